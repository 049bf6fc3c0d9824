"""The ``settled`` memory policy: per action, which literals are settled and which are open.

It folds the predictions of exact generators (``settling``, whose ``non_preconditions`` and
``non_effects`` rule literals out, and ``rules``): a predicted precondition or effect is
confirmed, a non-precondition or non-effect ruled out, and every other candidate literal
(:mod:`.candidates`) stays open.

- ``sample`` gives the *cautious* hypothesis: confirmed and open preconditions, confirmed
  effects. A plan found on it cannot fail on a precondition: every true precondition is among
  them (a negative one only where the skeleton's requirements allow negative candidates, or
  once an error has reported it). An action never executed successfully has no effects in it,
  so the planner has no use for it before its effects are known. (The optimistic
  alternative, confirmed preconditions only, makes the planner propose plans that fail on
  literals exploration would settle more cheaply; each failure costs the whole plan prefix.)
- ``final`` gives what is settled, confirmed preconditions and confirmed effects, and of
  each reported fact or observed change whose lifting the task never told apart, one
  lifting (:mod:`.choice`): one of them is a precondition or an effect for sure, and a
  domain without any of them plans with actions that do nothing. Where failures do not give
  every reason (``errors`` "first" or "none"), a precondition can stay open without any
  proof that it is none (one that holds wherever the confirmed ones do is never shown by a
  failure that says nothing), so ``final`` keeps every open positive candidate of an action
  that has succeeded: each held before every success, and a plan on such a domain cannot
  fail on a precondition where the effects are right (the safe model of Juba, Le and Stern's
  SAM learning, KR 2021); an action that never succeeded keeps its confirmed ones.
- ``statuses`` gives the same knowledge typed (``LiteralStatus`` per candidate literal); the
  loop passes it to the sampler as ``LearnerView.statuses``, which ``explore`` reads.
- ``beliefs`` gives 1.0 for confirmed literals and 0.5 for open ones (ruled-out ones are left
  out), for logs, reports and prompts; effects only for actions that have executed
  successfully.

Planning is held back by the loop's stopping rule ``stop_when="settled"``, which asks the
planner only once the sampler proposes nothing. Should two such iterations pass in a row (the
cautious hypothesis has no plan: an open literal that cannot be falsified blocks it), the
planner gets the settled literals alone.
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Sequence

import attrs

from psalm_core.candidates import (
    as_literal,
    candidate_literals,
    literal_text,
    precondition_candidates,
)
from psalm_core.components import BuildContext
from psalm_core.config import check_parameters
from psalm_core.statuses import LiteralBook
from psalm_core.types import (
    ActionSemantics,
    ActionStatuses,
    Domain,
    Literal,
    LiteralStatus,
    Semantics,
    SemanticsPrediction,
    restore_state,
    saved_state,
)
from psalm_plugins.settled.choice import one_of_each

EXACT_SOURCES = frozenset({"settling", "rules"})
BELIEF = {LiteralStatus.CONFIRMED: 1.0, LiteralStatus.OPEN: 0.5}


# The name older run states give the memory's books.
ActionStatus = LiteralBook


@attrs.define(getstate_setstate=False)
class SettledMemory:
    """Settled and open literals per action (see the module docstring).

    :param sources: prediction sources folded in; a guess settles nothing.
    :param hint_sources: prediction sources kept apart as guesses: the latest prediction of
        each action is passed on in its statuses (``predicted_preconditions``,
        ``predicted_effects``) until the action has executed successfully.
    """

    skeleton: Domain
    sources: frozenset[str] = EXACT_SOURCES
    # What a failure says in this run (BuildContext.errors).
    errors: str = "all"
    hint_sources: frozenset[str] = frozenset({"llm", "llm-prior"})
    table: dict[str, LiteralBook] = attrs.field(factory=dict)
    hints: dict[str, tuple[frozenset[Literal], frozenset[Literal]]] = attrs.field(factory=dict)
    samples_since_update: int = 0
    _status_cache: dict[str, ActionStatuses] | None = attrs.field(default=None, repr=False)

    def __getstate__(self) -> dict:
        return saved_state(self, leave_out=("_status_cache",))

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)
        # Older run states kept the guesses as text.
        self.hints = {name: tuple(frozenset(map(as_literal, part)) for part in parts)
                      for name, parts in self.hints.items()}

    def __attrs_post_init__(self) -> None:
        for schema in self.skeleton.actions:
            self.table.setdefault(schema.name, LiteralBook(
                schema, pre_universe=set(precondition_candidates(self.skeleton, schema)),
                eff_universe=set(candidate_literals(self.skeleton, schema))))

    def update(self, predictions: Sequence[SemanticsPrediction]) -> None:
        self.samples_since_update = 0
        self._status_cache = None
        for p in predictions:
            if p.source in self.hint_sources:
                self.hints[p.action] = (frozenset(p.preconditions), frozenset(p.effects))
            if p.source not in self.sources:
                continue
            status = self.table.setdefault(p.action, LiteralBook())
            status.pre_universe |= p.preconditions | p.non_preconditions
            for options in p.ambiguous_preconditions:
                # the liftings of a report join the candidates, open until settled, as the
                # generator keeps them (``(link ?from ?from)`` from a failing ``(hop c c)``)
                status.pre_universe |= options
            status.eff_universe |= p.effects | p.non_effects
            status.pre_confirmed |= p.preconditions
            status.pre_ruled_out |= p.non_preconditions - status.pre_confirmed
            status.eff_confirmed |= p.effects
            status.eff_ruled_out |= p.non_effects - status.eff_confirmed
            status.executed = status.executed or p.succeeded
            if p.source == "settling":
                status.pre_pending = _in_text_order(
                    options - status.pre_ruled_out - status.pre_confirmed
                    for options in p.ambiguous_preconditions
                    if not options & status.pre_confirmed)
                status.eff_pending = _in_text_order(
                    options - status.eff_ruled_out for options in p.ambiguous_effects
                    if not options & status.eff_confirmed)

    def cautious(self) -> Semantics:
        return Semantics({
            name: ActionSemantics(status.pre_confirmed | status.pre_open(),
                                  status.eff_confirmed)
            for name, status in sorted(self.table.items())})

    def sample(self, rng: random.Random) -> Semantics:
        self.samples_since_update += 1
        # NOTE: an iteration samples twice (for the sampler's view, then for the planner); six
        # samples without an update are two iterations in a row with nothing executed: the
        # sampler has nothing to try and the cautious hypothesis has no plan (an open literal
        # it cannot falsify blocks it). Plan on the settled literals alone; a failure teaches.
        if self.samples_since_update >= 6:
            return self.settled()
        return self.cautious()

    def settled(self) -> Semantics:
        """The confirmed literals alone."""
        return Semantics({name: ActionSemantics(status.pre_confirmed, status.eff_confirmed)
                          for name, status in sorted(self.table.items())})

    def final(self) -> Semantics:
        """The confirmed literals, and one literal of each ambiguous set: of a reported fact,
        one of its liftings is a precondition, and of an observed change, one of its liftings
        an effect; the task could not tell which (see :func:`.choice.one_of_each`). Where
        failures do not give every reason, the open positive candidates of each action that
        has succeeded as well (see the module docstring)."""
        found = {}
        for name, status in sorted(self.table.items()):
            schema = self.skeleton.action(name)
            confirmed = status.pre_confirmed
            if self.errors != "all" and status.succeeded:
                confirmed = confirmed | {lit for lit in status.pre_open() if lit.positive}
            pre, eff = one_of_each(schema, confirmed, status.pre_pending,
                                   status.eff_confirmed, status.eff_pending)
            found[name] = ActionSemantics(pre, eff)
        return Semantics(found)

    def beliefs(self) -> dict[str, dict[str, dict[str, float]]]:
        return _belief_values(self.statuses())

    def statuses(self) -> dict[str, ActionStatuses]:
        """Per action, the status of every candidate literal; effects only once the action
        has executed successfully."""
        if self._status_cache is None:
            self._status_cache = {
                name: ActionStatuses(
                    _statuses(status.pre_confirmed, status.pre_open(), status.pre_ruled_out),
                    _statuses(status.eff_confirmed, status.eff_open(), status.eff_ruled_out)
                    if status.succeeded else None,
                    *(self.hints.get(name, ((), ())) if not status.succeeded else ((), ())),
                    ambiguous_preconditions=[options for options in status.pre_pending
                                             if len(options) > 1])
                for name, status in sorted(self.table.items())}
        return self._status_cache

def _in_text_order(sets: Iterable[frozenset[Literal]]) -> list[frozenset[Literal]]:
    """The distinct sets, in the order of their literals' text (a set's iteration order
    depends on string hashing, which differs between processes)."""
    return sorted(set(sets), key=lambda s: sorted(map(literal_text, s)))


def _statuses(confirmed: set[Literal], open_: set[Literal], ruled_out: set[Literal]
              ) -> dict[Literal, LiteralStatus]:
    found = dict.fromkeys(ruled_out, LiteralStatus.RULED_OUT)
    found.update(dict.fromkeys(open_, LiteralStatus.OPEN))
    found.update(dict.fromkeys(confirmed, LiteralStatus.CONFIRMED))
    return dict(sorted(found.items(), key=lambda item: literal_text(item[0])))


def _belief_values(statuses: dict[str, ActionStatuses]) -> dict[str, dict[str, dict[str, float]]]:
    """The belief of each confirmed or open literal; ruled-out ones are left out."""
    def values(items) -> dict[str, float]:
        return {literal_text(x): BELIEF[s] for x, s in (items or {}).items() if s in BELIEF}

    return {name: {"pre": values(s.preconditions), "eff": values(s.effects)}
            for name, s in statuses.items()}


def build_settled(context: BuildContext, **params: object) -> SettledMemory:
    check_parameters("memory 'settled'", params, ["sources", "hint_sources"])
    for key in ("sources", "hint_sources"):
        if key in params:
            params[key] = frozenset(params[key])
    return SettledMemory(context.skeleton, errors=context.errors, **params)
