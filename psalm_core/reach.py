"""Which open literals no execution can ever decide: proofs over the task's groundings and the
states reachable from its initial state.

A precondition candidate is decided only by executing its action under a grounding that makes
it false. So a negative candidate ``(not p ...)`` stays open for good when no reachable state
holds any of its groundings, and a positive one when every reachable state holds all of them.
The groundings of a literal are those of its own parameters (their typed object pools), never
the product of all the action's parameters. An equality decides by its arguments alone:
``(= ?x ?y)`` can be false where the two pools hold two objects, ``(not (= ?x ?y))`` where
they share one.

The reachable states are over-approximated with what is known: the confirmed preconditions
(a subset of the true ones) and the effects settled so far. When every action's effects are
known exactly, the states are enumerated, each successor found by joining the confirmed
preconditions with the state's facts, within a budget of states and joined groundings;
otherwise (or past the budget) a delete-relaxed fixpoint, lifted the same way, bounds the
atoms that can ever hold, and the atoms that no action can delete bound those that always
hold. An action never executed successfully could change any atom over its arguments and the
domain's constants. Budgets count work, never seconds, so a proof does not depend on the
machine.

Two candidates that ground to the same atom under every grounding of the task (their
parameters' pools hold one and the same object) can never be told apart:
:func:`indistinguishable` finds them.
"""

from __future__ import annotations

import functools
import itertools
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence

import attrs

from psalm_core.grounding import (
    GroundingIndex,
    facts_by_predicate,
    matching_groundings,
    objects_by_type,
)
from psalm_core.statuses import LiteralBook
from psalm_core.types import ActionSchema, ActionStatuses, Atom, Domain, Literal, Task

# Reachable states a proof lists, at most; past it, no proof that needs them.
MAX_STATES = 60_000
# Groundings that joins may list over a whole proof; past it, no proof that needs them.
MAX_GROUNDINGS = 2_000_000
# Literal tests under those groundings over a whole proof (some seconds of work); past it,
# no proof that needs them.
MAX_TESTS = 40_000_000
# States one projection of the task lists, at most, and tests made over all projections of
# one proof; past them, no proof from projections.
MAX_PROJECTED_STATES = 5_000
MAX_PROJECTION_TESTS = 20_000_000


def _ground(atom: Atom, bind: Mapping[str, str]) -> Atom:
    return atom.substitute(bind)


def _state_keys(state: Iterable[Atom]) -> frozenset[tuple[str, tuple[str, ...]]]:
    """A state's atoms as ``(predicate, args)`` pairs, for :func:`_holds`."""
    if isinstance(state, frozenset):
        return _frozen_state_keys(state)
    return frozenset((atom.predicate, atom.args) for atom in state)


@functools.lru_cache(maxsize=64)
def _frozen_state_keys(state: frozenset[Atom]) -> frozenset[tuple[str, tuple[str, ...]]]:
    # Proofs test every action in one state after the other: its keys are made once.
    return frozenset((atom.predicate, atom.args) for atom in state)


@functools.lru_cache(maxsize=4096)
def _holds(literal: Literal, variables: tuple[str, ...]
           ) -> Callable[[tuple[str, ...], frozenset], bool]:
    """``literal.substitute(binding).holds_in(state)`` as a function of the grounding's
    arguments (in ``variables``' order) and the state's :func:`_state_keys`: the proofs test
    millions of groundings, and building an atom for each test costs most of their time."""
    position = {v: i for i, v in enumerate(variables)}
    picks = tuple((position.get(a), a) for a in literal.atom.args)
    positive = literal.positive
    if literal.atom.is_equality:
        (i, a), (j, b) = picks

        def equal(args: tuple[str, ...], keys: frozenset) -> bool:
            return ((a if i is None else args[i]) == (b if j is None else args[j])) == positive
        return equal
    predicate = literal.atom.predicate

    def held(args: tuple[str, ...], keys: frozenset) -> bool:
        ground = tuple(c if i is None else args[i] for i, c in picks)
        return ((predicate, ground) in keys) == positive
    return held


@attrs.frozen
class Reachable:
    """What the proofs start from: the task's groundings, and every reachable state (None
    when an action whose effects are not known may apply, or past the budget), with the
    actions never executed successfully that apply in none of them, and each action's
    :func:`exact_effects`."""

    index: GroundingIndex
    states: list[frozenset[Atom]] | None
    inert: frozenset[str] = frozenset()
    effects: Mapping[str, tuple[list[Atom], list[Atom]] | None] = attrs.field(factory=dict)


class _Budget:
    """Groundings a proof may list, and literals it may test under them (a grounding tested
    against every option of many clauses costs hundreds of tests)."""

    def __init__(self, groundings: int, tests: int | None = None) -> None:
        self.left = groundings
        self.tests_left = MAX_TESTS if tests is None else tests

    def spend(self, count: int) -> bool:
        self.left -= count
        return self.left >= 0

    def test(self, count: int) -> bool:
        self.tests_left -= count
        return self.tests_left >= 0


