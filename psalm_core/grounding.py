"""STRIPS semantics over ground states: typed grounding, applicability, successor states.

tarski's grounders reject three of the seven benchmark domains (see docs/pddl.md); these few
functions cover the typed STRIPS fragment psalm learns, and they are the only state semantics
in psalm: the simulator environment, prospection and the samplers all use them.
"""

from __future__ import annotations

import bisect
import itertools
import random
from collections.abc import Iterable, Iterator, Mapping, Sequence

from attrs import frozen

from psalm_core.types import (
    ActionSchema,
    ActionSemantics,
    Atom,
    Domain,
    GroundAction,
    Literal,
    Semantics,
    Task,
)


def objects_by_type(domain: Domain, task: Task) -> dict[str, tuple[str, ...]]:
    """Every type (and ``object``) mapped to the objects and constants of that type or below."""
    members: dict[str, list[str]] = {"object": []}
    for item in (*domain.constants, *task.objects):
        for type_name in domain.ancestors(item.type):
            members.setdefault(type_name, [])
            if item.name not in members[type_name]:
                members[type_name].append(item.name)
    return {t: tuple(sorted(names)) for t, names in members.items()}


def binding(schema: ActionSchema, action: GroundAction) -> dict[str, str]:
    return dict(zip(schema.variables, action.args))


def ground_literals(literals: Iterable[Literal], bind: Mapping[str, str]) -> list[Literal]:
    return [lit.substitute(bind) for lit in literals]


@frozen
class ActionGroundings:
    """The groundings of one action: the product of its parameters' object pools, never
    enumerated. Grounding ``i`` is the ``i``-th of :func:`itertools.product` over the pools
    (the last parameter varies fastest), so numbers and order agree with
    :func:`enumerate_ground_actions`."""

    name: str
    pools: tuple[tuple[str, ...], ...]
    count: int
    # How far apart two groundings are whose k-th argument differs by one.
    strides: tuple[int, ...]
    positions: tuple[Mapping[str, int], ...]

    @classmethod
    def of(cls, name: str, pools: Sequence[Sequence[str]]) -> ActionGroundings:
        pools = tuple(tuple(pool) for pool in pools)
        strides = []
        count = 1
        for pool in reversed(pools):
            strides.append(count)
            count *= len(pool)
        return cls(name, pools, count, tuple(reversed(strides)),
                   tuple({obj: i for i, obj in enumerate(pool)} for pool in pools))

    def args(self, number: int) -> tuple[str, ...]:
        """The arguments of grounding ``number``."""
        found = []
        for pool in reversed(self.pools):
            number, digit = divmod(number, len(pool))
            found.append(pool[digit])
        return tuple(reversed(found))

    def number(self, args: Sequence[str]) -> int:
        """The number of the grounding with these arguments (KeyError if one does not fit)."""
        return sum(self.positions[k][arg] * self.strides[k] for k, arg in enumerate(args))

    def numbers(self, fixed: Mapping[int, str]) -> Iterator[int]:
        """The numbers of the groundings whose argument ``k`` is ``fixed[k]``, ascending; none
        if an object does not fit its parameter's pool."""
        base = 0
        free = []
        for k, pool in enumerate(self.pools):
            if k in fixed:
                position = self.positions[k].get(fixed[k])
                if position is None:
                    return
                base += position * self.strides[k]
            else:
                free.append((len(pool), self.strides[k]))
        if not free:
            yield base
            return
        for digits in itertools.product(*(range(size) for size, _ in free)):
            yield base + sum(d * stride for d, (_, stride) in zip(digits, free))

    def spread(self, fixed: Mapping[int, str], count: int) -> list[int]:
        """At most ``count`` numbers of the groundings with these fixed arguments, spread
        evenly over them (all of them when they are fewer), ascending."""
        base = 0
        free = []
        for k, pool in enumerate(self.pools):
            if k in fixed:
                position = self.positions[k].get(fixed[k])
                if position is None:
                    return []
                base += position * self.strides[k]
            else:
                free.append((len(pool), self.strides[k]))
        total = 1
        for size, _ in free:
            total *= size
        if total <= count:
            return list(self.numbers(fixed))
        found = []
        for j in range(count):
            rest, number = j * total // count, base
            for size, stride in reversed(free):
                rest, digit = divmod(rest, size)
                number += digit * stride
            found.append(number)
        return sorted(found)

    def count_with(self, fixed_positions: Iterable[int]) -> int:
        """How many groundings share the arguments at these positions."""
        fixed = set(fixed_positions)
        total = 1
        for k, pool in enumerate(self.pools):
            if k not in fixed:
                total *= len(pool)
        return total


