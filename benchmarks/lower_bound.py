"""A lower bound on the executed steps of any learner that confirms a precondition only when an
error reports it, computed from the true domain of each reference training task.

    python benchmarks/lower_bound.py [--domains blocksworld grippers storage] [--max-states N]
        [--schedule-states N] [--longest N] [--show]

A run needs (a) one execution whose states reach the goal, at least as long as a shortest plan,
and (b) for every action, executions that fail on it and between them report each of its true
preconditions. A failure ends its execution, so failures of different actions are different
executions, and an error reporting precondition ``p`` of action ``a`` happens in a state where
some grounding of ``a`` has ``p`` false: at least ``d(a) = max over p of depth(a, p)`` steps
from the initial state, plus the failing step. The execution that reaches the goal may go on
to fail on one action ``a`` and serve as its failure; that execution is at least
``max(shortest plan, d(a)) + 1`` steps long. Hence

    NES >= sum over actions a of (1 + d(a)) + max(0, shortest plan - max over actions a of d(a))

The bound ignores everything else a learner has to find out (effects, ruling out the other
candidates), so real runs lie above it. States are enumerated breadth first on the true domain.

The oracle schedule (``--show`` prints it; needs scipy, the ``bench`` extra) counts all of it:
the fewest steps in which executions chosen by someone who knows the true domain settle every
literal any execution can settle and pass through the goal (:func:`schedule_bound`). A learner
that does not know the domain can only need more.
"""

from __future__ import annotations

import argparse
import collections
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DOMAINS = ("blocksworld", "grippers", "storage", "barman", "floortile", "termes", "tyreworld")


def bound(folder, max_states: int) -> dict | None:
    from psalm_core.grounding import (
        binding,
        enumerate_ground_actions,
        ground_effects,
        is_applicable,
        successor,
    )

    domain, task = folder.domain, folder.task(folder.training_task)
    actions = list(enumerate_ground_actions(domain, task))
    schemas = {a.name: a for a in domain.actions}
    start = frozenset(task.init)
    depth = {start: 0}
    frontier = collections.deque([start])
    shortest = None
    # (action, precondition) -> the least depth of a state where some grounding falsifies it
    first_false: dict[tuple[str, object], int] = {}
    wanted = {(s.name, p) for s in domain.actions for p in s.semantics.preconditions}
    while frontier:
        state = frontier.popleft()
        d = depth[state]
        if shortest is None and task.goal_reached(state):
            shortest = d
        for action in actions:
            schema = schemas[action.name]
            bind = binding(schema, action)
            for p in schema.semantics.preconditions:
                key = (action.name, p)
                if key not in first_false and not p.substitute(bind).holds_in(state):
                    first_false[key] = d
            if is_applicable(schema.semantics, schema, action, state):
                nxt = successor(state, *ground_effects(schema.semantics, schema, action))
                if nxt not in depth:
                    if len(depth) >= max_states:
                        return None
                    depth[nxt] = d + 1
                    frontier.append(nxt)
        if shortest is not None and wanted <= set(first_false):
            break
    per_action = {}
    for schema in domain.actions:
        if not schema.semantics.preconditions:
            continue
        # A precondition no reachable state falsifies is never reported: no execution needs it.
        depths = [first_false[(schema.name, p)] for p in schema.semantics.preconditions
                  if (schema.name, p) in first_false]
        if depths:
            per_action[schema.name] = 1 + max(depths)
    # The execution through the goal can end with the deepest failure.
    deepest = max(per_action.values(), default=1) - 1
    return {"shortest_plan": shortest, "failures": per_action,
            "bound": sum(per_action.values()) + max(0, (shortest or 0) - deepest),
            "states": len(depth)}


