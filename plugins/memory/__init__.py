"""The paper's belief memory with exponential forgetting (PSALM section 4.4).

Every predicted literal phi of action a has a belief p(phi|a). Per update, for every literal of
an action that received predictions this step (those in memory and those predicted now):

    p <- 1[phi predicted]                        if p == 0
    p <- gamma * p + (1 - gamma) * 1[predicted]   otherwise

A literal once predicted by the rule-based generator is exact: its belief is set to 1 and it
never decays (gamma_phi = 1). Hypotheses keep each literal with probability p; the final domain
keeps the literals with p >= ``threshold``.

``update_rule="authors_code"`` follows the authors' published code instead: every belief of the
action is first multiplied by gamma, then the fraction of this step's predictions containing the
literal is mixed in; that code's default gamma is 1.
"""

from __future__ import annotations

import random
from collections.abc import Sequence

import attrs

from psalm_core.components import BuildContext
from psalm_core.config import check_parameters
from psalm_core.errors import ConfigError
from psalm_core.hookspecs import hookimpl
from psalm_core.types import ActionSemantics, Literal, Semantics, SemanticsPrediction

KINDS = ("pre", "eff")


def _by_text(item: tuple[Literal, Belief]) -> str:
    return str(item[0])


@attrs.define
class Belief:
    probability: float
    exact: bool = False  # predicted by a rule-based generator at least once


@attrs.define
class ForgettingMemory:
    gamma: float = 0.8
    threshold: float = 0.5
    update_rule: str = "paper"
    rule_sources: frozenset[str] = frozenset({"rules"})
    table: dict[str, dict[str, dict[Literal, Belief]]] = attrs.field(factory=dict)

    def __attrs_post_init__(self) -> None:
        if not 0.0 <= self.gamma <= 1.0:
            raise ConfigError(f"gamma must lie in [0, 1]; got {self.gamma}")
        if self.update_rule not in ("paper", "authors_code"):
            raise ConfigError(f"update_rule must be 'paper' or 'authors_code'; got "
                              f"{self.update_rule!r}")

    def _slot(self, action: str, kind: str) -> dict[Literal, Belief]:
        return self.table.setdefault(action, {"pre": {}, "eff": {}})[kind]

    def update(self, predictions: Sequence[SemanticsPrediction]) -> None:
        by_action: dict[str, list[SemanticsPrediction]] = {}
        for prediction in predictions:
            by_action.setdefault(prediction.action, []).append(prediction)
        for action, preds in by_action.items():
            for kind in KINDS:
                slot = self._slot(action, kind)
                predicted_sets = [p.preconditions if kind == "pre" else p.effects for p in preds]
                exact_now = set().union(*(
                    (p.preconditions if kind == "pre" else p.effects)
                    for p in preds if p.source in self.rule_sources))
                predicted_now = set().union(*predicted_sets)
                for literal in predicted_now - slot.keys():
                    slot[literal] = Belief(0.0)
                for literal, belief in slot.items():
                    if literal in exact_now or belief.exact:
                        belief.probability, belief.exact = 1.0, True
                    elif self.update_rule == "paper":
                        hit = 1.0 if literal in predicted_now else 0.0
                        belief.probability = (hit if belief.probability == 0.0 else
                                              self.gamma * belief.probability
                                              + (1 - self.gamma) * hit)
                    else:
                        share = sum(literal in s for s in predicted_sets) / len(predicted_sets)
                        belief.probability = min(1.0, self.gamma * belief.probability + share)

    def sample(self, rng: random.Random) -> Semantics:
        chosen: dict[str, ActionSemantics] = {}
        for action, kinds in sorted(self.table.items()):
            picked = {kind: [lit for lit, b in sorted(kinds[kind].items(), key=_by_text)
                             if b.probability >= 1.0 or rng.random() < b.probability]
                      for kind in KINDS}
            chosen[action] = ActionSemantics(picked["pre"], picked["eff"])
        return Semantics(chosen)

    def belief_threshold(self) -> float:
        """The belief at or above which a literal is in the learned domain."""
        return self.threshold

    def final(self) -> Semantics:
        return Semantics({
            action: ActionSemantics(
                [lit for lit, b in kinds["pre"].items() if b.probability >= self.threshold],
                [lit for lit, b in kinds["eff"].items() if b.probability >= self.threshold])
            for action, kinds in self.table.items()})

    def beliefs(self) -> dict[str, dict[str, dict[str, float]]]:
        return {action: {kind: {str(lit): round(b.probability, 4)
                                for lit, b in sorted(kinds[kind].items(), key=_by_text)}
                         for kind in KINDS}
                for action, kinds in sorted(self.table.items())}


def build_forgetting(context: BuildContext, **params: object) -> ForgettingMemory:
    check_parameters("the forgetting memory", params, ("gamma", "threshold", "update_rule"))
    return ForgettingMemory(**params)


@hookimpl
def psalm_register_memory_policies(register) -> None:
    register("forgetting", build_forgetting)
