"""The learned domain beside the true one, per action and literal.

As in :mod:`psalm_core.compare`, parameters are matched by position: the learned action's
variables are renamed to the true action's before literals are compared.
"""

from __future__ import annotations

import attrs

from psalm_core.types import ActionSchema, Domain, Literal

KIND_NAMES = {"pre": "preconditions", "eff": "effects"}


@attrs.frozen
class LiteralMark:
    text: str
    status: str  # "match", "missed" (true, not learned), "extra" (learned, not true), "learned"
    belief: float | None  # the memory's final belief; None when never predicted


@attrs.frozen
class ActionComparison:
    name: str
    signature: str
    learned: dict[str, tuple[LiteralMark, ...]]  # by kind
    true: dict[str, tuple[LiteralMark, ...]] | None  # None without a true domain

    def count(self, status: str) -> int:
        columns = [self.learned] + ([self.true] if self.true else [])
        return sum(mark.status == status for column in columns for marks in column.values()
                   for mark in marks)


def _parts(schema: ActionSchema) -> dict[str, frozenset[Literal]]:
    return {"pre": schema.semantics.preconditions, "eff": schema.semantics.effects}


def _sorted(literals) -> list[Literal]:
    return sorted(literals, key=lambda lit: (lit.atom, not lit.positive))


def compare_actions(learned: Domain, true: Domain | None,
                    beliefs: dict) -> list[ActionComparison]:
    """One comparison per action of the learned domain (the true domain's order when known).

    :param beliefs: the last log record's beliefs, ``{action: {kind: {literal: p}}}``.
    """
    comparisons = []
    for schema in learned.actions:
        belief = beliefs.get(schema.name, {})
        reference = None
        if true is not None:
            reference = next((a for a in true.actions if a.name == schema.name), None)
        if reference is None:
            marks = {kind: tuple(LiteralMark(str(lit), "learned",
                                             belief.get(kind, {}).get(str(lit)))
                                 for lit in _sorted(lits))
                     for kind, lits in _parts(schema).items()}
            comparisons.append(ActionComparison(schema.name, schema.signature(), marks, None))
            continue
        to_true = {got.name: want.name for want, got in zip(reference.parameters,
                                                            schema.parameters)}
        to_learned = {want: got for got, want in to_true.items()}
        learned_marks, true_marks = {}, {}
        for kind, literals in _parts(schema).items():
            true_literals = _parts(reference)[kind]
            kind_beliefs = belief.get(kind, {})
            learned_marks[kind] = tuple(
                LiteralMark(str(lit), "match" if lit.substitute(to_true) in true_literals
                            else "extra", kind_beliefs.get(str(lit)))
                for lit in _sorted(literals))
            renamed = {lit.substitute(to_true) for lit in literals}
            true_marks[kind] = tuple(
                LiteralMark(str(lit), "match" if lit in renamed else "missed",
                            kind_beliefs.get(str(lit.substitute(to_learned))))
                for lit in _sorted(true_literals))
        comparisons.append(ActionComparison(schema.name, reference.signature(), learned_marks,
                                            true_marks))
    if true is not None:
        order = {a.name: i for i, a in enumerate(true.actions)}
        comparisons.sort(key=lambda c: order.get(c.name, len(order)))
    return comparisons