def schedule_bound(folder, max_states: int, longest: int) -> dict | None:
    """The fewest executed steps of executions chosen by someone who knows the true domain,
    whose feedback settles every literal that some execution can settle, one of which passes
    through the goal. None when the task has more than ``max_states`` reachable states.

    It is a mixed integer program (scipy's HiGHS) over executions of at most ``longest`` steps:
    integer flow from the initial state through a graph layered by step, each unit one
    execution, each successful step one edge to the next layer, a failing step an edge out.
    An execution of the optimum is at most as long as the optimum, so when the optimum is at
    most ``longest`` it is exact over executions of any length. What a step settles follows
    the ``settling`` generator's rules:

    - a failure confirms each true precondition its grounding makes false, and rules out each
      other candidate false there that the error does not report;
    - a success rules out each precondition candidate false before it, each effect candidate
      it does not apply, and shows the action's effects.
    """
    import numpy as np
    from psalm_plugins.settled.candidates import candidate_literals, precondition_candidates
    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import coo_matrix

    from psalm_core.grounding import binding, enumerate_ground_actions, ground_effects

    domain, task = folder.domain, folder.task(folder.training_task)
    skeleton = domain.skeleton()
    atom_ids: dict = {}
    requirement_ids: dict[tuple, int] = {}

    def atom_id(atom) -> int:
        return atom_ids.setdefault(atom, len(atom_ids))

    def requirement(*key) -> int:
        return requirement_ids.setdefault(key, len(requirement_ids))

    # Per ground action: its true preconditions and the other precondition candidates, as
    # (atom, positive, requirement); its effects; what any success of it settles.
    ground = []
    for action in enumerate_ground_actions(domain, task):
        schema, blank = domain.action(action.name), skeleton.action(action.name)
        bind = binding(schema, action)
        true_pre = set(schema.semantics.preconditions)
        needs = [(atom_id(p.substitute(bind).atom), p.positive,
                  requirement("confirm precondition", action.name, str(p))) for p in true_pre]
        others = [(atom_id(c.substitute(bind).atom), c.positive,
                   requirement("rule out precondition", action.name, str(c)))
                  for c in precondition_candidates(skeleton, blank) if c not in true_pre]
        added, deleted = ground_effects(schema.semantics, schema, action)
        added, deleted = frozenset(map(atom_id, added)), frozenset(map(atom_id, deleted))
        shown = {requirement("effects of", action.name)}
        for c in candidate_literals(skeleton, blank):
            if atom_id(c.substitute(bind).atom) not in (added if c.positive else deleted):
                shown.add(requirement("rule out effect", action.name, str(c)))
        ground.append((action, needs, others, added, deleted, shown))

    start = frozenset(atom_id(a) for a in task.init)
    goal = [(atom_id(lit.atom), lit.positive) for lit in task.goal]
    index, states = {start: 0}, [start]
    successes: list[tuple[int, int, int, frozenset[int]]] = []  # tail, head, action, settles
    failures_at: dict[int, dict[int, int]] = collections.defaultdict(dict)  # mask -> action
    for tail_state in states:  # grows while it is read: breadth first
        tail = index[tail_state]
        for number, (_, needs, others, added, deleted, shown) in enumerate(ground):
            unsatisfied = [(a, positive, r) for a, positive, r in needs
                           if (a in tail_state) != positive]
            false_others = [(a, positive, r) for a, positive, r in others
                            if (a in tail_state) != positive]
            if not unsatisfied:
                head_state = (tail_state - deleted) | added
                if head_state not in index:
                    if len(states) >= max_states:
                        return None
                    index[head_state] = len(states)
                    states.append(head_state)
                successes.append((tail, index[head_state], number,
                                  frozenset(shown | {r for _, _, r in false_others})))
            else:
                reported = {(a, positive) for a, positive, _ in unsatisfied}
                mask = 0
                for a, positive, r in unsatisfied + [o for o in false_others
                                                     if o[:2] not in reported]:
                    mask |= 1 << r
                failures_at[tail].setdefault(mask, number)

    # A failure settling no more than another in the same state, or than one in the initial
    # state (a reset costs nothing), is never needed.
    def widest(masks) -> list[int]:
        kept: list[int] = []
        for mask in sorted(set(masks), key=lambda m: -m.bit_count()):
            if not any(mask & ~other == 0 for other in kept):
                kept.append(mask)
        return kept

    at_start = widest(failures_at[0])
    failures = [(0, mask, failures_at[0][mask]) for mask in at_start]
    for tail, by_mask in failures_at.items():
        if tail:
            failures += [(tail, mask, by_mask[mask]) for mask in widest(by_mask)
                         if not any(mask & ~other == 0 for other in at_start)]

    distance = {0: 0}
    heads = collections.defaultdict(list)
    for tail, head, _, _ in successes:
        heads[tail].append(head)
    queue = collections.deque([0])
    while queue:
        v = queue.popleft()
        for w in heads[v]:
            if w not in distance:
                distance[w] = distance[v] + 1
                queue.append(w)

    # Columns: a success edge or a failure at each layer it can be reached by, a stop at each
    # node, and the number of executions.
    columns: list[tuple[str, int, int]] = []
    for e, (tail, *_rest) in enumerate(successes):
        columns += [("success", e, d) for d in range(distance[tail], longest)]
    for e, (tail, _, _) in enumerate(failures):
        columns += [("failure", e, d) for d in range(distance[tail], longest)]
    for v in range(len(states)):
        columns += [("stop", v, d) for d in range(distance[v], longest + 1)]
    columns.append(("start", 0, 0))
    rows, cols, values, lower, upper = [], [], [], [], []
    node_rows: dict[tuple[int, int], int] = {}

    def node(v: int, d: int) -> int:
        if (v, d) not in node_rows:
            node_rows[(v, d)] = len(lower)
            lower.append(0)
            upper.append(0)
        return node_rows[(v, d)]

    covering = collections.defaultdict(list)
    to_goal = []
    for c, (kind, e, d) in enumerate(columns):
        if kind == "success":
            tail, head, _, settles = successes[e]
            entries = [(node(tail, d), -1.0), (node(head, d + 1), 1.0)]
            for r in settles:
                covering[r].append(c)
            if all((a in states[head]) == positive for a, positive in goal):
                to_goal.append(c)
        elif kind == "failure":
            entries = [(node(failures[e][0], d), -1.0)]
            mask = failures[e][1]
            for r in range(mask.bit_length()):
                if mask >> r & 1:
                    covering[r].append(c)
        else:
            entries = [(node(e, d), -1.0 if kind == "stop" else 1.0)]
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

    for r in sorted(covering):
        at_least_one(covering[r])
    if not task.goal_reached(frozenset(task.init)):
        at_least_one(to_goal)
    matrix = coo_matrix((values, (rows, cols)), shape=(len(lower), len(columns))).tocsr()
    cost = np.array([1.0 if kind in ("success", "failure") else 0.0 for kind, _, _ in columns])
    result = milp(cost, constraints=LinearConstraint(matrix, lower, upper),
                  integrality=np.ones(len(columns)), bounds=Bounds(0, longest))
    if result.x is None:
        return {"steps": None, "states": len(states), "requirements": len(covering),
                "executions": []}
    flow = {columns[c]: round(v) for c, v in enumerate(result.x) if round(v) > 0}
    return {"steps": round(result.fun), "states": len(states),
            "requirements": len(covering),
            "executions": _executions(flow, successes, failures, ground)}


