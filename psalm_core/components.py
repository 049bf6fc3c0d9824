"""What each kind of component must do: structural protocols and the context they are built in.

A plugin registers a *factory* per component name (see :mod:`psalm_core.hookspecs`); psalm calls
``factory(context, **params)`` and expects an object that satisfies the protocol of its kind.
"""

from __future__ import annotations

import random
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

from attrs import field, frozen

from psalm_core.grounding import GroundingIndex
from psalm_core.types import (
    ActionStatuses,
    Atom,
    Domain,
    Feedback,
    GroundAction,
    PlanResult,
    Semantics,
    SemanticsPrediction,
    Task,
    Trajectory,
)

if TYPE_CHECKING:
    from psalm_core.registry import Registry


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
    # Whether the run's environment resets (LearnConfig.resets): an environment built for a
    # run with "never" goes on from the state it is in.
    resets: str = "always"
    # What a failure says in this run (LearnConfig.errors): "all", "first" or "none".
    errors: str = "all"
    # The registry the component is built from, so that it can build others by name.
    registry: Registry | None = field(default=None, eq=False, repr=False)

    def build(self, kind: str, spec: object) -> object:
        """The component of ``kind`` that ``spec`` names (a name, a
        :class:`~psalm_core.config.ComponentSpec` or a built object), built in this context:
        components compose through the registry, never by importing another plugin."""
        if self.registry is None:
            from psalm_core.errors import ConfigError

            raise ConfigError(f"cannot build {kind} {spec!s}: this context has no registry")
        return self.registry.build(kind, spec, self)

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
    # Typed statuses per action, from a memory that is ReportsStatuses (e.g. ``settled``);
    # None for memories that keep belief values only.
    statuses: Mapping[str, ActionStatuses] | None = None
    # Whether some execution of this run has passed through the goal.
    goal_seen: bool = False
    # The run's planner, for samplers that plan their way to what they want to try (a task of
    # their own making), and the time limit of a call (a safety net).
    planner: Planner | None = None
    planner_time_limit: float = 30.0
    # What a failure says in this run (LearnConfig.errors): "all", "first" or "none".
    errors: str = "all"
    # Whether the world resets between executions (LearnConfig.resets): "always", or "never"
    # (each execution starts where the one before it left the world, ``task.init``).
    resets: str = "always"


@runtime_checkable
class Environment(Protocol):
    def execute(self, plan: Sequence[GroundAction]) -> Feedback:
        """Execute ``plan`` open loop from the task's initial state, then reset; built for a
        run that never resets (``BuildContext.resets``), from the state it is in, and stay
        there (after a failure, in the state before the failing action)."""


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


# ---------------------------------------------------------------------------- capabilities
# What a component may offer beyond its kind's protocol. The loop asks with ``isinstance``; a
# component offers a capability by having the method, no base class needed.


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


@runtime_checkable
class ReportsStatuses(Protocol):
    """A memory that knows each candidate literal's status (confirmed, open, ruled out); the
    loop hands them to samplers as ``LearnerView.statuses``."""

    def statuses(self) -> Mapping[str, ActionStatuses]:
        """``{action: ActionStatuses}`` as of now."""


@runtime_checkable
class OffersPrior(Protocol):
    """A generator that predicts from the skeleton alone, before anything is executed (the
    paper's beliefs initialised from action names and parameters); the loop folds the
    prediction into the memory once, at the start of a fresh run."""

    def prior(self, view: LearnerView) -> list[SemanticsPrediction]:
        """Predictions from ``view.skeleton`` and ``view.task`` alone."""


@runtime_checkable
class ReportsUndecided(Protocol):
    """A component that can say which literals it left open, and why (the run summary's
    ``undecided``, and the settled stop rule's test for literals proven undecidable)."""

    def undecided(self) -> Mapping[str, Mapping[str, str]]:
        """``{action: {"pre (p ?x)" | "eff ...": reason}}``; the reasons of
        :data:`psalm_core.metrics.PROVEN_UNDECIDABLE` come with a proof."""


@runtime_checkable
class ReportsUsage(Protocol):
    """A component backed by a paid service (a language model): its calls and costs, summed
    into the run summary under the keys of :data:`psalm_core.metrics.USAGE_KEYS`."""

    def usage(self) -> Mapping[str, float]:
        """Counts so far, e.g. ``{"llm_calls": 3, "llm_cost_usd": 0.01}``."""


@runtime_checkable
class CarriedOver(Protocol):
    """A generator whose learning carries over to a run on another task (``continue_from``)
    while some of its parts belong to one run only (a model client with its budget and
    counters): the carried-over generator takes those parts from the freshly built one."""

    def take_run_parts(self, fresh: object) -> None:
        """Replace this run's parts by those of ``fresh``, built for the new run."""


@runtime_checkable
class KeepsState(Protocol):
    """An environment that can go on from where it is, without resetting: ``resets`` says
    whether it does ("never", as ``BuildContext.resets`` asked) or not ("always"), and
    ``state`` which state the next plan starts from."""

    resets: str

    def state(self) -> frozenset[Atom]:
        """The state the next plan is executed from."""


@runtime_checkable
class LearnsFromErrors(Protocol):
    """A generator that learns only where failures say some things (``LearnConfig.errors``):
    a run whose failures say less is refused before it starts."""

    def error_modes(self) -> frozenset[str]:
        """The modes of ``psalm_core.config.ERROR_MODES`` it learns under."""


@runtime_checkable
class KeepsByThreshold(Protocol):
    """A memory whose learned domain keeps the literals believed at least as much as
    ``belief_threshold()`` (any other memory keeps the certain ones, belief 1)."""

    def belief_threshold(self) -> float: ...


CAPABILITIES: tuple[type, ...] = (OffersSatisficing, ReportsTimeLimits, ReportsStatuses,
                                  OffersPrior, ReportsUndecided, ReportsUsage, CarriedOver,
                                  KeepsByThreshold, LearnsFromErrors, KeepsState)


PROTOCOLS: dict[str, type] = {
    "environment": Environment,
    "planner": Planner,
    "trajectory_sampler": TrajectorySampler,
    "semantics_generator": SemanticsGenerator,
    "memory_policy": BeliefMemory,
}
