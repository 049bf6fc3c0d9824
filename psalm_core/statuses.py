"""Typed statuses of candidate literals, and the book that settles them.

A memory such as ``settled`` knows, per action, which literals are confirmed, ruled out or still
open (a :class:`LiteralBook` per action), and says so through ``statuses()``, which the loop
puts in ``LearnerView.statuses``. For any other memory :func:`view_statuses` reads its belief
values by a stated rule.
"""

from __future__ import annotations

from collections.abc import Mapping

import attrs

from psalm_core.candidates import as_literal, literal_text, parse_literal
from psalm_core.components import LearnerView
from psalm_core.types import (
    ActionSchema,
    ActionStatuses,
    Literal,
    LiteralStatus,
    restore_state,
    saved_state,
)


def _status(belief: float) -> LiteralStatus:
    if belief >= 1.0:
        return LiteralStatus.CONFIRMED
    if belief > 0.0:
        return LiteralStatus.OPEN
    return LiteralStatus.RULED_OUT


def view_statuses(view: LearnerView) -> Mapping[str, ActionStatuses]:
    """The memory's statuses when it gives them, else its beliefs read by :func:`statuses_of`."""
    return view.statuses if view.statuses is not None else statuses_of(view.beliefs)


def with_literal_keys(statuses: Mapping[str, ActionStatuses]) -> dict[str, ActionStatuses]:
    """Statuses saved by an older psalm, which wrote literals as text, with Literal values."""
    def keyed(items):
        return None if items is None else {as_literal(k): v for k, v in items.items()}

    return {name: ActionStatuses(
        keyed(s.preconditions), keyed(s.effects),
        frozenset(map(as_literal, s.predicted_preconditions)),
        frozenset(map(as_literal, s.predicted_effects)),
        [frozenset(map(as_literal, options)) for options in s.ambiguous_preconditions])
        for name, s in statuses.items()}


def statuses_of(beliefs: Mapping[str, Mapping[str, Mapping[str, float]]]
                ) -> dict[str, ActionStatuses]:
    """Belief values read as statuses: 1 confirmed, between 0 and 1 open, 0 or absent ruled
    out, and effects unknown while none is listed."""
    found = {}
    for action, kinds in beliefs.items():
        eff = kinds.get("eff", {})
        found[action] = ActionStatuses(
            {parse_literal(text): _status(b) for text, b in kinds.get("pre", {}).items()},
            {parse_literal(text): _status(b) for text, b in eff.items()} if eff else None)
    return found


# ---------------------------------------------------------------------------- the settled book

_LITERAL_SETS = ("pre_universe", "eff_universe", "pre_confirmed", "pre_ruled_out",
                 "eff_confirmed", "eff_ruled_out")
_PENDING = ("pre_pending", "eff_pending")
# Older run states named two fields otherwise.
_RENAMED = {"universe": "pre_universe", "pending": "pre_pending"}


@attrs.define(getstate_setstate=False)
class LiteralBook:
    """What is settled of one action's candidate literals: the candidates (universe), those
    confirmed and those ruled out, of its preconditions and of its effects; the rest is open.

    ``pre_pending`` and ``eff_pending`` are reported facts and observed changes whose lifting
    is still ambiguous: of each set, one literal is a precondition (an effect). ``executed``
    says that the action has executed successfully: its effects are open only from then on.
    The ``settling`` generator and the ``settled`` memory keep one each; the proofs of
    :mod:`psalm_core.reach` read them.
    """

    schema: ActionSchema | None = None
    pre_universe: set[Literal] = attrs.field(factory=set)
    eff_universe: set[Literal] = attrs.field(factory=set)
    pre_confirmed: set[Literal] = attrs.field(factory=set)
    pre_ruled_out: set[Literal] = attrs.field(factory=set)
    eff_confirmed: set[Literal] = attrs.field(factory=set)
    eff_ruled_out: set[Literal] = attrs.field(factory=set)
    pre_pending: list[frozenset[Literal]] = attrs.field(factory=list)
    eff_pending: list[frozenset[Literal]] = attrs.field(factory=list)
    executed: bool = False
    _texts: dict = attrs.field(factory=dict, repr=False, eq=False)

    @property
    def succeeded(self) -> bool:
        return self.executed or bool(self.eff_confirmed or self.eff_ruled_out)

    def pre_open(self) -> set[Literal]:
        return self.pre_universe - self.pre_confirmed - self.pre_ruled_out

    def eff_open(self) -> set[Literal]:
        if not self.succeeded:
            return set(self.eff_universe)
        return self.eff_universe - self.eff_confirmed - self.eff_ruled_out

    @classmethod
    def of_statuses(cls, schema: ActionSchema, statuses: ActionStatuses) -> LiteralBook:
        """The book that ``statuses`` describe (a memory's, as samplers get them); its
        ambiguous sets are left out."""
        def having(items, *wanted: LiteralStatus) -> set[Literal]:
            return {literal for literal, st in (items or {}).items() if st in wanted}

        everything = (LiteralStatus.CONFIRMED, LiteralStatus.OPEN, LiteralStatus.RULED_OUT)
        return cls(schema,
                   pre_universe=having(statuses.preconditions, *everything),
                   eff_universe=having(statuses.effects, *everything),
                   pre_confirmed=having(statuses.preconditions, LiteralStatus.CONFIRMED),
                   pre_ruled_out=having(statuses.preconditions, LiteralStatus.RULED_OUT),
                   eff_confirmed=having(statuses.effects, LiteralStatus.CONFIRMED),
                   eff_ruled_out=having(statuses.effects, LiteralStatus.RULED_OUT),
                   executed=statuses.effects is not None)

    # NOTE: the run state is pickled after every iteration; literals pickle much faster as
    # their text than as attrs objects. The sets only grow, so their size tells whether the
    # text made last time is still good.
    def __getstate__(self) -> dict:
        state = saved_state(self, leave_out=("_texts",))
        for name in _LITERAL_SETS:
            cached = self._texts.get(name)
            if cached is None or cached[0] != len(state[name]):
                cached = self._texts[name] = (len(state[name]),
                                              [literal_text(x) for x in state[name]])
            state[name] = cached[1]
        for name in _PENDING:
            state[name] = [[literal_text(x) for x in options] for options in state[name]]
        return state

    def __setstate__(self, state: dict) -> None:
        converted = {}
        for name, value in state.items():
            name = _RENAMED.get(name, name)
            if name in _LITERAL_SETS:
                value = set(map(as_literal, value))
            elif name in _PENDING:
                value = [frozenset(map(as_literal, options)) for options in value]
            converted[name] = value
        restore_state(self, converted)
