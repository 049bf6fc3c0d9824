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
- where failures give no reasons and nothing else is found, a target where an action that
  never succeeded may succeed needs an option of each of its clauses, and the planner
  chooses which (:func:`_clause_checks`): once the world is where the target would run, a
  step stops it, the clauses are checked one after the other, each by a step per option
  that binds the target's arguments the option names, and the target needs the bindings
  and the last clause checked. Choosing the options beforehand offers a few of the smallest
  choices, and those can all be out of reach where the true one is not (barman's
  ``empty-shaker``, with 23 clauses: the smallest choices held a clean shaker with a
  cocktail in it). Options that no initial fact and no effect of an action that has
  succeeded can make true, over objects of their parameters' types, are never chosen.

The plan's last step is a target; the trajectory proposed is the plan with the real action in
its place, and each step under the name of the action it stands for. A target keeps only the
parameters that its preconditions mention other than in equalities (an unmentioned one of a
7-parameter action would make the planner ground every object for it: 21^7 groundings on an
mprime task); the others are filled with objects of their type, equal or distinct as the
equalities left out say.
"""

from __future__ import annotations

import functools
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
    # Steps that only check, where the target would run, that its clauses hold: not actions.
    checks: tuple[str, ...] = ()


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
              reasons: str = "all", achievable: Callable[[Literal], bool] | None = None,
              chained: bool = False, most_clauses: int = 0
              ) -> list[tuple[str, list[Literal], tuple[frozenset[Literal], ...]]]:
    """The open questions of one action, each with the preconditions of its target and the
    clauses of which it needs one option each (left to the planner to choose).

    ``reasons`` is what a failure reports (``all``, ``first`` or ``none``). A target takes
    one option of each ambiguous report (each clause, without reasons) itself, a few
    choices of them, those that ``possible`` accepts first, and needs no clause. With
    ``chained``, only the target where an action that has never succeeded may succeed is
    given, needing the clauses instead, and only where they are ``most_clauses`` at most
    (0: any number). Options that ``achievable`` rejects are left out, and where a clause
    has none left, no target where the action may succeed is given."""
    found: list[tuple[str, list[Literal], tuple[frozenset[Literal], ...]]] = []
    either = known.either
    if achievable is not None:
        either = tuple(frozenset(o for o in options if achievable(o)) for options in either)
    held = all(either)
    # Where it may succeed: its confirmed preconditions, and one option of each clause.
    if chained:
        few = not most_clauses or len(either) <= most_clauses
        succeeding = [(sorted(known.confirmed), either)] if held and either and few else []
    elif not held:
        succeeding = []
    else:
        chosen_sets = [sorted({*known.confirmed, *chosen}) for chosen in
                       itertools.islice(_hitting_sets(either), _COMBINATIONS * 8)]
        if possible is not None:
            chosen_sets.sort(key=lambda pre: not possible(pre))
        succeeding = [(pre, ()) for pre in chosen_sets[:_COMBINATIONS]]
    if not known.succeeded:
        for number, (pre, clauses) in enumerate(succeeding):
            found.append((f"effects {number}", pre, clauses))
    elif known.effects is None and not chained:
        opens = sorted(known.open_effects)
        for i, first in enumerate(opens):
            for second in opens[i + 1:]:
                if first.positive == second.positive and \
                        first.atom.predicate == second.atom.predicate:
                    apart = _differences(first, second)
                    for number, (pre, clauses) in enumerate(
                            succeeding[:_ALTERNATIVES] if apart else ()):
                        found.append((f"apart {first} {second} {number}", pre + apart,
                                      clauses))
    # Executing the action where a candidate is false decides it: an error reports it or
    # not, a success rules it out. Where it is an option of an ambiguous report, another
    # option of it holds there, so that an error cannot report the same fact through it.
    # Where errors give fewer than every reason, a failure on a confirmed precondition or on
    # a clause with every option false says nothing: those hold as well, and the first
    # choice has every other open candidate hold, so that a failure confirms this one.
    reasonless = reasons != "all"
    for literal in sorted(known.open_preconditions) if not chained else ():
        others = [options - {literal} for options in either if literal in options]
        if reasonless:
            others += [options for options in either if literal not in options]
        every = tuple(sorted(set().union(*others))) if others else ()
        choices = [every]
        if all(others):
            choices += itertools.islice(_hitting_sets(others), _ALTERNATIVES)
        if reasonless:
            rest = tuple(sorted(known.open_preconditions - {literal}))
            choices = [tuple(sorted({*known.confirmed, *chosen})) for chosen in (rest, *choices)]
        for number, chosen in enumerate(dict.fromkeys(choices)):
            found.append((f"pre {literal} {number}", sorted({literal.negate(), *chosen}), ()))
    return found


def answerable_at_start(skeleton: Domain, task: Task, schema: ActionSchema,
                        pre: Sequence[Literal],
                        clauses: Sequence[frozenset[Literal]] = ()) -> bool:
    """Some grounding of the action meets a target's preconditions in the initial state, and
    an option of each of its clauses."""
    variables = sorted(_variables(pre) | _variables(o for c in clauses for o in c),
                       key=schema.variables.index)
    target = ActionSchema("target", tuple(p for p in schema.parameters if p.name in variables))
    groundings = GroundingIndex.build(attrs.evolve(skeleton, actions=(target,)), task)
    space = groundings.by_action["target"]
    state = frozenset(task.init)
    facts = facts_by_predicate(state)
    for number in matching_groundings(target, space, [lit.atom for lit in pre if lit.positive],
                                      facts, limit=1000):
        bind = dict(zip(target.variables, space.args(number)))
        if all(lit.substitute(bind).holds_in(state) for lit in pre) and all(
                any(o.substitute(bind).holds_in(state) for o in options) for options in clauses):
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


def _achievable(skeleton: Domain, task: Task, knowledge: Mapping[str, ActionKnowledge]
                ) -> Callable[[ActionSchema, Literal], bool]:
    """Whether a literal of an action may hold for some grounding in the compiled task: a
    positive one only where an initial fact or an effect of an action that has succeeded
    has that predicate over objects its parameters' types share (``(used ?s ?b)`` of
    ``empty-shaker``, a shaker and a cocktail, where only ingredients were ever poured).
    Types only, so it keeps some literals that can never hold; it drops none that can."""
    members = objects_by_type(skeleton, task)
    facts: dict[str, list[tuple[str, ...]]] = {}
    for atom in task.init:
        facts.setdefault(atom.predicate, []).append(atom.args)

    def pools(schema: ActionSchema, atom: Atom) -> tuple[frozenset[str], ...]:
        types = {p.name: p.type for p in schema.parameters}
        return tuple(frozenset(members.get(types[t], ())) if t in types else frozenset({t})
                     for t in atom.args)

    made: dict[str, list[tuple[frozenset[str], ...]]] = {}
    for schema in skeleton.actions:
        known = knowledge.get(schema.name)
        if known is None or not known.succeeded:
            continue
        effects = known.effects if known.effects is not None else (
            known.confirmed_effects | known.open_effects)
        for literal in effects:
            if literal.positive:
                made.setdefault(literal.atom.predicate, []).append(pools(schema, literal.atom))

    def achievable(schema: ActionSchema, literal: Literal) -> bool:
        if not literal.positive or literal.atom.is_equality:
            return True
        wanted = pools(schema, literal.atom)
        predicate = literal.atom.predicate
        return (any(all(a in w for a, w in zip(args, wanted))
                    for args in facts.get(predicate, ()))
                or any(all(m & w for m, w in zip(pool, wanted))
                       for pool in made.get(predicate, ())))

    return achievable


def probe_task(skeleton: Domain, task: Task, knowledge: Mapping[str, ActionKnowledge],
               cautious: bool = True, skip: Iterable[str] = (), deep_only: bool = False,
               reasons: str = "all", distinct: bool = False, chained: bool = False,
               most_clauses: int = 0) -> tuple[Domain, Task, dict[str, Target]]:
    """The compiled domain and task (see the module docstring), and its target actions, but
    for the questions named in ``skip`` (``"ACTION: QUESTION"``) and, with ``deep_only``, those
    the initial state already answers (the search's part). With ``distinct``, a target binds
    no two parameters to one object. With ``chained`` (failures without reasons), the targets
    are the first successes of actions with ``most_clauses`` clauses at most (0: any), and
    the planner chooses an option of each."""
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
    # Without reasons only: the options of clauses a target may choose.
    achievable = _achievable(skeleton, task, knowledge) if reasons == "none" else None
    names |= {p.name for p in skeleton.predicates} | {goal}
    checking = Predicate(_fresh("psalm-checking", names))
    predicates: list[Predicate] = []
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
        for number, (question, pre, clauses) in enumerate(questions(
                schema, known, possible, reasons,
                functools.partial(achievable, schema) if achievable else None,
                chained and reasons == "none", most_clauses)):
            question = f"{schema.name}: {question}"
            if question in skip or (deep_only and answerable_at_start(
                    skeleton, task, schema, pre, clauses)):
                continue
            if apart:
                pre = sorted({*pre, *apart})
            used = _variables(lit for lit in pre if not _equality(lit)) | _variables(
                option for options in clauses for option in options)
            kept = tuple(v for v in schema.variables if v in used)
            inside = [lit for lit in pre if _variables([lit]) <= used]
            left_out = tuple(lit for lit in pre if not _variables([lit]) <= used)
            name = _fresh(f"probe-{number}-{schema.name}", names)
            parameters = tuple(TypedName(v, types[v]) for v in kept)
            checks: tuple[str, ...] = ()
            if clauses:
                steps, made, inside = _clause_checks(name, parameters, clauses, inside, names,
                                                     checking)
                actions.extend(steps)
                predicates.extend(made)
                checks = tuple(step.name for step in steps)
            actions.append(ActionSchema(
                name, parameters,
                semantics=ActionSemantics(inside, {Literal(Atom(goal, ()), True)})))
            targets[name] = Target(schema.name, kept, question, left_out, stand_for, checks)
    if any(target.checks for target in targets.values()):
        # Once a check has begun, the world stands still until its target.
        check_steps = {step for target in targets.values() for step in target.checks}
        idle = Literal(Atom(checking.name, ()), positive=False)
        actions = [a if a.name in check_steps or a.name in targets else attrs.evolve(
            a, semantics=ActionSemantics({*a.semantics.preconditions, idle},
                                         a.semantics.effects)) for a in actions]
        predicates.append(checking)
    domain = attrs.evolve(skeleton, predicates=(*skeleton.predicates, Predicate(goal, ()),
                                                *predicates), actions=tuple(actions))
    return domain, attrs.evolve(task, goal=(Literal(Atom(goal, ()), True),)), targets


def _clause_checks(target: str, parameters: tuple[TypedName, ...],
                   clauses: Sequence[frozenset[Literal]], pre: list[Literal], names: set[str],
                   checking: Predicate
                   ) -> tuple[list[ActionSchema], list[Predicate], list[Literal]]:
    """The steps by which a plan shows, in the state where it would execute a target, that
    one option of each clause holds there, leaving the planner to choose which.

    A step begins the check and stops the world. Then, clause by clause in order, a step
    per option marks the clause held, binding those of the target's arguments that the
    option names and no option before it bound; steps for the arguments left follow the
    last clause. The target's preconditions gain the bindings and the last mark. The steps
    grow with the options (two to the power of an option's parameters each), where choosing
    an option of each clause beforehand grows with their product; and a state's successors
    gain one beginning per target, where binding every argument at once would give one per
    grounding (486 in a barman state) that the search must try."""
    own_check = Predicate(_fresh(f"psalm-{target}-checking", names))
    mine = Literal(Atom(own_check.name, ()), True)
    busy = Literal(Atom(checking.name, ()), True)
    types = {p.name: p for p in parameters}
    arguments = {p.name: Predicate(_fresh(f"psalm-{target}-argument-{i}", names), (p,))
                 for i, p in enumerate(parameters)}
    settled = {v: Predicate(_fresh(f"{a.name}-set", names)) for v, a in arguments.items()}

    def bound(v: str) -> Literal:
        return Literal(Atom(arguments[v].name, (v,)), True)

    def is_set(v: str) -> Literal:
        return Literal(Atom(settled[v].name, ()), True)

    steps = [ActionSchema(_fresh(f"{target}-check", names), (), semantics=ActionSemantics(
        {busy.negate()}, {busy, mine}))]
    made = [own_check, *arguments.values(), *settled.values()]
    last: list[Literal] = []
    for k, options in enumerate(clauses):
        mark = Predicate(_fresh(f"psalm-{target}-clause-{k}", names))
        made.append(mark)
        held = Literal(Atom(mark.name, ()), True)
        for j, option in enumerate(sorted(options)):
            own = [v for v in types if v in _variables([option])]
            for fresh in itertools.product((False, True), repeat=len(own)):
                new = [v for v, f in zip(own, fresh) if f]
                binding = {bound(v) for v in own if v not in new}
                steps.append(ActionSchema(
                    _fresh(f"{target}-clause-{k}-{j}", names), tuple(types[v] for v in own),
                    semantics=ActionSemantics(
                        {mine, *last, option, *binding, *(is_set(v).negate() for v in new)},
                        {held, *(is_set(v) for v in new),
                         *(bound(v) for v in new)})))
        # In order: checked in any order, the clauses would give the search a state for
        # each set of them held.
        last = [held]
    for v in types:
        steps.append(ActionSchema(
            _fresh(f"{target}-bind-{v.lstrip('?')}", names), (types[v],),
            semantics=ActionSemantics({mine, *last, is_set(v).negate()},
                                      {is_set(v), bound(v)})))
    return steps, made, [*pre, mine, *last, *(bound(v) for v in types)]


def _fits(literals: Iterable[Literal], bind: Mapping[str, str]) -> bool:
    """No literal whose variables ``bind`` gives all is false under it."""
    return all(lit.substitute(bind).holds_in(frozenset()) for lit in literals
               if _variables([lit]) <= bind.keys())


def probe_plan(skeleton: Domain, task: Task, targets: Mapping[str, Target],
               plan: Sequence[GroundAction]) -> tuple[GroundAction, ...] | None:
    """The trajectory for a plan of the compiled task: its steps but the target's checks, the
    last (a target) replaced by the real action, its other parameters filled with objects of
    their type: the object of a parameter the target's equalities make them equal to, else
    one distinct from the arguments already chosen where the pool allows it. None where the
    equalities cannot hold."""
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
    checks = set(target.checks)
    return (*(GroundAction(aliases.get(step.name, step.name), step.args) for step in plan[:-1]
              if step.name not in checks),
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
