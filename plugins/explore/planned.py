"""Probes too far for the search to find, planned by the run's planner on a compiled task.

The search of :mod:`.sampler` looks a few steps ahead over states it enumerates; where an
action can only be tried after a chain of others (move, sample, move where the lander is in
view, then communicate), or where the states branch too much, it finds nothing. The run's
planner does not enumerate: Fast Downward grounds by relaxed reachability. So the open
questions become goals of a planning task:

- the actions whose effects are known, with their confirmed and open preconditions (a plan
  over them cannot fail; with ``cautious`` False, over the confirmed ones only, so that a
  step may fail and report what it needed; where failures give no reasons, with one option
  of each clause as well, one step per choice, since a failure with every option false
  would report nothing) and their settled effects;
- one *target* action per open question, whose preconditions say where executing the real
  action settles it: an action never executed successfully, where its confirmed
  preconditions hold; an open positive candidate, where it is false; an open negative one,
  where its atom holds; two effect candidates not told apart, where their terms differ. A
  target's only effect is the goal atom. Where failures give fewer than every reason, a
  candidate's target also holds the confirmed preconditions and an option of each clause,
  and its first choice every other open candidate: a failure there confirms it.

The plan's last step is a target; the trajectory proposed is the plan with the real action in
its place, and each step under the name of the action it stands for. A target keeps only the
parameters that its preconditions mention other than in equalities (an unmentioned one of a
7-parameter action would make the planner ground every object for it: 21^7 groundings on an
mprime task); the others are filled with objects of their type, equal or distinct as the
equalities left out say.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Mapping, Sequence

import attrs

from psalm_core.grounding import (
    GroundingIndex,
    facts_by_predicate,
    ground_effects,
    is_applicable,
    matching_groundings,
    objects_by_type,
    successor,
)
from psalm_core.types import (
    ActionSchema,
    ActionSemantics,
    Atom,
    Domain,
    GroundAction,
    Literal,
    Predicate,
    Task,
    TypedName,
)


@attrs.frozen
class ActionKnowledge:
    """What the compilation reads of one action."""

    confirmed: frozenset[Literal]
    open_preconditions: frozenset[Literal]
    effects: frozenset[Literal] | None  # settled exactly, else None
    open_effects: frozenset[Literal] = frozenset()
    confirmed_effects: frozenset[Literal] = frozenset()
    succeeded: bool = False
    # Reported facts whose lifting is ambiguous: one literal of each is a precondition.
    either: tuple[frozenset[Literal], ...] = ()


@attrs.frozen
class Target:
    """A target action of the compiled task and the real action it stands for."""

    action: str
    parameters: tuple[str, ...]  # the real action's parameters it keeps, in order
    question: str = ""
    # Equalities and inequalities over the parameters it leaves out, for filling them.
    equalities: tuple[Literal, ...] = ()
    # Steps of the compiled domain under a name of their own, and the action each stands for.
    aliases: tuple[tuple[str, str], ...] = ()


def _fresh(name: str, taken: set[str]) -> str:
    """``name``, with dashes added until ``taken`` does not hold it; then taken."""
    while name in taken:
        name += "-"
    taken.add(name)
    return name


def _goal_name(domain: Domain) -> str:
    return _fresh("psalm-probe-reached", {p.name for p in domain.predicates})


def _variables(literals: Iterable[Literal]) -> set[str]:
    return {a for lit in literals for a in lit.atom.args if a.startswith("?")}


def _equality(literal: Literal) -> bool:
    return literal.atom.predicate == "="


def _differences(first: Literal, second: Literal) -> list[Literal]:
    """``(not (= s t))`` for each position where two literals of one predicate differ."""
    found = []
    for a, b in zip(first.atom.args, second.atom.args):
        if a != b and (a.startswith("?") or b.startswith("?")):
            found.append(Literal(Atom("=", (a, b)), positive=False))
    return found


# Combinations of the options of ambiguous reports tried as a target's preconditions, at most.
_COMBINATIONS = 8
# Choices offered per question where one has to be made.
_ALTERNATIVES = 3
# Choices looked at per enumeration of hitting sets, at most: with many clauses of many
# options (mprime's, one reason a failure) the small ones are few, and looking for the next
# went through millions of combinations for minutes.
_HITTING_WORK = 2_000


def _hitting_sets(sets: Sequence[frozenset[Literal]]) -> Iterable[tuple[Literal, ...]]:
    """Choices of literals that take one option of every set, smallest first, options that
    many sets share before the others (one true literal may explain several reports). Past
    ``_HITTING_WORK`` choices looked at, the greedy one (the option most sets left hold,
    again and again) ends them, unless it came already."""
    if not sets:
        yield ()
        return
    counts: dict[Literal, int] = {}
    for options in sets:
        for option in options:
            counts[option] = counts.get(option, 0) + 1
    universe = sorted(counts, key=lambda o: (-counts[o], o))
    given: set[frozenset[Literal]] = set()
    looked = 0
    for size in range(1, min(len(sets), len(universe)) + 1):
        for chosen in itertools.combinations(universe, size):
            looked += 1
            if looked > _HITTING_WORK:
                greedy = _greedy_hitting_set(sets, universe)
                if frozenset(greedy) not in given:
                    yield greedy
                return
            if all(options & set(chosen) for options in sets):
                given.add(frozenset(chosen))
                yield chosen


def _greedy_hitting_set(sets: Sequence[frozenset[Literal]], universe: Sequence[Literal]
                        ) -> tuple[Literal, ...]:
    left = list(sets)
    chosen: list[Literal] = []
    while left:
        best = max(universe, key=lambda o: sum(o in options for options in left))
        chosen.append(best)
        left = [options for options in left if best not in options]
    return tuple(sorted(chosen, key=universe.index))


def questions(schema: ActionSchema, known: ActionKnowledge,
              possible: Callable[[list[Literal]], bool] | None = None,
              reasons: str = "all") -> list[tuple[str, list[Literal]]]:
    """The open questions of one action, each with the preconditions of its target.
    ``possible`` tells which choices of options of ambiguous reports to offer first;
    ``reasons`` is what a failure reports (``all``, ``first`` or ``none``)."""
    found: list[tuple[str, list[Literal]]] = []
    # Where it may succeed: its confirmed preconditions, and one option of each ambiguous
    # report (which one is not known, so a few choices are offered, those that ``possible``
    # accepts first).
    succeeding = [sorted({*known.confirmed, *chosen})
                  for chosen in itertools.islice(_hitting_sets(known.either), _COMBINATIONS * 8)]
    if possible is not None:
        succeeding.sort(key=lambda pre: not possible(pre))
    succeeding = succeeding[:_COMBINATIONS]
    if not known.succeeded:
        for number, pre in enumerate(succeeding):
            found.append((f"effects {number}", pre))
    elif known.effects is None:
        opens = sorted(known.open_effects)
        for i, first in enumerate(opens):
            for second in opens[i + 1:]:
                if first.positive == second.positive and \
                        first.atom.predicate == second.atom.predicate:
                    apart = _differences(first, second)
                    for number, pre in enumerate(succeeding[:_ALTERNATIVES] if apart else ()):
                        found.append((f"apart {first} {second} {number}", pre + apart))
    # Executing the action where a candidate is false decides it: an error reports it or
    # not, a success rules it out. Where it is an option of an ambiguous report, another
    # option of it holds there, so that an error cannot report the same fact through it.
    # Where errors give fewer than every reason, a failure on a confirmed precondition or on
    # a clause with every option false says nothing: those hold as well, and the first
    # choice has every other open candidate hold, so that a failure confirms this one.
    reasonless = reasons != "all"
    for literal in sorted(known.open_preconditions):
        others = [options - {literal} for options in known.either if literal in options]
        if reasonless:
            others += [options for options in known.either if literal not in options]
        every = tuple(sorted(set().union(*others))) if others else ()
        choices = [every, *itertools.islice(_hitting_sets(others), _ALTERNATIVES)]
        if reasonless:
            rest = tuple(sorted(known.open_preconditions - {literal}))
            choices = [tuple(sorted({*known.confirmed, *chosen}))
                       for chosen in (rest, *choices)]
        for number, chosen in enumerate(dict.fromkeys(choices)):
            found.append((f"pre {literal} {number}", sorted({literal.negate(), *chosen})))
    return found


def answerable_at_start(skeleton: Domain, task: Task, schema: ActionSchema,
                        pre: Sequence[Literal]) -> bool:
    """Some grounding of the action meets a target's preconditions in the initial state."""
    variables = sorted(_variables(pre), key=schema.variables.index)
    target = ActionSchema("target", tuple(p for p in schema.parameters if p.name in variables))
    groundings = GroundingIndex.build(attrs.evolve(skeleton, actions=(target,)), task)
    space = groundings.by_action["target"]
    state = frozenset(task.init)
    facts = facts_by_predicate(state)
    for number in matching_groundings(target, space, [lit.atom for lit in pre if lit.positive],
                                      facts, limit=1000):
        bind = dict(zip(target.variables, space.args(number)))
        if all(lit.substitute(bind).holds_in(state) for lit in pre):
            return True
    return False