def _applicable(schema: ActionSchema, index: GroundingIndex, book, facts, state, budget,
                relaxed: bool = False) -> list[tuple[str, ...]] | None:
    """The argument tuples under which the action's confirmed preconditions hold in
    ``state`` (in the delete relaxation: its positive ones and equalities); None past the
    budget."""
    groundings = index.by_action[schema.name]
    required = [lit.atom for lit in book.pre_confirmed if lit.positive]
    numbers = matching_groundings(schema, groundings, required, facts,
                                  limit=max(budget.left, 0) + 1)
    if not budget.spend(len(numbers)):
        return None
    checked = [lit for lit in book.pre_confirmed
               if not relaxed or lit.atom.is_equality or lit.positive]
    # A reported fact whose lifting is ambiguous: one of its options is a precondition, so
    # the action fails where all of them are false.
    either = [options for options in _open_sets(book)
              if not relaxed or all(o.positive or o.atom.is_equality for o in options)]
    variables = tuple(schema.variables)
    checks = [_holds(lit, variables) for lit in checked]
    clauses = [[_holds(o, variables) for o in options] for options in either]
    if not budget.test(len(numbers) * (len(checks) + sum(map(len, clauses)))):
        return None
    keys = _state_keys(state)
    found = []
    for number in numbers:
        args = groundings.args(number)
        if all(check(args, keys) for check in checks) and all(
                any(option(args, keys) for option in options) for options in clauses):
            found.append(args)
    return found


def _open_sets(book) -> list[frozenset[Literal]]:
    """The book's ambiguous precondition sets less the options ruled out since: one of the
    rest is a precondition."""
    return [options - book.pre_ruled_out for options in book.pre_pending]


def reachable(domain: Domain, task: Task, books: Mapping[str, LiteralBook],
              max_states: int = MAX_STATES, max_groundings: int = MAX_GROUNDINGS) -> Reachable:
    """The states the actions with known effects reach. They are every reachable state where
    no action whose effects are unknown applies in any of them: such an action never runs."""
    index = GroundingIndex.build(domain, task)
    exact = {name: exact_effects(domain, task, book) for name, book in books.items()}
    unknown = [name for name, effects in exact.items() if effects is None]
    if any(books[name].succeeded for name in unknown):
        return Reachable(index, None, effects=exact)  # seen but not known: no exact successors
    states = _states(domain, task, index, books, exact, max_states, _Budget(max_groundings))
    if states is None:
        return Reachable(index, None, effects=exact)
    return Reachable(index, states, frozenset(unknown), exact)


def _states(domain: Domain, task: Task, index: GroundingIndex, books, exact, max_states: int,
            budget: _Budget) -> list[frozenset[Atom]] | None:
    """Every state reachable with the known effects, or None past the budget or where an
    action whose effects are unknown applies in one of them."""
    start = frozenset(task.init)
    seen = {start}
    order = [start]
    queue = deque([start])
    schemas = [(domain.action(name), book) for name, book in books.items()]
    while queue:
        state = queue.popleft()
        facts = facts_by_predicate(state)
        for schema, book in schemas:
            applicable = _applicable(schema, index, book, facts, state, budget)
            if applicable is None:
                return None
            if exact[schema.name] is None:
                if applicable:
                    return None
                continue
            adds, deletes = exact[schema.name]
            for args in applicable:
                bind = dict(zip(schema.variables, args))
                nxt = (state - {_ground(a, bind) for a in deletes}) | {_ground(a, bind)
                                                                       for a in adds}
                if nxt not in seen:
                    if len(seen) >= max_states:
                        return None
                    seen.add(nxt)
                    order.append(nxt)
                    queue.append(nxt)
    return order


def _instances(literal: Literal, schema: ActionSchema, pools: Mapping[str, Sequence[str]]
               ) -> Iterable[Atom]:
    """The ground atoms of a literal over its own parameters' pools."""
    variables = sorted({a for a in literal.atom.args if a in pools})
    for values in itertools.product(*(pools[v] for v in variables)):
        yield _ground(literal.atom, dict(zip(variables, values)))


def _pools(domain: Domain, task: Task, schema: ActionSchema) -> dict[str, tuple[str, ...]]:
    members = objects_by_type(domain, task)
    return {p.name: members.get(p.type, ()) for p in schema.parameters}


def never_falsifiable(domain: Domain, task: Task, books: Mapping[str, LiteralBook],
                      reach: Reachable | None = None, max_instances: int = MAX_GROUNDINGS
                      ) -> dict[str, set[Literal]]:
    """Per action, the open precondition candidates proven never false in a reachable state.

    ``books`` maps action names to :class:`~psalm_core.statuses.LiteralBook`; ``reach`` is
    :func:`reachable` of the same books.
    """
    reach = reach or reachable(domain, task, books)
    if reach.states is not None:
        union: set[Atom] | None = set().union(*reach.states)
        always: set[Atom] | None = set(reach.states[0]).intersection(*reach.states)
    else:
        union, always = _relaxed(domain, task, reach.index, books)
    proven: dict[str, set[Literal]] = {}
    budget = _Budget(max_instances)
    for name, book in books.items():
        schema = book.schema
        if not reach.index.by_action[name].count:
            continue
        pools = _pools(domain, task, schema)
        for literal in sorted(book.pre_open()):
            if literal.atom.is_equality:
                safe = not _equality_falsifiable(literal, pools)
            else:
                # A positive literal's atoms hold in every reachable state; a negative
                # literal's in none.
                held = always if literal.positive else union
                if held is None:
                    continue
                safe = True
                for atom in _instances(literal, schema, pools):
                    if not budget.spend(1):
                        return proven
                    if (atom in held) != literal.positive:
                        safe = False
                        break
            if safe:
                proven.setdefault(name, set()).add(literal)
    return proven


def _equality_falsifiable(literal: Literal, pools: Mapping[str, Sequence[str]]) -> bool:
    """Some grounding makes the equality literal false."""
    first, second = (pools.get(a, (a,)) for a in literal.atom.args)
    if literal.positive:  # false where the two differ
        return len(set(first) | set(second)) > 1 and bool(first) and bool(second)
    return bool(set(first) & set(second))  # false where the two are one object


