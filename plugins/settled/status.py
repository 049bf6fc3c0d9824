"""Typed statuses of candidate literals: what a memory that settles literals tells a sampler.

A memory such as ``settled`` knows, per action, which literals are confirmed, ruled out or still
open; belief values cannot say that without a convention. Its ``beliefs()`` returns
:class:`StatusBeliefs`: the usual ``{action: {"pre"|"eff": {literal: belief}}}`` mapping for
logs and prompts, which also carries the typed statuses it was made from. A sampler reads them
with :func:`statuses_of`, which reads any other memory's beliefs by a stated rule instead.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping

import attrs


class LiteralStatus(enum.Enum):
    CONFIRMED = "confirmed"
    OPEN = "open"
    RULED_OUT = "ruled_out"


@attrs.frozen
class ActionStatuses:
    """The status of each candidate literal of one action, literals written as ``str(Literal)``.

    ``effects`` is None while the action has never executed successfully: nothing is known
    about its effects then, not even which candidates are open.
    """

    preconditions: Mapping[str, LiteralStatus] = attrs.field(factory=dict, converter=dict)
    effects: Mapping[str, LiteralStatus] | None = attrs.field(
        default=None, converter=attrs.converters.optional(dict))

    @property
    def effects_known(self) -> bool:
        """Every effect candidate is settled."""
        return self.effects is not None and LiteralStatus.OPEN not in self.effects.values()


class StatusBeliefs(dict):
    """Beliefs as a plain dict (logs, prompts, JSON), with the statuses they were made from."""

    def __init__(self, beliefs: Mapping, statuses: Mapping[str, ActionStatuses]) -> None:
        super().__init__(beliefs)
        self.statuses = dict(statuses)


def _status(belief: float) -> LiteralStatus:
    if belief >= 1.0:
        return LiteralStatus.CONFIRMED
    if belief > 0.0:
        return LiteralStatus.OPEN
    return LiteralStatus.RULED_OUT


def statuses_of(beliefs: Mapping[str, Mapping[str, Mapping[str, float]]]
                ) -> dict[str, ActionStatuses]:
    """The statuses that ``beliefs`` carries; for a memory that gives belief values only,
    these read as: 1 confirmed, between 0 and 1 open, 0 or absent ruled out, and effects
    unknown while none is listed."""
    carried = getattr(beliefs, "statuses", None)
    if carried is not None:
        return carried
    found = {}
    for action, kinds in beliefs.items():
        eff = kinds.get("eff", {})
        found[action] = ActionStatuses(
            {text: _status(b) for text, b in kinds.get("pre", {}).items()},
            {text: _status(b) for text, b in eff.items()} if eff else None)
    return found
