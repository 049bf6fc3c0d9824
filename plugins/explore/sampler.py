"""The ``explore`` trajectory sampler: trajectories chosen for what they settle.

It reads the status of every candidate literal (confirmed, open, ruled out; effects only for
actions that have succeeded) through :func:`~psalm_core.statuses.view_statuses`:
typed, as the ``settled`` memory gives them in ``LearnerView.statuses``, or read from another
memory's belief values by the rule stated there. It builds one trajectory open loop:

1. From the current state, a breadth-first search over *safe* steps (actions whose effects are
   known and whose confirmed and open preconditions all hold, so that they cannot fail) looks
   for a *probe*: a ground action whose execution settles literals, scored by the number of
   open precondition candidates its grounding makes false (executing it decides each of them:
   an error reports the true preconditions among them, and every unreported one is ruled out),
   plus a bonus when its effects are not known yet and it may succeed (after a success that
   left an effect's lifting ambiguous, only where the grounding tells the open candidates
   apart). The bonus is halved for every open positive candidate the grounding makes false
   (each is a precondition by even odds, and then the probe fails and shows no effect; a
   model's predicted preconditions shift those odds), and a first success earns the full
   bonus only where no two candidates share a ground atom. A probe is worth its score divided
   by the steps it costs (the path to it and itself); between probes worth the same, one whose
   success would meet the goal wins.
2. The path and the probe are appended. If the probe may succeed, the trajectory goes on from
   the state its success would give (if it fails, the environment stops there, and nothing
   after it costs a step). When the probe's effects are not known yet, they can still only
   touch atoms over its arguments and the domain's constants: those become unknown, and the
   trajectory goes on with steps that do not depend on them (at most ``speculate`` times),
   or with another action whose effects are not known yet and that may succeed there (putdown
   then pickup of the same block). A probe that must fail ends the trajectory.
3. When nothing within the search bounds is worth a probe, a wider search (``deep_states``)
   looks for the nearest state where anything can be settled (barman needs a filled shaker
   before ``shake`` can be tried at all).

Once the effects of all actions but one are known, and the states the hypothesis reaches are
few (``schedule_states``), the rest is planned as a whole instead (:mod:`.schedule`): the
cheapest set of executions that settles every open literal and, if no execution has yet,
passes through the goal. Its state graph takes the confirmed preconditions only; a step that
makes an open candidate false may fail, so the steps after it cost more (``schedule_doubt``),
and a step of the action whose effects are unknown ends its execution. The execution that
settles most is proposed, and the schedule is made again after it. Where the world never
resets, the schedule is one walk instead: each execution starts where the one before it left
the world (a failure leaves it where it was), and its first execution is proposed.

Where the memory passes on a model's predicted semantics for an action that has not succeeded
yet (``ActionStatuses.predicted_effects``), the predicted effects stand in for the unknown ones:
the action can be a step on the way to a probe where its predicted preconditions hold, and a
probe of it lets the trajectory go on from the predicted state. A wrong prediction makes a
trajectory stop earlier than planned; it never settles anything.

Ground actions are compiled once into the atom ids of their candidate literals, and a state is
a frozenset of ids; safe steps are found through an index on one required atom, so the search
stays fast with tens of thousands of ground actions (termes). Probes that must fail are drawn
from a bounded random sample of each action's groundings.

When nothing within the search bounds settles anything, no trajectory is proposed: the loop
then executes nothing, and the ``settled`` memory takes that as the signal to let the planner
end the run.
"""

from __future__ import annotations

import functools
import itertools
import math
import random
from collections import deque
from collections.abc import Callable, Iterable, Mapping

import attrs
import structlog

from psalm_core.candidates import as_literal, candidate_atoms, equality_atoms
from psalm_core.components import LearnerView, OffersSatisficing
from psalm_core.grounding import (
    ActionGroundings,
    FactIndex,
    GroundingIndex,
    facts_by_predicate,
    matching_groundings,
)
from psalm_core.reach import (
    agreeing_by_invariants,
    alike_classes,
    books_of,
    implied_by_confirmed,
    implied_by_invariants,
)
from psalm_core.statuses import view_statuses, with_literal_keys
from psalm_core.types import (
    ActionStatuses,
    Atom,
    GroundAction,
    Literal,
    LiteralStatus,
    Trajectory,
    restore_state,
    saved_state,
)
from psalm_plugins.explore.planned import (
    ActionKnowledge,
    fails_for_nothing,
    probe_plan,
    probe_task,
    questions,
)
from psalm_plugins.explore.schedule import Step, cheapest_schedule, prune_endings

log = structlog.get_logger(__name__)

SOURCE = "explore"


def _recipe(args: tuple[str, ...], variables: tuple[str, ...]) -> tuple:
    """How to ground an atom's arguments: a parameter position, or a constant name."""
    position = {v: i for i, v in enumerate(variables)}
    return tuple((True, position[a]) if a in position else (False, a) for a in args)


# Caches per action are cleared when they grow past this many entries, so memory stays bounded
# however many groundings a search touches.
_CACHE_ENTRIES = 200_000
# Groundings the probe pools cached hold, at most (tens of MB).
_POOL_ENTRIES = 1_000_000
# Groundings listed for one ground atom of one candidate at most; past it, the groundings
# that share the atom are found by a join on all required atoms instead.
_ENTRY_LIMIT = 5_000
# Groundings an unconstrained query lists at most (an action whose preconditions bind few of
# its parameters).
_QUERY_LIMIT = 20_000
# Groundings taken from those that share an atom, where they are too many to list.
_SPREAD = 16
# Up to this many groundings, probes are sampled at a fixed stride from a random offset; above
# it, each sample is drawn on its own (a stride would keep the first parameters fixed).
_STRIDE_LIMIT = 1 << 20


# Actions with at most this many groundings number every candidate atom of a grounding they
# score (see _Schema.numbered).
_NUMBERED_LIMIT = 100_000


def _compiled(parameters: str, terms: list[str], constants: dict,
              locals_first: dict[str, str] | None = None) -> Callable:
    """``lambda PARAMETERS: TERM | TERM | ...``, with ``constants`` bound as locals and the
    expressions of ``locals_first`` assigned to their names before."""
    body = " | ".join(terms) or "0"
    defaults = "".join(f", {name}={name}" for name in constants)
    first = "".join(f"    {name} = {expression}\n"
                    for name, expression in (locals_first or {}).items())
    namespace: dict = {}
    exec(f"def read({parameters}{defaults}):\n{first}    return {body}\n", dict(constants),
         namespace)
    return namespace["read"]


def _bounded(cache: dict) -> dict:
    if len(cache) > _CACHE_ENTRIES:
        cache.clear()
    return cache


