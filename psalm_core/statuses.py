"""Typed statuses of candidate literals, as a sampler reads them from a learner view.

A memory such as ``settled`` knows, per action, which literals are confirmed, ruled out or still
open, and says so through ``statuses()``, which the loop puts in ``LearnerView.statuses``.
For any other memory :func:`view_statuses` reads its belief values by a stated rule.
"""

from __future__ import annotations

from collections.abc import Mapping

from psalm_core.components import LearnerView
from psalm_core.types import ActionStatuses, LiteralStatus


def _status(belief: float) -> LiteralStatus:
    if belief >= 1.0:
        return LiteralStatus.CONFIRMED
    if belief > 0.0:
        return LiteralStatus.OPEN
    return LiteralStatus.RULED_OUT


def view_statuses(view: LearnerView) -> Mapping[str, ActionStatuses]:
    """The memory's statuses when it gives them, else its beliefs read by :func:`statuses_of`."""
    return view.statuses if view.statuses is not None else statuses_of(view.beliefs)


def statuses_of(beliefs: Mapping[str, Mapping[str, Mapping[str, float]]]
                ) -> dict[str, ActionStatuses]:
    """Belief values read as statuses: 1 confirmed, between 0 and 1 open, 0 or absent ruled
    out, and effects unknown while none is listed."""
    found = {}
    for action, kinds in beliefs.items():
        eff = kinds.get("eff", {})
        found[action] = ActionStatuses(
            {text: _status(b) for text, b in kinds.get("pre", {}).items()},
            {text: _status(b) for text, b in eff.items()} if eff else None)
    return found
