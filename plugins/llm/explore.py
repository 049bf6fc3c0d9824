"""The ``llm-explore`` trajectory sampler: the model proposes, exploration fills the rest.

The model is asked for a plan to the goal (the ``llm`` sampler's prompt) while its proposals
teach something: each one is executed, and the ``settling`` generator settles whatever it
shows, exactly as for any other trajectory. Once a proposal leaves every literal's status as it
was, or after ``llm_rounds`` proposals, the ``explore`` sampler takes over for good and settles
what the model's trajectories left open. A wrong proposal costs steps but never a wrong
literal: only feedback settles anything.
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from typing import Any

import attrs
import structlog

from psalm_core.candidates import parse_literal
from psalm_core.components import BuildContext, LearnerView, ReportsTimeLimits, TrajectorySampler
from psalm_core.config import ComponentSpec
from psalm_core.errors import ConfigError
from psalm_core.statuses import view_statuses
from psalm_core.types import ActionStatuses, Trajectory, restore_state, saved_state
from psalm_plugins.llm.components import LLMTrajectorySampler, build_llm_sampler

log = structlog.get_logger(__name__)


def knowledge(statuses: Mapping[str, ActionStatuses]) -> tuple:
    """Every precondition and effect status, to tell whether a trajectory changed any."""
    return tuple((name, frozenset(s.preconditions.items()),
                  None if s.effects is None else frozenset(s.effects.items()))
                 for name, s in sorted(statuses.items()))


@attrs.define
class LLMThenExplore:
    """The model's plans first, then exploration (see the module docstring).

    :param llm_rounds: model proposals at most before exploration takes over.
    """

    llm: LLMTrajectorySampler
    explore: TrajectorySampler
    llm_rounds: int = 3
    rounds: int = 0
    handed_over: bool = False
    proposed: set = attrs.field(factory=set)
    _before: tuple | None = None

    def propose(self, view: LearnerView, rng: random.Random, count: int) -> list[Trajectory]:
        if not self.handed_over:
            now = knowledge(view_statuses(view))
            if self.rounds >= self.llm_rounds or (self._before is not None
                                                   and now == self._before):
                self.handed_over = True
                log.info("llm_explore_hands_over", rounds=self.rounds)
            else:
                proposals = self.llm.propose(view, rng, 1)
                self.rounds += 1
                fresh = [t for t in proposals if t.actions not in self.proposed]
                if fresh:
                    self._before = now
                    self.proposed.update(t.actions for t in fresh)
                    return fresh
                self.handed_over = True  # it repeats itself: the same steps teach nothing
                log.info("llm_explore_hands_over", rounds=self.rounds)
        return self.explore.propose(view, rng, count)

    def usage(self) -> dict[str, float]:
        return self.llm.usage()

    def time_limits_hit(self) -> dict[str, int]:
        explore = self.explore
        return dict(explore.time_limits_hit()) if isinstance(explore, ReportsTimeLimits) else {}

    def __getstate__(self) -> dict:
        return saved_state(self)

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)
        before = self._before
        if before and before[0] and isinstance(before[0][1], tuple):
            # Saved by an older psalm: sorted (text, status) pairs, now Literal-keyed sets.
            self._before = tuple(
                (name, frozenset((parse_literal(t), st) for t, st in pre),
                 None if eff is None else frozenset((parse_literal(t), st) for t, st in eff))
                for name, pre, eff in before)

    @property
    def client(self):
        """The model's client, so that budgets and usage reach it like any llm component's."""
        return self.llm.client


def build_llm_explore(context: BuildContext, **params: Any) -> LLMThenExplore:
    """Factory of ``llm-explore``: ``model`` and the llm sampler's parameters, ``llm_rounds``,
    and ``explore`` (a table of the explore sampler's parameters)."""
    params = dict(params)
    explore_params = params.pop("explore", {})
    if not isinstance(explore_params, Mapping):
        raise ConfigError(f"llm-explore: 'explore' must be a table of the explore sampler's "
                          f"parameters, got {explore_params!r}")
    rounds = params.pop("llm_rounds", 3)
    if not isinstance(rounds, int) or rounds < 0:
        raise ConfigError(f"llm-explore: llm_rounds must be an integer >= 0, got {rounds!r}")
    explore = context.build("trajectory_sampler", ComponentSpec("explore", explore_params))
    return LLMThenExplore(llm=build_llm_sampler(context, **params), explore=explore,
                          llm_rounds=rounds)