def implied_by_confirmed(domain: Domain, task: Task, books: Mapping[str, LiteralBook],
                         reach: Reachable | None = None, max_groundings: int = MAX_GROUNDINGS
                         ) -> dict[str, set[Literal]]:
    """Per action, the open precondition candidates that hold wherever its confirmed
    preconditions hold, in every state reachable from the task's initial state.

    Such a literal can be decided only by an execution that fails on a confirmed precondition
    anyway; with or without it the action applies in exactly the same reachable states. The
    proof needs every action's effects settled exactly; where the states are too many to list,
    :func:`implied_by_invariants` gives it. ``reach`` is :func:`reachable` of the same books.
    """
    reach = reach or reachable(domain, task, books)
    states = reach.states
    if states is None:
        return implied_by_invariants(domain, task, books, reach.index, max_groundings,
                                     reach.effects)
    budget = _Budget(max_groundings)
    proven: dict[str, set[Literal]] = {}
    for name, book in books.items():
        open_literals = sorted(book.pre_open())
        if not open_literals:
            continue
        schema = book.schema
        falsified: set[Literal] = set()
        variables = tuple(schema.variables)
        tests = [(lit, _holds(lit, variables)) for lit in open_literals]
        for state in states:
            applicable = _applicable(schema, reach.index, book, facts_by_predicate(state), state,
                                     budget)
            if applicable is None or not budget.test(len(applicable) * len(tests)):
                return {}
            keys = _state_keys(state)
            for args in applicable:
                for lit, test in tests:
                    if lit not in falsified and not test(args, keys):
                        falsified.add(lit)
            if len(falsified) == len(open_literals):
                break
        implied = set(open_literals) - falsified
        if implied:
            proven[name] = implied
    return proven


def clauses_never_told_apart(domain: Domain, task: Task, books: Mapping[str, LiteralBook],
                             reach: Reachable | None = None,
                             max_groundings: int = MAX_GROUNDINGS
                             ) -> dict[str, set[frozenset[Literal]]]:
    """Per action, the ambiguous sets left open (``pre_pending`` less what is ruled out) whose
    options agree in every reachable state under every grounding where the action can apply:
    its confirmed preconditions hold, and an option of each of its sets.

    Where failures give no reasons, only such a grounding can tell the options apart: a
    success there rules out those that are false, and a failure anywhere else says nothing
    that is not known already (a confirmed precondition or a whole set was false). So the
    options of a set proven here stay ambiguous in this task whatever is executed. Where
    the states are too many to list, :func:`agreeing_by_invariants` gives it. ``reach`` is
    :func:`reachable` of the same books.
    """
    reach = reach or reachable(domain, task, books)
    if reach.states is None:
        return agreeing_by_invariants(domain, task, books, reach.index, max_groundings)
    budget = _Budget(max_groundings)
    proven: dict[str, set[frozenset[Literal]]] = {}
    for name, book in books.items():
        sets = list(dict.fromkeys(_open_sets(book)))
        sets = [options for options in sets if len(options) > 1]
        if not sets:
            continue
        schema = book.schema
        told_apart: set[int] = set()
        variables = tuple(schema.variables)
        tests = [[_holds(o, variables) for o in options] for options in sets]
        for state in reach.states:
            applicable = _applicable(schema, reach.index, book, facts_by_predicate(state), state,
                                     budget)
            if applicable is None or not budget.test(len(applicable)
                                                     * sum(map(len, tests))):
                return proven
            keys = _state_keys(state)
            for args in applicable:
                for i, options in enumerate(tests):
                    if i not in told_apart and len({test(args, keys) for test in options}) > 1:
                        told_apart.add(i)
            if len(told_apart) == len(sets):
                break
        agreeing = {options for i, options in enumerate(sets) if i not in told_apart}
        if agreeing:
            proven[name] = agreeing
    return proven


def implied_by_invariants(domain: Domain, task: Task, books: Mapping[str, LiteralBook],
                          index: GroundingIndex | None = None,
                          max_groundings: int = MAX_GROUNDINGS,
                          effects: Mapping[str, tuple[list[Atom], list[Atom]] | None]
                          | None = None) -> dict[str, set[Literal]]:
    """Per action, the open precondition candidates that hold wherever its confirmed
    preconditions hold, proven without listing the reachable states (where there are too
    many): by atoms that never change, by groups of atoms of which at most one holds, and by
    literals that never hold together with a confirmed precondition, in the pairs that the
    steps reach (:class:`_Pairs`) or in a projection onto one object (:class:`_Projections`).

    An atom no grounding that can ever apply adds or deletes keeps its initial value; a
    grounding can apply only where its confirmed preconditions on such atoms hold initially
    (a fixpoint from the groundings that apply initially). ``(at ?x)`` for every ``?x``, or
    ``(height ?p ?h)`` for every ``?h`` of one ``?p``, holds at most once when it does
    initially and every action that adds one deletes another of the same group that its
    confirmed preconditions require. A negative candidate is then implied where a confirmed
    precondition holds another atom of its group, a candidate on an unchanging atom where that
    atom's value makes it true. Needs every action that can apply to have its effects known
    exactly; otherwise nothing is proven. A reported fact counts as one of its options.
    ``effects`` are the books' :func:`exact_effects` where already computed (``Reachable``).
    """
    found = _invariants(domain, task, books, index, max_groundings, effects)
    if found is None:
        return {}
    proven: dict[str, set[Literal]] = {}
    for name, book in books.items():
        confirmed_atoms = [lit.atom for lit in book.pre_confirmed
                           if lit.positive and not lit.atom.is_equality]
        binds = found.binds[name]
        implied = set()
        for literal in sorted(book.pre_open()):
            if literal.atom.is_equality or not binds:
                continue
            if not found.budget.spend(len(binds)):
                return proven
            if all(_holds_where_confirmed(literal, bind, confirmed_atoms, found.init,
                                          found.touched, found.groups)
                   or found.never_with(literal.negate().substitute(bind), bind, required, book)
                   for bind, required in binds):
                implied.add(literal)
        if implied:
            proven[name] = implied
    return proven


