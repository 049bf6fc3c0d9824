"""The ``novelty`` trajectory sampler: random exploration that seeks out unknown actions.

Like psalm's built-in ``random`` sampler it continues the longest planner candidate with random
well-typed ground actions, but each step picks, with probability ``bias``, an action whose
schema has no belief yet (it never ran, neither successfully nor failing). Untried schemas are
where the learner knows least, so executing them early teaches more per reset.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from typing import Any

import attrs

from psalm_core.components import BuildContext, LearnerView
from psalm_core.errors import ConfigError
from psalm_core.hookspecs import hookimpl
from psalm_core.types import GroundAction, Trajectory

PARAMETERS = ("bias", "length")


@attrs.define
class NoveltySampler:
    """``length`` random actions after the longest candidate, biased toward unknown schemas.

    ``length=None`` uses the loop's prospection steps v, as the random sampler does.
    """

    bias: float = attrs.field(default=0.5)
    length: int | None = None

    @bias.validator
    def _check_bias(self, attribute: attrs.Attribute, value: float) -> None:
        if not 0.0 <= value <= 1.0:
            raise ConfigError(f"sampler 'novelty': bias must lie in [0, 1]; got {value}")

    def unknown_schemas(self, view: LearnerView) -> list[str]:
        """Schemas without a single precondition or effect belief, in skeleton order."""
        return [a.name for a in view.skeleton.actions
                if not any(view.beliefs.get(a.name, {}).values())]

    def propose(self, view: LearnerView, rng: random.Random, count: int) -> list[Trajectory]:
        prefix = max(view.candidates, key=len).actions if view.candidates else ()
        steps = self.length if self.length is not None else view.trajectory_length
        unknown = set(self.unknown_schemas(view))
        # NOTE: index order is fixed, so the same rng state gives the same trajectories.
        novel: list[GroundAction] = [a for a in view.index.actions if a.name in unknown]
        everything = view.index.actions
        proposals = []
        for _ in range(max(1, count)):
            tail = []
            for _ in range(steps if everything else 0):
                pool = novel if novel and rng.random() < self.bias else everything
                tail.append(rng.choice(pool))
            proposals.append(Trajectory(prefix + tuple(tail), source="novelty",
                                        prefix_length=len(prefix)))
        return proposals


def build_novelty(context: BuildContext, **params: Any) -> NoveltySampler:
    unknown = sorted(set(params) - set(PARAMETERS))
    if unknown:
        raise ConfigError(f"unknown parameters for sampler 'novelty': {unknown}; "
                          f"allowed: {list(PARAMETERS)}")
    return NoveltySampler(**params)


@hookimpl
def psalm_register_trajectory_samplers(register: Callable[..., None]) -> None:
    register("novelty", build_novelty)
