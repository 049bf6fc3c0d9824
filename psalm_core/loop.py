"""The learning loop (paper section 4): sample, execute, generate semantics, update memory,
sample a domain, plan; until the planner's plan reaches the goal.

One iteration:
1. the sampler proposes ``l`` trajectories from the task, the beliefs, up to ``k`` candidate
   partial trajectories from the planner and up to ``g`` earlier failed trajectories;
2. each is checked by prospection against a hypothesis sampled from memory;
3. the environment executes it; NES counts every executed action, the failing one too, and NR
   every execution that does not reach the goal;
4. every semantics generator predicts literals from the feedback and memory folds them in;
   with ``stop_when="goal"`` an execution that reaches the goal ends the run here;
5. a hypothesis is sampled from memory and planned on; a plan is executed (and learned from,
   as in step 3-4); if it reaches the goal the run succeeds. Without a plan, the planner's
   candidates feed step 1 of the next iteration.

A generator that fails (a :class:`BackendError`) costs only its own predictions: memory still
takes the other generators' predictions, the execution is recorded with the error, and the
failed generator sits out the rest of the iteration, which goes on (planner, plan execution)
and counts as a backend error. ``MAX_CONSECUTIVE_BACKEND_ERRORS`` such iterations in a row,
or one :class:`BackendUnusableError` (a missing or rejected key: retrying cannot help), stop
the run with stop_reason ``backend_error``; what was learned stays, and ``--resume`` goes on.

After every iteration the run directory holds the log line, the learned domain so far and a
signed, pickled :class:`RunState` (:mod:`psalm_core.run_files`); ``Learner.resume`` continues
from it. Every iteration draws from its
own ``random.Random(seed, iteration)``, so a resumed run repeats the uninterrupted one.
"""

from __future__ import annotations

import json
import random
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import attrs
import pluggy
import structlog

from psalm_core.components import (
    BuildContext,
    CarriedOver,
    FailedTrajectory,
    KeepsState,
    LearnerView,
    LearnsFromErrors,
    OffersPrior,
    ReportsStatuses,
    ReportsTimeLimits,
    ReportsUndecided,
)
from psalm_core.config import ComponentSpec, LearnConfig
from psalm_core.errors import (
    BackendError,
    BackendUnusableError,
    BudgetExhaustedError,
    ConfigError,
    PsalmError,
)
from psalm_core.grounding import GroundingIndex
from psalm_core.metrics import (
    RunSummary,
    extra_literals,
    missed_literals,
    score_semantics,
    total_usage,
)
from psalm_core.pddl_io import render_domain
from psalm_core.prospection import prospect
from psalm_core.registry import Registry, default_registry, observer_manager, observer_methods
from psalm_core.run_files import (
    dump_state,
    load_state_bytes,
    lock_run_dir,
    unlock_run_dir,
    write_atomic,
)
from psalm_core.stopping import STOP_RULES
from psalm_core.types import (
    Domain,
    Feedback,
    GroundAction,
    PlanResult,
    Semantics,
    Task,
    Trajectory,
    restore_state,
    saved_state,
)

log = structlog.get_logger(__name__)

STATE_FILE = "state.pkl"
LOG_FILE = "log.jsonl"
SUMMARY_FILE = "summary.json"
LEARNED_FILE = "learned-domain.pddl"
MAX_CONSECUTIVE_BACKEND_ERRORS = 3


@attrs.frozen
class RunInfo:
    domain: str
    task: str
    seed: int
    config: dict
    run_dir: Path | None
    resumed_from: int


@attrs.frozen
class ExecutionRecord:
    """One execution in the environment, as the log keeps it."""

    source: str
    plan: tuple[str, ...]
    executed_steps: int
    goal_reached: bool
    failure: dict | None
    unsatisfied_goals: tuple[str, ...]
    learned: dict
    # The fewest steps after which the state met the goal in this execution; None if none did.
    goal_seen_after: int | None = None
    # The generators that failed on this execution: {"generator": name, "error": message}.
    errors: tuple[dict, ...] = ()


@attrs.frozen
class IterationRecord:
    """One line of ``log.jsonl``."""

    iteration: int
    executions: tuple[ExecutionRecord, ...]
    planner: dict
    resets: int
    executed_steps: int
    learned_literals: int
    success: bool
    seconds: float
    beliefs: dict

    def to_json(self) -> dict:
        return attrs.asdict(self)


