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

The oracle schedule (``--show`` prints it) counts all of it:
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


def _breadth_first(start, visit, max_states: int, goal, stop=lambda shortest: False,
                   partial: bool = False):
    """Visit the states reachable from ``start`` breadth first: ``visit(state, depth)`` gives
    the states it leads to; ``stop(shortest)`` ends the search early. Returns every visited
    state's depth, the depth of the first state ``goal`` holds in, and None; where there are
    more than ``max_states`` states, None, or with ``partial`` the same for the states met
    so far and, last, the depth below which every state was looked at."""
    depth = {start: 0}
    frontier = collections.deque([start])
    shortest = None
    while frontier:
        state = frontier.popleft()
        d = depth[state]
        if shortest is None and goal(state):
            shortest = d
        for nxt in visit(state, d):
            if nxt not in depth:
                if len(depth) >= max_states:
                    return (depth, shortest, d) if partial else None
                depth[nxt] = d + 1
                frontier.append(nxt)
        if stop(shortest):
            break
    return depth, shortest, None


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
    # (action, precondition) -> the least depth of a state where some grounding falsifies it
    first_false: dict[tuple[str, object], int] = {}
    wanted = {(s.name, p) for s in domain.actions for p in s.semantics.preconditions}

    def visit(state, d):
        for action in actions:
            schema = schemas[action.name]
            bind = binding(schema, action)
            for p in schema.semantics.preconditions:
                key = (action.name, p)
                if key not in first_false and not p.substitute(bind).holds_in(state):
                    first_false[key] = d
            if is_applicable(schema.semantics, schema, action, state):
                yield successor(state, *ground_effects(schema.semantics, schema, action))

    found = _breadth_first(frozenset(task.init), visit, max_states, task.goal_reached,
                           stop=lambda shortest: shortest is not None
                           and wanted <= set(first_false))
    if found is None:
        return None
    depth, shortest, _ = found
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


