"""The paper's random trajectory sampler: the longest planner candidate, then random actions.

Prospection (in the loop) then replaces random actions that the current hypothesis says are
not applicable, which is what makes this baseline work at all.
"""

from __future__ import annotations

import random

import attrs

from psalm_core.components import BuildContext, LearnerView
from psalm_core.config import check_parameters
from psalm_core.hookspecs import hookimpl
from psalm_core.types import Trajectory


@attrs.define
class RandomSampler:
    """``length`` random well-typed actions after the longest candidate (none: from the start).

    ``length=None`` uses the loop's prospection steps v, as the paper does.
    """

    length: int | None = None

    def propose(self, view: LearnerView, rng: random.Random, count: int) -> list[Trajectory]:
        prefix = max(view.candidates, key=len).actions if view.candidates else ()
        steps = self.length if self.length is not None else view.trajectory_length
        proposals = []
        for _ in range(max(1, count)):
            tail = tuple(view.index.random_action(rng) for _ in range(steps)) \
                if len(view.index) else ()
            proposals.append(Trajectory(prefix + tail, source="random",
                                        prefix_length=len(prefix)))
        return proposals


def build_random(context: BuildContext, **params: object) -> RandomSampler:
    check_parameters("the random sampler", params, ("length",))
    return RandomSampler(**params)


@hookimpl
def psalm_register_trajectory_samplers(register) -> None:
    register("random", build_random)
