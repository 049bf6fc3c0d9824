"""The ``unified_planning`` planner: psalm's hypothesised domains planned by any installed UP
one-shot planner.

psalm's domain and task are rendered as PDDL and read by UP's ``PDDLReader`` in a UP
environment of the planner's own (no credits printed); the engine's plan comes back as psalm's
ground actions under the same names. The answer follows the ``fast_downward`` planner's
conventions: ``solved`` with a plan, ``unsolvable`` (proven, or an incomplete search that
ended) with candidate partial trajectories for growing subsets of the goal, ``timeout`` when
the time limit stopped the engine (counted as a safety net that fired), ``error`` when it ran
out of memory; an engine that fails or cannot take the problem raises :class:`BackendError`
naming the engine and the tail of its output.
"""

from __future__ import annotations

import contextlib
import os
import time
import warnings
from collections.abc import Iterator, Mapping
from typing import Any

import attrs
import structlog
from unified_planning.engines import PlanGenerationResultStatus
from unified_planning.exceptions import (
    UPException,
    UPNoRequestedEngineAvailableException,
    UPNoSuitableEngineAvailableException,
)

from psalm_core.errors import BackendError, BackendUnavailableError, ConfigError
from psalm_core.grounding import simulate
from psalm_core.types import (
    Atom,
    Domain,
    GroundAction,
    Literal,
    PlanResult,
    Task,
    Trajectory,
    restore_state,
    saved_state,
)
from psalm_unified_planning.translation import up_environment, up_problem

log = structlog.get_logger(__name__)

PLANNER = "unified_planning"

_SOLVED = {PlanGenerationResultStatus.SOLVED_SATISFICING,
           PlanGenerationResultStatus.SOLVED_OPTIMALLY}
_UNSOLVABLE = {PlanGenerationResultStatus.UNSOLVABLE_PROVEN,
               PlanGenerationResultStatus.UNSOLVABLE_INCOMPLETELY}


def installed_planners() -> tuple[str, ...]:
    """The names of the installed UP engines that are one-shot planners."""
    factory = up_environment().factory
    return tuple(name for name in factory.engines
                 if factory.engine(name).is_oneshot_planner())


@contextlib.contextmanager
def _fixed_hash_seed() -> Iterator[None]:
    # NOTE: Fast Downward's translator iterates over sets of strings, so its output, and the
    # plan, depend on the hash seed of its process; UP starts it with psalm's environment, so
    # the seed is fixed there while the engine runs.
    previous = os.environ.get("PYTHONHASHSEED")
    os.environ["PYTHONHASHSEED"] = "0"
    try:
        yield
    finally:
        if previous is None:
            del os.environ["PYTHONHASHSEED"]
        else:
            os.environ["PYTHONHASHSEED"] = previous