def reasonless_bound(domain, task, max_states: int, partial: bool = False,
                     max_groundings: int = 500_000) -> dict | None:
    """What a learner told only that an action failed can find out on ``task``, and the fewest
    steps it takes; None when the task has more than ``max_states`` reachable states, or with
    ``partial`` what the first ``max_states`` of them show (``complete`` False): fewer literals
    found decidable and a shortest plan no shorter than the depth looked at in full, so the
    bounds are lower still, and still bounds. None, too, where more than ``max_groundings``
    ground actions miss at most one of their unchanging preconditions initially (each is
    looked at in every state).

    A candidate that is no precondition of ``a`` is *decidable* where some reachable state has
    it false in a grounding where ``a`` applies: the success rules it out. A failure without
    reasons says that one of the candidates false before it is a precondition; the clause
    settles on a true precondition ``p`` only once every other candidate in it is ruled out.
    So ``p`` is decidable where some reachable state has a grounding of ``a`` with ``p`` the
    only true precondition false and every other candidate false there decidable; it costs a
    failure of its own, at least ``depth(a, p)`` steps from the initial state. Effects are
    decidable for the actions that apply somewhere.

    - online (no resets): every decidable precondition costs one failing step, the goal a
      shortest plan's steps, and each action that can succeed one success:
      ``NES >= preconditions + max(shortest plan, actions that can succeed)``;
    - with resets each failure ends an execution that starts from the initial state:
      ``NES >= sum over decidable p of (1 + depth(a, p)) + max(0, shortest - deepest)``.
    """
    from psalm_core.candidates import precondition_candidates
    from psalm_core.grounding import binding, ground_effects

    # Atoms are numbered and a grounding's other candidates are bits of one mask: the search
    # hashes and compares small integers, not atoms and literals.
    numbers: dict = {}
    predicates: list[str] = []  # of each atom number

    def number(atom) -> int:
        found = numbers.get(atom)
        if found is None:
            found = numbers[atom] = len(predicates)
            predicates.append(atom.predicate)
        return found

    def tests(literals):
        """(index, atom number, positive) of each literal but equalities, and the indices of
        the equalities that are false."""
        tested, false = [], []
        for i, literal in enumerate(literals):
            if literal.atom.predicate == "=":
                if not literal.holds_in(()):
                    false.append(i)
            else:
                tested.append((i, number(literal.atom), literal.positive))
        return tested, false

    skeleton = domain.skeleton()
    others_of: dict[str, list] = {}
    # Atoms of predicates no effect touches keep their initial values in every state.
    changing = {lit.atom.predicate for s in domain.actions for lit in s.semantics.effects}
    initial = frozenset(map(number, task.init))
    actions = []
    # A grounding that misses two true preconditions is skipped: it is looked at only where
    # one of two of its changing preconditions holds (watched, as a SAT solver watches
    # literals), or one where a constant one is false already; never where two constant
    # ones are false.
    always: list[int] = []
    watchers: dict[int, list[int]] = collections.defaultdict(list)
    listed = _missing_at_most_one(domain, task, changing, max_groundings)
    if listed is None:
        return None
    for action in listed:
        schema = domain.action(action.name)
        bind = binding(schema, action)
        needs = sorted(schema.semantics.preconditions, key=str)
        if action.name not in others_of:
            others_of[action.name] = [
                c for c in precondition_candidates(skeleton, skeleton.action(action.name))
                if c not in schema.semantics.preconditions]
        others = others_of[action.name]
        need_tests, need_false = tests([p.substitute(bind) for p in needs])
        other_tests, other_false = tests([c.substitute(bind) for c in others])
        # Most groundings miss two or more true preconditions in a state: two set operations
        # tell, before any literal is tested one by one.
        present = frozenset(a for _, a, positive in need_tests if positive)
        absent = frozenset(a for _, a, positive in need_tests if not positive)
        added, deleted = ground_effects(schema.semantics, schema, action)
        constant = {a for _, a, _ in need_tests if predicates[a] not in changing}
        missing = (len(need_false) + len((present & constant) - initial)
                   + len(absent & constant & initial))
        if missing >= 2:
            continue
        watched = sorted(present - constant)[:2 - missing]
        if len(watched) < 2 - missing:
            always.append(len(actions))
        else:
            for a in watched:
                watchers[a].append(len(actions))
        actions.append((action, bind, needs, need_tests, need_false, present, absent,
                        [(1 << i, a, positive) for i, a, positive in other_tests],
                        sum(1 << i for i in other_false),
                        frozenset(map(number, added)), frozenset(map(number, deleted))))
    ruled_out: dict[str, int] = collections.defaultdict(int)
    applied: dict[str, dict[tuple, dict]] = collections.defaultdict(dict)
    # (action, true precondition) -> {mask of the other candidates false with it: least depth}
    isolating: dict[tuple[str, object], dict[int, int]] = collections.defaultdict(dict)

    def visit(state, d):
        looked_at = set(always)
        for a in state:
            looked_at.update(watchers.get(a, ()))
        for k in sorted(looked_at):
            (action, bind, needs, need_tests, need_false, present, absent, other_tests,
             other_false, added, deleted) = actions[k]
            if len(need_false) + len(present - state) + len(absent & state) > 1:
                continue
            false = [needs[i] for i in need_false] + [
                needs[i] for i, a, positive in need_tests if (a in state) != positive]
            false_others = other_false
            for bit, a, positive in other_tests:
                if (a in state) != positive:
                    false_others |= bit
            if false:
                isolating[(action.name, false[0])].setdefault(false_others, d)
                continue
            applied[action.name].setdefault(action.args, bind)
            ruled_out[action.name] |= false_others
            yield (state - deleted) | added

    goal_tests, goal_false = tests(task.goal)
    found = _breadth_first(
        frozenset(map(number, task.init)), visit, max_states,
        lambda state: not goal_false and all((a in state) == positive
                                                  for _, a, positive in goal_tests),
        partial=partial)
    if found is None:
        return None
    depth, shortest, cut = found
    # Cut short, the goal lies no shallower than every state looked at.
    least_plan = shortest if shortest is not None or cut is None else cut
    decidable = {}
    for (name, p), by_companions in isolating.items():
        depths = [d for companions, d in by_companions.items()
                  if not companions & ~ruled_out[name]]
        if depths:
            decidable[(name, p)] = min(depths)
    deepest = max(decidable.values(), default=0)
    return {
        "states": len(depth), "complete": cut is None, "shortest_plan": shortest,
        "decidable_preconditions": {(a, str(p)) for a, p in decidable},
        "decidable_non_preconditions": {(name, str(c)) for name, mask in ruled_out.items()
                                        for i, c in enumerate(others_of[name])
                                        if mask >> i & 1},
        "executable_actions": set(applied),
        "applied_bindings": {name: list(binds.values()) for name, binds in applied.items()},
        "online": len(decidable) + max(least_plan or 0, len(applied)),
        "resets": sum(1 + d for d in decidable.values()) + max(0, (least_plan or 0) - deepest),
    }


def _missing_at_most_one(domain, task, changing: set[str], most: int):
    """The ground actions, in enumeration order, whose true positive preconditions over
    predicates no effect changes miss at most one fact of the initial state: joins over
    those facts, one with each such precondition left out, as a grounder does them (a task
    may have billions of ground actions; mprime's 1.8). None past ``most`` of them."""
    from psalm_core.grounding import GroundingIndex, facts_by_predicate, matching_groundings
    from psalm_core.types import GroundAction

    index = GroundingIndex.build(domain, task)
    facts = facts_by_predicate(frozenset(a for a in task.init if a.predicate not in changing))
    found: list = []
    for schema in domain.actions:
        constant = [lit.atom for lit in schema.semantics.preconditions
                    if lit.positive and not lit.atom.is_equality
                    and lit.atom.predicate not in changing]
        groundings = index.by_action[schema.name]
        numbers: set[int] = set()
        for left_out in range(-1, len(constant)):
            required = [atom for i, atom in enumerate(constant) if i != left_out]
            numbers.update(matching_groundings(schema, groundings, required, facts,
                                               limit=most - len(found) + 1))
            if len(found) + len(numbers) > most:
                return None
        found.extend(GroundAction(schema.name, groundings.args(n)) for n in sorted(numbers))
    return found


