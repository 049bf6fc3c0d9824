"""Delete-relaxed reachability: a cheap, sound test that a goal literal cannot be reached.

In the learning loop the hypothesised domain starts with no effects at all and gains them
slowly, so most early hypotheses cannot reach most goal literals. Starting Fast Downward to
find that out costs a fifth of a second per call; this check costs a few milliseconds.

The relaxation is the one Fast Downward's heuristics use on binary variables: every atom ``p``
has a twin ``not p``; an add effect reaches ``p``, a delete effect reaches ``not p``, and
nothing is ever lost. A negative precondition ``(not p)`` needs the twin, which holds initially
when ``p`` does not. Reached sets only grow, so they over-approximate what real plans reach, and
"unreachable" here is a proof that no plan exists.

Grounding enumerates every combination of parameter values, millions for an action with six
untyped parameters, so it runs only below a number of ground actions; above it the lifted
check alone (predicates instead of atoms) stands in for it.
"""

from __future__ import annotations

import itertools
import math
from collections import OrderedDict
from collections.abc import Callable, Iterable, Sequence
from operator import itemgetter

import attrs
from attrs import frozen

from psalm_core.grounding import objects_by_type
from psalm_core.types import ActionSchema, ActionSemantics, Atom, Domain, Literal, Task

# Internally an atom is the tuple ``(predicate, *args)``: building attrs objects for every
# ground precondition would dominate the cost of the check. The twin of ``(p, *args)`` is
# ``("not p", *args)``; predicate names contain no spaces, so the two never collide.
AtomKey = tuple[str, ...]
_Builder = Callable[[tuple[str, ...]], AtomKey]
_NOT = "not "


def atom_key(atom: Atom) -> AtomKey:
    return (atom.predicate, *atom.args)


def literal_key(literal: Literal) -> AtomKey:
    """The atom for a positive literal, its twin for a negative one."""
    name = literal.atom.predicate if literal.positive else _NOT + literal.atom.predicate
    return (name, *literal.atom.args)


def _holds_initially(key: AtomKey, init: frozenset[AtomKey]) -> bool:
    if key[0].startswith(_NOT):
        return (key[0][len(_NOT):], *key[1:]) not in init
    return key in init


@frozen
class GroundSchema:
    """Every ground action of one schema under one semantics: the relaxed view."""

    preconditions: tuple[tuple[AtomKey, ...], ...]
    effects: tuple[tuple[AtomKey, ...], ...]  # adds, and the twins of deletes
    twins: frozenset[AtomKey]  # the negative preconditions' twins, to seed from the init


@frozen
class RelaxedReachability:
    """Which atoms and twins the delete relaxation reaches from the initial state."""

    init: frozenset[AtomKey]
    reached: frozenset[AtomKey]

    def achievable(self, literal: Literal) -> bool:
        """False only if no plan can make ``literal`` true (sound, not complete)."""
        if literal.atom.is_equality:
            return literal.holds_in(frozenset())
        key = literal_key(literal)
        return key in self.reached or _holds_initially(key, self.init)


def _builder(name: str, args: Iterable[str], schema: ActionSchema) -> _Builder:
    """A function from the action's arguments to a ground atom, as fast as Python allows."""
    slots = {var: i for i, var in enumerate(schema.variables)}
    args = tuple(args)
    if not all(arg in slots for arg in args):
        parts = tuple((True, slots[arg]) if arg in slots else (False, arg) for arg in args)
        return lambda values: (name, *(values[v] if is_slot else v for is_slot, v in parts))
    indices = [slots[arg] for arg in args]
    if not indices:
        constant = (name,)
        return lambda values: constant
    if len(indices) == 1:
        i = indices[0]
        return lambda values: (name, values[i])
    getter = itemgetter(*indices)
    return lambda values: (name, *getter(values))