@attrs.define
class Components:
    environment: Any
    planner: Any
    sampler: Any
    generators: list[Any]
    memory: Any


@attrs.define(getstate_setstate=False)
class RunState:
    """Everything needed to continue a run, pickled after every iteration."""

    config: LearnConfig
    skeleton: Domain
    task: Task
    true_domain: Domain | None
    components: Components
    iteration: int = 0
    resets: int = 0
    executed_steps: int = 0
    planner_calls: int = 0
    backend_errors: int = 0
    consecutive_backend_errors: int = 0
    idle_iterations: int = 0
    candidates: tuple[Trajectory, ...] = ()
    failed: list[FailedTrajectory] = attrs.field(factory=list)
    failing_prefixes: set[tuple[GroundAction, ...]] = attrs.field(factory=set)
    success: bool = False
    stop_reason: str = ""
    wall_seconds: float = 0.0
    domain_label: str = ""
    continued_from: str = ""
    # The folder the domain and task came from, when they came from one (psalm report
    # evaluates on its tasks).
    domain_folder: str = ""
    # (iteration, steps into its execution) where an executed state first met the goal.
    goal_seen_at: tuple[int, int] | None = None
    # The error that stopped the run, when a backend did.
    stop_detail: str = ""

    def __getstate__(self) -> dict:
        return saved_state(self)

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)


def goal_seen_after(feedback: Feedback, task: Task) -> int | None:
    """The fewest executed steps after which the state met the goal, replayed from the
    reported transitions; None if no state of this execution met it."""
    for steps, state in enumerate(feedback.states(task.init)):
        if task.goal_reached(state):
            return steps
    return None


def build_components(config: LearnConfig, context: BuildContext,
                     registry: Registry) -> Components:
    return Components(
        environment=registry.build("environment", config.environment, context),
        planner=registry.build("planner", config.planner, context),
        sampler=registry.build("trajectory_sampler", config.sampler, context),
        generators=[registry.build("semantics_generator", g, context)
                    for g in config.generators],
        memory=registry.build("memory_policy", config.memory, context),
    )


def _plugins(pm: pluggy.PluginManager | None, registry: Registry | None
             ) -> tuple[pluggy.PluginManager | None, Registry]:
    """The given manager and registry, or those of the installed plugins."""
    if registry is not None:
        return pm, registry
    if pm is not None:
        return pm, Registry.from_plugin_manager(pm)
    return default_registry()


