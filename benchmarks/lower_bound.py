"""A lower bound on the executed steps of any learner that confirms a precondition only when an
error reports it, computed from the true domain of each reference training task.

    python benchmarks/lower_bound.py [--domains blocksworld grippers storage] [--max-states N]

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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domains", nargs="+", default=list(DOMAINS[:3]))
    parser.add_argument("--max-states", type=int, default=200_000)
    args = parser.parse_args()
    from psalm_core.problems import find_reference_set, load_domain_folder

    root = find_reference_set(__file__)
    if root is None:
        raise SystemExit("the reference set ../shared/benchmarks/llmp was not found")
    print("| domain | shortest plan | failing executions (steps each) | lower bound | states |")
    print("|---|---:|---|---:|---:|")
    for name in args.domains:
        found = bound(load_domain_folder(root / name), args.max_states)
        if found is None:
            print(f"| {name} | - | more than {args.max_states} states | - | - |")
            continue
        failures = ", ".join(f"{a} {n}" for a, n in sorted(found["failures"].items()))
        print(f"| {name} | {found['shortest_plan']} | {failures} | {found['bound']} | "
              f"{found['states']} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