def _where_alike(known: ActionKnowledge) -> tuple[frozenset[Literal], frozenset[Literal]]:
    """Effects of an action whose effects are not told apart yet, and where they are
    certain: its open effect candidates of one predicate and polarity ground to one fact
    where their differing terms are equal, so under those equalities one of them stands for
    all (``(on-sale ?g ?m ?l1)`` or ``(on-sale ?g ?m ?l3)``, where ``?l1`` is ``?l3``)."""
    groups: dict[tuple[str, bool], list[Literal]] = {}
    for literal in sorted(known.open_effects):
        groups.setdefault((literal.atom.predicate, literal.positive), []).append(literal)
    effects = set(known.confirmed_effects)
    equal: set[Literal] = set()
    for members in groups.values():
        effects.add(members[0])
        for other in members[1:]:
            for a, b in zip(members[0].atom.args, other.atom.args):
                if a != b:
                    equal.add(Literal(Atom("=", tuple(sorted((a, b)))), True))
    return frozenset(effects), frozenset(equal)


def _static_so_far(skeleton: Domain, knowledge: Mapping[str, ActionKnowledge]) -> set[str]:
    """Predicates that no action seen to succeed may change."""
    changed = {lit.atom.predicate for known in knowledge.values() if known.succeeded
               for lit in (known.effects or frozenset()) | known.open_effects}
    return {p.name for p in skeleton.predicates} - changed