@attrs.define
class UnifiedPlanningPlanner:
    """Plans with a UP one-shot planner, by engine name.

    :param engine: a UP engine name (``fast-downward``, ``pyperplan``, ...); None lets UP
        choose the first installed engine of its preference list that takes the problem.
    :param engine_params: the engine's own options, passed to UP's ``OneshotPlanner``.
    :param time_limit: seconds per :meth:`plan` call when the caller gives none; passed to
        the engine as UP's ``timeout`` (an engine that ignores it warns, and is not stopped).
    :param candidates: how many candidate partial trajectories to return at most (k).
    :param max_calls: engine calls per :meth:`plan` call, the full goal's included.
    """

    engine: str | None = None
    engine_params: Mapping[str, Any] = attrs.field(factory=dict)
    time_limit: float = 30.0
    candidates: int = 3
    max_calls: int = 8
    calls: int = attrs.field(default=0, init=False)
    _limits_hit: dict = attrs.field(factory=dict, init=False, repr=False)
    _environment: object = attrs.field(default=None, init=False, repr=False)

    def __attrs_post_init__(self) -> None:
        if self.engine is not None:
            known = installed_planners()
            if self.engine not in known:
                raise ConfigError(f"planner unified_planning: no installed UP one-shot planner "
                                  f"{self.engine!r}; installed: {', '.join(known) or 'none'}")
        if not isinstance(self.engine_params, Mapping):
            raise ConfigError(f"planner unified_planning: engine_params must be a mapping of "
                              f"the engine's options, got {self.engine_params!r}")
        self.engine_params = dict(self.engine_params)
        if not isinstance(self.time_limit, (int, float)) or not self.time_limit > 0:
            raise ConfigError(f"planner unified_planning: time_limit must be positive, "
                              f"got {self.time_limit!r}")
        for name, low in (("candidates", 0), ("max_calls", 1)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ConfigError(f"planner unified_planning: {name} must be an integer "
                                  f">= {low}, got {value!r}")

    # NOTE: the run state is pickled after every iteration; the UP environment holds engines
    # and problems, and a restored planner makes its own.
    def __getstate__(self) -> dict:
        return saved_state(self, leave_out=("_environment",))

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)

    @property
    def engine_label(self) -> str:
        return self.engine or "chosen by UP"

    def plan(self, domain: Domain, task: Task, time_limit: float | None = None) -> PlanResult:
        """Plan for ``task`` on ``domain``; candidates for goal subsets when no plan is found.

        Raises :class:`BackendError` when the engine fails or refuses the problem, and
        :class:`BackendUnavailableError` when no installed engine takes it.
        """
        limit = self.time_limit if time_limit is None else float(time_limit)
        if not limit > 0:
            raise ConfigError(f"planner unified_planning: time limit must be positive, "
                              f"got {limit!r}")
        start = time.perf_counter()

        def result(status: str, plan=None, candidates=(), message: str = "") -> PlanResult:
            return PlanResult(status, plan=plan, candidates=candidates,
                              seconds=time.perf_counter() - start, message=message)

        if task.goal_reached(task.init):
            return result("solved", plan=(), message="the goal holds in the initial state")
        status, plan, message = self._solve(domain, task, limit, "search")
        calls = 1
        if status == "solved":
            log.info("plan_found", planner=PLANNER, engine=self.engine_label,
                     length=len(plan), seconds=round(time.perf_counter() - start, 3))
            return result(status, plan=plan, message=message)
        candidates = () if status != "unsolvable" else self._candidates(domain, task, limit,
                                                                        calls)
        log.info("plan_not_found", planner=PLANNER, engine=self.engine_label, status=status,
                 candidates=len(candidates), seconds=round(time.perf_counter() - start, 3))
        return result(status, candidates=candidates, message=message)

    def time_limits_hit(self) -> Mapping[str, int]:
        """How often the time limit stopped the engine: ``search`` (the full goal) and
        ``candidate_search`` (a subset of it)."""
        return {name: count for name, count in self._limits_hit.items() if count}

    # ------------------------------------------------------------------ internals

    def _solve(self, domain: Domain, task: Task, limit: float,
               limit_name: str) -> tuple[str, tuple[GroundAction, ...] | None, str]:
        """One engine call: (status, plan or None, message)."""
        if self._environment is None:
            self._environment = up_environment()
        problem = up_problem(domain, task, self._environment)
        command = ("unified_planning", "OneshotPlanner", self.engine_label)
        if self.engine is not None:
            engine_class = self._environment.factory.engine(self.engine)
            if not engine_class.supports(problem.kind):
                beyond = sorted(set(problem.kind.features)
                                - set(engine_class.supported_kind().features))
                raise BackendError(f"UP planner {self.engine} cannot take the problem of "
                                   f"domain {domain.name!r}: it does not support "
                                   f"{', '.join(beyond) or 'its kind'}", command=command)
        self.calls += 1
        try:
            with self._environment.factory.OneshotPlanner(
                    name=self.engine, params=self.engine_params or None,
                    problem_kind=problem.kind) as engine:
                command = ("unified_planning", "OneshotPlanner", engine.name)
                with warnings.catch_warnings(), _fixed_hash_seed():
                    warnings.filterwarnings("ignore", message=".*does not support timeout")
                    answer = engine.solve(problem, timeout=limit)
        except UPException as exc:
            error = BackendUnavailableError if isinstance(exc, (
                UPNoSuitableEngineAvailableException,
                UPNoRequestedEngineAvailableException)) else BackendError
            raise error(f"UP planner {self.engine_label} cannot solve the problem of domain "
                        f"{domain.name!r}: {' '.join(str(exc).split())}",
                        command=command) from exc
        output = "\n".join(m.message for m in answer.log_messages or () if m.message)
        status = answer.status
        label = f"UP planner {answer.engine_name or self.engine_label}"
        if status in _SOLVED or (status == PlanGenerationResultStatus.INTERMEDIATE
                                 and answer.plan is not None):
            plan = tuple(GroundAction(a.action.name, tuple(p.object().name
                                                            for p in a.actual_parameters))
                         for a in answer.plan.actions)
            return "solved", plan, f"{label}: {status.name}"
        if status in _UNSOLVABLE:
            return "unsolvable", None, f"{label} found no plan ({status.name})"
        if status in (PlanGenerationResultStatus.TIMEOUT,
                      PlanGenerationResultStatus.INTERMEDIATE):
            self._limits_hit[limit_name] = self._limits_hit.get(limit_name, 0) + 1
            log.info("time_limit_hit", planner=PLANNER, limit=limit_name)
            return "timeout", None, f"{label}: no answer within {limit:.1f} s"
        if status == PlanGenerationResultStatus.MEMOUT:
            return "error", None, f"{label} ran out of memory"
        raise BackendError(f"{label} failed: {status.name}", command=command, output=output)

    def _candidates(self, domain: Domain, task: Task, limit: float,
                    calls: int) -> tuple[Trajectory, ...]:
        """Plans for a greedily grown subset of the goal, the ``candidates`` longest first, as
        the ``fast_downward`` planner makes them: the goal literals that hold come first, and
        a literal is kept when the plan so far, or else the engine, reaches the subset with
        it. A call that times out leaves its literal out."""
        if self.candidates == 0:
            return ()
        per_call = max(2.0, limit / self.max_calls)
        order = [g for g in task.goal if g.holds_in(task.init)]
        order += [g for g in task.goal if not g.holds_in(task.init)]
        subset: list[Literal] = []
        state: frozenset[Atom] = frozenset(task.init)
        found: list[tuple[GroundAction, ...]] = []
        for literal in order:
            trial = [*subset, literal]
            if all(g.holds_in(state) for g in trial):
                subset = trial
                continue
            if len(trial) == len(task.goal):
                continue  # the full goal has no plan
            if calls >= self.max_calls:
                break
            status, plan, _ = self._solve(domain, attrs.evolve(task, goal=tuple(trial)),
                                          per_call, "candidate_search")
            calls += 1
            if status != "solved":
                continue
            subset = trial
            states, _ = simulate(domain, domain.semantics, task, plan)
            state = states[-1]
            if plan:
                found.append(plan)
        distinct: list[tuple[GroundAction, ...]] = []
        for plan in sorted(found, key=len, reverse=True):
            if plan not in distinct:
                distinct.append(plan)
        return tuple(Trajectory(plan, source=PLANNER) for plan in distinct[:self.candidates])
