"""The timeline of a run: what each iteration executed and what it changed in memory.

A run may have 1000 iterations, most of which change nothing; the timeline keeps every
*eventful* iteration (something learned, a plan found, the goal reached, the first and the
last) and folds each run of quiet iterations between them into one :class:`QuietSpan`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import attrs

# Planner answers that are worth a look even when nothing was learned.
NOTABLE_PLANNER_STATUSES = frozenset({"solved", "backend_error", "error"})


@attrs.frozen
class BeliefChange:
    """One literal's belief before and after an iteration (None: not in memory)."""

    action: str
    kind: str  # "pre" or "eff"
    literal: str
    before: float | None
    after: float | None

    def changes_membership(self, threshold: float) -> bool:
        """Whether the literal entered or left the learned domain (or memory)."""
        if self.before is None or self.after is None:
            return True
        return (self.before >= threshold) != (self.after >= threshold)


def belief_changes(before: dict, after: dict) -> list[BeliefChange]:
    """Every literal whose belief differs between two ``beliefs`` snapshots of the log."""
    changes = []
    for action in sorted(before.keys() | after.keys()):
        for kind in ("pre", "eff"):
            old = before.get(action, {}).get(kind, {})
            new = after.get(action, {}).get(kind, {})
            for literal in sorted(old.keys() | new.keys()):
                p, q = old.get(literal), new.get(literal)
                if p != q:
                    changes.append(BeliefChange(action, kind, literal, p, q))
    return changes


@attrs.frozen
class IterationEntry:
    record: dict
    changes: tuple[BeliefChange, ...]

    @property
    def iteration(self) -> int:
        return self.record["iteration"]


@attrs.frozen
class QuietSpan:
    """Consecutive iterations that learned nothing and found no plan."""

    entries: tuple[IterationEntry, ...]
    executed_steps: int  # NES added by the span
    resets: int  # NR added by the span

    @property
    def first(self) -> int:
        return self.entries[0].iteration

    @property
    def last(self) -> int:
        return self.entries[-1].iteration

    @property
    def drifted(self) -> int:
        """Belief changes that moved no literal in or out of the learned domain."""
        return sum(len(entry.changes) for entry in self.entries)

    def planner_statuses(self) -> Counter:
        return Counter(entry.record["planner"].get("status", "none") for entry in self.entries)


def _eventful(entry: IterationEntry, threshold: float, first: int, last: int) -> bool:
    record = entry.record
    return (entry.iteration in (first, last) or record["success"]
            or any(execution["learned"] for execution in record["executions"])
            or any(change.changes_membership(threshold) for change in entry.changes)
            or record["planner"].get("status") in NOTABLE_PLANNER_STATUSES)


def build_timeline(records: Sequence[dict], threshold: float
                   ) -> list[IterationEntry | QuietSpan]:
    """Eventful iterations in order, with every run of quiet ones folded into a span."""
    if not records:
        return []
    entries = []
    previous: dict = {}
    for record in records:
        entries.append(IterationEntry(record, tuple(belief_changes(previous, record["beliefs"]))))
        previous = record["beliefs"]
    first, last = records[0]["iteration"], records[-1]["iteration"]
    timeline: list[IterationEntry | QuietSpan] = []
    quiet: list[IterationEntry] = []
    # The cumulative counters just before the current quiet span.
    counters_before = {"executed_steps": 0, "resets": 0}
    for index, entry in enumerate(entries):
        if not _eventful(entry, threshold, first, last):
            if not quiet and index:
                counters_before = entries[index - 1].record
            quiet.append(entry)
            continue
        if quiet:
            timeline.append(_span(quiet, counters_before))
            quiet = []
        timeline.append(entry)
    return timeline  # the last iteration is eventful, so no span is left open


def _span(quiet: list[IterationEntry], counters_before: dict) -> QuietSpan:
    end = quiet[-1].record
    return QuietSpan(tuple(quiet),
                     executed_steps=end["executed_steps"] - counters_before["executed_steps"],
                     resets=end["resets"] - counters_before["resets"])


def visible_steps(length: int, failed_step: int | None, limit: int) -> list[int | None]:
    """Plan step indices to show, None marking an elided stretch: the head, the steps around
    the failing one and the tail of a plan longer than ``limit``."""
    if length <= limit:
        return list(range(length))
    keep = set(range(limit // 2)) | set(range(length - 3, length))
    if failed_step is not None:
        keep |= set(range(max(0, failed_step - 3), min(length, failed_step + 4)))
    shown: list[int | None] = []
    for index in range(length):
        if index in keep:
            shown.append(index)
        elif shown and shown[-1] is not None:
            shown.append(None)
    return shown
