"""One lifting of each ambiguous report, for the learned domain.

Where every execution of a task grounds two candidates to the same fact, the task cannot
tell which of them is the precondition or the effect (tpp with two levels: ``(loaded ?g ?t
?l1)`` and ``(loaded ?g ?t ?l3)`` are one fact whenever ``load`` succeeds). One of them is
certain, so a learned domain without either has an action that changes nothing, or one that
applies where it fails. The learned domain takes one, by rules that hold in most STRIPS
domains:

- a deleted fact is one the action requires: ``(not (loaded ?g ?t ?l2))`` rather than
  ``(not (loaded ?g ?t ?l4))`` where ``(loaded ?g ?t ?l2)`` is a precondition;
- an added fact of a predicate the action also deletes takes the argument that a
  precondition relates to the deleted one: ``(loaded ?g ?t ?l1)``, through ``(next ?l2
  ?l1)``; it is not a fact the action requires already (adding it would change nothing);
- otherwise one that names no argument twice (``(on ?bm ?bf)`` rather than ``(on ?bm
  ?bm)``), then the arguments in the order of the action's parameters, which by convention name
  what an action takes from before what it gives to: a precondition or deletion on the
  first, ``(connected ?from ?to)`` rather than ``(connected ?to ?from)``, an addition on the
  last, ``(visited ?to)`` rather than ``(visited ?from)``.

The run's summary still lists every such literal as undecided, with its proof.
"""

from __future__ import annotations

from collections.abc import Iterable

from psalm_core.types import ActionSchema, Literal


def _variables(literal: Literal) -> set[str]:
    return {a for a in literal.atom.args if a.startswith("?")}


def _in_parameter_order(schema: ActionSchema, added: frozenset[Literal] = frozenset()):
    rank = {v: i for i, v in enumerate(schema.variables)}

    def key(literal: Literal) -> tuple:
        # An addition: its latest parameter first, as (visited ?to) comes before (visited ?from).
        sign = -1 if literal.positive and literal in added else 1
        args = literal.atom.args
        return (len(args) - len(set(args)),
                tuple(sign * rank.get(a, len(rank)) for a in args), str(literal))

    return key


def _related(first: str, second: str, preconditions: Iterable[Literal]) -> bool:
    return any(lit.atom.predicate != "=" and {first, second} <= _variables(lit)
               for lit in preconditions)


def _effect_rank(literal: Literal, preconditions: set[Literal], effects: set[Literal]) -> int:
    required = Literal(literal.atom, True) in preconditions
    if not literal.positive:
        return 0 if required else 1
    if required:
        return 2
    for deleted in effects:
        if deleted.positive or deleted.atom.predicate != literal.atom.predicate:
            continue
        if any(a != b and _related(a, b, preconditions)
               for a, b in zip(literal.atom.args, deleted.atom.args)):
            return 0
    return 1


def _in_order(sets: Iterable[frozenset[Literal]]) -> list[frozenset[Literal]]:
    return sorted((s for s in sets if s), key=lambda s: sorted(str(x) for x in s))


def one_of_each(schema: ActionSchema, preconditions: set[Literal],
                ambiguous_preconditions: Iterable[frozenset[Literal]], effects: set[Literal],
                ambiguous_effects: Iterable[frozenset[Literal]]
                ) -> tuple[set[Literal], set[Literal]]:
    """The preconditions and effects with one literal added from each ambiguous set that has
    none of them yet (see the module docstring)."""
    order = _in_parameter_order(schema)
    pre = set(preconditions)
    for options in _in_order(ambiguous_preconditions):
        if not options & pre:
            pre.add(min(options, key=order))
    eff = set(effects)
    sets = _in_order(ambiguous_effects)
    order = _in_parameter_order(schema, frozenset(x for s in sets for x in s if x.positive))
    # Deletions first: an addition is told by the deletion it goes with.
    for options in [s for s in sets if not any(x.positive for x in s)] + \
            [s for s in sets if any(x.positive for x in s)]:
        if not options & eff:
            eff.add(min(options, key=lambda x: (_effect_rank(x, pre, eff), order(x))))
    return pre, eff
