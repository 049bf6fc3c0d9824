"""Which open literals no execution can ever decide: proofs over the states reachable from the
task's initial state.

A precondition candidate is decided only by executing its action in a state where its grounding
is false. So a negative candidate ``(not p ...)`` stays open for good when no reachable state
holds any of its groundings, and a positive one when every reachable state holds all of them.
The reachable states are over-approximated with what is known: the confirmed preconditions
(a subset of the true ones) and the effects settled so far. When every action's effects are
known exactly, the states are enumerated within a budget; otherwise (or past the budget) a
delete-relaxed fixpoint bounds the atoms that can ever hold, and the atoms that no action can
delete bound those that always hold.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Mapping

import attrs
from psalm_plugins.settled.candidates import parse_literal

from psalm_core.grounding import enumerate_ground_actions
from psalm_core.types import Atom, Domain, GroundAction, Literal, LiteralStatus, Task

MAX_STATES = 20_000
MAX_SECONDS = 5.0


def _ground(atom: Atom, bind: Mapping[str, str]) -> Atom:
    return atom.substitute(bind)


@attrs.frozen
class Reachable:
    """What both proofs start from: the ground actions by name, and every reachable state
    (None when some effects are not settled exactly, or past the budget)."""

    grounded: dict[str, list[GroundAction]]
    states: list[frozenset[Atom]] | None


def reachable(domain: Domain, task: Task, books: Mapping[str, object],
              max_states: int = MAX_STATES, max_seconds: float = MAX_SECONDS) -> Reachable:
    grounded: dict[str, list[GroundAction]] = {}
    for action in enumerate_ground_actions(domain, task):
        grounded.setdefault(action.name, []).append(action)
    exact = {name: _effects(book) for name, book in books.items()}
    states = None
    if all(effects is not None for effects in exact.values()):
        compiled = _compile(books, grounded, lambda name, book: exact[name])
        states = _states(task, compiled, max_states, max_seconds)
    return Reachable(grounded, states)


def never_falsifiable(domain: Domain, task: Task, books: Mapping[str, object],
                      reach: Reachable | None = None) -> dict[str, set[Literal]]:
    """Per action, the open precondition candidates proven never false in a reachable state.

    ``books`` maps action names to :class:`~psalm_plugins.settled.generator.ActionBook`;
    ``reach`` is :func:`reachable` of the same books, computed here when not given.
    """
    reach = reach or reachable(domain, task, books)
    grounded = reach.grounded
    if reach.states is not None:
        union: set[Atom] | None = set().union(*reach.states)
        always: set[Atom] | None = set(reach.states[0]).intersection(*reach.states)
    else:
        union, always = _relaxed(task, books, grounded)
    proven: dict[str, set[Literal]] = {}
    for name, book in books.items():
        schema = book.schema
        binds = [dict(zip(schema.variables, g.args)) for g in grounded.get(name, ())]
        for literal in book.pre_open():
            atoms = [_ground(literal.atom, b) for b in binds]
            if literal.positive:
                safe = always is not None and all(a in always for a in atoms)
            else:
                safe = union is not None and not any(a in union for a in atoms)
            if safe:
                proven.setdefault(name, set()).add(literal)
    return proven


def implied_by_confirmed(domain: Domain, task: Task, books: Mapping[str, object],
                         reach: Reachable | None = None, max_seconds: float = MAX_SECONDS
                         ) -> dict[str, set[Literal]]:
    """Per action, the open precondition candidates that hold wherever its confirmed
    preconditions hold, in every state reachable from the task's initial state.

    Such a literal can be decided only by an execution that fails on a confirmed precondition
    anyway; with or without it the action applies in exactly the same reachable states. The
    proof needs every action's effects settled exactly and the states enumerated within the
    budget; otherwise nothing is proven. ``reach`` is :func:`reachable` of the same books.
    """
    reach = reach or reachable(domain, task, books)
    grounded, states = reach.grounded, reach.states
    if states is None:
        return {}
    deadline = time.perf_counter() + max_seconds
    proven: dict[str, set[Literal]] = {}
    for name, book in books.items():
        open_literals = sorted(book.pre_open())
        if not open_literals:
            continue
        required = [lit.atom for lit in book.pre_confirmed if lit.positive]
        forbidden = [lit.atom for lit in book.pre_confirmed if not lit.positive]
        falsified: set[Literal] = set()
        for action in grounded.get(name, ()):
            if time.perf_counter() > deadline:
                return {}
            bind = dict(zip(book.schema.variables, action.args))
            need = frozenset(_ground(a, bind) for a in required)
            avoid = frozenset(_ground(a, bind) for a in forbidden)
            ground = [(lit, _ground(lit.atom, bind)) for lit in open_literals
                      if lit not in falsified]
            if not ground:
                break
            for state in states:
                if need <= state and avoid.isdisjoint(state):
                    for lit, atom in ground:
                        if (atom in state) != lit.positive:
                            falsified.add(lit)
        implied = set(open_literals) - falsified
        if implied:
            proven[name] = implied
    return proven


def _states(task: Task, compiled, max_states: int, max_seconds: float
            ) -> list[frozenset[Atom]] | None:
    """Every state reachable with the compiled actions, or None past the budget."""
    by_trigger: dict[Atom | None, list] = {}
    for item in compiled:
        trigger = min(item[0]) if item[0] else None
        by_trigger.setdefault(trigger, []).append(item)
    start = frozenset(task.init)
    seen = {start}
    queue = deque([start])
    deadline = time.perf_counter() + max_seconds
    while queue:
        if len(seen) > max_states or time.perf_counter() > deadline:
            return None
        state = queue.popleft()
        pool = list(by_trigger.get(None, ()))
        for atom in state:
            pool.extend(by_trigger.get(atom, ()))
        for required, forbidden, adds, deletes in pool:
            if required <= state and state.isdisjoint(forbidden):
                nxt = (state - deletes) | adds
                if nxt not in seen:
                    seen.add(nxt)
                    queue.append(nxt)
    return list(seen)


@attrs.frozen
class StatusBook:
    """What the proofs read of an action, built from the statuses a memory gives samplers."""

    schema: object
    pre_confirmed: frozenset[Literal]
    open_preconditions: frozenset[Literal]
    eff_confirmed: frozenset[Literal]
    open_effects: frozenset[Literal]
    succeeded: bool

    def pre_open(self) -> frozenset[Literal]:
        return self.open_preconditions

    def eff_open(self) -> frozenset[Literal]:
        return self.open_effects


def books_of(domain: Domain, statuses: Mapping[str, object]) -> dict[str, StatusBook]:
    """Proof input from ``ActionStatuses`` (``LearnerView.statuses``)."""

    def having(items, wanted):
        return frozenset(parse_literal(t) for t, st in (items or {}).items() if st is wanted)

    return {schema.name: StatusBook(
        schema,
        having(statuses[schema.name].preconditions, LiteralStatus.CONFIRMED),
        having(statuses[schema.name].preconditions, LiteralStatus.OPEN),
        having(statuses[schema.name].effects, LiteralStatus.CONFIRMED),
        having(statuses[schema.name].effects, LiteralStatus.OPEN),
        statuses[schema.name].effects is not None)
        for schema in domain.actions if schema.name in statuses}


def _effects(book) -> tuple[list[Atom], list[Atom]] | None:
    """(adds, deletes) of an action whose effects are settled exactly, else None."""
    if not book.succeeded or book.eff_open():
        return None
    adds = [lit.atom for lit in book.eff_confirmed if lit.positive]
    deletes = [lit.atom for lit in book.eff_confirmed if not lit.positive]
    return adds, deletes


def _compile(books, grounded, effects_of):
    compiled = []
    for name, book in books.items():
        effects = effects_of(name, book)
        if effects is None:
            continue
        adds, deletes = effects
        required = [lit.atom for lit in book.pre_confirmed if lit.positive]
        forbidden = [lit.atom for lit in book.pre_confirmed if not lit.positive]
        for action in grounded.get(name, ()):
            bind = dict(zip(book.schema.variables, action.args))
            compiled.append((frozenset(_ground(a, bind) for a in required),
                             frozenset(_ground(a, bind) for a in forbidden),
                             frozenset(_ground(a, bind) for a in adds),
                             frozenset(_ground(a, bind) for a in deletes)))
    return compiled


def _relaxed(task: Task, books, grounded):
    """Delete-relaxed bounds; an action whose effects are unknown could do anything."""
    if any(not book.succeeded for book in books.values()):
        return None, None

    def possible(name, book):
        adds = [lit.atom for lit in book.eff_confirmed | book.eff_open() if lit.positive]
        deletes = [lit.atom for lit in book.eff_confirmed | book.eff_open() if not lit.positive]
        return adds, deletes

    compiled = _compile(books, grounded, possible)
    union = set(task.init)
    changed = True
    while changed:
        changed = False
        for required, _forbidden, adds, _deletes in compiled:
            if required <= union and not adds <= union:
                union |= adds
                changed = True
    deletable: set[Atom] = set()
    for required, _forbidden, _adds, deletes in compiled:
        if required <= union:
            deletable |= deletes
    always = set(task.init) - deletable
    return union, always