@attrs.define
class Learner:
    """Runs the loop over a :class:`RunState`, writing the run directory as it goes."""

    state: RunState
    run_dir: Path | None = None
    pm: pluggy.PluginManager | None = None
    observers: list[Any] = attrs.field(factory=list)
    _index: GroundingIndex | None = None
    _last_saved: bytes | None = None

    # ------------------------------------------------------------------ construction

    @classmethod
    def create(cls, config: LearnConfig, skeleton: Domain, task: Task,
               true_domain: Domain | None = None, run_dir: str | Path | None = None,
               registry: Registry | None = None, pm: pluggy.PluginManager | None = None,
               domain_label: str = "", continue_from: str | Path | None = None,
               domain_folder: str | Path | None = None) -> Learner:
        """A new run. With ``continue_from`` (an earlier run's directory) the run starts from
        that run's memory and generators, learned on another task of the same domain."""
        pm, registry = _plugins(pm, registry)
        skeleton = skeleton.skeleton()
        path = Path(run_dir) if run_dir is not None else None
        if path is not None:
            path.mkdir(parents=True, exist_ok=True)
            lock_run_dir(path)
            if (path / STATE_FILE).exists():
                unlock_run_dir(path)
                raise ConfigError(f"{path} already holds a run; use --resume {path} to continue "
                                  "it, or choose another --out")
        context = BuildContext(skeleton=skeleton, task=task, true_domain=true_domain,
                               seed=config.seed, run_dir=path, registry=registry,
                               resets=config.resets, errors=config.errors)
        components = build_components(config, context, registry)
        _check_error_modes(config, components)
        _check_resets(config, components.environment)
        if continue_from is not None:
            _carry_over(Path(continue_from), config, skeleton, components)
        # NOTE: built observers (progress bars, open files) stay out of the pickled state; named
        # ones are rebuilt on resume.
        stored = config.evolve(observers=tuple(o for o in config.observers
                                               if isinstance(o, ComponentSpec)))
        state = RunState(config=stored, skeleton=skeleton, task=task, true_domain=true_domain,
                         components=components, domain_label=domain_label or skeleton.name,
                         continued_from=str(continue_from) if continue_from else "",
                         domain_folder=str(domain_folder) if domain_folder else "")
        learner = cls(state=state, run_dir=path, pm=pm)
        learner.observers = [registry.build("observer", o, context)
                             for o in config.observers]
        if path is not None:
            (path / LOG_FILE).write_text("")
        return learner

    @classmethod
    def resume(cls, run_dir: str | Path, registry: Registry | None = None,
               pm: pluggy.PluginManager | None = None,
               max_iterations: int | None = None) -> Learner:
        path = Path(run_dir)
        if path.is_dir():
            lock_run_dir(path)
        try:
            state = load_state(path, "to resume")
        except BaseException:
            unlock_run_dir(path)
            raise
        if max_iterations is not None:
            state.config = state.config.evolve(max_iterations=max_iterations)
        resumable = ["interrupted", "backend_error", "budget"]
        if state.iteration < state.config.max_iterations:
            resumable.append("max_iterations")
        if state.stop_reason in resumable:
            state.stop_reason = ""
            state.stop_detail = ""
            state.consecutive_backend_errors = 0
        _truncate_log(path / LOG_FILE, state.iteration)
        pm, registry = _plugins(pm, registry)
        context = BuildContext(skeleton=state.skeleton, task=state.task,
                               true_domain=state.true_domain, seed=state.config.seed,
                               run_dir=path, registry=registry, resets=state.config.resets,
                               errors=state.config.errors)
        learner = cls(state=state, run_dir=path, pm=pm)
        learner.observers = [registry.build("observer", o, context)
                             for o in state.config.observers]
        return learner

    # ------------------------------------------------------------------ helpers

    @property
    def index(self) -> GroundingIndex:
        if self._index is None:
            self._index = GroundingIndex.build(self.state.skeleton, self.state.task)
        return self._index

    def _notify(self, hook: str, **kwargs: Any) -> None:
        """One pluggy call reaches the plugins' implementations of ``hook`` and the run's
        observers' methods of that name: the observers in their order, after the plugins'
        ``tryfirst`` implementations and before the others."""
        if self.pm is None:
            self.pm = observer_manager()
        caller = getattr(self.pm.hook, hook)
        methods = observer_methods(self.observers, hook)
        if methods:
            # NOTE: pluggy calls the methods it is given last first.
            caller.call_extra(list(reversed(methods)), kwargs)
        else:
            caller(**kwargs)

    @property
    def _online(self) -> bool:
        """The environment never resets: each plan goes on from where the last one ended."""
        return self.state.config.resets == "never"

    def _start(self) -> frozenset | None:
        """Where the next plan starts: None for the task's initial state (the environment
        resets), else the state the environment is in."""
        return self.state.components.environment.state() if self._online else None

    def _no_plan_detail(self, result: PlanResult) -> str:
        where = ("from the state the world is in (it does not reset)" if self._online
                 else "from the initial state")
        said = f": {result.message}" if result.message else ""
        return (f"nothing left to try, and the planner found no plan to the goal {where} under "
                f"the hypothesis ({result.status}{said})")

    def _task_now(self) -> Task:
        """The task as the next plan sees it: from the state the environment is in."""
        start = self._start()
        s = self.state
        return s.task if start is None else attrs.evolve(s.task, init=start)

    def _view(self, hypothesis) -> LearnerView:
        s = self.state
        long_failures = [f for f in s.failed if f.feedback.executed_steps >= 3]
        memory = s.components.memory
        return LearnerView(
            skeleton=s.skeleton, task=self._task_now(), index=self.index, hypothesis=hypothesis,
            beliefs=s.components.memory.beliefs(), candidates=s.candidates,
            failed=tuple(long_failures[-s.config.failed_trajectories:])
            if s.config.failed_trajectories else (),
            iteration=s.iteration + 1, trajectory_length=s.config.prospection_steps or 10,
            statuses=memory.statuses() if isinstance(memory, ReportsStatuses) else None,
            goal_seen=s.goal_seen_at is not None, planner=s.components.planner,
            planner_time_limit=s.config.planner_time_limit, errors=s.config.errors,
            resets=s.config.resets)

    def _is_known_failure(self, actions: Sequence[GroundAction]) -> bool:
        return any(tuple(actions[:n]) in self.state.failing_prefixes
                   for n in range(1, len(actions) + 1))

    def _select_candidates(self, result: PlanResult) -> tuple[Trajectory, ...]:
        fresh = [c for c in result.candidates if c.actions
                 and not self._is_known_failure(c.actions)]
        fresh.sort(key=len, reverse=True)
        return tuple(fresh[:self.state.config.candidate_trajectories])

    def _execute(self, trajectory: Trajectory, view: LearnerView,
                 failed: dict[int, BackendError]) -> tuple[Feedback, ExecutionRecord]:
        """Execute ``trajectory`` and learn from it. A generator that fails is added to
        ``failed`` (by position) and sits out the iteration's later executions."""
        s = self.state
        feedback = s.components.environment.execute(trajectory.actions).with_reasons(
            s.config.errors)
        s.executed_steps += feedback.executed_steps
        online = self._online
        if not feedback.goal_reached and not online:
            s.resets += 1
        seen_after = goal_seen_after(feedback, s.task)
        if seen_after is not None and s.goal_seen_at is None:
            s.goal_seen_at = (s.iteration + 1, seen_after)
        if feedback.failure is not None:
            if not online:  # a prefix fails again only from the same state
                s.failing_prefixes.add(tuple(trajectory.actions[:feedback.failure.step + 1]))
            s.failed.append(FailedTrajectory(trajectory, feedback))
            del s.failed[:-50]
        predictions = []
        errors = []
        for number, generator in enumerate(s.components.generators):
            if number in failed:
                continue
            try:
                predictions.extend(generator.generate(feedback, view))
            except BackendError as exc:
                failed[number] = exc
                name = self._generator_name(number)
                errors.append({"generator": name, "error": str(exc)})
                log.error("generator_failed", iteration=s.iteration + 1, generator=name,
                          error=str(exc))
        before = _literal_keys(s.components.memory.beliefs())
        s.components.memory.update(predictions)
        after = _literal_keys(s.components.memory.beliefs())
        learned: dict[str, list[str]] = {}
        for action, literal in sorted(after - before):
            learned.setdefault(action, []).append(literal)
        failure = None
        if feedback.failure is not None:
            failure = {"step": feedback.failure.step, "action": str(feedback.failure.action),
                       "unsatisfied": [str(x) for x in feedback.failure.unsatisfied]}
        record = ExecutionRecord(
            source=trajectory.source, plan=tuple(str(a) for a in trajectory.actions),
            executed_steps=feedback.executed_steps, goal_reached=feedback.goal_reached,
            failure=failure, unsatisfied_goals=tuple(str(g) for g in feedback.unsatisfied_goals),
            learned=learned, goal_seen_after=seen_after, errors=tuple(errors))
        return feedback, record

    def _generator_name(self, number: int) -> str:
        spec = self.state.config.generators[number]
        return spec.name if isinstance(spec, ComponentSpec) else type(spec).__name__

    def _backend_failed(self, exc: BackendError, number: int) -> None:
        """Count an iteration in which a backend failed; stop the run when it cannot go on."""
        s = self.state
        s.backend_errors += 1
        s.consecutive_backend_errors += 1
        log.error("backend_error", iteration=number, error=str(exc))
        unusable = isinstance(exc, BackendUnusableError)
        if not s.stop_reason and (unusable or s.consecutive_backend_errors
                                  >= MAX_CONSECUTIVE_BACKEND_ERRORS):
            s.stop_reason = "backend_error"
            s.stop_detail = str(exc)

    # ------------------------------------------------------------------ the loop

    def _apply_priors(self) -> None:
        """Generators that offer a prior seed the memory before anything runs (paper section
        5.4: beliefs predicted from action names and parameters alone)."""
        view = self._view(Semantics())
        for generator in self.state.components.generators:
            if isinstance(generator, OffersPrior):
                self.state.components.memory.update(generator.prior(view))

    def iterate(self) -> IterationRecord:
        s = self.state
        started = time.perf_counter()
        number = s.iteration + 1
        rng = random.Random(s.config.seed * 1_000_003 + number)
        memory = s.components.memory
        executions: list[ExecutionRecord] = []
        planner_info: dict[str, Any] = {}
        failed: dict[int, BackendError] = {}
        rule = STOP_RULES[s.config.stop_when]
        try:
            if number == 1 and not s.continued_from:
                self._apply_priors()
            view = self._view(memory.sample(rng))
            proposals = s.components.sampler.propose(view, rng,
                                                     s.config.trajectories_per_iteration)
            reached = False
            # Online, only the first proposal: the others were made for the state it leaves.
            tried = 1 if self._online else s.config.trajectories_per_iteration
            for proposal in proposals[:tried]:
                trajectory = prospect(proposal, self.index, view.hypothesis,
                                      s.config.prospection_steps, rng, start=self._start())
                feedback, record = self._execute(trajectory, view, failed)
                executions.append(record)
                _raise_unusable(failed)
                if feedback.goal_reached and rule.ends_at_goal:
                    reached = True
                    break
            result = None
            if reached:
                planner_info = {"status": "skipped", "reason": "goal reached"}
                s.success = True
                s.stop_reason = "goal_reached"
                s.candidates = ()
            else:
                skipped = rule.skip_planning(s, proposals, self._undecided)
                if skipped is not None:
                    planner_info = skipped
                else:
                    hypothesis = memory.sample(rng)
                    domain = s.skeleton.with_semantics(hypothesis)
                    s.planner_calls += 1
                    result = s.components.planner.plan(domain, self._task_now(),
                                                       s.config.planner_time_limit)
                    planner_info = {"status": result.status,
                                    "seconds": round(result.seconds, 3),
                                    "plan_length": len(result.plan) if result.solved else None,
                                    "candidates": len(result.candidates)}
            if result is None:
                s.idle_iterations = 0
            elif result.solved:
                plan = Trajectory(result.plan, source="planner")
                feedback, record = self._execute(plan, self._view(hypothesis), failed)
                executions.append(record)
                _raise_unusable(failed)
                if feedback.goal_reached:
                    rule.plan_reached_goal(s)
                else:
                    valid = result.plan[:len(feedback.transitions)]
                    s.candidates = (Trajectory(valid, source="planner-prefix"),) if valid else ()
            else:
                s.candidates = self._select_candidates(result)
                rule.no_plan(s, proposals, self._undecided)
                if s.stop_reason and not s.stop_detail:
                    s.stop_detail = self._no_plan_detail(result)
            if failed:
                self._backend_failed(next(iter(failed.values())), number)
            else:
                s.consecutive_backend_errors = 0
        except BackendError as exc:
            planner_info = {"status": "backend_error", "error": str(exc)}
            self._backend_failed(exc, number)
        if self._online:
            s.candidates = ()  # prefixes planned from a state the environment has left
        s.iteration = number
        seconds = time.perf_counter() - started
        s.wall_seconds += seconds
        beliefs = memory.beliefs()
        record = IterationRecord(
            iteration=number, executions=tuple(executions), planner=planner_info,
            resets=s.resets, executed_steps=s.executed_steps,
            learned_literals=len(_literal_keys(beliefs)), success=s.success,
            seconds=round(seconds, 4), beliefs=beliefs)
        if s.iteration >= s.config.max_iterations and not s.stop_reason:
            s.stop_reason = "max_iterations"
        self._persist(record)
        self._notify("psalm_on_iteration", record=record)
        return record

    def _undecided(self) -> dict[str, dict[str, str]]:
        return undecided_of(self.state.components)

    def run(self) -> RunSummary:
        """Iterate until the run stops; the run directory's lock is released however it ends."""
        try:
            return self._run()
        finally:
            if self.run_dir is not None:
                unlock_run_dir(self.run_dir)

    def _run(self) -> RunSummary:
        s = self.state
        self._notify("psalm_on_run_start", run=RunInfo(
            domain=s.domain_label, task=s.task.name, seed=s.config.seed,
            config=s.config.describe(), run_dir=self.run_dir, resumed_from=s.iteration))
        log.info("run_start", domain=s.domain_label, task=s.task.name, seed=s.config.seed,
                 iteration=s.iteration)
        self._save_state()
        try:
            while not s.stop_reason and s.iteration < s.config.max_iterations:
                self.iterate()
        except BudgetExhaustedError as exc:
            # The half-done iteration is dropped: the run goes back to the last finished one,
            # which --resume (with a larger budget) repeats; cached answers make that free.
            log.warning("budget_exhausted", iteration=s.iteration, reason=str(exc))
            if self._last_saved is not None:
                self.state = s = load_state_bytes(self._last_saved, Path(STATE_FILE))
            s.stop_reason = "budget"
        except KeyboardInterrupt:
            # NOTE: the state on disk is that of the last finished iteration; the half-done
            # one in memory is never saved, so that --resume repeats it from its start.
            log.warning("run_interrupted", iteration=s.iteration)
            s.stop_reason = "interrupted"
            self._notify("psalm_on_run_end", summary=self.summary())
            raise
        if not s.stop_reason:
            s.stop_reason = "max_iterations"
        self._save_state()
        summary = self.summary()
        if self.run_dir is not None:
            write_atomic(self.run_dir / SUMMARY_FILE,
                         json.dumps(summary.to_json(), indent=2).encode())
        self._notify("psalm_on_run_end", summary=summary)
        return summary

    # ------------------------------------------------------------------ outputs

    def learned_domain(self) -> Domain:
        return self.state.skeleton.with_semantics(self.state.components.memory.final())

    def summary(self) -> RunSummary:
        s = self.state
        learned = s.components.memory.final()
        scores = (score_semantics(learned, s.true_domain.semantics)
                  if s.true_domain is not None else None)
        undecided = self._undecided()
        usage = total_usage([s.components.environment, s.components.planner,
                             s.components.sampler, *s.components.generators,
                             s.components.memory])
        return RunSummary(
            domain=s.domain_label, task=s.task.name, seed=s.config.seed, config=s.config.name,
            stop_when=s.config.stop_when, errors=s.config.errors, reset_mode=s.config.resets,
            success=s.success, stop_reason=s.stop_reason or "running", iterations=s.iteration,
            resets=s.resets, executed_steps=s.executed_steps,
            recall=round(scores.recall, 4) if scores else None,
            precision=round(scores.precision, 4) if scores else None,
            f1=round(scores.f1, 4) if scores else None,
            learned_literals=learned.literal_count(),
            true_literals=scores.true_literals if scores else None,
            llm_calls=int(usage["llm_calls"]), llm_cost_usd=usage["llm_cost_usd"],
            prompt_tokens=int(usage["prompt_tokens"]),
            completion_tokens=int(usage["completion_tokens"]),
            cached_calls=int(usage["cached_calls"]), wall_seconds=round(s.wall_seconds, 3),
            planner_calls=s.planner_calls, backend_errors=s.backend_errors,
            missed_literals=missed_literals(learned, s.true_domain.semantics)
            if s.true_domain is not None else {},
            extra_literals=extra_literals(learned, s.true_domain.semantics)
            if s.true_domain is not None else {},
            undecided=undecided, continued_from=s.continued_from,
            goal_seen_at=list(s.goal_seen_at) if s.goal_seen_at else None,
            time_limits_hit=self.time_limits_hit(), stop_detail=s.stop_detail,
            llm_requests=int(usage["llm_requests"]), llm_retries=int(usage["llm_retries"]),
            llm_failed_calls=int(usage["llm_failed_calls"]),
            llm_dropped_items=int(usage["llm_dropped_items"]))

    def time_limits_hit(self) -> dict[str, int]:
        """The wall-clock safety nets that fired in this run, by component kind and name."""
        c = self.state.components
        found: dict[str, int] = {}
        for kind, component in (("environment", c.environment), ("planner", c.planner),
                                ("sampler", c.sampler), ("memory", c.memory),
                                *(("generator", g) for g in c.generators)):
            if isinstance(component, ReportsTimeLimits):
                for name, count in component.time_limits_hit().items():
                    if count:
                        key = f"{kind}.{name}"
                        found[key] = found.get(key, 0) + int(count)
        return dict(sorted(found.items()))

    def _save_state(self) -> None:
        try:
            data = dump_state(self.state)
        except Exception as exc:
            raise PsalmError(f"cannot save the run state (a component is not picklable): "
                             f"{exc}") from exc
        self._last_saved = data
        if self.run_dir is not None:
            write_atomic(self.run_dir / STATE_FILE, data)

    def _persist(self, record: IterationRecord) -> None:
        if self.run_dir is None:
            self._save_state()
            return
        with open(self.run_dir / LOG_FILE, "a", encoding="utf-8") as handle:
            handle.write(json.dumps(record.to_json(), sort_keys=True) + "\n")
        write_atomic(self.run_dir / LEARNED_FILE, render_domain(self.learned_domain()).encode())
        self._save_state()