def ground_schema(schema: ActionSchema, semantics: ActionSemantics,
                  arguments: Sequence[tuple[str, ...]]) -> GroundSchema:
    """The relaxed preconditions and effects of every ground action of one schema.

    Equality preconditions hold by the arguments alone: the actions they rule out are left
    out, and they are not preconditions of the others.
    """
    def builders(literals: Iterable[Literal]) -> list[_Builder]:
        keys = sorted({(lit.atom.predicate if lit.positive else _NOT + lit.atom.predicate,
                        lit.atom.args) for lit in literals})
        return [_builder(name, args, schema) for name, args in keys]

    equalities = [(_builder("=", lit.atom.args, schema), lit.positive)
                  for lit in semantics.preconditions if lit.atom.is_equality]
    if equalities:
        arguments = [args for args in arguments
                     if all((key[1] == key[2]) == positive
                            for key, positive in ((b(args), pos) for b, pos in equalities))]
    pre = builders(lit for lit in semantics.preconditions if not lit.atom.is_equality)
    eff = builders(semantics.effects)
    preconditions = tuple(tuple(b(args) for b in pre) for args in arguments)
    twins = frozenset(atom for atoms in preconditions for atom in atoms
                      if atom[0].startswith(_NOT))
    return GroundSchema(preconditions, tuple(tuple(b(args) for b in eff) for args in arguments),
                        twins)


def drop_static(ground: GroundSchema, static: frozenset[str],
                init: frozenset[AtomKey]) -> GroundSchema:
    """Remove the actions whose static preconditions fail initially, and those preconditions.

    A predicate (or twin) no action reaches is static: its atoms hold exactly when they hold
    initially.
    """
    pres, effs = [], []
    for pre, eff in zip(ground.preconditions, ground.effects):
        if all(_holds_initially(atom, init) for atom in pre if atom[0] in static):
            pres.append(tuple(atom for atom in pre if atom[0] not in static))
            effs.append(eff)
    twins = frozenset(atom for atoms in pres for atom in atoms if atom[0].startswith(_NOT))
    return GroundSchema(tuple(pres), tuple(effs), twins)


def relaxed_fixpoint(init: frozenset[AtomKey],
                     schemas: Sequence[GroundSchema]) -> RelaxedReachability:
    """Every atom and twin reachable when nothing is lost (counting missing preconditions)."""
    pres: list[tuple[AtomKey, ...]] = []
    effs: list[tuple[AtomKey, ...]] = []
    reached: set[AtomKey] = set(init)
    for schema in schemas:
        pres.extend(schema.preconditions)
        effs.extend(schema.effects)
        reached.update(twin for twin in schema.twins if _holds_initially(twin, init))
    pending: list[AtomKey] = []
    waiting: dict[AtomKey, list[int]] = {}
    missing_count = [0] * len(pres)
    ready: list[int] = []
    for index, pre in enumerate(pres):
        missing = 0
        for atom in pre:
            if atom not in reached:
                missing += 1
                waiting.setdefault(atom, []).append(index)
        if missing:
            missing_count[index] = missing
        else:
            ready.append(index)
    while ready or pending:
        # Actions applicable now reach their effects; each new atom wakes its waiters.
        for index in ready:
            for atom in effs[index]:
                if atom not in reached:
                    reached.add(atom)
                    pending.append(atom)
        ready = []
        while pending:
            for index in waiting.pop(pending.pop(), ()):
                missing_count[index] -= 1
                if missing_count[index] == 0:
                    ready.append(index)
    return RelaxedReachability(init=init, reached=frozenset(reached))


