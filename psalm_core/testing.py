"""Public fakes for testing components and plugins without the real backends.

They are small real implementations, not mocks: a breadth-first planner over the hypothesis,
an environment that replays scripted feedback, and an observer that records what it saw;
:class:`FakesPlugin`, which registers the planner by name; and :func:`write_domain_folder`, a
domain of a test's own as psalm reads one.
"""

from __future__ import annotations

import collections
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import attrs

from psalm_core.grounding import enumerate_ground_actions, ground_effects, is_applicable, successor
from psalm_core.hookspecs import hookimpl
from psalm_core.problems import DomainFolder, load_domain_folder
from psalm_core.types import Domain, GroundAction, PlanResult, Task


@attrs.define
class BreadthFirstPlanner:
    """Optimal-length planning by breadth-first search; for small tasks in tests."""

    max_states: int = 50_000
    calls: int = 0

    def plan(self, domain: Domain, task: Task, time_limit: float = 0.0) -> PlanResult:
        self.calls += 1
        actions = list(enumerate_ground_actions(domain, task))
        schemas = {a.name: a for a in domain.actions}
        start = frozenset(task.init)
        parents: dict[frozenset, tuple[frozenset, GroundAction] | None] = {start: None}
        frontier = collections.deque([start])
        while frontier:
            state = frontier.popleft()
            if task.goal_reached(state):
                plan: list[GroundAction] = []
                while parents[state] is not None:
                    state, step = parents[state]
                    plan.append(step)
                return PlanResult("solved", tuple(reversed(plan)))
            if len(parents) > self.max_states:
                return PlanResult("timeout", message="state limit reached")
            for action in actions:
                schema = schemas[action.name]
                if is_applicable(schema.semantics, schema, action, state):
                    nxt = successor(state, *ground_effects(schema.semantics, schema, action))
                    if nxt not in parents:
                        parents[nxt] = (state, action)
                        frontier.append(nxt)
        return PlanResult("unsolvable")


class FakesPlugin:
    """A plugin that registers the fakes by name, for runs of the loop that need a planner
    but not Fast Downward: ``breadth_first`` is :class:`BreadthFirstPlanner` (its parameter
    ``max_states``)."""

    __name__ = "psalm-testing-fakes"  # the plugin's name in the manager

    @hookimpl
    def psalm_register_planners(self, register: Any) -> None:
        register("breadth_first", lambda context=None, **params: BreadthFirstPlanner(**params))


@attrs.define
class ScriptedPlanner:
    """Answers with the given results in turn, then repeats the last one."""

    results: list[PlanResult]
    seen: list[tuple[Domain, Task]] = attrs.field(factory=list)

    def plan(self, domain: Domain, task: Task, time_limit: float = 0.0) -> PlanResult:
        self.seen.append((domain, task))
        index = min(len(self.seen) - 1, len(self.results) - 1)
        return self.results[index]


@attrs.define
class RecordingObserver:
    """Keeps every hook call it receives, for assertions; usable as a configured observer or
    registered in a plugin manager."""

    runs: list[Any] = attrs.field(factory=list)
    records: list[Any] = attrs.field(factory=list)
    summaries: list[Any] = attrs.field(factory=list)

    @hookimpl
    def psalm_on_run_start(self, run: Any) -> None:
        self.runs.append(run)

    @hookimpl
    def psalm_on_iteration(self, record: Any) -> None:
        self.records.append(record)

    @hookimpl
    def psalm_on_run_end(self, summary: Any) -> None:
        self.summaries.append(summary)


def actions(*texts: str) -> tuple[GroundAction, ...]:
    """``actions("(pickup a)", "(stack a b)")`` as GroundActions."""
    return tuple(GroundAction.parse(t) for t in texts)


def plan_text(plan: Iterable[GroundAction]) -> list[str]:
    return [str(step) for step in plan]


def write_domain_folder(path: str | Path, domain_text: str, *task_texts: str) -> DomainFolder:
    """A domain folder at ``path``: ``domain.pddl`` and ``p01.pddl``, ``p02.pddl``, ... from
    these texts, loaded as ``psalm learn PATH`` loads it."""
    folder = Path(path)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "domain.pddl").write_text(domain_text)
    for number, text in enumerate(task_texts, start=1):
        (folder / f"p{number:02d}.pddl").write_text(text)
    return load_domain_folder(folder)