def agreeing_by_invariants(domain: Domain, task: Task, books: Mapping[str, LiteralBook],
                           index: GroundingIndex | None = None,
                           max_groundings: int = MAX_GROUNDINGS
                           ) -> dict[str, set[frozenset[Literal]]]:
    """:func:`clauses_never_told_apart` without listing the states: the sets whose options,
    under every grounding that can apply, all hold or all fail wherever the confirmed
    preconditions hold, by the literals that never hold together with them (see
    :func:`implied_by_invariants`). Where every option fails, the grounding never applies."""
    found = _invariants(domain, task, books, index, max_groundings)
    if found is None:
        return {}
    proven: dict[str, set[frozenset[Literal]]] = {}
    for name, book in books.items():
        sets = [options for options in dict.fromkeys(_open_sets(book)) if len(options) > 1]
        agreeing = set()
        for options in sets:
            if not found.budget.spend(len(found.binds[name]) * len(options)):
                return proven
            values = [{found.forced(option.substitute(bind), bind, required, book)
                       for option in options} for bind, required in found.binds[name]]
            if all(None not in seen and len(seen) == 1 for seen in values):
                agreeing.add(options)
        if agreeing:
            proven[name] = agreeing
    return proven


@attrs.define
class _Invariants:
    """What the proofs without the states read: the atoms that can change, the groundings
    that may apply (with the numbers of their confirmed preconditions among the pairs), the
    groups of one atom, and the pairs and projections over the steps that may apply."""

    init: frozenset[Atom]
    touched: set[Atom]
    binds: dict[str, list[tuple[dict[str, str], list[int]]]]
    groups: set[tuple[str, tuple[int, ...]]]
    pairs: _Pairs | None
    projections: _Projections
    budget: _Budget

    def never_with(self, ground: Literal, bind: Mapping[str, str], required: list[int],
                   book) -> bool:
        """Whether the ground literal never holds where the confirmed preconditions do."""
        if _excluded_by_pairs(ground, required, self.pairs):
            return True
        query = [g for g in (lit.substitute(bind) for lit in book.pre_confirmed
                             if not lit.atom.is_equality) if g.atom in self.touched]
        if ground.atom in self.touched:
            query.append(ground)
        elif not ground.holds_in(self.init):
            return True  # it never holds
        # (Where it never changes and holds, only if the confirmed ones never hold.)
        return self.projections.excluded(query)

    def forced(self, ground: Literal, bind: Mapping[str, str], required: list[int],
               book) -> bool | None:
        """The ground literal's value wherever the confirmed preconditions hold, or None
        where it is not proven to have one."""
        if ground.atom.is_equality or ground.atom not in self.touched:
            return ground.holds_in(self.init)
        if self.never_with(ground.negate(), bind, required, book):
            return True
        if self.never_with(ground, bind, required, book):
            return False
        return None


def _invariants(domain: Domain, task: Task, books: Mapping[str, LiteralBook],
                index: GroundingIndex | None, max_groundings: int,
                effects: Mapping[str, tuple[list[Atom], list[Atom]] | None] | None = None
                ) -> _Invariants | None:
    """The invariants of :func:`implied_by_invariants`; None where an action that may apply
    has unknown effects, or past the budget."""
    index = index or GroundingIndex.build(domain, task)
    init = frozenset(task.init)
    if not effects:
        effects = {name: exact_effects(domain, task, book) for name, book in books.items()}
    budget = _Budget(max_groundings)
    found = _possible_groundings(index, books, effects, init, budget)
    if found is None:
        return None
    possible, touched = found
    groups = _at_most_one_groups(domain, init, books, effects, possible)
    steps = _ground_steps(books, effects, possible, init, touched)
    projection_budget = _Budget(0, MAX_PROJECTION_TESTS)
    # A step whose preconditions hold together in no projection never applies: left out,
    # the pairs and the projections read the rest.
    projections = _Projections(steps, init, touched, projection_budget)
    steps = [step for step in steps if not projections.excluded(step[0])]
    pairs = _pairs_reached(steps, init, touched, budget)
    projections = _Projections(steps, init, touched, projection_budget)
    binds: dict[str, list[tuple[dict[str, str], list[int]]]] = {}
    for name, book in books.items():
        fluent = [lit for lit in book.pre_confirmed if not lit.atom.is_equality]
        binds[name] = []
        for args in possible[name]:
            bind = dict(zip(book.schema.variables, args))
            required = ([] if pairs is None else
                        [n for n in (pairs.literal(lit.substitute(bind)) for lit in fluent)
                         if n is not None])
            # Where two confirmed preconditions never hold together, it never applies.
            if all(pairs.together(a, b)
                   for a, b in itertools.combinations_with_replacement(required, 2)):
                binds[name].append((bind, required))
    return _Invariants(init, touched, binds, groups, pairs, projections, budget)