def undecided_of(components: Components) -> dict[str, dict[str, str]]:
    """What the components that report it say is left open, per action, with the reason."""
    undecided: dict[str, dict[str, str]] = {}
    for component in (*components.generators, components.memory):
        if isinstance(component, ReportsUndecided):
            for action, items in component.undecided().items():
                undecided[action] = dict(items)
    return undecided


def load_state(run_dir: str | Path, purpose: str) -> RunState:
    """The run state saved in ``run_dir``; a ConfigError saying there is no run ``purpose``
    ("to resume") when it is missing, or why it cannot be read."""
    path = Path(run_dir) / STATE_FILE
    if not path.exists():
        raise ConfigError(f"{run_dir} holds no run {purpose} (no {STATE_FILE})")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror}") from exc
    try:
        state = load_state_bytes(data, path)
    except ConfigError:
        raise
    except Exception as exc:  # NOTE: unpickling raises anything a missing plugin class causes
        raise ConfigError(f"cannot read {path}: {exc}") from exc
    if not isinstance(state, RunState):
        raise ConfigError(f"{path} holds a {type(state).__name__}, not a psalm run state")
    return state


def _carry_over(previous_dir: Path, config: LearnConfig, skeleton: Domain,
                components: Components) -> None:
    """Replace the fresh memory and generators by those of the run in ``previous_dir``."""
    previous = load_state(previous_dir, "to continue from")
    if previous.skeleton.name != skeleton.name or [a.name for a in previous.skeleton.actions
                                                    ] != [a.name for a in skeleton.actions]:
        raise ConfigError(f"{previous_dir} learned domain {previous.skeleton.name!r}; it "
                          f"cannot be continued on {skeleton.name!r}")
    for part in ("memory", "generators"):
        if getattr(previous.config, part) != getattr(config, part):
            raise ConfigError(f"{previous_dir} used {part} {getattr(previous.config, part)}; "
                              f"continue it with the same {part}, not "
                              f"{getattr(config, part)}")
    # What was learned comes over; what belongs to a run (an LLM client with its counters,
    # budget, ledger and cache folder) is the freshly built component's.
    for carried, fresh in zip(previous.components.generators, components.generators):
        if isinstance(carried, CarriedOver):
            carried.take_run_parts(fresh)
    components.memory = previous.components.memory
    components.generators = previous.components.generators


