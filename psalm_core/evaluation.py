"""Evaluate a learned domain: plan every task with it, check each plan in the true domain.

The true domain is planned with the same planner and limit, so a learned domain is judged
against what is achievable at all (floortile's true domain itself times out on most tasks).
The limit is a task's whole planning budget for each domain: the planner's own checks and
grounding count against it. Answers of a registered planner are cached on disk per domain,
task, planner and limit: the true domain is planned once, and so is a learned domain that
several seeds arrive at. The cache can never break an evaluation (:mod:`psalm_core.cache`): an
entry that is not exactly one this module writes, for this task, is a miss.
"""

from __future__ import annotations

import collections
import hashlib
import json
import math
import threading
import time
from concurrent.futures import ThreadPoolExecutor, wait
from pathlib import Path
from typing import Any

import attrs
import structlog

from psalm_core import processes
from psalm_core.cache import DiskCache
from psalm_core.components import BuildContext, ReportsTimeLimits
from psalm_core.config import ComponentSpec, as_component, cache_root
from psalm_core.errors import BackendError, ConfigError, Interrupted
from psalm_core.pddl_io import render_domain, render_task
from psalm_core.problems import DomainFolder
from psalm_core.registry import Registry, default_registry
from psalm_core.types import Domain, Feedback, Task

log = structlog.get_logger(__name__)

# Only the plan is judged: the candidate partial trajectories a learning run asks for when
# there is none would cost subgoal searches beyond the task's limit.
EVALUATION_PLANNER = ComponentSpec("fast_downward", {"candidates": 0})
# The statuses whose outcomes are cached: answers, not failures.
CACHED_STATUSES = ("valid", "invalid", "unsolvable", "timeout")


@attrs.frozen
class TaskOutcome:
    task: str
    solved: bool
    status: str
    plan_length: int | None
    seconds: float
    message: str = ""


@attrs.frozen
class EvaluationReport:
    domain: str
    learned_file: str
    time_limit: float
    rows: tuple[dict, ...]
    # The wall-clock safety nets that fired, by component kind and name ("environment.validate":
    # a VAL run stopped by its limit); answers taken from the cache count nothing.
    time_limits_hit: dict = attrs.field(factory=dict)

    @property
    def tasks_total(self) -> int:
        return len(self.rows)

    @property
    def tasks_solved_learned(self) -> int:
        return sum(row["learned"]["solved"] for row in self.rows)

    @property
    def tasks_solved_true(self) -> int:
        return sum(row["true"]["solved"] for row in self.rows)

    def to_json(self) -> dict:
        return {"domain": self.domain, "learned_file": self.learned_file,
                "time_limit": self.time_limit, "tasks_total": self.tasks_total,
                "tasks_solved_learned": self.tasks_solved_learned,
                "tasks_solved_true": self.tasks_solved_true,
                "time_limits_hit": dict(self.time_limits_hit), "tasks": list(self.rows)}

    def backend_errors(self) -> list[tuple[str, str, str]]:
        """``(task, "learned" or "true", message)`` of every plan or validation that failed."""
        return [(row["task"], side, row[side]["message"]) for row in self.rows
                for side in ("learned", "true") if row[side]["status"] == "backend_error"]


def _cache_dir() -> Path:
    return cache_root() / "plans"


def _limits(kind: str, component: Any) -> collections.Counter:
    """The safety nets of ``component`` that fired so far (a ready-made one counts across
    tasks: callers take differences)."""
    if not isinstance(component, ReportsTimeLimits):
        return collections.Counter()
    return collections.Counter({f"{kind}.{name}": int(count)
                                for name, count in component.time_limits_hit().items()})


def _solve(planner: Any, environment_spec: Any, domain: Domain, true_domain: Domain,
           task: Task, time_limit: float, registry: Registry,
           hits: collections.Counter) -> TaskOutcome:
    started = time.perf_counter()
    try:
        result = planner.plan(domain, task, time_limit)
    except BackendError as exc:
        return TaskOutcome(task.name, False, "backend_error", None,
                           time.perf_counter() - started, str(exc))
    if result.plan is None:
        return TaskOutcome(task.name, False, result.status, None, result.seconds, result.message)
    context = BuildContext(skeleton=true_domain.skeleton(), task=task, true_domain=true_domain)
    environment = registry.build("environment", environment_spec, context)
    before = _limits("environment", environment)
    try:
        feedback = environment.execute(result.plan)
    except BackendError as exc:
        return TaskOutcome(task.name, False, "backend_error", len(result.plan), result.seconds,
                           str(exc))
    finally:
        hits.update(_limits("environment", environment) - before)
    status = "valid" if feedback.goal_reached else "invalid"
    return TaskOutcome(task.name, feedback.goal_reached, status, len(result.plan),
                       result.seconds, outcome_message(feedback))


def outcome_message(feedback: Feedback) -> str:
    """Why an executed plan did not reach the goal, in one line ("" when it did)."""
    if feedback.failure is not None:
        return (f"step {feedback.failure.step + 1} {feedback.failure.action} fails: "
                + ", ".join(str(x) for x in feedback.failure.unsatisfied))
    if not feedback.goal_reached:
        return "goal not reached: " + ", ".join(str(g) for g in feedback.unsatisfied_goals)
    return ""