def _possible_groundings(index: GroundingIndex, books, effects, init: frozenset[Atom],
                         budget: _Budget
                         ) -> tuple[dict[str, list[tuple[str, ...]]], set[Atom]] | None:
    """The groundings that can ever apply, over-approximated, and the atoms they change: a
    fixpoint from the initial state, joining each action's confirmed positive preconditions
    with the atoms that can hold (initial or added), the others judged by the atoms that keep
    their initial value. None where one with unknown effects may apply, or past the budget
    (the joins list their groundings each round)."""
    union = set(init)
    touched: set[Atom] = set()
    possible: dict[str, list[tuple[str, ...]]] = {name: [] for name in books}
    accepted: dict[str, set[int]] = {name: set() for name in books}
    changed = True
    while changed:
        changed = False
        facts = facts_by_predicate(union)
        for name, book in books.items():
            groundings = index.by_action[name]
            confirmed = list(book.pre_confirmed)
            pending = _open_sets(book)
            required = [lit.atom for lit in confirmed
                        if lit.positive and not lit.atom.is_equality]
            numbers = matching_groundings(book.schema, groundings, required, facts,
                                          limit=max(budget.left, 0) + 1)
            if not budget.spend(len(numbers)):
                return None
            for number in numbers:
                if number in accepted[name]:
                    continue
                args = groundings.args(number)
                bind = dict(zip(book.schema.variables, args))
                if not _may_hold(confirmed, pending, bind, init, touched):
                    continue
                if effects[name] is None:
                    return None  # it may apply, and what it changes is not known
                accepted[name].add(number)
                possible[name].append(args)
                adds, deletes = effects[name]
                for atom in (*adds, *deletes):
                    grounded = _ground(atom, bind)
                    if grounded not in touched:
                        touched.add(grounded)
                        changed = True
                for atom in adds:
                    union.add(_ground(atom, bind))
    return possible, touched


class _Pairs:
    """Which pairs of ground literals over the atoms that change may hold together in a
    reachable state, over-approximated as Haslum and Geffner's h^2 does, negative literals
    included. A pair is reached where it holds initially, or where a grounding applies in a
    state where each pair of its confirmed preconditions, and of them with a third literal,
    is reached: it reaches its effects together, and each with that literal where it keeps
    it. A pair never reached holds in no reachable state."""

    def __init__(self, atoms: Iterable[Atom], init: frozenset[Atom]) -> None:
        self.ids = {atom: number for number, atom in enumerate(sorted(atoms))}
        self.init = init
        # (required literals, their mask, effect literals, their mask, literals changed)
        self.groundings: list[tuple[list[int], int, list[int], int, int]] = []
        self.together_with: list[int] = []

    def literal(self, literal: Literal) -> int | None:
        """A ground literal's number: its atom's twice, plus one if negative (None where
        the atom never changes)."""
        number = self.ids.get(literal.atom)
        return None if number is None else 2 * number + (not literal.positive)

    def add_grounding(self, pre: Iterable[Literal], adds: Iterable[Atom],
                      deletes: Iterable[Atom]) -> None:
        required = sorted({n for n in map(self.literal, pre) if n is not None})
        added = {self.ids[a] for a in adds}
        deleted = {self.ids[d] for d in deletes} - added  # an atom added and deleted is added
        effects = [2 * n for n in sorted(added)] + [2 * n + 1 for n in sorted(deleted)]
        changed = 0
        for n in added | deleted:
            changed |= 0b11 << (2 * n)
        self.groundings.append((required, _mask(required), effects, _mask(effects), changed))

    def solve(self, budget: _Budget) -> bool:
        """Reach every pair that can be; False past the budget (then nothing is known)."""
        size = 2 * len(self.ids)
        start = [2 * n + (atom not in self.init) for atom, n in self.ids.items()]
        pairs = [0] * size
        for literal in start:
            pairs[literal] = _mask(start)
        changed = True
        while changed:
            changed = False
            if not budget.test(sum(1 + len(g[0]) + len(g[2]) for g in self.groundings)):
                return False
            for required, required_mask, effects, effect_mask, touched in self.groundings:
                if any(pairs[r] & required_mask != required_mask for r in required):
                    continue  # not applicable (yet)
                if required:
                    compatible = -1
                    for literal in required:
                        compatible &= pairs[literal]
                else:
                    compatible = _mask(n for n in range(size) if pairs[n] >> n & 1)
                compatible &= ~touched
                gained = effect_mask | compatible
                for effect in effects:
                    new = gained & ~pairs[effect]
                    if not new:
                        continue
                    changed = True
                    pairs[effect] |= new
                    bit = 1 << effect
                    while new:
                        low = new & -new
                        pairs[low.bit_length() - 1] |= bit
                        new ^= low
        self.together_with = pairs
        return True

    def together(self, first: int, second: int) -> bool:
        """Whether the two literals (numbers) may hold together in a reachable state."""
        return bool(self.together_with[first] >> second & 1)


def _mask(numbers: Iterable[int]) -> int:
    mask = 0
    for number in numbers:
        mask |= 1 << number
    return mask


