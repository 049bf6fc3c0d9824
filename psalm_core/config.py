"""Configurations composed in Python: which components a run uses, with which parameters."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import attrs
from attrs import field, frozen

from psalm_core.errors import ConfigError
from psalm_core.types import REASONS, restore_state, saved_state


@frozen
class ComponentSpec:
    """A registered component name and the keyword parameters for its factory."""

    name: str
    params: Mapping[str, Any] = field(factory=dict, converter=dict)

    def __str__(self) -> str:
        if not self.params:
            return self.name
        args = ",".join(f"{k}={v}" for k, v in sorted(self.params.items()))
        return f"{self.name}({args})"


def cache_root() -> Path:
    """Where psalm caches what never changes (true-domain plans, LLM answers):
    ``$PSALM_CACHE_DIR``, else ``$XDG_CACHE_HOME/psalm`` or ``~/.cache/psalm``."""
    base = os.environ.get("PSALM_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "psalm")
    return Path(base)


def check_parameters(component: str, params: Mapping[str, Any], allowed: Iterable[str]) -> None:
    """Factories call this so that a misspelt parameter fails with the list of valid ones."""
    allowed = sorted(allowed)
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ConfigError(f"unknown parameter(s) of {component}: {', '.join(unknown)}; "
                          f"allowed: {', '.join(allowed) or 'none'}")


def as_component(value: Any) -> Any:
    """A name becomes a spec; a spec or an already-built object passes through."""
    if isinstance(value, str):
        return ComponentSpec(value)
    return value


def _components(values: Any) -> tuple:
    if isinstance(values, (str, ComponentSpec)) or not hasattr(values, "__iter__"):
        values = (values,)
    return tuple(as_component(v) for v in values)


def _one_of(choices: Callable[[], Iterable[str]]) -> Callable[[Any, attrs.Attribute, Any], None]:
    """A validator: the value is one of ``choices()`` (read when checked), else one line."""

    def check(instance: Any, attribute: attrs.Attribute, value: Any) -> None:
        allowed = tuple(choices())
        if value not in allowed:
            raise ConfigError(f"{attribute.name} must be one of {', '.join(allowed)}; "
                              f"got {value!r}")

    return check


def _stop_rules() -> Iterable[str]:
    from psalm_core.stopping import STOP_RULES

    return STOP_RULES


# What the environment says of a failing action (``Feedback.reasons``): every unsatisfied
# precondition (VAL's "Follow each of"), the first of them (the paper's environments), or
# nothing but the failure (a robot, a game).
ERROR_MODES = tuple(reversed(REASONS))  # ("all", "first", "none")


# Whether the environment returns to the initial state after a failure and at the end of a
# trajectory (the paper), or goes on from where it is (a robot, a game: online learning).
RESET_MODES = ("always", "never")


def _positive(instance: Any, attribute: attrs.Attribute, value: Any) -> None:
    if value < 0:
        raise ConfigError(f"{attribute.name} must not be negative; got {value}")


@frozen
class LearnConfig:
    """One learning configuration. Defaults are the paper's non-LLM setting.

    ``prospection_steps`` is v, ``trajectories_per_iteration`` l, ``candidate_trajectories`` k,
    ``failed_trajectories`` g and ``planner_time_limit`` W (seconds).
    """

    name: str = "paper-random"
    environment: Any = field(default="simulator", converter=as_component)
    planner: Any = field(default="fast_downward", converter=as_component)
    sampler: Any = field(default="random", converter=as_component)
    generators: tuple = field(default=("rules",), converter=_components)
    memory: Any = field(default="forgetting", converter=as_component)
    observers: tuple = field(default=(), converter=_components)
    max_iterations: int = field(default=1000, validator=_positive)
    prospection_steps: int = field(default=10, validator=_positive)
    trajectories_per_iteration: int = field(default=1, validator=_positive)
    candidate_trajectories: int = field(default=3, validator=_positive)
    failed_trajectories: int = field(default=5, validator=_positive)
    planner_time_limit: float = field(default=30.0, validator=_positive)
    seed: int = 0
    # "goal": stop at the first execution that reaches the goal, the sampler's or the
    # planner's (the paper). "settled": go on exploring while the sampler proposes anything,
    # and only then let a plan end the run.
    stop_when: str = field(default="goal", validator=_one_of(_stop_rules))
    # How much a failure says (ERROR_MODES): the loop passes on no more of the environment's
    # reasons than this.
    errors: str = field(default="all", validator=_one_of(lambda: ERROR_MODES))
    # Whether the environment resets (RESET_MODES); "never" needs one that keeps its state.
    resets: str = field(default="always", validator=_one_of(lambda: RESET_MODES))

    def evolve(self, **changes: Any) -> LearnConfig:
        return attrs.evolve(self, **changes)

    def __getstate__(self) -> dict:
        return saved_state(self)

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)  # a run state saved before a field was added still loads

    def describe(self) -> dict[str, Any]:
        def text(value: Any) -> Any:
            if isinstance(value, tuple):
                return [text(v) for v in value]
            return str(value) if isinstance(value, ComponentSpec) else type(value).__name__

        return {
            "name": self.name,
            "environment": text(self.environment),
            "planner": text(self.planner),
            "sampler": text(self.sampler),
            "generators": text(self.generators),
            "memory": text(self.memory),
            "observers": text(self.observers),
            "max_iterations": self.max_iterations,
            "prospection_steps": self.prospection_steps,
            "trajectories_per_iteration": self.trajectories_per_iteration,
            "candidate_trajectories": self.candidate_trajectories,
            "failed_trajectories": self.failed_trajectories,
            "planner_time_limit": self.planner_time_limit,
            "seed": self.seed,
            "stop_when": self.stop_when,
            # NOTE: only where it differs from the default, so that earlier grid cells keep
            # their fingerprints.
            **({"errors": self.errors} if self.errors != "all" else {}),
            **({"resets": self.resets} if self.resets != "always" else {}),
        }


# What ``psalm learn`` runs without --config (and ``psalm bench default``): exploration, which
# uses fewer executed steps than the paper's random sampler on all seven reference domains
# (`psalm bench nollm`, seeds 0-2), reaches every goal and solves every task the true domain
# solves. ``explore-lean`` is the same where a skeleton has no negative precondition
# candidates (six of the seven), and uses more steps on termes.
DEFAULT_CONFIG = "explore"
# What watches a psalm learn run unless it is --quiet (psalm learn --observe NAME to choose).
DEFAULT_OBSERVERS = ("progress",)

# Active exploration without an LLM: probes chosen for what they settle, exact
# settling of candidate literals, plans held back until exploration has nothing to try.
_EXPLORE = LearnConfig(name="explore", sampler="explore", generators=("settling",),
                       memory="settled",
                       planner=ComponentSpec("fast_downward", {"optimal_expansions": 100_000}),
                       prospection_steps=0, max_iterations=300, stop_when="settled")

# Named configurations users can start from (``psalm learn --config NAME``).
NAMED_CONFIGS: dict[str, LearnConfig] = {
    "paper-random": LearnConfig(),
    "paper-random-no-prospection": LearnConfig(name="paper-random-no-prospection",
                                               prospection_steps=0),
    "explore": _EXPLORE,
    # The same, but negative candidates proven implied by the confirmed preconditions (false
    # only where the action fails anyway) are left open instead of costing a reset each: for
    # skeletons that allow negative preconditions they do not need.
    "explore-lean": _EXPLORE.evolve(name="explore-lean",
                                    sampler=ComponentSpec("explore", {"lean": True})),
    # Exploration guided by a model's predicted preconditions and effects (one prompt per
    # action and part, before the first iteration): predictions choose probes, only feedback
    # settles literals.
    "explore-llm-prior": _EXPLORE.evolve(
        name="explore-llm-prior",
        generators=("settling", ComponentSpec("llm", {"prior": True, "after_feedback": False}))),
    # The model's plans first, then exploration for what they left open.
    "explore-llm": _EXPLORE.evolve(name="explore-llm", sampler="llm-explore"),
    # The paper's LLM configuration (section 4) and its ablations (figure 2). The model is a
    # parameter of each "llm" component: psalm_plugins.llm.with_model (--llm MODEL) fills it.
    "paper-llm": LearnConfig(name="paper-llm", sampler="llm", generators=("rules", "llm"),
                             memory=ComponentSpec("forgetting", {"gamma": 0.8}),
                             max_iterations=100),
    "llm-no-rules": LearnConfig(name="llm-no-rules", sampler="llm", generators=("llm",),
                                memory=ComponentSpec("forgetting", {"gamma": 0.8}),
                                max_iterations=100),
    "llm-no-llm-asg": LearnConfig(name="llm-no-llm-asg", sampler="llm", generators=("rules",),
                                  memory=ComponentSpec("forgetting", {"gamma": 0.8}),
                                  max_iterations=100),
    "llm-random-sampler": LearnConfig(name="llm-random-sampler", sampler="random",
                                      generators=("rules", "llm"),
                                      memory=ComponentSpec("forgetting", {"gamma": 0.8}),
                                      max_iterations=100),
    "llm-no-prospection": LearnConfig(name="llm-no-prospection", sampler="llm",
                                      generators=("rules", "llm"),
                                      memory=ComponentSpec("forgetting", {"gamma": 0.8}),
                                      max_iterations=100, prospection_steps=0),
    # Paper 5.4, without error messages: failures say only that the action failed, so the
    # rules generator (which needs the reported preconditions) is left out.
    "llm-no-errors": LearnConfig(name="llm-no-errors", sampler="llm", generators=("llm",),
                                 memory=ComponentSpec("forgetting", {"gamma": 0.8}),
                                 max_iterations=100, errors="none"),
    # Paper 5.4: the random baseline with LLM-predicted initial beliefs only (one prompt per
    # action and part before the first iteration, none after).
    "paper-random-llm-prior": LearnConfig(
        name="paper-random-llm-prior", generators=(
            "rules", ComponentSpec("llm", {"prior": True, "after_feedback": False}))),
}


def named_config(name: str) -> LearnConfig:
    from psalm_core.errors import UnknownComponentError

    try:
        return NAMED_CONFIGS[name]
    except KeyError:
        raise UnknownComponentError("configuration", name, NAMED_CONFIGS) from None