@attrs.define
class RelaxedAnalyser:
    """Computes :class:`RelaxedReachability`, caching the grounding between calls.

    The ground actions depend only on types and objects, fixed during a learning run, and the
    ground atoms of a schema only on its own semantics, which repeat from one sampled
    hypothesis to the next; both are cached (LRU). Only schemas with effects are grounded,
    and only when they have at most ``ground_limit`` ground actions together.
    """

    cache_size: int = 256
    ground_limit: int = 200_000
    enumerated: int = attrs.field(default=0, init=False)  # ground actions built so far
    _arguments: OrderedDict = attrs.field(factory=OrderedDict, init=False, repr=False)
    _ground: OrderedDict = attrs.field(factory=OrderedDict, init=False, repr=False)
    _pruned: OrderedDict = attrs.field(factory=OrderedDict, init=False, repr=False)

    def ground_actions(self, domain: Domain, task: Task) -> int:
        """How many ground actions :meth:`analyse` would enumerate: the products of the
        parameters' domains, over the schemas with effects."""
        members = objects_by_type(domain, task)
        return sum(math.prod(len(members.get(p.type, ())) for p in schema.parameters)
                   for schema in domain.actions if schema.semantics.effects)

    def analyse(self, domain: Domain, task: Task) -> RelaxedReachability | None:
        """The relaxed reachability, or None when grounding would exceed ``ground_limit``."""
        if self.ground_actions(domain, task) > self.ground_limit:
            return None
        grounding = (tuple(sorted(domain.types.items())), domain.constants, task.objects)
        init = frozenset(atom_key(a) for a in task.init)
        reachable_names = {literal_key(lit)[0] for a in domain.actions
                           for lit in a.semantics.effects}
        schemas = []
        for schema in domain.actions:
            if not schema.semantics.effects:
                # NOTE: an action without effects changes nothing, relaxed or not.
                continue
            arguments = self._lookup(self._arguments, (grounding, schema.parameters),
                                     lambda s=schema: self._enumerate(s, domain, task))
            key = (grounding, schema.name, schema.parameters, schema.semantics)
            ground = self._lookup(self._ground, key, lambda s=schema, a=arguments: ground_schema(
                s, s.semantics, a))
            static = frozenset(name for name in (literal_key(lit)[0]
                                                 for lit in schema.semantics.preconditions
                                                 if not lit.atom.is_equality)
                               if name not in reachable_names)
            if static:
                ground = self._lookup(self._pruned, (key, static, init),
                                      lambda g=ground, st=static: drop_static(g, st, init))
            schemas.append(ground)
        return relaxed_fixpoint(init, schemas)

    def _enumerate(self, schema: ActionSchema, domain: Domain,
                   task: Task) -> tuple[tuple[str, ...], ...]:
        members = objects_by_type(domain, task)
        arguments = tuple(itertools.product(*(members.get(p.type, ())
                                              for p in schema.parameters)))
        self.enumerated += len(arguments)
        return arguments

    def _lookup(self, cache: OrderedDict, key, make):
        value = cache.get(key)
        if value is None:
            value = make()
            cache[key] = value
            while len(cache) > self.cache_size:
                cache.popitem(last=False)
        else:
            cache.move_to_end(key)
        return value


@frozen
class LiftedReachability:
    """The delete relaxation on predicates instead of atoms: no grounding, coarser.

    A predicate (or its twin) is available when some atom of it may hold: initially, or once
    an action whose preconditions' predicates are all available adds (deletes) one. It
    over-approximates :class:`RelaxedReachability`, so "unreachable" is again a proof.
    """

    init: frozenset[Atom]
    changed: frozenset[str]  # predicates, and twins, that some reachable action makes true

    def achievable(self, literal: Literal) -> bool:
        """False only if no plan can make ``literal`` true (sound, not complete)."""
        return literal_key(literal)[0] in self.changed or literal.holds_in(self.init)


def lifted_reachability(domain: Domain, task: Task) -> LiftedReachability:
    """The predicates and twins reachable actions change, found without grounding."""
    names = {p.name for p in domain.predicates} | {
        lit.atom.predicate for a in domain.actions
        for lit in (*a.semantics.preconditions, *a.semantics.effects)}
    available = {atom.predicate for atom in task.init}
    holding = {atom.predicate for atom in task.init if not atom.args}
    # An atom with arguments may be false initially (the check does not ask which): the twin
    # of its predicate is available, as is that of a 0-ary predicate that does not hold.
    available.update(_NOT + name for name in names if name not in holding)
    changed: set[str] = set()
    waiting = [a for a in domain.actions if a.semantics.effects]
    progress = True
    while progress:
        progress = False
        for action in list(waiting):
            # NOTE: equality preconditions are left to the grounded check.
            if all(lit.atom.is_equality or literal_key(lit)[0] in available
                   for lit in action.semantics.preconditions):
                waiting.remove(action)
                effects = {literal_key(lit)[0] for lit in action.semantics.effects}
                changed |= effects
                available |= effects
                progress = True
    return LiftedReachability(frozenset(task.init), frozenset(changed))