@frozen
class GroundingIndex:
    """The ground actions of a task, numbered in :func:`enumerate_ground_actions` order but
    never enumerated: a task may have millions of them (a 7-parameter action over 21 objects
    has 1.8 billion)."""

    domain: Domain
    task: Task
    by_action: Mapping[str, ActionGroundings]
    offsets: tuple[int, ...]
    count: int

    @classmethod
    def build(cls, domain: Domain, task: Task) -> GroundingIndex:
        members = objects_by_type(domain, task)
        by_action = {}
        offsets = []
        total = 0
        for schema in domain.actions:
            groundings = ActionGroundings.of(
                schema.name, [members.get(p.type, ()) for p in schema.parameters])
            by_action[schema.name] = groundings
            offsets.append(total)
            total += groundings.count
        return cls(domain, task, by_action, tuple(offsets), total)

    def __len__(self) -> int:
        return self.count

    def schema(self, name: str) -> ActionSchema:
        return self.domain.action(name)

    def action_at(self, number: int) -> GroundAction:
        """Ground action ``number`` (0 <= number < len(self)), in enumeration order."""
        if not 0 <= number < self.count:
            raise IndexError(number)
        # The last schema starting at or before ``number``: never one without groundings.
        k = bisect.bisect_right(self.offsets, number) - 1
        groundings = self.by_action[self.domain.actions[k].name]
        return GroundAction(groundings.name, groundings.args(number - self.offsets[k]))

    def random_action(self, rng: random.Random) -> GroundAction | None:
        """A uniformly random ground action; the same draw as ``rng.choice`` over all of
        them."""
        return self.action_at(rng.randrange(self.count)) if self.count else None

    @property
    def actions(self) -> tuple[GroundAction, ...]:
        """Every ground action, enumerated: only for tasks known to be small."""
        return tuple(enumerate_ground_actions(self.domain, self.task))


def enumerate_ground_actions(domain: Domain, task: Task) -> Iterator[GroundAction]:
    """Every well-typed ground action, one schema after the other."""
    members = objects_by_type(domain, task)
    for schema in domain.actions:
        pools = [members.get(p.type, ()) for p in schema.parameters]
        for args in itertools.product(*pools):
            yield GroundAction(schema.name, args)


@frozen
class FactIndex:
    """A state's atoms by predicate, and by predicate, argument position and value: what
    :func:`matching_groundings` joins over."""

    by_predicate: Mapping[str, tuple[tuple[str, ...], ...]]
    by_value: Mapping[tuple[str, int, str], tuple[tuple[str, ...], ...]]

    def matching(self, predicate: str, bound: Sequence[tuple[int, str]]
                 ) -> tuple[tuple[str, ...], ...]:
        """The facts of ``predicate`` that may match these (position, value) pairs: the
        shortest list among those the pairs select (every pair is still to be checked)."""
        best = self.by_predicate.get(predicate, ())
        for position, value in bound:
            found = self.by_value.get((predicate, position, value), ())
            if len(found) < len(best):
                best = found
                if not best:
                    break
        return best


def facts_by_predicate(state: Iterable[Atom] | Iterable[tuple[str, ...]]) -> FactIndex:
    """Index a state (atoms, or ``(predicate, *args)`` tuples) for :func:`matching_groundings`.

    Lists are sorted: a frozenset's order follows string hashing, which changes from process
    to process, and joins must not.
    """
    by_predicate: dict[str, list[tuple[str, ...]]] = {}
    for item in state:
        if isinstance(item, Atom):
            by_predicate.setdefault(item.predicate, []).append(item.args)
        else:
            by_predicate.setdefault(item[0], []).append(tuple(item[1:]))
    by_value: dict[tuple[str, int, str], list[tuple[str, ...]]] = {}
    for predicate, items in by_predicate.items():
        items.sort()
        for args in items:
            for position, value in enumerate(args):
                by_value.setdefault((predicate, position, value), []).append(args)
    return FactIndex({p: tuple(items) for p, items in by_predicate.items()},
                     {k: tuple(items) for k, items in by_value.items()})


