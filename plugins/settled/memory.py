"""The ``settled`` memory policy: per action, which literals are settled and which are open.

It folds the predictions of exact generators (``settling``, whose ``non_preconditions`` and
``non_effects`` rule literals out, and ``rules``): a predicted precondition or effect is
confirmed, a non-precondition or non-effect ruled out, and every other candidate literal
(:mod:`.candidates`) stays open.

- ``sample`` gives the *cautious* hypothesis: confirmed and open preconditions, confirmed
  effects. A plan found on it cannot fail on a precondition: every true precondition is among
  them. An action never executed successfully keeps both polarities of its candidates, so the
  planner cannot use it before its effects are known. (The optimistic alternative, confirmed
  preconditions only, makes the planner propose plans that fail on literals exploration would
  settle more cheaply; each failure costs the whole plan prefix.)
- ``final`` gives only what is settled: confirmed preconditions and confirmed effects.
- ``beliefs`` gives 1.0 for confirmed literals and 0.5 for open ones (ruled-out ones are left
  out); effects only for actions that have executed successfully. The ``explore`` sampler reads
  the statuses from there.

``hold_plans`` emulates the stopping rule "stop when settled" inside the current loop, which
stops as soon as a plan reaches the goal: while the sampler keeps proposing, the hypothesis
given to the planner is empty (no action has an effect), so that it finds no plan (the
planner proves that before it starts Fast Downward) and the run cannot end before exploration has settled
what it can. The sampler signals that it has nothing left to try by proposing no trajectory:
the loop then samples three times without an update in between (the planner's sample, the
next view's, the next planner's), and from then on the cautious hypothesis is given. Should
two more iterations pass with nothing executed (the cautious hypothesis has no plan: an open
literal that cannot be falsified blocks it), the planner gets the settled literals alone.
"""

from __future__ import annotations

import random
from collections.abc import Sequence

import attrs

from psalm_core.components import BuildContext
from psalm_core.errors import ConfigError
from psalm_core.types import ActionSemantics, Domain, Literal, Semantics, SemanticsPrediction
from psalm_plugins.settled.candidates import candidate_literals, literal_text, parse_literal

EXACT_SOURCES = frozenset({"settling", "rules"})
OPEN = 0.5


@attrs.define(getstate_setstate=False)
class ActionStatus:
    universe: set[Literal]
    eff_universe: set[Literal] = attrs.field(factory=set)
    pre_confirmed: set[Literal] = attrs.field(factory=set)
    pre_ruled_out: set[Literal] = attrs.field(factory=set)
    eff_confirmed: set[Literal] = attrs.field(factory=set)
    eff_ruled_out: set[Literal] = attrs.field(factory=set)
    _texts: dict = attrs.field(factory=dict, repr=False, eq=False)

    @property
    def succeeded(self) -> bool:
        return bool(self.eff_confirmed or self.eff_ruled_out)

    # NOTE: the run state is pickled after every iteration; literals pickle much faster as
    # their text than as attrs objects.
    # The sets only grow, so their size tells whether the text made last time is still good.
    def __getstate__(self) -> dict:
        state = {}
        for a in attrs.fields(type(self)):
            if a.name == "_texts":
                continue
            items = getattr(self, a.name)
            cached = self._texts.get(a.name)
            if cached is None or cached[0] != len(items):
                cached = self._texts[a.name] = (len(items), [literal_text(x) for x in items])
            state[a.name] = cached[1]
        return state

    def __setstate__(self, state: dict) -> None:
        for name, texts in state.items():
            object.__setattr__(self, name, {parse_literal(t) for t in texts})
        object.__setattr__(self, "_texts", {})

    def pre_open(self) -> set[Literal]:
        return self.universe - self.pre_confirmed - self.pre_ruled_out

    def eff_open(self) -> set[Literal]:
        if not self.succeeded:
            return set(self.eff_universe)
        return self.eff_universe - self.eff_confirmed - self.eff_ruled_out


