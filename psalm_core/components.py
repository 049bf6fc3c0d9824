"""What each kind of component must do: structural protocols and the context they are built in.

A plugin registers a *factory* per component name (see :mod:`psalm_core.hookspecs`); psalm calls
``factory(context, **params)`` and expects an object that satisfies the protocol of its kind.
"""

from __future__ import annotations

import random
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Protocol, runtime_checkable

from attrs import field, frozen

from psalm_core.grounding import GroundingIndex
from psalm_core.types import (
    ActionStatuses,
    Domain,
    Feedback,
    GroundAction,
    PlanResult,
    Semantics,
    SemanticsPrediction,
    Task,
    Trajectory,
)

KINDS = ("environment", "planner", "trajectory_sampler", "semantics_generator", "memory_policy",
         "observer")


@frozen
class BuildContext:
    """What a factory may know when it builds a component for one learning run.

    ``true_domain`` is the hidden ground truth; only environments (and evaluation) may read it.
    """

    skeleton: Domain
    task: Task
    true_domain: Domain | None = None
    seed: int = 0
    run_dir: Path | None = None

    def require_true_domain(self, component: str) -> Domain:
        if self.true_domain is None:
            from psalm_core.errors import ConfigError

            raise ConfigError(f"{component} needs the true domain "
                              "(BuildContext.true_domain is None)")
        return self.true_domain


@frozen
class FailedTrajectory:
    """An executed trajectory that did not reach the goal, with what the environment said."""

    trajectory: Trajectory
    feedback: Feedback


@frozen
class LearnerView:
    """Everything a trajectory sampler may look at in one iteration."""

    skeleton: Domain
    task: Task
    index: GroundingIndex
    hypothesis: Semantics
    beliefs: Mapping[str, Mapping[str, Mapping[str, float]]]
    candidates: tuple[Trajectory, ...] = field(default=(), converter=tuple)
    failed: tuple[FailedTrajectory, ...] = field(default=(), converter=tuple)
    iteration: int = 0
    trajectory_length: int = 10
    # Typed statuses per action, from a memory that has ``statuses()`` (e.g. ``settled``);
    # None for memories that keep belief values only.
    statuses: Mapping[str, ActionStatuses] | None = None
    # Whether some execution of this run has passed through the goal.
    goal_seen: bool = False
    # The run's planner, for samplers that plan their way to what they want to try (a task of
    # their own making), and the time limit of a call (a safety net).
    planner: Planner | None = None
    planner_time_limit: float = 30.0


@runtime_checkable
class Environment(Protocol):
    def execute(self, plan: Sequence[GroundAction]) -> Feedback:
        """Execute ``plan`` open loop from the task's initial state, then reset."""


@runtime_checkable
class Planner(Protocol):
    def plan(self, domain: Domain, task: Task, time_limit: float) -> PlanResult:
        """Plan on a hypothesised domain; candidates when no plan is found."""


@runtime_checkable
class TrajectorySampler(Protocol):
    def propose(self, view: LearnerView, rng: random.Random, count: int) -> list[Trajectory]:
        """Propose up to ``count`` trajectories to execute."""


@runtime_checkable
class SemanticsGenerator(Protocol):
    def generate(self, feedback: Feedback, view: LearnerView) -> list[SemanticsPrediction]:
        """Predict preconditions and effects, per action, from one execution's feedback."""


@runtime_checkable
class BeliefMemory(Protocol):
    def update(self, predictions: Sequence[SemanticsPrediction]) -> None:
        """Fold one iteration's predictions into the beliefs."""

    def sample(self, rng: random.Random) -> Semantics:
        """A concrete hypothesis drawn from the beliefs."""

    def final(self) -> Semantics:
        """The learned semantics to write out."""

    def beliefs(self) -> dict[str, dict[str, dict[str, float]]]:
        """``{action: {"pre"|"eff": {literal: belief}}}`` for logs and prompts."""


@runtime_checkable
class OffersSatisficing(Protocol):
    """A planner that can also answer without proving its plans shortest: components that
    need any plan (a way to a probe) ask that variant."""

    def satisficing(self) -> Planner: ...


@runtime_checkable
class ReportsTimeLimits(Protocol):
    """A component whose wall-clock safety nets can fire (a planner's time limit, say).

    Learning decisions never depend on wall-clock time; where a limit exists only to keep a
    backend from hanging, its firing changes what the component answers, so it is counted
    and the run summary reports it (``time_limits_hit``): a run whose count is not zero may
    differ from the same run on an idler machine.
    """

    def time_limits_hit(self) -> Mapping[str, int]:
        """How often each named limit fired in this run, e.g. ``{"search": 1}``."""


PROTOCOLS: dict[str, type] = {
    "environment": Environment,
    "planner": Planner,
    "trajectory_sampler": TrajectorySampler,
    "semantics_generator": SemanticsGenerator,
    "memory_policy": BeliefMemory,
}