def _ground_steps(books, effects, possible, init: frozenset[Atom], touched: set[Atom]
                  ) -> list[tuple[list[Literal], list[Atom], list[Atom]]]:
    """The groundings that may apply, as (preconditions on atoms that change, adds, deletes).
    Their preconditions are the confirmed ones, and the one option of a clause whose other
    options never hold under the grounding: one of them is a precondition, so the grounding
    applies only where that one holds."""
    steps = []
    for name, book in books.items():
        if not possible[name]:
            continue
        adds, deletes = effects[name]
        pre = [lit for lit in book.pre_confirmed if not lit.atom.is_equality]
        clauses = _open_sets(book)
        for args in possible[name]:
            bind = dict(zip(book.schema.variables, args))
            required = [g for g in (lit.substitute(bind) for lit in pre) if g.atom in touched]
            for options in clauses:
                grounded = [option.substitute(bind) for option in options]
                changing = [g for g in grounded if g.atom in touched]
                if len(changing) == 1 and not any(g.holds_in(init) for g in grounded
                                                  if g.atom not in touched):
                    required.append(changing[0])
            steps.append((required, [_ground(a, bind) for a in adds],
                          [_ground(d, bind) for d in deletes]))
    return steps


def _pairs_reached(steps, init: frozenset[Atom], touched: set[Atom],
                   budget: _Budget) -> _Pairs | None:
    """The pairs of literals reachable (:class:`_Pairs`) under the ground steps; None past
    the budget."""
    pairs = _Pairs(touched, init)
    for pre, adds, deletes in steps:
        pairs.add_grounding(pre, adds, deletes)
    return pairs if pairs.solve(budget) else None


class _Projections:
    """Reachability in the task projected onto the atoms that change and name one object:
    every step keeps only its preconditions and effects on those atoms, so each
    reachable state, cut down to them, is reachable in the projection. A conjunction that
    holds in no state of some projection holds in no reachable state. Unlike :class:`_Pairs`,
    a projection counts: a shaker holding two ingredients at its top level takes no third.
    Each projection lists at most ``max_states`` states; the budget bounds the work."""

    def __init__(self, steps, init: frozenset[Atom], touched: set[Atom], budget: _Budget,
                 max_states: int | None = None) -> None:
        self.steps = steps
        self.init = init
        self.max_states = MAX_PROJECTED_STATES if max_states is None else max_states
        self.budget = budget
        self.by_object: dict[str, set[Atom]] = {}
        for atom in touched:
            for value in atom.args:
                self.by_object.setdefault(value, set()).add(atom)
        self.memo: dict[str, tuple[dict[Atom, int], list[int]] | None] = {}

    def excluded(self, query: list[Literal]) -> bool:
        """Whether the ground literals never hold together, shown by the projection onto the
        atoms of one of their objects."""
        objects = sorted({value for lit in query for value in lit.atom.args
                          if value in self.by_object})
        for value in objects:
            if value not in self.memo:
                self.memo[value] = self._search(sorted(self.by_object[value]))
            found = self.memo[value]
            if found is None:
                continue
            ids, states = found
            positive = negative = 0
            for lit in query:
                number = ids.get(lit.atom)
                if number is not None:
                    if lit.positive:
                        positive |= 1 << number
                    else:
                        negative |= 1 << number
            if not self.budget.test(len(states)):
                return False
            if not any(state & positive == positive and not state & negative
                       for state in states):
                return True
        return False

    def _search(self, pattern: list[Atom]) -> tuple[dict[Atom, int], list[int]] | None:
        """The projection's reachable states, each as a mask over ``pattern``; None past
        the bounds."""
        ids = {atom: number for number, atom in enumerate(pattern)}

        def mask(atoms: Iterable[Atom]) -> int:
            return _mask(ids[a] for a in atoms if a in ids)

        steps = []
        for pre, adds, deletes in self.steps:
            added, deleted = mask(adds), mask(deletes)
            deleted &= ~added
            if added or deleted:
                steps.append((mask(lit.atom for lit in pre if lit.positive),
                              mask(lit.atom for lit in pre if not lit.positive),
                              ~deleted, added))
        start = mask(self.init)
        seen = {start}
        queue = deque([start])
        while queue:
            state = queue.popleft()
            if not self.budget.test(len(steps)):
                return None
            for positive, negative, keep, added in steps:
                if state & positive == positive and not state & negative:
                    successor = (state & keep) | added
                    if successor not in seen:
                        if len(seen) >= self.max_states:
                            return None
                        seen.add(successor)
                        queue.append(successor)
        return ids, list(seen)

def _excluded_by_pairs(ground: Literal, required: list[int], pairs: _Pairs | None) -> bool:
    """Whether the ground literal never holds together with one of the required ones."""
    if pairs is None:
        return False
    number = pairs.literal(ground)
    return number is not None and any(not pairs.together(r, number)
                                      for r in (number, *required))


def _may_hold(confirmed: list[Literal], pending: list[frozenset[Literal]],
              bind: Mapping[str, str], init: frozenset[Atom], touched: set[Atom]) -> bool:
    """Whether the confirmed preconditions, and one option of each reported fact, can hold
    under ``bind``, judged by the atoms that keep their initial value."""
    def may(literal: Literal) -> bool:
        ground = literal.substitute(bind)
        return ground.atom in touched or ground.holds_in(init)

    return all(may(lit) for lit in confirmed) and all(
        any(may(option) for option in options) for options in pending)