def _executions(flow: dict, successes, failures, ground) -> list[tuple[list[str], bool]]:
    """The flow taken apart into executions: each its steps and whether the last one fails."""
    out = collections.defaultdict(list)
    for (kind, e, d), count in flow.items():
        if kind == "success":
            out[(successes[e][0], d)] += [(kind, e)] * count
        elif kind == "failure":
            out[(failures[e][0], d)] += [(kind, e)] * count
        elif kind == "stop":
            out[(e, d)] += [(kind, e)] * count
    executions = []
    for _ in range(flow.get(("start", 0, 0), 0)):
        v, d, steps, failed = 0, 0, [], False
        while not failed:
            kind, e = out[(v, d)].pop()
            if kind == "stop":
                break
            failed = kind == "failure"
            steps.append(str(ground[(failures if failed else successes)[e][2]][0]))
            if not failed:
                v, d = successes[e][1], d + 1
        if steps:  # the count of executions is free: some stop at once
            executions.append((steps, failed))
    return sorted(executions, key=lambda execution: len(execution[0]))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domains", nargs="+", default=list(DOMAINS[:3]))
    parser.add_argument("--max-states", type=int, default=200_000)
    parser.add_argument("--schedule-states", type=int, default=2_000,
                        help="reachable states up to which the oracle schedule is solved")
    parser.add_argument("--longest", type=int, default=14,
                        help="steps per execution in the oracle schedule's program")
    parser.add_argument("--show", action="store_true", help="print the oracle schedules")
    args = parser.parse_args()
    from psalm_core.problems import find_reference_set, load_domain_folder

    try:
        import scipy
    except ImportError:
        scipy = None
        print("(scipy is not installed: no oracle schedule; pip install -e '.[bench]')")
    root = find_reference_set(__file__)
    if root is None:
        raise SystemExit("the reference set ../shared/benchmarks/llmp was not found")
    print("| domain | shortest plan | failing executions (steps each) | lower bound | states "
          "| oracle schedule |")
    print("|---|---:|---|---:|---:|---:|")
    shown = []
    for name in args.domains:
        folder = load_domain_folder(root / name)
        found = bound(folder, args.max_states)
        if found is None:
            print(f"| {name} | - | more than {args.max_states} states | - | - | - |")
            continue
        oracle = "-"
        if scipy is not None:
            schedule = schedule_bound(folder, args.schedule_states, args.longest)
            if schedule is None:
                oracle = f"more than {args.schedule_states} states"
            elif schedule["steps"] is None or schedule["steps"] > args.longest:
                oracle = f"not within {args.longest}-step executions"
            else:
                oracle = str(schedule["steps"])
                shown.append((name, schedule))
        failures = ", ".join(f"{a} {n}" for a, n in sorted(found["failures"].items()))
        print(f"| {name} | {found['shortest_plan']} | {failures} | {found['bound']} | "
              f"{found['states']} | {oracle} |")
    if args.show:
        for name, schedule in shown:
            print(f"\n{name}: {schedule['steps']} steps, {len(schedule['executions'])} "
                  f"executions, {schedule['requirements']} literals to settle")
            for steps, failed in schedule["executions"]:
                print("  " + ", ".join(steps) + (" (fails)" if failed else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