@attrs.define
class SettledMemory:
    """Settled and open literals per action (see the module docstring).

    :param hold_plans: keep the planner from ending the run while the sampler still proposes.
    :param sources: prediction sources folded in; others are ignored, since a guess settles
        nothing.
    """

    skeleton: Domain
    hold_plans: bool = True
    sources: frozenset[str] = EXACT_SOURCES
    table: dict[str, ActionStatus] = attrs.field(factory=dict)
    samples_since_update: int = 0
    released: bool = False
    _beliefs: dict | None = attrs.field(default=None, repr=False)

    def __attrs_post_init__(self) -> None:
        for schema in self.skeleton.actions:
            literals = candidate_literals(self.skeleton, schema)
            self.table.setdefault(schema.name, ActionStatus(set(literals), set(literals)))

    def update(self, predictions: Sequence[SemanticsPrediction]) -> None:
        self.samples_since_update = 0
        self._beliefs = None
        for p in predictions:
            if p.source not in self.sources:
                continue
            status = self.table.setdefault(p.action, ActionStatus(set()))
            status.universe |= p.preconditions | p.non_preconditions
            status.eff_universe |= p.effects | p.non_effects
            status.pre_confirmed |= p.preconditions
            status.pre_ruled_out |= p.non_preconditions - status.pre_confirmed
            status.eff_confirmed |= p.effects
            status.eff_ruled_out |= p.non_effects - status.eff_confirmed

    def cautious(self) -> Semantics:
        return Semantics({
            name: ActionSemantics(status.pre_confirmed | status.pre_open(),
                                  status.eff_confirmed)
            for name, status in sorted(self.table.items())})

    def sample(self, rng: random.Random) -> Semantics:
        self.samples_since_update += 1
        # NOTE: an iteration samples twice (for the sampler's view, then for the planner), and
        # the first sample of the next iteration follows the planner's without an update; a
        # third sample in a row means an iteration in which nothing was executed.
        if self.samples_since_update >= 3:
            self.released = True
        if self.hold_plans and not self.released:
            return Semantics()
        if self.samples_since_update >= 6:
            # Two iterations in a row with nothing executed: the sampler has nothing to try
            # and the cautious hypothesis has no plan (an open literal it cannot falsify
            # blocks it). Plan on the settled literals alone; a failure teaches something.
            return self.final()
        return self.cautious()

    def final(self) -> Semantics:
        return Semantics({name: ActionSemantics(status.pre_confirmed, status.eff_confirmed)
                          for name, status in sorted(self.table.items())})

    def beliefs(self) -> dict[str, dict[str, dict[str, float]]]:
        if self._beliefs is None:
            self._beliefs = self._compute_beliefs()
        return self._beliefs

    def _compute_beliefs(self) -> dict[str, dict[str, dict[str, float]]]:
        found: dict[str, dict[str, dict[str, float]]] = {}
        for name, status in sorted(self.table.items()):
            pre = {str(lit): 1.0 for lit in status.pre_confirmed}
            pre.update({str(lit): OPEN for lit in status.pre_open()})
            eff: dict[str, float] = {}
            if status.succeeded:
                eff = {str(lit): 1.0 for lit in status.eff_confirmed}
                eff.update({str(lit): OPEN for lit in status.eff_open()})
            found[name] = {"pre": dict(sorted(pre.items())), "eff": dict(sorted(eff.items()))}
        return found

    def open_count(self) -> int:
        return sum(len(s.pre_open()) + (len(s.eff_open()) if s.succeeded else 0)
                   for s in self.table.values())


def build_settled(context: BuildContext, **params: object) -> SettledMemory:
    allowed = {"hold_plans", "sources"}
    unknown = set(params) - allowed
    if unknown:
        raise ConfigError(f"unknown parameters for memory 'settled': {sorted(unknown)}; "
                          f"allowed: {sorted(allowed)}")
    if "sources" in params:
        params["sources"] = frozenset(params["sources"])
    return SettledMemory(context.skeleton, **params)