def _check_resets(config: LearnConfig, environment: object) -> None:
    if isinstance(environment, KeepsState):
        if environment.resets != config.resets:
            raise ConfigError(f"the environment {config.environment!s} was built with "
                              f"resets={environment.resets!r}; this run's are "
                              f"{config.resets!r}")
    elif config.resets == "never":
        raise ConfigError(f"resets='never' needs an environment that goes on from where it "
                          f"is; {config.environment!s} does not say which state it is in")


def _check_error_modes(config: LearnConfig, components: Components) -> None:
    for spec, generator in zip(config.generators, components.generators):
        if isinstance(generator, LearnsFromErrors) and config.errors not in (
                modes := generator.error_modes()):
            raise ConfigError(f"the semantics generator {spec!s} learns only where failures "
                              f"say errors={'|'.join(sorted(modes))}; this run's errors are "
                              f"{config.errors!r}")


def _raise_unusable(failed: dict[int, BackendError]) -> None:
    """A generator's failure that retrying cannot mend ends the iteration, and the run."""
    for exc in failed.values():
        if isinstance(exc, BackendUnusableError):
            raise exc


def _literal_keys(beliefs: dict) -> set[tuple[str, str]]:
    return {(action, f"{kind} {literal}") for action, kinds in beliefs.items()
            for kind, literals in kinds.items() for literal in literals}


def _truncate_log(path: Path, iteration: int) -> None:
    """Drop log lines past the saved state (written before a crash cut the iteration short)."""
    if not path.exists():
        return
    kept = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            if json.loads(line)["iteration"] <= iteration:
                kept.append(line)
        except (ValueError, KeyError):
            break
    path.write_text("".join(f"{line}\n" for line in kept), encoding="utf-8")