def probe_task(skeleton: Domain, task: Task, knowledge: Mapping[str, ActionKnowledge],
               cautious: bool = True, skip: Iterable[str] = (), deep_only: bool = False,
               reasons: str = "all", distinct: bool = False
               ) -> tuple[Domain, Task, dict[str, Target]]:
    """The compiled domain and task (see the module docstring), and its target actions, but
    for the questions named in ``skip`` (``"ACTION: QUESTION"``) and, with ``deep_only``, those
    the initial state already answers (the search's part). With ``distinct``, a target binds
    no two parameters to one object."""
    skip = set(skip)
    goal = _goal_name(skeleton)
    names = {a.name for a in skeleton.actions}
    actions: list[ActionSchema] = []
    aliases: dict[str, str] = {}
    for schema in skeleton.actions:
        known = knowledge.get(schema.name)
        if known is None or not known.succeeded:
            continue
        pre = known.confirmed | (known.open_preconditions if cautious else frozenset())
        effects = known.effects
        if effects is None:
            effects, alike = _where_alike(known)
            pre = pre | alike
        if cautious or reasons != "none" or not known.either:
            actions.append(attrs.evolve(schema, semantics=ActionSemantics(pre, effects)))
            continue
        # A step that fails on a clause with every option false would report nothing: one
        # step per choice of an option of each (the smallest few), under a name of its own.
        for chosen in itertools.islice(_hitting_sets(known.either), _COMBINATIONS):
            name = _fresh(f"{schema.name}-psalm-step", names)
            aliases[name] = schema.name
            actions.append(attrs.evolve(schema, name=name,
                                        semantics=ActionSemantics(pre | set(chosen), effects)))
    stand_for = tuple(sorted(aliases.items()))
    targets: dict[str, Target] = {}
    for schema in skeleton.actions:
        known = knowledge.get(schema.name)
        if known is None:
            continue
        types = {p.name: p.type for p in schema.parameters}
        static = _static_so_far(skeleton, knowledge)

        def possible(pre: list[Literal], schema=schema, static=static) -> bool:
            kept = [lit for lit in pre if lit.atom.predicate in static]
            return answerable_at_start(skeleton, task, schema, kept)

        apart = [Literal(Atom("=", (x, y)), positive=False)
                 for i, x in enumerate(schema.variables)
                 for y in schema.variables[i + 1:]] if distinct else []
        for number, (question, pre) in enumerate(questions(schema, known, possible,
                                                                  reasons)):
            question = f"{schema.name}: {question}"
            if question in skip or (deep_only and answerable_at_start(skeleton, task, schema,
                                                                       pre)):
                continue
            if apart:
                pre = sorted({*pre, *apart})
            used = _variables(lit for lit in pre if not _equality(lit))
            kept = tuple(v for v in schema.variables if v in used)
            inside = [lit for lit in pre if _variables([lit]) <= used]
            left_out = tuple(lit for lit in pre if not _variables([lit]) <= used)
            name = _fresh(f"probe-{number}-{schema.name}", names)
            actions.append(ActionSchema(
                name, tuple(TypedName(v, types[v]) for v in kept),
                semantics=ActionSemantics(inside, {Literal(Atom(goal, ()), True)})))
            targets[name] = Target(schema.name, kept, question, left_out, stand_for)
    domain = attrs.evolve(skeleton, predicates=(*skeleton.predicates, Predicate(goal, ())),
                          actions=tuple(actions))
    return domain, attrs.evolve(task, goal=(Literal(Atom(goal, ()), True),)), targets


