"""The cheapest set of executions that settles everything asked for: a mixed integer program.

The input is a state graph: successful steps (tail state, head state, label, what the step
settles) and steps that end an execution (tail state, label, what it settles), such as a
failure. Executions start in state 0 and are at most ``longest`` steps long; the program finds
the fewest steps in total such that every requirement is settled by some step, and, if goal
states are given, some execution passes through one of them.

It is integer flow through the graph layered by step (a node is a state at a depth, so no
execution can loop without paying for it): each unit of flow is one execution, a successful
step moves it one layer on, an ending step or a stop takes it out. scipy's HiGHS solves it.
When the optimum is at most ``longest`` it is also the optimum over executions of any length
(none of an optimal set can be longer than the whole).
"""

from __future__ import annotations

import collections
from collections.abc import Callable, Hashable, Sequence

import attrs

# scipy.optimize.milp's statuses
_OPTIMAL, _INFEASIBLE, _UNBOUNDED = 0, 2, 3


@attrs.frozen
class Step:
    tail: int
    label: Hashable
    settles: frozenset[Hashable]
    head: int | None = None  # None: the step ends the execution
    # It is planned to succeed but may fail: the steps after it in its execution may be lost.
    uncertain: bool = False
    # It is planned to fail (online, where the world stays as it was: ``head`` is ``tail``).
    fails: bool = False


@attrs.frozen
class Execution:
    labels: tuple[Hashable, ...]
    ended: bool  # its last step ends it (a failure)
    settles: frozenset[Hashable]


@attrs.frozen
class Schedule:
    steps: int
    executions: tuple[Execution, ...]  # the shortest first (a walk's: in its order)


def _widest(steps: list[Step]) -> list[Step]:
    """The steps no other step of the list settles a superset of."""
    distinct = {step.settles: step for step in reversed(steps)}  # the first of equals
    kept: list[Step] = []
    for step in sorted(distinct.values(), key=lambda s: -len(s.settles)):
        if not any(step.settles <= other.settles for other in kept):
            kept.append(step)
    return kept


def prune_endings(endings: Sequence[Step], resets: bool = True) -> list[Step]:
    """Ending steps that can be part of an optimum: in each state, those that settle most; and
    where the world resets, elsewhere only those a step ending in the initial state does not
    match (a reset is free)."""
    by_tail: dict[int, list[Step]] = collections.defaultdict(list)
    for step in endings:
        if step.settles:
            by_tail[step.tail].append(step)
    if not resets:
        return [kept for steps in by_tail.values() for kept in _widest(steps)]
    at_start = _widest(by_tail.pop(0, []))
    kept = list(at_start)
    for steps in by_tail.values():
        kept += [s for s in _widest(steps)
                 if not any(s.settles <= other.settles for other in at_start)]
    return kept


def cheapest_schedule(successes: Sequence[Step], endings: Sequence[Step],
                      goal_states: set[int] | None, longest: int, doubt: float = 0.5,
                      node_limit: int | None = None, time_limit: float | None = None,
                      column_limit: int | None = None,
                      on_limit: Callable[[str], None] | None = None,
                      walk: bool = False) -> Schedule | None:
    """The cheapest schedule (see the module docstring), or None when there is none within
    ``longest`` steps per execution. A step after an uncertain one costs ``1 + doubt``: the
    chance that it is lost and has to be paid again.

    With ``walk`` the world never resets: the schedule is one walk from state 0 of at most
    ``longest`` steps, each execution starting where the one before it left the world. A
    step that ``fails`` leaves the world at its tail and ends its execution, the next one
    starting there; an ending ends the walk (what follows it is not known). Its executions
    come in the order they are to run.

    The solver stops at ``node_limit`` branch-and-bound nodes (the same on any machine) and,
    as a safety net, at ``time_limit`` seconds; a program of more than ``column_limit``
    variables is not solved. In each case there is no schedule, and ``on_limit`` is told
    which limit it was (``"nodes"``, ``"seconds"`` or ``"columns"``)."""
    import numpy as np

    # Of parallel steps (same tail, head, doubt and outcome) only those settling most can
    # matter.
    parallel: dict[tuple, list[Step]] = collections.defaultdict(list)
    for step in successes:
        parallel[(step.tail, step.head, step.uncertain, step.fails)].append(step)
    successes = [kept for steps in parallel.values() for kept in _widest(steps)]
    distance = _distances(successes)
    endings = [s for s in endings if s.tail in distance]
    # Columns: each step at each depth it can be taken at, a stop at each node, the number of
    # executions; with uncertain steps, each also in a copy of the layers for what follows one
    # of them, where a step costs ``1 + doubt``. Rows: flow kept at each node, one per
    # requirement, the goal.
    doubts = (False, True) if any(step.uncertain for step in successes) else (False,)
    columns: list[tuple[str, int, int, bool]] = []
    for e, step in enumerate(successes):
        if step.tail in distance:
            columns += [("step", e, d, t) for d in range(distance[step.tail], longest)
                        for t in doubts]
    for e, step in enumerate(endings):
        columns += [("end", e, d, t) for d in range(distance[step.tail], longest)
                    for t in doubts]
    for v, d0 in distance.items():
        columns += [("stop", v, d, t) for d in range(d0, longest + 1) for t in doubts]
    columns.append(("start", 0, 0, False))
    if column_limit is not None and len(columns) > column_limit:
        if on_limit is not None:
            on_limit("columns")
        return None
    rows: list[int] = []
    cols: list[int] = []
    values: list[float] = []
    lower: list[float] = []
    upper: list[float] = []
    node_rows: dict[tuple[int, int, bool], int] = {}

    def node(v: int, d: int, t: bool) -> int:
        if (v, d, t) not in node_rows:
            node_rows[(v, d, t)] = len(lower)
            lower.append(0)
            upper.append(0)
        return node_rows[(v, d, t)]

    covering: dict[Hashable, list[int]] = collections.defaultdict(list)
    to_goal: list[int] = []
    cost = np.zeros(len(columns))
    for c, (kind, e, d, t) in enumerate(columns):
        if kind == "step":
            step = successes[e]
            entries = [(node(step.tail, d, t), -1.0),
                       (node(step.head, d + 1, t or step.uncertain), 1.0)]
            if goal_states and step.head in goal_states:
                to_goal.append(c)
        elif kind == "end":
            step = endings[e]
            entries = [(node(step.tail, d, t), -1.0)]
        else:
            step = None
            entries = [(node(e, d, t), 1.0 if kind == "start" else -1.0)]
        if step is not None:
            cost[c] = 1.0 + doubt * t
            for requirement in step.settles:
                covering[requirement].append(c)
        for r, value in entries:
            rows.append(r)
            cols.append(c)
            values.append(value)

    def at_least_one(cs: list[int]) -> None:
        for c in cs:
            rows.append(len(lower))
            cols.append(c)
            values.append(1.0)
        lower.append(1)
        upper.append(np.inf)

    for requirement in sorted(covering, key=repr):
        at_least_one(covering[requirement])
    if goal_states is not None and 0 not in goal_states:
        if not to_goal:
            return None
        at_least_one(to_goal)
    if walk:  # one execution starts, and the others follow it
        rows.append(len(lower))
        cols.append(len(columns) - 1)
        values.append(1.0)
        lower.append(1)
        upper.append(1)
    solution = _solve(cost, rows, cols, values, lower, upper, node_limit, time_limit, on_limit)
    if solution is None:
        return None
    flow = {columns[c]: round(v) for c, v in enumerate(solution) if round(v) > 0}
    executions = _executions(flow, successes, endings, in_order=walk)
    return Schedule(sum(len(e.labels) for e in executions), executions)