class _Schema:
    """One action: its candidate atoms, its groundings (numbered, never enumerated: see
    :class:`~psalm_core.grounding.ActionGroundings`), and what is computed of them on
    demand."""

    def __init__(self, model: _Model, schema, domain, space: ActionGroundings) -> None:
        self.name = schema.name
        self.schema = schema
        self.variables = schema.variables
        self.model = model
        self.space = space
        self.count = space.count
        # With few groundings every candidate atom of a grounding scored is numbered at once
        # (the order atoms are numbered in decides the order states are read in, and so how
        # ties break); with many, only the atoms a step needs are.
        self.numbered = space.count <= _NUMBERED_LIMIT
        self.atoms = [*candidate_atoms(domain, schema), *equality_atoms(domain, schema)]
        self.recipes = [(a.predicate, _recipe(a.args, self.variables)) for a in self.atoms]
        self.literal_bit: dict[Literal, tuple[int, bool]] = {}
        for i, atom in enumerate(self.atoms):
            self.literal_bit[Literal(atom, True)] = (i, True)
            self.literal_bit[Literal(atom, False)] = (i, False)
        self._ground_atoms: dict[int, tuple[int, ...]] = {}
        self._args: dict[int, tuple[str, ...]] = {}
        self._truths: dict[tuple[int, frozenset[int]], frozenset] = {}
        self._test_cache: dict[tuple, Callable] = {}
        self._readers: dict[tuple | None, Callable] = {}
        self._unique: dict[tuple, int] = {}
        self._unique_of: dict[int, int] = {}
        self._triggers: dict[int, int | None] = {}
        self._entries: dict[tuple[int, int], list[int] | None] = {}
        self._spread: dict[tuple[int, int], list[int]] = {}
        self._joins: dict[tuple[int, frozenset[int]], list[int]] = {}
        self._joined = 0  # groundings the joins cached hold
        self._effects: dict[int, tuple[frozenset[int], frozenset[int]]] = {}
        self._conditions: dict[tuple[int, int], dict] = {}
        self._steps: dict[tuple[int, int, frozenset[int]], tuple[int, list]] = {}
        self._stepped = 0  # steps the cache holds
        self._pool_bases: dict[tuple, _PoolBase] = {}
        self._pooled = 0  # groundings the pool bases hold
        # Filled from the statuses on every proposal.
        self.cp = self.cn = self.op = self.on = 0
        self.effects: tuple[list, list] | None = None
        # Effects settled by an execution; else ``effects`` may hold a model's prediction,
        # with the preconditions it predicts (``hp``, ``hn``) telling where it should apply.
        self.known = False
        self.succeeded = False  # some execution of it has succeeded
        # Atoms of the effect candidates still open after a success (ambiguous lifting): only
        # a grounding that tells them apart teaches more about the effects.
        self.ambiguous = 0
        self.hp = self.hn = 0
        # Open candidates left out of the search (proven implied: see ExploreSampler.lean).
        self.xp = self.xn = 0
        # Open effect candidates standing for their indistinguishable classes (_Model._alike).
        self.alike: list[Literal] = []
        # Reported facts whose lifting is ambiguous: (positive, negative) masks of the options,
        # one of which is a precondition.
        self.either: list[tuple[int, int]] = []
        # The size of a hitting set of those clauses (see extra_cover), once asked for.
        self.cover: int | None = None

    def fails_either(self, truth: int, unsure: int = 0) -> bool:
        """Some reported fact of ambiguous lifting has every option false (``truth`` holds the
        candidates true in the state, ``unsure`` those whose value is not known)."""
        for positives, negatives in self.either:
            if not (positives & (truth | unsure) or negatives & (~truth | unsure)):
                return True
        return False

    def clause_odds(self, truth: int, unsure: int = 0, chance: float = 0.5) -> float:
        """The factor by which the clauses (one option of each is a precondition) lower the
        odds that a grounding meets every precondition, each option taken for no
        precondition by the odds ``chance`` (even by default): a clause of ``size`` options of
        which ``held`` hold here contributes ``(1 - chance**held) / (1 - chance**size)``, the
        odds that one of those is its precondition."""
        odds = 1.0
        for positives, negatives in self.either:
            size = positives.bit_count() + negatives.bit_count()
            held = ((positives & (truth | unsure)).bit_count()
                    + (negatives & (~truth | unsure)).bit_count())
            if held < size:
                odds *= (1.0 - chance ** held) / (1.0 - chance ** size)
        return odds

    def extra_cover(self, truth: int, unsure: int = 0) -> int:
        """How many more preconditions it takes to explain every clause (a hitting set of
        them, found greedily) with only the options that hold here than with all of them:
        a probe whose success needs a less parsimonious explanation of the failures seen
        is less likely to succeed."""
        if self.cover is None:
            self.cover = _greedy_cover([self._options(positives, negatives)
                                         for positives, negatives in self.either])
        held = [self._options(positives & (truth | unsure), negatives & (~truth | unsure))
                for positives, negatives in self.either]
        return max(0, _greedy_cover(held) - self.cover)

    def _options(self, positives: int, negatives: int) -> int:
        """A clause's positive and negative options as one mask."""
        return positives | (negatives << len(self.atoms))

    def surely_reported(self, g: int, truth: int, unsure: int, among: int) -> int:
        """The candidates of ``among`` whose ground fact a failure of ``g`` is sure to report,
        so that the report cannot tell them from the precondition behind it: the fact of a
        false confirmed precondition, or the one fact that all options of a reported fact of
        ambiguous lifting ground to, false."""
        args = self.args(g)
        facts = {self._key(i, args) for i in _indices(self.cp & ~truth & ~unsure)}
        for positives, negatives in self.either:
            if negatives or positives & (truth | unsure):
                continue
            keys = {self._key(i, args) for i in _indices(positives)}
            if len(keys) == 1:
                facts |= keys
        if not facts:
            return 0
        return sum(1 << i for i in _indices(among) if self._key(i, args) in facts)

    def _key(self, i: int, args: tuple[str, ...]) -> tuple:
        predicate, recipe = self.recipes[i]
        return (predicate, *(args[x] if var else x for var, x in recipe))

    def args(self, g: int) -> tuple[str, ...]:
        found = self._args.get(g)
        if found is None:
            found = _bounded(self._args)[g] = self.space.args(g)
        return found

    def collapsed(self, g: int) -> bool:
        """Two of its parameters are bound to one object (``(move-t-to-b b2 b2)``)."""
        args = self.args(g)
        return len(set(args)) < len(args)

    def index_of(self, args: tuple[str, ...]) -> int:
        return self.space.number(args)

    def add_literal(self, literal: Literal) -> tuple[int, bool]:
        """A literal outside the candidate set (it can come from a widened lifting)."""
        atom = literal.atom
        if Literal(atom, True) not in self.literal_bit:
            self.atoms.append(atom)
            self.recipes.append((atom.predicate, _recipe(atom.args, self.variables)))
            i = len(self.atoms) - 1
            self.literal_bit[Literal(atom, True)] = (i, True)
            self.literal_bit[Literal(atom, False)] = (i, False)
            self._ground_atoms.clear()
            self._unique.clear()
            self._unique_of.clear()
            self._triggers.clear()
            self._entries.clear()
            self._spread.clear()
            self._joins.clear()
            self._truths.clear()
            self._test_cache.clear()
            self._readers.clear()
            self._conditions.clear()
            self._steps.clear()
            self._pool_bases.clear()
        return self.literal_bit[literal]

    def masks(self, literals: Iterable[Literal]) -> tuple[int, int]:
        """The bits of these literals: (positive ones, negative ones)."""
        positives = negatives = 0
        for literal in literals:
            i, positive = self.literal_bit.get(literal) or self.add_literal(literal)
            if positive:
                positives |= 1 << i
            else:
                negatives |= 1 << i
        return positives, negatives

    def ground_atoms(self, g: int) -> tuple[int, ...]:
        found = self._ground_atoms.get(g)
        if found is None:
            args = self.space.args(g)
            found = tuple(self.model.atom_id(p, tuple(args[x] if var else x for var, x in r))
                          for p, r in self.recipes)
            _bounded(self._ground_atoms)[g] = found
        return found

    def number_atoms(self, groundings: set[int]) -> None:
        """Number the candidate atoms of these groundings, in their order, as scoring them
        would (the order atoms are numbered in decides how ties break later)."""
        if not self._ground_atoms.keys() >= groundings:
            for g in groundings:
                self.ground_atoms(g)

    def unique(self, g: int) -> int:
        """Candidates whose grounding no other candidate shares: an error that reports a
        shared grounding leaves open which of them is the precondition.

        Which candidates share a ground atom depends only on which arguments are equal (to
        each other or to a constant), so it is computed once per such pattern."""
        found = self._unique_of.get(g)
        if found is not None:
            return found
        if self.numbered:
            self.ground_atoms(g)  # atoms are numbered in the order they are met
        args = self.args(g)
        pattern = tuple(args.index(a) if a not in self.model.constants else a for a in args)
        found = self._unique.get(pattern)
        if found is None:
            keys = [(p, *(args[x] if var else x for var, x in r)) for p, r in self.recipes]
            counts: dict[tuple, int] = {}
            for key in keys:
                counts[key] = counts.get(key, 0) + 1
            found = sum(1 << i for i, key in enumerate(keys) if counts[key] == 1)
            self._unique[pattern] = found
        _bounded(self._unique_of)[g] = found
        return found

    def truth(self, g: int, state: frozenset[int], indices: list[int] | None = None) -> int:
        """Bits of the candidate atoms (of ``indices``, else all) that hold in ``state``."""
        return self.truth_reader(state, indices)(g)

    def truth_reader(self, state: frozenset[int], indices: list[int] | None
                     ) -> Callable[[int], int]:
        """``truth(g, state, indices)`` as a function of ``g``, for scoring many groundings."""
        if self.numbered:
            read, atoms_of = self._atom_reader(indices), self.ground_atoms
            return lambda g: read(atoms_of(g), state)
        read_args, args_of = self._args_reader(state, indices), self.args
        return lambda g: read_args(args_of(g))

    def _atom_reader(self, indices: list[int] | None):
        """A function of (a grounding's atoms, a state) giving the bits of the candidates of
        ``indices`` that hold: generated once, as scoring calls it millions of times."""
        key = None if indices is None else tuple(indices)
        found = self._readers.get(key)
        if found is None:
            chosen = range(len(self.recipes)) if indices is None else indices
            terms = [f"({1 << i} if a[{i}] in s else 0)" for i in chosen]
            found = _compiled("a, s", terms, {})
            self._readers[key] = found
        return found

    def _args_reader(self, state: frozenset[int], indices: list[int] | None):
        """A function of a grounding's arguments giving the bits of the candidates of
        ``indices`` that hold in ``state``, generated once per state and indices."""
        key = (state, None if indices is None else tuple(indices))
        found = self._test_cache.get(key)
        if found is None:
            terms, values, keys = [], {}, {}
            for i in (range(len(self.recipes)) if indices is None else indices):
                true_values = self._true_values(i, state)
                if not true_values:
                    continue  # false under every grounding: its bit stays 0
                positions = tuple(x for var, x in self.recipes[i][1] if var)
                if len(positions) == 1:
                    read = f"a[{positions[0]}]"
                else:  # the tuple of these arguments is built once for every candidate
                    read = keys.setdefault(positions, f"k{len(keys)}")
                values[f"v{i}"] = true_values
                terms.append(f"({1 << i} if {read} in v{i} else 0)")
            found = _compiled("a", terms, values, {
                name: "(" + "".join(f"a[{x}], " for x in positions) + ")"
                for positions, name in keys.items()})
            if len(self._test_cache) > 4096:
                self._test_cache.clear()
            self._test_cache[key] = found
        return found

    def _true_values(self, i: int, state: frozenset[int]) -> frozenset:
        """The values of candidate ``i``'s variable arguments (one, or a tuple in parameter
        order) that make it true in ``state``."""
        key = (i, state)
        found = self._truths.get(key)
        if found is None:
            predicate, recipe = self.recipes[i]
            values = set()
            keys = self.model.keys
            for atom in state:
                fact = keys[atom]
                if fact[0] != predicate or len(fact) - 1 != len(recipe):
                    continue
                bound: dict[int, str] = {}
                for (var, x), value in zip(recipe, fact[1:]):
                    if not var:
                        if x != value:
                            break
                    elif bound.setdefault(x, value) != value:
                        break
                else:
                    picked = tuple(value for (var, _), value in zip(recipe, fact[1:]) if var)
                    values.add(picked[0] if len(picked) == 1 else picked)
            found = frozenset(values)
            if len(self._truths) > 20_000:
                self._truths.clear()
            self._truths[key] = found
        return found

    def condition(self, g: int, required: int, forbidden: int
                  ) -> tuple[frozenset[int], frozenset[int]]:
        """The atoms grounding ``g`` needs true and false under these masks, as sets: a subset
        test on a state is much faster than testing the candidates one by one."""
        key = (required, forbidden)
        table = self._conditions.get(key)
        if table is None:
            if len(self._conditions) > 32:
                self._conditions.clear()
            table = self._conditions[key] = {}
        found = table.get(g)
        if found is None:
            atoms = self.ground_atoms(g)
            found = _bounded(table)[g] = (frozenset(atoms[i] for i in _indices(required)),
                                          frozenset(atoms[i] for i in _indices(forbidden)))
        return found

    # -------------------------------------------------------- groundings that share an atom

    def _fixed(self, i: int, atom: int) -> dict[int, str] | None:
        """The arguments that candidate ``i`` grounding to ``atom`` fixes, by parameter
        position; None if it cannot ground to it."""
        predicate, recipe = self.recipes[i]
        key = self.model.keys[atom]
        if key[0] != predicate or len(key) - 1 != len(recipe):
            return None
        fixed: dict[int, str] = {}
        positions = self.space.positions
        for (is_var, x), value in zip(recipe, key[1:]):
            if is_var:
                if fixed.get(x, value) != value or value not in positions[x]:
                    return None
                fixed[x] = value
            elif x != value:
                return None
        return fixed

    def entry(self, i: int, atom: int) -> list[int] | None:
        """The groundings (ascending) in which candidate ``i`` grounds to ``atom``; None when
        they are more than ``_ENTRY_LIMIT`` (the atom binds few parameters)."""
        key = (i, atom)
        if key in self._entries:
            return self._entries[key]
        fixed = self._fixed(i, atom)
        if fixed is None:
            found: list[int] | None = []
        elif self.space.count_with(fixed) > _ENTRY_LIMIT:
            found = None
        else:
            found = list(self.space.numbers(fixed))
        _bounded(self._entries)[key] = found
        return found

    def holding(self, i: int, state: frozenset[int]) -> int:
        """How many groundings make candidate ``i`` true in ``state`` (counted, not listed)."""
        total = 0
        predicate = self.recipes[i][0]
        keys = self.model.keys
        for atom in state:
            if keys[atom][0] == predicate:
                fixed = self._fixed(i, atom)
                if fixed is not None:
                    total += self.space.count_with(fixed)
        return total

    def pick_trigger(self, mask: int) -> int | None:
        """The required atom that splits the groundings most finely: the one with the most
        distinct ground atoms (the product of its parameters' pools)."""
        if mask in self._triggers:
            return self._triggers[mask]
        best, best_keys = None, -1
        for i in _indices(mask):
            variables = {x for var, x in self.recipes[i][1] if var}
            keys = 1
            for x in variables:
                keys *= len(self.space.pools[x])
            if keys > best_keys:
                best, best_keys = i, keys
        self._triggers[mask] = best
        return best

    def has_trigger(self, mask: int, state: frozenset[int]) -> bool:
        """Some grounding's trigger atom (of ``mask``) holds in ``state``."""
        trigger = self.pick_trigger(mask)
        if trigger is None or not self.count:
            return self.count > 0
        predicate = self.recipes[trigger][0]
        keys = self.model.keys
        return any(keys[atom][0] == predicate and self._fixed(trigger, atom) is not None
                   for atom in state)

    def with_required(self, mask: int, state: frozenset[int]) -> list[int]:
        """Groundings whose trigger atom (one of ``mask``'s) holds in ``state``; where an atom
        is shared by too many groundings, those under which every atom of ``mask`` holds."""
        trigger = self.pick_trigger(mask)
        if trigger is None:
            return list(itertools.islice(range(self.count), _QUERY_LIMIT))
        predicate = self.recipes[trigger][0]
        keys = self.model.keys
        found: list[int] = []
        for atom in state:
            if keys[atom][0] != predicate:
                continue
            groundings = self.entry(trigger, atom)
            if groundings is None:
                return self.join(mask, state)
            found.extend(groundings)
        return found

    def join(self, mask: int, state: frozenset[int]) -> list[int]:
        """The groundings (ascending, at most ``_QUERY_LIMIT``) under which every atom of
        ``mask`` holds in ``state``."""
        key = (mask, state)
        found = self._joins.get(key)
        if found is None:
            # The same states come back search after search; joins cost the most of it.
            required = [self.atoms[i] for i in _indices(mask)]
            found = matching_groundings(self.schema, self.space, required,
                                        self.model.facts(state), limit=_QUERY_LIMIT)
            if self._joined > _CACHE_ENTRIES * 10:
                self._joins.clear()
                self._joined = 0
            self._joins[key] = found
            self._joined += len(found) + 1
        return found

    def negative_hits(self, mask: int, atom: int) -> list[int]:
        """Groundings in which some candidate of ``mask`` grounds to ``atom`` (where they are
        more than ``_ENTRY_LIMIT``, a few spread over them)."""
        found: list[int] = []
        for i in _indices(mask):
            groundings = self.entry(i, atom)
            if groundings is None:
                key = (i, atom)
                groundings = self._spread.get(key)
                if groundings is None:
                    groundings = self.space.spread(self._fixed(i, atom), _SPREAD)
                    _bounded(self._spread)[key] = groundings
            found.extend(groundings)
        return found

    def matches_any(self, mask: int, state: frozenset[int]) -> bool:
        """Some candidate of ``mask`` is true in ``state`` under some grounding."""
        if not self.count:
            return False
        keys = self.model.keys
        indices = _indices(mask)
        predicates = {self.recipes[i][0] for i in indices}
        for atom in state:
            if keys[atom][0] in predicates and any(self._fixed(i, atom) is not None
                                                   for i in indices):
                return True
        return False

    def steps(self, required: int, forbidden: int, state: frozenset[int]
              ) -> tuple[int, list[tuple[int, frozenset[int], frozenset[int], frozenset[int],
                                         frozenset[int]]]]:
        """The groundings looked at, and those that may be applied in ``state`` under these
        masks and change it: (grounding, adds, deletes, atoms required, atoms forbidden).
        The same states come back search after search."""
        key = (required, forbidden, state)
        found = self._steps.get(key)
        if found is None:
            # An action with many groundings joins all its required atoms at once.
            groundings = (self.with_required(required, state) if self.numbered
                          else self.join(required, state))
            applicable = []
            for g in groundings:
                need, avoid = self.condition(g, required, forbidden)
                if not need <= state or not avoid.isdisjoint(state):
                    continue
                adds, deletes = self.ground_effects(g)
                if (state - deletes) | adds != state:
                    applicable.append((g, adds, deletes, need, avoid))
            if self._stepped > _CACHE_ENTRIES:
                self._steps.clear()
                self._stepped = 0
            found = self._steps[key] = (len(groundings), applicable)
            self._stepped += len(applicable) + 1
        return found

    def pool_base(self, op: int, on: int, state: frozenset[int], unknown: frozenset[int]
                  ) -> _PoolBase:
        """What a probe pool holds before its random share (:class:`_PoolBase`)."""
        key = (self.cp, op, on, state, unknown)
        found = self._pool_bases.get(key)
        if found is None:
            met = list(self.with_required(self.cp, state | unknown)) if self.cp else []
            if on:
                for atom in state:
                    met.extend(self.negative_hits(on, atom))
            found = _PoolBase(met, frozenset(met),
                              any(self.holding(i, state) < self.count for i in _indices(op)))
            if self._pooled > _POOL_ENTRIES:
                self._pool_bases.clear()
                self._pooled = 0
            self._pool_bases[key] = found
            self._pooled += len(met) + 1
        return found

    def ground_effects(self, g: int) -> tuple[frozenset[int], frozenset[int]]:
        found = self._effects.get(g)
        if found is None:
            args = self.space.args(g)
            adds, deletes = self.effects
            found = (frozenset(self.model.atom_id(p, tuple(args[x] if var else x for var, x in r))
                               for p, r in adds),
                     frozenset(self.model.atom_id(p, tuple(args[x] if var else x for var, x in r))
                               for p, r in deletes))
            _bounded(self._effects)[g] = found
        return found