def _fits(literals: Iterable[Literal], bind: Mapping[str, str]) -> bool:
    """No literal whose variables ``bind`` gives all is false under it."""
    return all(lit.substitute(bind).holds_in(frozenset()) for lit in literals
               if _variables([lit]) <= bind.keys())


def probe_plan(skeleton: Domain, task: Task, targets: Mapping[str, Target],
               plan: Sequence[GroundAction]) -> tuple[GroundAction, ...] | None:
    """The trajectory for a plan of the compiled task: its steps, the last (a target) replaced
    by the real action, its other parameters filled with objects of their type: the object of
    a parameter the target's equalities make them equal to, else one distinct from the
    arguments already chosen where the pool allows it. None where the equalities cannot hold."""
    if not plan or plan[-1].name not in targets:
        return None
    target = targets[plan[-1].name]
    schema = skeleton.action(target.action)
    chosen = dict(zip(target.parameters, plan[-1].args))
    members = objects_by_type(skeleton, task)
    # Terms the equalities make one: each joins the class of the first it is equal to.
    leader: dict[str, str] = {}

    def find(term: str) -> str:
        while leader.get(term, term) != term:
            term = leader[term]
        return term

    for literal in target.equalities:
        if literal.positive:
            first, second = (find(t) for t in literal.atom.args)
            if first != second:
                leader[second] = first
    value: dict[str, str] = {find(v): o for v, o in chosen.items()}
    for term in leader.keys() | set(leader.values()):
        if not term.startswith("?"):
            value.setdefault(find(term), term)  # a constant
    for parameter in schema.parameters:
        if parameter.name in chosen:
            continue
        pool = members.get(parameter.type, ())
        root = find(parameter.name)
        if root in value:
            if value[root] not in pool:
                return None
            chosen[parameter.name] = value[root]
            continue
        taken = set(chosen.values())
        order = [o for o in pool if o not in taken] + [o for o in pool if o in taken]
        fitting = (o for o in order if _fits(target.equalities, {**chosen, parameter.name: o}))
        obj = next(fitting, None)
        if obj is None:
            return None
        chosen[parameter.name] = value[root] = obj
    if not _fits(target.equalities, chosen):
        return None
    args = tuple(chosen[v] for v in schema.variables)
    aliases = dict(target.aliases)
    return (*(GroundAction(aliases.get(step.name, step.name), step.args) for step in plan[:-1]),
            GroundAction(schema.name, args))


def fails_for_nothing(skeleton: Domain, task: Task, knowledge: Mapping[str, ActionKnowledge],
                      actions: Sequence[GroundAction], reasons: str) -> bool:
    """Some step of ``actions`` fails where a failure says nothing (errors ``first`` or
    ``none``): a confirmed precondition of it is false, or (``none``) every option of a
    clause of it. Read by the known effects of the steps before, up to the first step whose
    effects are not known."""
    if reasons == "all":
        return False
    state = frozenset(task.init)
    for action in actions:
        known = knowledge.get(action.name)
        if known is None:
            return False
        schema = skeleton.action(action.name)
        if not is_applicable(ActionSemantics(known.confirmed), schema, action, state):
            return True
        if reasons == "none" and not all(
                any(is_applicable(ActionSemantics({option}), schema, action, state)
                    for option in options)
                for options in known.either):
            return True
        effects = known.effects
        if effects is None:
            if not known.succeeded:
                return False
            effects = _where_alike(known)[0]
        state = successor(state, *ground_effects(ActionSemantics(effects=effects), schema,
                                                 action))
    return False