def _distances(steps: Sequence[Step]) -> dict[int, int]:
    """Steps from state 0 to each state the steps reach."""
    distance = {0: 0}
    heads = collections.defaultdict(list)
    for step in steps:
        heads[step.tail].append(step.head)
    queue = collections.deque([0])
    while queue:
        v = queue.popleft()
        for w in heads[v]:
            if w not in distance:
                distance[w] = distance[v] + 1
                queue.append(w)
    return distance


def _solve(cost, rows: list[int], cols: list[int], values: list[float], lower: list[float],
           upper: list[float], node_limit: int | None, time_limit: float | None,
           on_limit: Callable[[str], None] | None):
    """The integer program's optimal values, or None (infeasible, or a limit fired: then
    ``on_limit`` is told which)."""
    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import coo_matrix

    matrix = coo_matrix((values, (rows, cols)), shape=(len(lower), len(cost))).tocsr()
    options: dict[str, float] = {}
    if node_limit is not None:
        options["node_limit"] = node_limit
    if time_limit is not None:
        options["time_limit"] = time_limit
    result = milp(cost, constraints=LinearConstraint(matrix, lower, upper),
                  integrality=[1] * len(cost), bounds=Bounds(0, float("inf")), options=options)
    if result.status in (_INFEASIBLE, _UNBOUNDED):
        return None
    if result.status != _OPTIMAL or result.x is None:
        # HiGHS reports a node limit as an unrecognised status; a time limit by name.
        if on_limit is not None:
            on_limit("seconds" if "time limit" in str(result.message).lower() else "nodes")
        return None
    return result.x


def _executions(flow: dict, successes: Sequence[Step], endings: Sequence[Step],
                in_order: bool = False) -> tuple[Execution, ...]:
    """The flow taken apart into executions, the shortest first or, ``in_order``, in the
    order a walk takes them (a step that fails ends one, and the next starts there)."""
    out: dict[tuple[int, int, bool], list] = collections.defaultdict(list)
    for (kind, e, d, t), count in flow.items():
        if kind == "step":
            out[(successes[e].tail, d, t)] += [(kind, e)] * count
        elif kind == "end":
            out[(endings[e].tail, d, t)] += [(kind, e)] * count
        elif kind == "stop":
            out[(e, d, t)] += [(kind, e)] * count
    executions = []
    for _ in range(flow.get(("start", 0, 0, False), 0)):
        v, d, t, labels, ended, settles = 0, 0, False, [], False, set()
        while not ended:
            kind, e = out[(v, d, t)].pop()
            if kind == "stop":
                break
            ended = kind == "end"
            step = endings[e] if ended else successes[e]
            labels.append(step.label)
            settles |= step.settles
            if not ended:
                v, d, t = step.head, d + 1, t or step.uncertain
                if step.fails:
                    executions.append(Execution(tuple(labels), True, frozenset(settles)))
                    labels, settles = [], set()
        if labels:  # the number of executions costs nothing: some stop at once
            executions.append(Execution(tuple(labels), ended, frozenset(settles)))
    if in_order:
        return tuple(executions)
    return tuple(sorted(executions, key=lambda execution: len(execution.labels)))