def _cached_outcome(planner_spec: Any, planner: Any, environment_spec: Any, domain: Domain,
                    folder: DomainFolder, task: Task, time_limit: float, registry: Registry,
                    hits: collections.Counter) -> TaskOutcome:
    """``_solve`` through a disk cache: a domain, a task, a planner and a limit give the same
    answer every time (seeds that learn the same domain are planned once). Planner objects
    passed in ready-made are not cached: their name says nothing of what they do."""
    if not isinstance(planner_spec, ComponentSpec):
        return _solve(planner, environment_spec, domain, folder.domain, task, time_limit,
                      registry, hits)
    key = hashlib.sha256(json.dumps([
        render_domain(domain), render_domain(folder.domain), render_task(task, folder.domain),
        str(planner_spec), str(environment_spec), time_limit]).encode()).hexdigest()[:24]
    cache = DiskCache(_cache_dir(), "plan cache")
    cached = outcome_from_json(cache.read(f"{key}.json"), task.name)
    if cached is not None:
        return cached
    outcome = _solve(planner, environment_spec, domain, folder.domain, task, time_limit,
                     registry, hits)
    if outcome.status in CACHED_STATUSES:
        cache.write(f"{key}.json", attrs.asdict(outcome))
    return outcome


def outcome_from_json(entry: Any, task: str) -> TaskOutcome | None:
    """The outcome a cache entry holds for ``task``, or None unless the entry is exactly what
    ``attrs.asdict`` of a cached TaskOutcome of that task gives."""
    names = {a.name for a in attrs.fields(TaskOutcome)}
    if not isinstance(entry, dict) or set(entry) != names:
        return None
    length, seconds, status = entry["plan_length"], entry["seconds"], entry["status"]
    planned = status in ("valid", "invalid")
    if not (entry["task"] == task and status in CACHED_STATUSES
            and entry["solved"] is (status == "valid")
            and isinstance(entry["message"], str)
            and (type(length) is int and length >= 0 if planned else length is None)
            and type(seconds) in (int, float) and math.isfinite(seconds) and seconds >= 0):
        return None
    return TaskOutcome(**entry)


def check_fits(folder: DomainFolder, learned: Domain, learned_file: str = "") -> None:
    """Refuse a learned domain that is not of ``folder``'s domain: its actions and their
    parameter types must be those of the folder's (a learned domain of another domain would
    plan nothing, or plans that VAL refuses, without a word about why)."""
    def signatures(domain: Domain) -> dict[str, tuple[str, ...]]:
        return {a.name: tuple(p.type for p in a.parameters) for a in domain.actions}

    where = f"{learned_file}: " if learned_file else ""
    expected, found = signatures(folder.domain), signatures(learned)
    for name, types in expected.items():
        if name not in found:
            raise ConfigError(f"{where}the learned domain has no action {name!r}; expected "
                              f"the actions of {folder.path} ({', '.join(expected)})")
        if found[name] != types:
            raise ConfigError(f"{where}action {name!r} has parameters of types "
                              f"({' '.join(found[name])}); expected ({' '.join(types)}) as in "
                              f"{folder.path}")
    extra = [name for name in found if name not in expected]
    if extra:
        raise ConfigError(f"{where}the learned domain has an action {extra[0]!r} that "
                          f"{folder.path} does not declare")


def evaluate(folder: DomainFolder, learned: Domain, *, time_limit: float = 30.0,
             planner: Any = EVALUATION_PLANNER, environment: Any = "val", jobs: int = 2,
             learned_file: str = "", registry: Registry | None = None) -> EvaluationReport:
    """Plan each task of ``folder`` with ``learned`` and with the true domain, each within
    ``time_limit`` seconds, and execute each plan in ``environment`` (a VAL run's own limit
    is the val environment's ``timeout``: ``ComponentSpec("val", {"timeout": 10})``)."""
    if not time_limit > 0:
        raise ConfigError(f"the evaluation time limit must be positive, got {time_limit!r}")
    check_fits(folder, learned, learned_file)
    registry = registry or default_registry()[1]
    planner_spec = as_component(planner)
    environment_spec = as_component(environment)
    tasks = folder.tasks()

    stopping = threading.Event()

    def one(task: Task) -> tuple[dict, collections.Counter]:
        hits: collections.Counter = collections.Counter()
        context = BuildContext(skeleton=folder.domain.skeleton(), task=task)
        task_planner = registry.build("planner", planner_spec, context)
        before = _limits("planner", task_planner)
        outcomes = []
        for domain in (learned, folder.domain):
            if stopping.is_set():
                raise Interrupted(message="the evaluation is stopping")
            outcomes.append(_cached_outcome(planner_spec, task_planner, environment_spec,
                                            domain, folder, task, time_limit, registry, hits))
        hits.update(_limits("planner", task_planner) - before)
        log.info("task_evaluated", task=task.name, learned=outcomes[0].status,
                 true=outcomes[1].status)
        return {"task": task.name, "learned": attrs.asdict(outcomes[0]),
                "true": attrs.asdict(outcomes[1])}, hits

    if isinstance(planner_spec, ComponentSpec) and jobs > 1:
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(one, task) for task in tasks]
            try:
                results = [future.result() for future in futures]
            except BaseException:
                # Ctrl-C, SIGTERM or a failure: the other tasks stop too, and no backend
                # process started by a worker outlives this call.
                stopping.set()
                for future in futures:
                    future.cancel()
                while wait(futures, timeout=0.05).not_done:
                    processes.stop_children()
                raise
    else:
        results = [one(task) for task in tasks]
    hits = sum((counts for _, counts in results), collections.Counter())
    # The file is kept as an absolute path: psalm evaluate tells by it whose evaluation a
    # folder holds.
    return EvaluationReport(domain=folder.name,
                            learned_file=str(Path(learned_file).resolve()) if learned_file else "",
                            time_limit=time_limit, rows=tuple(row for row, _ in results),
                            time_limits_hit=dict(sorted(hits.items())))


