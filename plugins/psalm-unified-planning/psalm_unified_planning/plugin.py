"""The plugin's factories and hooks, kept apart from unified-planning itself: psalm loads
every plugin on start, and importing UP's engines takes a second (ConfigSpace), so UP is
imported only when a factory builds something."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from psalm_core.components import BuildContext
from psalm_core.config import check_parameters
from psalm_core.errors import ConfigError
from psalm_core.hookspecs import Register, hookimpl
from psalm_core.types import Domain, Task

if TYPE_CHECKING:
    from psalm_unified_planning.environment import UnifiedPlanningEnvironment
    from psalm_unified_planning.planner import UnifiedPlanningPlanner
    from psalm_unified_planning.translation import Translation

ENVIRONMENT_PARAMETERS = ("domain_file", "problem_file", "simulator")
PLANNER_PARAMETERS = ("engine", "engine_params", "time_limit", "candidates", "max_calls")


def _signature(domain: Domain, task: Task) -> dict[str, object]:
    """What the learner and the environment must agree on: actions with their parameter
    types, objects and constants with their types, and the initial state."""
    return {
        "actions": {a.name: tuple(p.type for p in a.parameters) for a in domain.actions},
        "objects": {o.name: o.type for o in (*domain.constants, *task.objects)},
        "initial state": task.init,
    }


def _check_matches(translation: Translation, context: BuildContext) -> None:
    ours = _signature(translation.domain, translation.task)
    theirs = _signature(context.skeleton, context.task)
    for part, value in ours.items():
        if value != theirs[part]:
            only_ours = sorted(map(str, set(value) - set(theirs[part])))[:3]
            only_theirs = sorted(map(str, set(theirs[part]) - set(value)))[:3]
            raise ConfigError(
                f"the unified_planning environment's problem and the task "
                f"{context.task.name!r} differ in their {part} (only in the problem: "
                f"{', '.join(only_ours) or '-'}; only in the task: "
                f"{', '.join(only_theirs) or '-'}); make the skeleton and the task with "
                f"psalm_unified_planning.translate")


def build_environment(context: BuildContext, **params: Any) -> UnifiedPlanningEnvironment:
    """Factory of the ``unified_planning`` environment.

    With ``domain_file`` and ``problem_file`` it simulates the problem UP's ``PDDLReader``
    reads from them; without, the run's true domain and task (as the ``simulator``
    environment does). ``simulator`` names a UP simulator engine.
    """
    from psalm_unified_planning.environment import UnifiedPlanningEnvironment
    from psalm_unified_planning.translation import psalm_translation, read_problem, translate

    check_parameters("the unified_planning environment", params, ENVIRONMENT_PARAMETERS)
    files = [params.get("domain_file"), params.get("problem_file")]
    if any(files) and not all(files):
        raise ConfigError("the unified_planning environment takes domain_file and "
                          "problem_file together")
    if all(files):
        translation = translate(read_problem(*files))
    else:
        true_domain = context.require_true_domain("the unified_planning environment")
        translation = psalm_translation(true_domain, context.task)
    _check_matches(translation, context)
    return UnifiedPlanningEnvironment(translation, resets=context.resets,
                                      simulator=params.get("simulator"))


def build_planner(context: BuildContext | None = None,
                  **params: Any) -> UnifiedPlanningPlanner:
    """Factory of the ``unified_planning`` planner; the build context is not needed."""
    from psalm_unified_planning.planner import UnifiedPlanningPlanner

    check_parameters("the unified_planning planner", params, PLANNER_PARAMETERS)
    return UnifiedPlanningPlanner(**params)


@hookimpl
def psalm_register_environments(register: Register) -> None:
    register("unified_planning", build_environment)


@hookimpl
def psalm_register_planners(register: Register) -> None:
    register("unified_planning", build_planner)