@attrs.frozen
class _PoolBase:
    """A probe pool before its random share, in a state: the groundings that may succeed
    (their trigger atom holds or is unknown), then those that make an open negative candidate
    false, as met (``met``, repeats and all: a set built from it is the pool as it was built
    one by one); the same as a set; and whether an open positive candidate can be false (then
    groundings are drawn at random too)."""

    met: list[int]
    members: frozenset[int]
    need_sample: bool
    _ordered: list[int] = attrs.field(factory=list, init=False)

    def ordered(self) -> list[int]:
        """``members`` sorted (made on first use: only a pool cut down to its share needs
        it)."""
        if not self._ordered and self.members:
            self._ordered.extend(sorted(self.members))
        return self._ordered


def _sample(rng: random.Random, population: list[int], k: int) -> list[int]:
    """``random.Random.sample(population, k)`` as CPython 3.11 draws it: the same random
    numbers and the same result, without a method call per draw (and the same on any Python
    version, whatever its own ``sample`` does)."""
    getrandbits = rng.getrandbits
    n = len(population)
    result = [0] * k
    setsize = 21
    if k > 5:
        setsize += 4 ** math.ceil(math.log(k * 3, 4))
    if n <= setsize:
        pool = list(population)
        for i in range(k):
            below = n - i
            bits = below.bit_length()
            j = getrandbits(bits)
            while j >= below:
                j = getrandbits(bits)
            result[i] = pool[j]
            pool[j] = pool[below - 1]
    else:
        selected: set[int] = set()
        bits = n.bit_length()
        for i in range(k):
            j = getrandbits(bits)
            while j >= n or j in selected:
                j = getrandbits(bits)
            selected.add(j)
            result[i] = population[j]
    return result


def _greedy_cover(masks: list[int]) -> int:
    """The size of a hitting set of ``masks`` (each the options of one clause) found by
    taking the option in most clauses not yet hit, lowest first between equals; a clause
    with no option makes it ``len(masks) + 1``."""
    left = masks
    picks = 0
    while left:
        common = functools.reduce(int.__and__, left)
        if common:
            return picks + 1
        counts: dict[int, int] = {}
        for mask in left:
            if not mask:
                return len(masks) + 1
            for i in _indices(mask):
                counts[i] = counts.get(i, 0) + 1
        top = max(counts.values())
        bit = 1 << min(i for i, n in counts.items() if n == top)
        left = [mask for mask in left if not mask & bit]
        picks += 1
    return picks


@functools.lru_cache(maxsize=65536)
def _indices(mask: int) -> list[int]:
    found = []
    i = 0
    while mask:
        if mask & 1:
            found.append(i)
        mask >>= 1
        i += 1
    return found