def _at_most_one_groups(domain: Domain, init: frozenset[Atom], books, effects, possible
                        ) -> set[tuple[str, tuple[int, ...]]]:
    """The (predicate, fixed argument positions) of which at most one atom holds, per value of
    the fixed arguments, in every reachable state (see :func:`implied_by_invariants`)."""
    required = {name: {lit.atom for lit in book.pre_confirmed if lit.positive}
                for name, book in books.items() if possible[name]}  # (the others never apply)
    found = set()
    for predicate in domain.predicates:
        for fixed in _fixed_choices(len(predicate.parameters)):
            key = functools.partial(_group_key, fixed)
            initial = [key(a) for a in init if a.predicate == predicate.name]
            if len(initial) != len(set(initial)):
                continue
            balanced = True
            for name, needed in required.items():
                adds = [a for a in effects[name][0] if a.predicate == predicate.name]
                if not adds:
                    continue
                deletes = [a for a in effects[name][1] if a.predicate == predicate.name
                           and a in needed]
                if len(adds) > 1 or not any(key(d) == key(adds[0]) for d in deletes):
                    balanced = False
                    break
            if balanced:
                found.add((predicate.name, fixed))
    return found


def _group_key(fixed: tuple[int, ...], atom: Atom) -> tuple[str, ...]:
    return tuple(atom.args[i] for i in fixed)


def _holds_where_confirmed(literal: Literal, bind: Mapping[str, str], confirmed: list[Atom],
                           init: frozenset[Atom], touched: set[Atom],
                           groups: set[tuple[str, tuple[int, ...]]]) -> bool:
    ground = literal.substitute(bind)
    if ground.atom not in touched:
        return ground.holds_in(init)
    if ground.positive:
        return False
    atom = ground.atom
    for required in confirmed:
        other = _ground(required, bind)
        if other.predicate != atom.predicate or other == atom:
            continue
        if any((atom.predicate, fixed) in groups
               and _group_key(fixed, other) == _group_key(fixed, atom)
               for fixed in _fixed_choices(len(atom.args))):
            return True  # the confirmed one holds, and only one of their group can
    return False


@functools.cache
def _fixed_choices(arity: int) -> list[tuple[int, ...]]:
    return [fixed for size in range(arity) for fixed in itertools.combinations(range(arity), size)]


def indistinguishable(domain: Domain, task: Task, schema: ActionSchema, first: Literal,
                      second: Literal) -> bool:
    """The two literals ground to the same fact under every grounding of the action in this
    task: each pair of terms is one term, or parameters (or a parameter and a constant)
    whose pools hold one and the same object."""
    if first.positive != second.positive or first.atom.predicate != second.atom.predicate \
            or len(first.atom.args) != len(second.atom.args):
        return False
    pools = _pools(domain, task, schema)

    def values(term: str) -> set[str]:
        return set(pools[term]) if term in pools else {term}

    return all(a == b or len(values(a) | values(b)) == 1
               for a, b in zip(first.atom.args, second.atom.args))


def static_predicates(domain: Domain, books: Mapping[str, LiteralBook], inert: Iterable[str]
                      ) -> set[str]:
    """Predicates no execution in the task can change: none of the confirmed or open effects
    of the actions seen to succeed has them, and every other action is proven never to
    execute (else: none)."""
    inert = set(inert)
    if any(not book.succeeded and name not in inert for name, book in books.items()):
        return set()
    changed = {lit.atom.predicate for book in books.values() if book.succeeded
               for lit in book.eff_confirmed | book.eff_open()}
    return {p.name for p in domain.predicates} - changed


def never_told_apart(domain: Domain, task: Task, schema: ActionSchema, first: Literal,
                     second: Literal, static: set[str], confirmed: Iterable[Literal] = (),
                     effect: bool = False, max_groundings: int = 100_000) -> bool:
    """No execution in this task can show the two candidates differ: they ground alike under
    every grounding (:func:`indistinguishable`), or they are over predicates no execution
    changes and agree in the initial state under every grounding (preconditions), or every
    grounding under which the action's confirmed preconditions over such predicates hold
    gives them the same fact (effects, seen only where the action succeeds)."""
    if indistinguishable(domain, task, schema, first, second):
        return True
    init = frozenset(task.init)
    fixed = [lit for lit in confirmed
             if lit.atom.is_equality or (lit.positive and lit.atom.predicate in static)]
    if not effect:
        if not all(lit.atom.is_equality or lit.atom.predicate in static
                   for lit in (first, second)):
            return False
        fixed = []
    variables = [v for v in schema.variables
                 if v in {a for lit in (first, second, *fixed) for a in lit.atom.args}]
    part = ActionSchema("part", tuple(p for p in schema.parameters if p.name in variables))
    space = GroundingIndex.build(attrs.evolve(domain, actions=(part,)), task).by_action["part"]
    numbers = matching_groundings(part, space, [lit.atom for lit in fixed if lit.positive],
                                  facts_by_predicate(init), limit=max_groundings + 1)
    if len(numbers) > max_groundings:
        return False
    for number in numbers:
        bind = dict(zip(part.variables, space.args(number)))
        if not all(lit.substitute(bind).holds_in(init) for lit in fixed):
            continue
        a, b = first.substitute(bind), second.substitute(bind)
        if effect:
            if a.atom != b.atom:
                return False
        elif a.holds_in(init) != b.holds_in(init):
            return False
    return True


def books_of(domain: Domain, statuses: Mapping[str, ActionStatuses], sets: bool = False
             ) -> dict[str, LiteralBook]:
    """Proof input from ``ActionStatuses`` (``LearnerView.statuses``); with ``sets``, their
    ambiguous sets too (one option of each is a precondition)."""
    books = {schema.name: LiteralBook.of_statuses(schema, statuses[schema.name])
             for schema in domain.actions if schema.name in statuses}
    if sets:
        for name, book in books.items():
            book.pre_pending = [frozenset(options)
                                for options in statuses[name].ambiguous_preconditions]
    return books