def decidable_mismatches(found: dict, learned, true) -> list[str]:
    """The literals a learned semantics gets wrong among those :func:`reasonless_bound` found
    decidable (``learned`` and ``true`` are :class:`~psalm_core.types.Semantics`)."""
    from psalm_core.grounding import ground_literals

    wrong = []
    for name, text in sorted(found["decidable_preconditions"]):
        if text not in {str(p) for p in learned[name].preconditions}:
            wrong.append(f"{name}: missed pre {text}")
    for name, text in sorted(found["decidable_non_preconditions"]):
        if text in {str(p) for p in learned[name].preconditions}:
            wrong.append(f"{name}: extra pre {text}")
    for name in sorted(found["executable_actions"]):
        # Liftings that ground alike wherever the action applies are never told apart.
        if any(set(ground_literals(learned[name].effects, bind))
               != set(ground_literals(true[name].effects, bind))
               for bind in found["applied_bindings"][name]):
            wrong.append(f"{name}: effects differ")
    return wrong


def schedule_bound(folder, max_states: int, longest: int) -> dict | None:
    """The fewest executed steps of executions chosen by someone who knows the true domain,
    whose feedback settles every literal that some execution can settle, one of which passes
    through the goal; None when the task has more than ``max_states`` reachable states.

    :func:`psalm_plugins.explore.schedule.cheapest_schedule` solves it over the true domain's
    state graph, with what a step settles by the ``settling`` generator's rules:

    - a failure confirms each true precondition its grounding makes false, and rules out each
      other candidate false there that the error does not report;
    - a success rules out each precondition candidate false before it, each effect candidate
      it does not apply, and shows the action's effects.
    """
    from psalm_core.candidates import candidate_literals, precondition_candidates
    from psalm_core.grounding import binding, enumerate_ground_actions, ground_effects
    from psalm_plugins.explore.schedule import Step, cheapest_schedule, prune_endings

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
                  requirement("confirm precondition", action.name, str(p)))
                 for p in sorted(true_pre, key=str)]  # ids in a fixed order: the same program
        others = [(atom_id(c.substitute(bind).atom), c.positive,
                   requirement("rule out precondition", action.name, str(c)))
                  for c in precondition_candidates(skeleton, blank) if c not in true_pre]
        added, deleted = ground_effects(schema.semantics, schema, action)
        added, deleted = frozenset(map(atom_id, added)), frozenset(map(atom_id, deleted))
        shown = {requirement("effects of", action.name)}
        for c in candidate_literals(skeleton, blank):
            if atom_id(c.substitute(bind).atom) not in (added if c.positive else deleted):
                shown.add(requirement("rule out effect", action.name, str(c)))
        ground.append((str(action), needs, others, added, deleted, frozenset(shown)))

    start = frozenset(atom_id(a) for a in task.init)
    goal = [(atom_id(lit.atom), lit.positive) for lit in task.goal]
    index, states = {start: 0}, [start]
    successes, endings = [], []
    for tail_state in states:  # grows while it is read: breadth first
        tail = index[tail_state]
        for label, needs, others, added, deleted, shown in ground:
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
                successes.append(Step(tail, label, shown | {r for _, _, r in false_others},
                                      index[head_state]))
            else:
                reported = {(a, positive) for a, positive, _ in unsatisfied}
                endings.append(Step(tail, label, frozenset(
                    [r for _, _, r in unsatisfied]
                    + [r for a, positive, r in false_others if (a, positive) not in reported])))
    goal_states = {i for i, state in enumerate(states)
                   if all((a in state) == positive for a, positive in goal)}
    settleable = set().union(*(s.settles for s in successes), *(s.settles for s in endings))
    schedule = cheapest_schedule(successes, prune_endings(endings), goal_states, longest)
    executions = schedule.executions if schedule else ()
    # Literals only a step deeper than ``longest`` settles are not asked for by the program.
    settled = set().union(*(e.settles for e in executions))
    return {"steps": schedule and schedule.steps, "states": len(states),
            "requirements": len(settleable), "settled": len(settled),
            "executions": [(list(e.labels), e.ended) for e in executions]}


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
        schedule = schedule_bound(folder, args.schedule_states, args.longest)
        if schedule is None:
            oracle = f"more than {args.schedule_states} states"
        elif (schedule["steps"] is None or schedule["steps"] > args.longest
              or schedule["settled"] < schedule["requirements"]):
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