class _Model:
    """The task, compiled once per run: atoms are numbered as they are met, a state is a
    frozenset of atom numbers, and groundings are numbered per action."""

    def __init__(self, index: GroundingIndex) -> None:
        self.ids: dict[tuple, int] = {}
        self.keys: list[tuple] = []
        self.nullary: list[int] = []
        self.by_object: dict[str, list[tuple[int, tuple[str, ...]]]] = {}
        self._facts: dict[frozenset[int], FactIndex] = {}
        self._keys: dict[frozenset[int], frozenset[tuple]] = {}
        domain = index.domain
        self.domain, self.task = domain, index.task
        self.constants = {c.name for c in domain.constants}
        self.schemas = {s.name: _Schema(self, s, domain, index.by_action[s.name])
                        for s in domain.actions}
        self.order = [self.schemas[s.name] for s in domain.actions]
        self.start = frozenset(index.task.init)
        self.init = self._ids(self.start)
        self.goal = frozenset(self.atom_id(lit.atom.predicate, lit.atom.args)
                              for lit in index.task.goal if lit.positive)

    def _ids(self, atoms: frozenset[Atom]) -> frozenset[int]:
        # Sorted: atom ids follow the order they are first met in, which must not depend on
        # string hashing, or ties between probes would break differently in every process.
        ids = [self.atom_id(a.predicate, a.args) for a in sorted(atoms)]
        if any(atom.is_equality for s in self.order for atom in s.atoms):
            # Equality holds of each object with itself, in every state: as atoms no action
            # changes, it is read like any other candidate.
            objects = sorted({o.name for o in (*self.domain.constants, *self.task.objects)})
            ids += [self.atom_id("=", (o, o)) for o in objects]
        return frozenset(ids)

    def start_from(self, atoms: frozenset[Atom]) -> None:
        """Plan probes from ``atoms``, where the environment does not reset, instead of the
        task's initial state."""
        self.start = atoms
        self.init = self._ids(atoms)

    def atom_id(self, predicate: str, args: tuple[str, ...]) -> int:
        key = (predicate, *args)
        found = self.ids.get(key)
        if found is None:
            found = self.ids[key] = len(self.ids)
            self.keys.append(key)
            if not args:
                self.nullary.append(found)
            for arg in set(args):
                self.by_object.setdefault(arg, []).append((found, args))
        return found

    def state_keys(self, state: frozenset[int]) -> frozenset[tuple]:
        """The state's atoms as ``(predicate, *args)`` tuples: candidates are tested against
        it without numbering every ground atom they could have."""
        found = self._keys.get(state)
        if found is None:
            keys = self.keys
            found = frozenset(keys[atom] for atom in state)
            if len(self._keys) > 4096:
                self._keys.clear()
            self._keys[state] = found
        return found

    def facts(self, state: frozenset[int]) -> FactIndex:
        """The state's atoms indexed for joins."""
        found = self._facts.get(state)
        if found is None:
            keys = self.keys
            found = facts_by_predicate(keys[atom] for atom in state)
            if len(self._facts) > 1024:
                self._facts.clear()
            self._facts[state] = found
        return found

    def touchable(self, args: tuple[str, ...]) -> frozenset[int]:
        """Atoms an action with these arguments could change: those over its arguments and
        the domain's constants only."""
        allowed = set(args) | self.constants
        found = set(self.nullary)
        keys = self.keys
        for arg in set(args):
            for atom, atom_args in self.by_object.get(arg, ()):
                if allowed.issuperset(atom_args) and keys[atom][0] != "=":
                    found.add(atom)
        return frozenset(found)

    def load(self, statuses: Mapping[str, ActionStatuses]) -> None:
        for schema in self.order:
            status = statuses.get(schema.name, ActionStatuses())
            cp = cn = op = on = 0
            for literal, literal_status in status.preconditions.items():
                if literal_status is LiteralStatus.RULED_OUT:
                    continue
                i, positive = schema.literal_bit.get(literal) or schema.add_literal(literal)
                bit = 1 << i
                if literal_status is LiteralStatus.CONFIRMED:
                    cp, cn = (cp | bit, cn) if positive else (cp, cn | bit)
                else:
                    op, on = (op | bit, on) if positive else (op, on | bit)
            schema.cp, schema.cn, schema.op, schema.on = cp, cn, op, on
            schema.either = [schema.masks(sorted(options, key=str))
                             for options in status.ambiguous_preconditions]
            schema.cover = None
            effects = None
            schema.known = status.effects_known
            schema.succeeded = status.effects is not None
            schema.ambiguous = 0
            schema.alike = []
            alike = None
            if status.effects is not None and not schema.known:
                open_effects = [literal for literal, literal_status in status.effects.items()
                                if literal_status is LiteralStatus.OPEN]
                alike = self._alike(schema, open_effects)
                schema.alike = alike or []
                if alike is None:
                    positives, negatives = schema.masks(open_effects)
                    schema.ambiguous = positives | negatives
                else:
                    schema.known = True
            schema.hp = schema.hn = 0
            if schema.known:
                effects = _effect_lists(schema, [*(literal for literal, literal_status
                                                   in status.effects.items()
                                                   if literal_status is LiteralStatus.CONFIRMED),
                                                 *(alike or ())])
            elif status.effects is None and status.predicted_effects:
                effects = _effect_lists(schema, status.predicted_effects)
                schema.hp, schema.hn = schema.masks(sorted(status.predicted_preconditions,
                                                           key=str))
            if effects != schema.effects:
                schema._effects.clear()
                schema._steps.clear()
                schema._stepped = 0
            schema.effects = effects

    def _alike(self, schema: _Schema, open_effects: list[Literal]) -> list[Literal] | None:
        """One candidate of each class of open effects that ground alike in every grounding
        of the task (:func:`~psalm_core.reach.alike_classes`), or None."""
        classes = alike_classes(self.domain, self.task, schema.schema, open_effects)
        return None if classes is None else [members[0] for members in classes]

    def exclude(self, implied: Mapping[str, list[Literal]] | None) -> None:
        for schema in self.order:
            schema.xp, schema.xn = schema.masks((implied or {}).get(schema.name, ()))


def _knowledge(statuses: Mapping[str, ActionStatuses],
               implied: Mapping[str, list[Literal]] | None, model: _Model
               ) -> dict[str, ActionKnowledge]:
    """What :mod:`.planned` compiles, read off the statuses (proven-implied literals left
    out), with the effects the model takes as known."""
    found = {}
    for name, status in statuses.items():
        schema = model.schemas.get(name)
        left_out = set((implied or {}).get(name, ()))

        def having(items, wanted, skip=frozenset()):
            return frozenset(literal for literal, st in (items or {}).items()
                             if st is wanted and literal not in skip)

        effects = None
        if status.effects_known or (schema is not None and schema.known and schema.alike):
            effects = having(status.effects, LiteralStatus.CONFIRMED) | frozenset(
                schema.alike if schema is not None else ())
        found[name] = ActionKnowledge(
            confirmed=having(status.preconditions, LiteralStatus.CONFIRMED),
            open_preconditions=having(status.preconditions, LiteralStatus.OPEN, left_out),
            effects=effects,
            open_effects=having(status.effects, LiteralStatus.OPEN),
            confirmed_effects=having(status.effects, LiteralStatus.CONFIRMED),
            succeeded=status.effects is not None,
            either=tuple(frozenset(options) for options in status.ambiguous_preconditions))
    return found


def _effect_lists(schema: _Schema, literals: Iterable[Literal]) -> tuple[list, list]:
    adds, deletes = [], []
    for lit in literals:
        item = (lit.atom.predicate, _recipe(lit.atom.args, schema.variables))
        (adds if lit.positive else deletes).append(item)
    return sorted(adds), sorted(deletes)


# The chance that an open positive candidate is not a precondition: even with nothing else
# known; where a model predicted the action's preconditions, low for a predicted one and high
# for the others (a guess, so neither is certain).
_OPEN_ODDS = 0.5
_PREDICTED_ODDS, _UNPREDICTED_ODDS = 0.1, 0.9


def _settled_odds(statuses: Mapping[str, ActionStatuses]) -> float:
    """The share of settled precondition candidates that are no precondition, over all
    actions (a clause counts as one precondition), with one of each added in: even odds
    before anything is settled."""
    confirmed = ruled_out = 0
    for action in statuses.values():
        confirmed += len(action.ambiguous_preconditions)
        for status in action.preconditions.values():
            if status is LiteralStatus.CONFIRMED:
                confirmed += 1
            elif status is LiteralStatus.RULED_OUT:
                ruled_out += 1
    return (ruled_out + 1) / (confirmed + ruled_out + 2)


# Ground actions looked at while building the schedule's state graph (states times groundings),
# at most: beyond it, one proposal would take seconds (storage's training task needs 0.1M).
_SCHEDULE_WORK = 1_000_000
_SCHEDULE_ATTEMPTS = 3
# The schedule's integer program stops at this many branch-and-bound nodes (none of the
# benchmark runs needs more than one); the seconds are only a safety net, counted in the
# run summary's time_limits_hit when they fire.
_SCHEDULE_NODES = 10_000
_SCHEDULE_SECONDS = 120.0
_SCHEDULE_COLUMNS = 20_000
# What a probe can score for the candidates it decides where failures give fewer reasons.
_REASONLESS_CAP = 1.5
# Plans asked for per proposal where a planned probe turns out to be tried already.
_PLANNED_ROUNDS = 8


@attrs.frozen
class _Probe:
    score: float
    schema: str
    grounding: int
    terminal: bool
    truth: int
    unknown: int = 0