def exact_effects(domain: Domain, task: Task, book) -> tuple[list[Atom], list[Atom]] | None:
    """(adds, deletes) of an action whose effects are known, else None: settled, or open only
    between candidates that ground alike in every grounding of the task (then one of each
    such class stands for it; see :func:`alike_classes`)."""
    if not book.succeeded:
        return None
    chosen = set(book.eff_confirmed)
    if book.eff_open():
        classes = alike_classes(domain, task, book.schema, book.eff_open())
        if classes is None:
            return None
        chosen.update(members[0] for members in classes)
    adds = [lit.atom for lit in chosen if lit.positive]
    deletes = [lit.atom for lit in chosen if not lit.positive]
    return adds, deletes


def alike_classes(domain: Domain, task: Task, schema: ActionSchema,
                  literals: Iterable[Literal]) -> list[list[Literal]] | None:
    """The open effect candidates in classes that ground alike under every grounding of the
    task (one object in a type: ``(visited ?x)`` and ``(visited ?y)`` of ``(move p1 p1)``);
    None unless every class has two members or more. The environment reports every effect it
    applies, so each such class stands for a reported fact, and what the action does is known
    though its lifting is not."""
    classes: list[list[Literal]] = []
    for literal in sorted(literals):
        for members in classes:
            if indistinguishable(domain, task, schema, members[0], literal):
                members.append(literal)
                break
        else:
            classes.append([literal])
    if not classes or any(len(members) < 2 for members in classes):
        return None
    return classes


def _fits(atom: Atom, literal_atom: Atom, pools: Mapping[str, Sequence[str]]) -> bool:
    """Some grounding of ``literal_atom`` (over the pools) is ``atom``."""
    if atom.predicate != literal_atom.predicate or len(atom.args) != len(literal_atom.args):
        return False
    bound: dict[str, str] = {}
    for value, term in zip(atom.args, literal_atom.args):
        if term in pools:
            if bound.get(term, value) != value or value not in pools[term]:
                return False
            bound[term] = value
        elif term != value:
            return False
    return True


def _relaxed(domain: Domain, task: Task, index: GroundingIndex, books,
             max_groundings: int = MAX_GROUNDINGS):
    """Delete-relaxed bounds: the atoms that may ever hold (None where an action whose effects
    are unknown may apply, or past the budget), and the initial atoms that no action can
    delete. An action whose confirmed preconditions never hold in the relaxation never
    executes, whatever its effects."""
    pools = {name: _pools(domain, task, book.schema) for name, book in books.items()}
    constants = {c.name for c in domain.constants}

    def possible(book, positive: bool) -> list[Atom]:
        if not book.succeeded:
            return []
        return [lit.atom for lit in book.eff_confirmed | book.eff_open()
                if lit.positive == positive]

    budget = _Budget(max_groundings)
    union: set[Atom] = set(task.init)
    applicable: dict[str, list[tuple[str, ...]]] = {}
    active_unknown: list[str] = []
    exceeded = False
    changed = True
    while changed and not exceeded:
        changed = False
        facts = facts_by_predicate(union)
        for name, book in books.items():
            found = _applicable(book.schema, index, book, facts, frozenset(union), budget,
                                relaxed=True)
            if found is None:
                exceeded = True
                break
            applicable[name] = found
            if not book.succeeded:
                if found and name not in active_unknown:
                    active_unknown.append(name)
                continue
            for args in found:
                bind = dict(zip(book.schema.variables, args))
                for atom in possible(book, True):
                    ground = _ground(atom, bind)
                    if ground not in union:
                        union.add(ground)
                        changed = True
        if active_unknown:
            break  # it could add anything over its arguments: no bound on what holds
    deletable: set[Atom] = set()
    if exceeded or active_unknown:
        # Any grounding may delete, and an action never executed successfully anything over
        # its arguments and the constants.
        for atom in task.init:
            for name, book in books.items():
                if not book.succeeded:
                    if exceeded or name in active_unknown:
                        objects = set().union(*pools[name].values()) | constants
                        hit = all(arg in objects for arg in atom.args)
                    else:
                        hit = False
                else:
                    hit = any(_fits(atom, delete, pools[name])
                              for delete in possible(book, False))
                if hit:
                    deletable.add(atom)
                    break
        return None, set(task.init) - deletable
    for name, book in books.items():
        certain = [lit.atom for lit in book.eff_confirmed if lit.positive]
        pending = book.eff_pending
        for args in applicable.get(name, ()):
            bind = dict(zip(book.schema.variables, args))
            # Deletes apply before adds: an atom the action surely adds again stays.
            kept = {_ground(atom, bind) for atom in certain}
            for options in pending:
                grounded = {Literal(_ground(o.atom, bind), o.positive) for o in options}
                if len(grounded) == 1:
                    only = next(iter(grounded))
                    if only.positive:
                        kept.add(only.atom)
            deletable.update(_ground(atom, bind) for atom in possible(book, False)
                             if _ground(atom, bind) not in kept)
    return union, set(task.init) - deletable


def never_executable(domain: Domain, task: Task, books: Mapping[str, LiteralBook],
                     reach: Reachable | None = None) -> set[str]:
    """The actions never executed successfully whose confirmed preconditions hold in no state
    the delete relaxation reaches: no execution in this task can show their effects."""
    reach = reach or reachable(domain, task, books)
    unknown = {name for name, book in books.items() if not book.succeeded}
    if not unknown:
        return set()
    if reach.states is not None:
        return set(reach.inert)
    union, _ = _relaxed(domain, task, reach.index, books)
    # Where the relaxation is bounded, no action whose effects are unknown applies in it.
    return unknown if union is not None else set()