def matching_groundings(schema: ActionSchema, groundings: ActionGroundings,
                        required: Sequence[Atom], facts: FactIndex,
                        limit: int | None = None) -> list[int]:
    """The numbers of the groundings under which every atom of ``required`` (over the action's
    parameters and constants) is among ``facts``, ascending; at most ``limit`` of them.

    A join, as a planner's grounder does it: the atom with the fewest matching facts binds
    parameters first, and only the parameters no atom mentions range over their whole pool.
    Its cost follows the matching facts, not the product of the parameters' pools.
    """
    slot = {var: k for k, var in enumerate(schema.variables)}
    patterns = [(atom.predicate,
                 tuple((True, slot[a]) if a in slot else (False, a) for a in atom.args))
                for atom in required if atom.predicate != "="]
    found: list[int] = []
    binding: dict[int, str] = {}
    positions = groundings.positions

    def candidates(pattern) -> tuple[tuple[str, ...], ...]:
        predicate, recipe = pattern
        bound = [(k, binding[x] if is_slot else x) for k, (is_slot, x) in enumerate(recipe)
                 if not is_slot or x in binding]
        return facts.matching(predicate, bound)

    def extend(left: list) -> bool:
        if not left:
            for number in groundings.numbers(binding):
                found.append(number)
                if limit is not None and len(found) >= limit:
                    return False
            return True
        options = [(candidates(pattern), i) for i, pattern in enumerate(left)]
        matches, chosen = min(options, key=lambda item: (len(item[0]), item[1]))
        recipe = left[chosen][1]
        rest = left[:chosen] + left[chosen + 1:]
        for args in matches:
            if len(args) != len(recipe):
                continue
            added = []
            fits = True
            for (is_slot, key), value in zip(recipe, args):
                if not is_slot:
                    if key != value:
                        fits = False
                        break
                elif key in binding:
                    if binding[key] != value:
                        fits = False
                        break
                elif value in positions[key]:
                    binding[key] = value
                    added.append(key)
                else:
                    fits = False
                    break
            going = not fits or extend(rest)
            for key in added:
                del binding[key]
            if not going:
                return False
        return True

    extend(patterns)
    return sorted(set(found))


def is_applicable(semantics: ActionSemantics, schema: ActionSchema, action: GroundAction,
                  state: frozenset[Atom]) -> bool:
    bind = binding(schema, action)
    return all(lit.substitute(bind).holds_in(state) for lit in semantics.preconditions)


def ground_effects(semantics: ActionSemantics, schema: ActionSchema,
                   action: GroundAction) -> tuple[frozenset[Atom], frozenset[Atom]]:
    """(added, deleted) atoms of the action, as PDDL applies them: deletes first, then adds."""
    bind = binding(schema, action)
    added = frozenset(a.substitute(bind) for a in semantics.add_effects)
    deleted = frozenset(a.substitute(bind) for a in semantics.delete_effects)
    return added, deleted


def successor(state: frozenset[Atom], added: frozenset[Atom],
              deleted: frozenset[Atom]) -> frozenset[Atom]:
    return (state - deleted) | added


def simulate(domain: Domain, semantics: Semantics, task: Task,
             plan: Sequence[GroundAction]) -> tuple[list[frozenset[Atom]], int | None]:
    """Replay ``plan`` under ``semantics``; the states reached and the index of the first
    inapplicable action (None if all apply)."""
    states = [frozenset(task.init)]
    for index, action in enumerate(plan):
        schema = domain.action(action.name)
        sem = semantics[action.name]
        if not is_applicable(sem, schema, action, states[-1]):
            return states, index
        added, deleted = ground_effects(sem, schema, action)
        states.append(successor(states[-1], added, deleted))
    return states, None


def lift_atom(atom: Atom, schema: ActionSchema, action: GroundAction,
              constants: Iterable[str]) -> list[Atom]:
    """Every way to write a ground atom over the action's parameters (and domain constants).

    More than one result means the observation is ambiguous (an object bound to two
    parameters, or a constant that is also an argument).
    """
    constant_names = set(constants)
    options: list[list[str]] = []
    for arg in atom.args:
        choices = [var for var, value in zip(schema.variables, action.args) if value == arg]
        if arg in constant_names:
            choices.append(arg)
        if not choices:
            return []
        options.append(choices)
    return [Atom(atom.predicate, tuple(args)) for args in itertools.product(*options)]