@attrs.define(getstate_setstate=False)
class ExploreSampler:
    """Explores for what each step settles (see the module docstring).

    :param max_depth: safe steps searched from each point of the trajectory.
    :param max_states: states expanded per search.
    :param probe_samples: groundings per action drawn as probes that may fail, per state.
    :param max_length: steps per trajectory at most.
    :param effect_bonus: score of learning an action's effects (a probe that may succeed).
    :param clause_weight: where a failure gives no reasons, what it is worth when it makes
        ``k`` open candidates false: ``clause_weight ** (k - 1)``. It leaves a clause (one of
        them is a precondition), which later successes narrow to one; 1 for ``k = 1``.
    :param terminal_weight: factor on the score of a probe that ends the trajectory.
    :param speculate: probes per trajectory that may succeed although their effects are not
        known yet; after one, the atoms it could change are unknown, and the trajectory goes
        on with steps that do not depend on them.
    :param deep_states: states of the wider search made when the usual one finds nothing.
    :param schedule_states: once the effects of all actions but ``schedule_unknown`` are
        known, the rest is planned as a whole: the cheapest set of executions that settles
        every open literal (and passes the goal, if no execution has yet), found by a mixed
        integer program over the states the hypothesis reaches (:mod:`.schedule`), taking open
        candidates for non-preconditions; its first execution is proposed. Up to this many
        states (0: never; then, and where it finds nothing, the search above decides).
    :param schedule_columns: variables of that program at most (0: any number); a larger
        one is not solved. On blocks-3op online programs of 40,000 to 85,000 variables took
        HiGHS 20 to 120 s each, and on storage with resets and one reason a failure one of
        146,000 took 87 s: near the solver's safety net of seconds, whose firing would make
        the run depend on the machine. A count bounds it the same on any machine.
    :param schedule_unknown: actions whose effects may still be unknown for that; their
        steps end an execution in the program.
    :param schedule_longest: steps per execution in the program.
    :param search_work: groundings scored per search, at most: once a probe is found, the
        search stops after this many (a count, so that the same inputs give the same probe
        on any machine).
    :param usual_work: groundings looked at per usual search before it has found any
        probe, at most (it then gives up, and the wider search follows).
    :param deep_work: the same for the wider search (then a planned probe may be asked for).
    :param clause_odds: where failures give fewer reasons, lower the odds that a probe
        succeeds by the clauses known (:meth:`_Schema.clause_odds`). ``build_explore`` sets
        it for runs that reset and whose failures give no reasons, unless it is given: there
        termes is learned (508 steps, where 300 iterations ran out at 650) and tyreworld and
        floortile take fewer steps, blocksworld and storage a few more. Online it spares
        steps on blocksworld, storage and tyreworld but costs termes many.
    :param clause_parsimony: where failures give fewer reasons, the factor on the odds
        that a probe succeeds for each precondition more that explaining every clause of its
        action takes with only the options that hold for the probe
        (:meth:`_Schema.extra_cover`); 0 leaves the odds as they are. A success is likelier
        where the simplest explanation of the failures seen holds (one candidate false in
        every failure of the action) than where it takes several. ``build_explore`` sets
        0.25 for runs that never reset, unless it is given (with resets it spared steps on
        blocksworld and cost some on storage and tyreworld).
    :param learned_odds: the chance that an open candidate is no precondition, which the
        odds of a probe's success are computed from, is the share of non-preconditions among
        the candidates settled so far over all actions (:func:`_settled_odds`) instead of
        even. Settled candidates are mostly ruled out, so the odds rise as the run goes on, and
        a first success is tried where it rules out more (tyreworld's one ``inflate``, with the
        wheel, the jack and the wrench put away). A probe that fails costs one step online but
        its whole execution with resets, where rising odds cost steps (tyreworld: 502 to 910):
        ``build_explore`` sets it for runs that never reset and whose failures give fewer
        than every reason, unless it is given.
    :param distinct_objects: groundings that bind two parameters to one object are tried
        only once nothing is left to try without them. They tell fewer candidates apart, and
        online their success can leave the world where nothing is learned any more (a block
        stacked on itself is never clear again); planned probes keep them apart too.
        ``build_explore`` sets it for runs that never reset, unless it is given.
    :param planned_probes: 1 to ask the run's planner for a way to a probe when no search
        finds one (:mod:`.planned`), 0 never to.
    :param planned_groundings: a probe task whose actions have more groundings than this (the
        product of the objects each parameter may take, over the compiled actions) is not
        planned for. Mprime's, with one reason a failure, had 1.4 trillion, and each call ran
        Fast Downward into its 30 s safety net; the largest of the other runs measured had
        4.6 million (pipesworld, answered in 6 s). A count, so the same on any machine.
    :param planned_clauses: without reasons, where no probe task with a choice of options
        made beforehand has a plan, the planner is asked to choose the options of the
        clauses of an action's first success (:mod:`.planned`), for actions with this many
        clauses at most (0: any number). Barman's ``empty-shaker`` with 23 was planned for in
        1 s; its ``pour-shaker-to-shot`` with 88 ran Fast Downward's search for more than
        300 s, into the safety net of every call. A count, so the same on any machine.
    :param last_resort: where nothing else finds a probe and some action has never
        succeeded, the wider search is made once more with this many times its states and
        its work (1: never), once under the same statuses. Barman with resets and no
        reasons had nothing else left that could find the first success of
        ``pour-shaker-to-shot``; the wider search with 20 times found one in 8 s.
    :param lean: a probe that must fail (a confirmed precondition is false) is scored on the
        positive candidates it decides only. Negative candidates are then decided by probes
        that may succeed, so those implied by the confirmed preconditions (false wherever
        the action applies, such as ``(not (holding ?underob))`` for ``stack`` where negative
        preconditions are allowed) are not probed one reset each. Once nothing is left to try
        that way, the open candidates are put to the proof of
        :func:`~psalm_core.reach.implied_by_confirmed`: those proven implied stay open (the
        summary lists them, with that reason), and the rest are settled as without ``lean``.
    """

    max_depth: int = 8
    max_states: int = 400
    probe_samples: int = 300
    max_length: int = 60
    effect_bonus: float = 4.0
    clause_weight: float = 0.5
    terminal_weight: float = 1.0
    speculate: int = 3
    deep_states: int = 20_000
    lean: bool = False
    schedule_states: int = 2_000
    schedule_unknown: int = 1
    schedule_longest: int = 14
    schedule_doubt: float = 1.0
    schedule_columns: int = _SCHEDULE_COLUMNS
    search_work: int = 200_000
    usual_work: int = 1_000_000
    deep_work: int = 5_000_000
    planned_probes: int = 1
    planned_groundings: int = 1_000_000_000
    planned_clauses: int = 40
    last_resort: int = 20
    clause_odds: bool = False
    clause_parsimony: float = 0.0
    learned_odds: bool = False
    distinct_objects: bool = False
    _model: _Model | None = attrs.field(default=None, repr=False)
    # Lean's last phase: the open literals proven implied (per action), None before it.
    _implied: dict[str, list[Literal]] | None = attrs.field(default=None, repr=False)
    # Without reasons: the open preconditions no execution can decide (proven to hold
    # wherever the confirmed ones do, or options of a clause that always agree), and the
    # statuses they were last proven under.
    _undecidable: dict[str, list[Literal]] = attrs.field(factory=dict, repr=False)
    _undecidable_under: object = attrs.field(default=None, repr=False)
    # The proposals made since the statuses last changed, and those statuses: the same
    # proposal under the same statuses means its execution taught nothing, and proposing it
    # again would loop.
    _tried: set = attrs.field(factory=set, repr=False)
    _tried_under: object = attrs.field(default=None, repr=False)
    # The statuses under which the last, widest search found nothing: not made again then.
    _wide_failed_under: object = attrs.field(default=None, repr=False)
    # Times the schedule's state graph outgrew its bounds (or its program took too long), and
    # the confirmed preconditions then: it is tried again only once more are confirmed (each
    # confirmed one takes steps out of the graph), and not after _SCHEDULE_ATTEMPTS times.
    _schedule_too_big: int = attrs.field(default=0, repr=False)
    _schedule_confirmed: int = attrs.field(default=-1, repr=False)
    _scored: int = attrs.field(default=0, repr=False)
    _limits_hit: dict[str, int] = attrs.field(factory=dict, repr=False)
    _probe_planner: object = attrs.field(default=None, repr=False)
    # A wider search found nothing: from then on planned probes come before it.
    _deep_failed: bool = attrs.field(default=False, repr=False)
    # What a failure says in this run (LearnerView.errors).
    _errors: str = attrs.field(default="all", repr=False)
    # The chance that an open candidate is not a precondition (see learned_odds).
    _open_odds: float = attrs.field(default=_OPEN_ODDS, repr=False)
    # Whether the world never resets in this run (LearnerView.resets).
    _online: bool = attrs.field(default=False, repr=False)
    # This proposal seeks no success of a grounding that binds two parameters to one object
    # (see distinct_objects).
    _distinct: bool = attrs.field(default=False, repr=False)

    # NOTE: the compiled model is a cache; the run state is pickled after every iteration, so
    # it is left out and rebuilt on the first proposal after a resume.
    def __getstate__(self) -> dict:
        return saved_state(self, leave_out=("_model", "_scored", "_probe_planner"))

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)
        # Older run states kept these literals as text.
        if self._implied is not None:
            self._implied = {name: list(map(as_literal, found))
                             for name, found in self._implied.items()}
        if self._tried_under is not None:
            self._tried_under = with_literal_keys(self._tried_under)

    def time_limits_hit(self) -> dict[str, int]:
        """How often the schedule's solver stopped at its safety net of seconds."""
        return {"explore_schedule_seconds": self._limits_hit.get("seconds", 0)}

    def _limit_hit(self, limit: str) -> None:
        self._limits_hit[limit] = self._limits_hit.get(limit, 0) + 1
        log.info("explore_schedule_limit", limit=limit)

    def _left_out(self) -> dict[str, list[Literal]] | None:
        """The open literals the search leaves out: lean's proven implied, and those no
        execution can decide."""
        if not self._undecidable:
            return self._implied
        merged = {name: set(found) for name, found in (self._implied or {}).items()}
        for name, found in self._undecidable.items():
            merged.setdefault(name, set()).update(found)
        return {name: sorted(found, key=str) for name, found in merged.items()}

    def _prove_undecidable(self, view: LearnerView, statuses) -> bool:
        """Without reasons, where the search finds nothing: prove which open preconditions
        hold wherever the confirmed ones do, and which clauses' options agree wherever the
        action can apply, without listing the states
        (:func:`~psalm_core.reach.implied_by_invariants`,
        :func:`~psalm_core.reach.agreeing_by_invariants`). No execution can decide them, so
        none is worth a probe. Whether it proved any not left out before."""
        if self._errors != "none" or statuses == self._undecidable_under:
            return False
        self._undecidable_under = statuses
        books = books_of(view.skeleton, statuses, sets=True)
        found = {name: set(lits) for name, lits in
                 implied_by_invariants(view.skeleton, view.task, books).items()}
        # The options of clauses that agree wherever the action can apply: a success there
        # holds them all, and a failure says nothing.
        for name, agreeing in agreeing_by_invariants(view.skeleton, view.task, books).items():
            book = books[name]
            sets = [options - book.pre_ruled_out for options in book.pre_pending]
            found.setdefault(name, set()).update(
                option for options in agreeing for option in options
                if all(other in agreeing for other in sets if option in other))
        new = {name: sorted(lits | set(self._undecidable.get(name, ())), key=str)
               for name, lits in found.items()}
        if all(set(lits) <= set(self._undecidable.get(name, ())) for name, lits in new.items()):
            return False
        self._undecidable.update(new)
        log.info("explore_undecidable", literals=sum(map(len, self._undecidable.values())))
        return True

    @property
    def _leaning(self) -> bool:
        return self.lean and self._implied is None

    def propose(self, view: LearnerView, rng: random.Random, count: int) -> list[Trajectory]:
        if self._model is None:
            self._model = _Model(view.index)
        model = self._model
        if frozenset(view.task.init) != model.start:
            model.start_from(frozenset(view.task.init))
        self._errors = view.errors
        self._online = view.resets == "never"
        statuses = view_statuses(view)
        model.load(statuses)
        model.exclude(self._left_out())
        self._open_odds = _settled_odds(statuses) if self.learned_odds else _OPEN_ODDS
        if statuses != self._tried_under:
            self._tried, self._tried_under = set(), statuses
        self._distinct = self.distinct_objects
        actions = self._proposal(view, statuses, model, rng)
        if not actions and self._distinct:
            # Nothing is left to try with distinct objects: with any.
            self._distinct = False
            actions = self._proposal(view, statuses, model, rng)
        if not actions:
            return []
        self._tried.add(actions)
        return [Trajectory(actions, source=SOURCE)]

    def _proposal(self, view: LearnerView, statuses, model: _Model, rng: random.Random
                  ) -> tuple[GroundAction, ...]:
        actions = self._scheduled(model, goal_needed=not view.goal_seen)
        if actions is None:
            actions = tuple(self._trajectory(model, rng, deep=not self._deep_failed))
        if not actions and self.lean and self._implied is None:
            # Lean has nothing left to try. What is still open is either proven implied, and
            # stays open, or it is settled now as explore would have settled it.
            # Positive candidates are settled whatever the proof says: one implied on this
            # task can be needed on another (storage's (available ?h) with one crate).
            self._implied = {name: sorted((lit for lit in found if not lit.positive), key=str)
                             for name, found in implied_by_confirmed(
                                 view.skeleton, view.task,
                                 books_of(view.skeleton, statuses)).items()}
            log.info("explore_lean_cleanup",
                     implied=sum(len(v) for v in self._implied.values()))
            model.exclude(self._left_out())
            actions = tuple(self._trajectory(model, rng))
        actions = self._untried(actions)
        if not actions and self._prove_undecidable(view, statuses):
            model.exclude(self._left_out())
            actions = self._untried(tuple(self._trajectory(model, rng,
                                                           deep=not self._deep_failed)))
        if not actions:
            actions = self._planned(view, statuses)
        if not actions and self._deep_failed:
            actions = self._untried(tuple(self._trajectory(model, rng)))
        if (not actions and self.last_resort > 1 and statuses != self._wide_failed_under
                and not all(s.succeeded for s in model.order)):
            # Else the run stops with an action that never succeeded: search once more,
            # wider (barman's pour-shaker-to-shot, after a shake nine steps in), once
            # under the same statuses.
            actions = self._untried(tuple(self._trajectory(model, rng,
                                                           widen=self.last_resort)))
            if not actions:
                self._wide_failed_under = statuses
        return actions

    def _untried(self, actions: tuple[GroundAction, ...]) -> tuple[GroundAction, ...]:
        """``actions``, or none where they were proposed already under these statuses."""
        if actions and actions in self._tried:
            log.info("explore_repeats_itself", length=len(actions), last=str(actions[-1]))
            return ()
        return actions

    # ---------------------------------------------------------------- planned probes

    def _planned(self, view: LearnerView, statuses) -> tuple[GroundAction, ...]:
        """Where no search finds a probe: a plan to one from the run's planner (see
        :mod:`.planned`), over the cautious hypothesis first and the confirmed preconditions
        alone if that has none."""
        if view.planner is None or self.planned_probes <= 0:
            return ()
        knowledge = _knowledge(statuses, self._left_out(), self._model)
        if not any(questions(view.skeleton.action(name), known)
                   for name, known in knowledge.items()):
            return ()
        # Any plan will do: no optimal search (A* with LM-cut took 10 GB on an mprime probe).
        if self._probe_planner is None:
            self._probe_planner = (view.planner.satisficing()
                                   if isinstance(view.planner, OffersSatisficing)
                                   else view.planner)
        planner = self._probe_planner
        # Questions the initial state answers are the search's; they come last. Without
        # reasons, where no plan reaches a choice of options of the clauses, the planner
        # chooses them (its choice is no simplest explanation: last).
        passes = [(True, True, False), (False, True, False), (True, False, False),
                  (False, False, False)]
        if self._errors == "none":
            passes.append((False, False, True))
        for cautious, deep_only, chained in passes:
            skipped: set[str] = set()
            for _ in range(_PLANNED_ROUNDS):
                domain, task, targets = probe_task(view.skeleton, view.task, knowledge,
                                                   cautious, skip=skipped, deep_only=deep_only,
                                                   reasons=self._errors,
                                                   distinct=self._distinct, chained=chained,
                                                   most_clauses=self.planned_clauses)
                if not targets:
                    break
                groundings = len(GroundingIndex.build(domain, task))
                if groundings > self.planned_groundings:
                    log.info("explore_planned_probe_too_large", groundings=groundings)
                    break
                result = planner.plan(domain, task, view.planner_time_limit)
                if not result.plan:
                    break
                actions = probe_plan(view.skeleton, view.task, targets, result.plan)
                if actions is None:
                    break
                if actions not in self._tried and not fails_for_nothing(
                        view.skeleton, view.task, knowledge, actions, self._errors):
                    log.info("explore_planned_probe", steps=len(actions), cautious=cautious,
                             probe=str(actions[-1]))
                    return actions
                # Tried already under these statuses, or a step of it would fail and say
                # nothing (a step's clause may have every option false): plan for the others.
                skipped.add(targets[result.plan[-1].name].question)
        return ()

    # ---------------------------------------------------------------- schedule

    def _scheduled(self, model: _Model, goal_needed: bool) -> tuple[GroundAction, ...] | None:
        """The first execution of the cheapest schedule for what is still open (see
        ``schedule_states``), or None where that does not apply or finds nothing."""
        if self.schedule_states <= 0 or self._schedule_too_big >= _SCHEDULE_ATTEMPTS:
            return None
        confirmed = sum((s.cp | s.cn).bit_count() for s in model.order)
        if confirmed <= self._schedule_confirmed:
            return None
        if sum(not s.known for s in model.order) > self.schedule_unknown:
            return None
        masks = {s.name: (s.op & ~s.xp, s.on & ~s.xn) for s in model.order}
        if not any(op | on for op, on in masks.values()) and all(s.known for s in model.order):
            return None  # only the goal is left: the planner's part
        graph = self._schedule_graph(model, masks)
        if graph is None:
            self._schedule_later(confirmed)
            log.info("explore_schedule_too_big", confirmed=confirmed)
            return None
        states, successes, endings = graph
        goal_states = ({i for i, state in enumerate(states) if model.goal <= state}
                       if goal_needed else None)
        # A reset is free only where the world resets.
        endings = prune_endings(endings, resets=not self._online)
        limits_before = sum(self._limits_hit.values())
        schedule = None
        # Short executions first (the program grows with their length); longer ones only where
        # none is found or one of them is as long as allowed. Where the goal is out of reach
        # within them, the search below goes on (settling the rest without the goal instead
        # gave tyreworld 108 steps against 112, but storage's tasks 1-8 seven more).
        # Online the schedule is one walk: what an execution leaves is where the next starts.
        for longest in sorted({min(8, self.schedule_longest), self.schedule_longest}):
            found = cheapest_schedule(successes, endings, goal_states, longest,
                                      doubt=self.schedule_doubt, node_limit=_SCHEDULE_NODES,
                                      column_limit=self.schedule_columns or None,
                                      time_limit=_SCHEDULE_SECONDS, on_limit=self._limit_hit,
                                      walk=self._online)
            if found is not None:
                schedule = found
                if (found.steps < longest if self._online
                        else all(len(e.labels) < longest for e in found.executions)):
                    break
        if sum(self._limits_hit.values()) > limits_before:  # as costly as a graph too big
            self._schedule_later(confirmed)
        if schedule is None or not schedule.executions:
            return None
        # The execution that settles most goes first; what it shows may change the rest.
        # Online, the executions run in the walk's order.
        first = (schedule.executions[0] if self._online else
                 max(schedule.executions, key=lambda e: (len(e.settles), -len(e.labels))))
        log.info("explore_schedule", steps=schedule.steps,
                 executions=len(schedule.executions), proposed=len(first.labels))
        return tuple(GroundAction(name, model.schemas[name].args(g))
                     for name, g in first.labels)

    def _schedule_later(self, confirmed: int) -> None:
        """Not again before more than ``confirmed`` preconditions are confirmed."""
        self._schedule_too_big += 1
        self._schedule_confirmed = confirmed

    def _schedule_graph(self, model: _Model, masks):
        """The states the hypothesis reaches from the initial one, the steps that may succeed
        between them, and the steps that end an execution (see ``schedule_states``); None
        when that is more than the bounds allow."""
        index, states = {model.init: 0}, [model.init]
        successes: list[Step] = []
        endings: list[Step] = []
        groundings = sum(s.count for s in model.order)
        if groundings > _SCHEDULE_WORK:
            return None
        leaning = self._leaning
        # Without every reason, a step that must fail (on a confirmed precondition or a known
        # clause) teaches nothing: it is no step of the program.
        reported = self._errors == "all"
        online = self._online
        distinct = self._distinct

        def told(s: _Schema, g: int, op: int, truth: int, false_open: int) -> int:
            """What a failure of ``g`` settles with every reason (lean counts the positive
            candidates only for it, as the search does)."""
            return (op & ~truth if leaning else false_open) & s.unique(g)

        def failing(tail: int, s: _Schema, g: int, mask: int) -> Step:
            """Online, a failure of ``g`` in state ``tail`` that settles ``mask``."""
            return Step(tail, (s.name, g), frozenset((s.name, i) for i in _indices(mask)),
                        tail, fails=True)

        # A first success shows the effects where the grounding keeps the candidates apart
        # as far as any grounding can (``(go r1 r1)`` shows nothing of ``(at ?from)``).
        widest = {s.name: max((s.unique(g).bit_count() for g in range(s.count)),
                              default=0) for s in model.order if not s.known}
        for state in states:  # grows while it is read: breadth first
            if len(states) * groundings > _SCHEDULE_WORK:
                return None
            tail = index[state]
            for s in model.order:
                op, on = masks[s.name]
                watched = _indices(op | on | s.cp | s.cn)
                for g in range(s.count):
                    truth = s.truth(g, state, watched)
                    false_open = op & ~truth | on & truth
                    if s.cp & ~truth or s.cn & truth or s.fails_either(truth):  # must fail
                        if not reported:
                            continue  # a failure that says no more than a known one would
                        decided = told(s, g, op, truth, false_open)
                        if decided:
                            if online:  # the world stays where it is
                                successes.append(failing(tail, s, g, decided))
                            else:
                                endings.append(Step(tail, (s.name, g), frozenset(
                                    (s.name, i) for i in _indices(decided))))
                        continue
                    if distinct and s.collapsed(g):
                        continue
                    settles = {(s.name, i) for i in _indices(false_open)}
                    if not s.known:
                        # Counted even where it may fail (a failure reports preconditions
                        # instead): counting it only where it cannot fail cost steps on
                        # grippers and storage (16 and 22 against 15 and 20).
                        if (s.ambiguous & s.unique(g) if s.ambiguous
                                else s.unique(g).bit_count() == widest[s.name]):
                            settles.add((s.name, "effects"))
                        if settles:
                            endings.append(Step(tail, (s.name, g), frozenset(settles)))
                        continue
                    adds, deletes = s.ground_effects(g)
                    head = (state - deletes) | adds
                    if head == state and not settles:
                        continue
                    if head not in index:
                        if len(states) >= self.schedule_states:
                            return None
                        index[head] = len(states)
                        states.append(head)
                    successes.append(Step(tail, (s.name, g), frozenset(settles), index[head],
                                          uncertain=bool(false_open)))
                    if online and false_open:
                        # Online it may fail as well, and then the world stays where it is:
                        # the walk may go on either way, settling what the failure would.
                        # Without every reason only a lone candidate is confirmed.
                        failed = told(s, g, op, truth, false_open) if reported else (
                            false_open & s.unique(g) if false_open.bit_count() == 1 else 0)
                        if failed:
                            successes.append(failing(tail, s, g, failed))
        return states, successes, endings

    # ------------------------------------------------------------------ search

    def _trajectory(self, model: _Model, rng: random.Random, deep: bool = True,
                    widen: int = 1) -> list[GroundAction]:
        masks = {s.name: (s.op & ~s.xp, s.on & ~s.xn) for s in model.order}
        state, unknown = model.init, frozenset()
        plan: list[GroundAction] = []
        tried: set[str] = set()  # actions whose effects this trajectory will reveal
        speculations = 0
        while len(plan) < self.max_length:
            found = self._search(model, masks, state, unknown, tried, rng,
                                 self.max_length - len(plan))
            if found is None and not plan and deep and self.deep_states > self.max_states:
                # Nothing within the usual bounds: look further, for the nearest state with
                # anything to settle (deep in barman: a shaker must be filled first).
                found = self._search(model, masks, state, unknown, tried, rng,
                                     self.max_length, depth=self.max_length - 1,
                                     states=self.deep_states * widen, first=True,
                                     work=self.deep_work * widen)
                if found is None:
                    # Blind search is then no better than the planner: ask that first.
                    self._deep_failed = True
            if found is None:
                break
            path, probe = found
            schema = model.schemas[probe.schema]
            for name, g, _, _ in path:
                plan.append(GroundAction(name, model.schemas[name].args(g)))
            if path:
                state, unknown = path[-1][2], path[-1][3]
            plan.append(GroundAction(schema.name, schema.args(probe.grounding)))
            if probe.terminal:
                break
            # The rest assumes the probe succeeds: its false open literals are then ruled out.
            op, on = masks[schema.name]
            known = ~probe.unknown
            masks[schema.name] = (op & (probe.truth | probe.unknown),
                                  on & ~(probe.truth & known))
            if not schema.known:
                tried.add(schema.name)
            if schema.effects is None:
                # Its effects are unknown, but they can only touch atoms over its arguments
                # and the constants: the rest of the state is still known.
                tried.add(schema.name)
                speculations += 1
                if speculations > self.speculate:
                    break
                unknown = unknown | model.touchable(schema.args(probe.grounding))
            else:
                adds, deletes = schema.ground_effects(probe.grounding)
                state = (state - deletes) | adds
                unknown = unknown - adds - deletes
        return plan

    def _search(self, model: _Model, masks, start: frozenset[int], unknown: frozenset[int],
                tried: set[str], rng: random.Random, room: int, depth: int | None = None,
                states: int | None = None, first: bool = False, work: int | None = None):
        max_depth = self.max_depth if depth is None else depth
        max_states = self.max_states if states is None else states
        skip = self.max_depth if first else -1  # depths the usual search has looked at
        best: _Probe | None = None
        best_value = 0.0
        best_path: list = []
        ceiling = self._ceiling(model, masks, tried)
        if ceiling <= 0:
            return None
        seen = {(start, unknown)}
        queue = deque([(start, unknown, [])])
        expanded = 0
        self._scored = 0
        while queue:
            state, unsure, path = queue.popleft()
            depth = len(path)
            if best is not None and ceiling / (depth + 1) <= best_value:
                break
            if self._scored > (self.search_work if best is not None
                               else (work or self.deep_work) if first else self.usual_work):
                log.debug("explore_search_work_spent", scored=self._scored, depth=depth,
                          found=best is not None)
                break
            if depth > skip and (not first or self._worth_probing(model, masks, state)):
                probe = self._best_probe(model, masks, state, unsure, tried, rng,
                                         beat=best_value, depth=depth)
                if probe is not None and probe.score / (depth + 1) > best_value:
                    best, best_value, best_path = probe, probe.score / (depth + 1), path
                    if first:
                        break
            expanded += 1
            if depth >= max_depth or depth + 2 > room or expanded >= max_states:
                continue
            for name, g, nxt, nxt_unsure in self._safe_steps(model, masks, state, unsure):
                if (nxt, nxt_unsure) not in seen:
                    seen.add((nxt, nxt_unsure))
                    queue.append((nxt, nxt_unsure, [*path, (name, g, nxt, nxt_unsure)]))
        if best is None:
            return None
        return best_path, best

    @property
    def _info_cap(self) -> float:
        """What a probe can score for the open candidates it makes false, at most, beyond
        one each. With every reason, nothing more; with fewer, a success (odds ``1/2^k``)
        scores at most ``k/2^k <= 1/2`` for ``k`` of them and a failure at most 1 (see
        :meth:`_best_probe`)."""
        return math.inf if self._errors == "all" else _REASONLESS_CAP

    def _ceiling(self, model: _Model, masks, tried: set[str]) -> float:
        """No probe can score more than this."""
        top = 0.0
        for s in model.order:
            op, on = masks[s.name]
            score = min(op.bit_count() + on.bit_count(), self._info_cap)
            if not s.known and s.name not in tried:
                score += self.effect_bonus
            top = max(top, score)
        return top

    def _safe_steps(self, model: _Model, masks, state: frozenset[int],
                    unknown: frozenset[int]):
        for s in model.order:
            if s.effects is None:
                continue
            op, on = masks[s.name]
            if s.known:
                required, forbidden = s.cp | op, s.cn | on
            else:  # predicted: where the confirmed and the predicted preconditions hold
                required, forbidden = s.cp | s.hp, s.cn | s.hn
            looked_at, applicable = s.steps(required, forbidden, state)
            self._scored += looked_at
            for g, adds, deletes, need, avoid in applicable:
                if self._distinct and s.collapsed(g):
                    continue
                if unknown and not (unknown.isdisjoint(need) and unknown.isdisjoint(avoid)):
                    continue  # it depends on an atom whose value is not known
                yield (s.name, g, (state - deletes) | adds,
                       (unknown - adds - deletes) if unknown else unknown)

    def _worth_probing(self, model: _Model, masks, state: frozenset[int]) -> bool:
        """A cheap test before scoring: some open candidate can be false in ``state`` (or an
        action whose effects are unknown may succeed there)."""
        for s in model.order:
            op, on = masks[s.name]
            if not s.known and s.cp and s.has_trigger(s.cp, state):
                return True
            if on:
                if not self._leaning:
                    if s.matches_any(on, state):
                        return True
                else:  # lean: a negative counts only where the action may succeed
                    for atom in state:
                        for g in s.negative_hits(on, atom):
                            need, avoid = s.condition(g, s.cp, s.cn)
                            if need <= state and avoid.isdisjoint(state):
                                return True
            for i in _indices(op):
                if s.holding(i, state) < s.count:
                    return True
        return False

    def _probe_pool(self, s: _Schema, op: int, on: int, state: frozenset[int],
                    unknown: frozenset[int], rng: random.Random) -> set[int]:
        """Groundings worth scoring in ``state``: those that may succeed (their trigger atom
        holds, or its value is unknown), those that make an open negative candidate false (its
        atom holds: found through the index), and a random sample when an open positive
        candidate can be false."""
        count = s.count
        base = s.pool_base(op, on, state, unknown)
        drawn: list[int] | range = []
        if base.need_sample:
            if count <= self.probe_samples:
                drawn = range(count)
            elif count <= _STRIDE_LIMIT:
                offset = rng.randrange(count)
                drawn = [(offset + k * 7919) % count for k in range(self.probe_samples)]
            else:
                drawn = [rng.randrange(count) for _ in range(self.probe_samples)]
        limit = 4 * self.probe_samples
        if len(base.members) <= limit:
            pool = set(base.met)
            pool.update(drawn)
            if len(pool) <= limit:
                return pool
            population = sorted(pool)
        else:
            members = base.members
            extra = {g for g in drawn if g not in members}
            ordered = base.ordered()
            population = sorted([*ordered, *extra]) if extra else ordered
        # Many groundings may succeed here: score a random share of them.
        return set(_sample(rng, population, limit))

    def _best_probe(self, model: _Model, masks, state: frozenset[int],
                    unknown: frozenset[int], tried: set[str], rng: random.Random,
                    beat: float = 0.0, depth: int = 0) -> _Probe | None:
        """The best probe in ``state``: the first of the highest (score, plus a quarter if the
        trajectory can go on after it; whether its success meets the goal). The search takes
        it only if its score over ``depth + 1`` beats ``beat``; groundings that cannot are not
        scored, and where the best would not, what is returned is not taken either."""
        best: _Probe | None = None
        best_key = (0.0, 0.0)
        leaning = self._leaning
        reasons = self._errors
        use_clauses = self.clause_odds and reasons != "all"
        parsimony = self.clause_parsimony if reasons != "all" else 0.0
        chance = self._open_odds
        cap = self._info_cap
        weight = max(1.0, self.terminal_weight)
        share = depth + 1
        distinct = self._distinct

        def beaten(bound: float) -> bool:
            return best is not None and bound * weight + 0.25 < best_key[0]

        def hopeless(bound: float) -> bool:
            # ``bound`` is at least the probe's score, so its key is at most bound + 0.25.
            return beaten(bound) or (bound * weight + 0.25) / share <= beat

        for s in model.order:
            op, on = masks[s.name]
            if not (op or on) and s.known:
                continue
            bound = min((op | on).bit_count(), cap) + (0.0 if s.known else self.effect_bonus)
            if beaten(bound) and not s.numbered:
                continue  # none of its groundings can beat the best probe
            pool = self._probe_pool(s, op, on, state, unknown, rng)
            self._scored += len(pool)
            if hopeless(bound) or not self._may_score(s, op, on, state, unknown, tried):
                # None can, nor beat what the search has: not scored, but drawn and counted
                # all the same, so that what follows is what it was when they were scored.
                if s.numbered:
                    s.number_atoms(pool)
                continue
            indices = _indices(op | on | s.cp | s.cn | s.hp | s.hn)
            true_of = s.truth_reader(state, indices)
            unsure_of = s.truth_reader(unknown, indices) if unknown else None
            open_positives, open_negatives = op, on
            bonus = self.effect_bonus if not s.known else 0.0
            for g in pool:
                truth = true_of(g)
                # What it can score at most, whether it may succeed or not: where even that
                # cannot beat the best, nothing below could (as hopeless() says, inlined).
                decided = ((open_positives & ~truth).bit_count()
                           + (open_negatives & truth).bit_count())
                top = ((decided if decided < cap else cap) + bonus) * weight + 0.25
                if (best is not None and top < best_key[0]) or top / share <= beat:
                    continue
                unsure = unsure_of(g) if unknown else 0
                may_succeed = not ((s.cp & ~truth | s.cn & truth) & ~unsure
                                   or s.fails_either(truth, unsure))
                if unsure & (op | on | s.cp | s.cn) and may_succeed and s.effects is not None:
                    continue  # its outcome, and the state after it, are not known
                if reasons != "all" and not may_succeed:
                    # It fails on a confirmed precondition: with no reasons that teaches
                    # nothing, and the first reason given is most often that one.
                    continue
                # Online, a success that binds two parameters to one object is a risk, not a
                # gain: only what its failure would settle counts.
                risky = distinct and may_succeed and s.collapsed(g)
                if risky and reasons == "all":
                    continue
                # A probe that must fail decides the candidates false in its state; lean
                # counts only the positive ones for it (see the class docstring).
                negatives = on if may_succeed or not leaning else 0
                decided = (op & ~truth).bit_count() + (negatives & truth).bit_count()
                if hopeless((decided if decided < cap else cap)
                            + (self.effect_bonus if not s.known else 0.0)):
                    continue  # it cannot beat the best one, whatever it shares
                # Preconditions more than the failures seen need if this probe may succeed.
                extra = s.extra_cover(truth, unsure) if parsimony and s.either else 0
                unique = s.unique(g) & ~unsure
                falsified = op & ~truth
                shared = falsified & ~unique
                if shared and not may_succeed:
                    falsified &= ~s.surely_reported(g, truth, unsure, shared)
                info = ((falsified & unique).bit_count()
                        + (negatives & truth & unique).bit_count()
                        + 0.25 * ((falsified & ~unique & ~unsure).bit_count()
                                  + (negatives & truth & ~unique & ~unsure).bit_count()))
                if reasons != "all":
                    # A failure settles one candidate only: the one it reports ("first"), or
                    # the only one false ("none"); a success rules out every one. (It may
                    # succeed, so ``falsified`` is every open positive false: ``decided``
                    # counts them as above.)
                    succeeds = chance ** decided
                    if use_clauses and s.either:
                        succeeds *= s.clause_odds(truth, unsure, chance)
                    if extra:
                        succeeds *= parsimony ** extra
                    if reasons == "first" or decided == 1:
                        one = 1.0
                    else:
                        one = self.clause_weight ** (decided - 1) if decided else 0.0
                    info = (0.0 if risky else info * succeeds) + (1.0 - succeeds) * one
                score = float(info)
                if not s.known and may_succeed and s.name not in tried and not risky:
                    # The bonus is earned only if the probe succeeds: each open positive
                    # candidate it makes false is taken as a precondition by even odds.
                    doubted = op & ~truth & ~unsure
                    if s.hp or s.hn:  # a model's prediction says which are preconditions
                        odds = (_PREDICTED_ODDS ** (doubted & s.hp).bit_count()
                                * _UNPREDICTED_ODDS ** (doubted & ~s.hp).bit_count())
                    else:
                        odds = chance ** doubted.bit_count()
                    if use_clauses and s.either:
                        odds *= s.clause_odds(truth, unsure, chance)
                    if extra:
                        odds *= parsimony ** extra
                    if s.ambiguous:
                        if s.ambiguous & unique:
                            score += self.effect_bonus * odds
                    else:
                        # A first success shows most where no two candidates share a ground
                        # atom (``move`` from a room to itself shows nothing of ``at-robby``).
                        spread = s.unique(g).bit_count() / max(1, len(s.atoms))
                        score += self.effect_bonus * (1 + spread) / 2 * odds
                if score <= 0:
                    continue
                if s.effects is not None and not s.known:
                    # Predicted effects: go on only where the predicted preconditions hold.
                    terminal = not may_succeed or bool((s.hp & ~truth | s.hn & truth)
                                                       | unsure & (s.hp | s.hn))
                else:
                    terminal = not may_succeed or risky or (s.effects is None and (
                        s.name in tried or self.speculate <= 0))
                # Prefer probes after which the trajectory can go on: a terminal one ends it,
                # and the next trajectory pays its prefix again.
                if terminal:
                    score *= self.terminal_weight
                # Between probes worth as much, one whose success would meet the goal: an
                # execution that passes through the goal spares the run its final plan.
                primary = score + (0.0 if terminal else 0.25)
                if best is not None and primary < best_key[0]:
                    continue  # the tie-break below cannot make up for it
                goal = 0.0
                if not terminal and not unsure & (s.cp | s.cn):
                    goal = self._completes_goal(model, s, g, state)
                key = (primary, goal)
                if best is None or key > best_key:
                    best_key = key
                    best = _Probe(score, s.name, g, terminal, truth, unsure)
        return best

    def _may_score(self, s: _Schema, op: int, on: int, state: frozenset[int],
                   unknown: frozenset[int], tried: set[str]) -> bool:
        """Some grounding of ``s`` may score above 0 in ``state``: an open positive candidate
        false, an open negative one true, or a first success possible (its confirmed
        preconditions true or unknown)."""
        if on and s.matches_any(on, state):
            return True
        if s.pool_base(op, on, state, unknown).need_sample:
            return True
        if s.known or s.name in tried:
            return False
        return not s.cp or bool(s.join(s.cp, state | unknown if unknown else state))

    @staticmethod
    def _completes_goal(model: _Model, s: _Schema, g: int, state: frozenset[int]) -> float:
        """1 if the probe's success meets the goal, 0.5 if it may (its effects are not known
        but can touch every goal atom still missing), else 0."""
        missing = model.goal - state
        if not missing:
            return 0.0
        if s.effects is not None:
            adds, deletes = s.ground_effects(g)
            return float(model.goal <= (state - deletes) | adds)
        return 0.5 * (missing <= model.touchable(s.args(g)))


def build_explore(context, **params: object) -> ExploreSampler:
    from psalm_core.config import check_parameters

    check_parameters("sampler 'explore'", params,
                     [a.name for a in attrs.fields(ExploreSampler) if not a.name.startswith("_")])
    # Online, a failure costs one step: there the odds are read off what is settled.
    params.setdefault("learned_odds", context.resets == "never" and context.errors != "all")
    params.setdefault("distinct_objects", context.resets == "never")
    params.setdefault("clause_parsimony", 0.25 if context.resets == "never" else 0.0)
    params.setdefault("clause_odds", context.resets != "never" and context.errors == "none")
    return ExploreSampler(**params)
