"""psalm on unified-planning (UP): UP's ``SequentialSimulator`` as the environment
``unified_planning``, UP's one-shot planners as the planner ``unified_planning``, and the
translation between a UP ``Problem`` and psalm's skeleton, task and true domain.

Learning a problem built in UP code::

    translation = translate(problem)
    learner = Learner.create(
        named_config("explore").evolve(environment=UnifiedPlanningEnvironment(translation)),
        translation.skeleton, translation.task, true_domain=translation.domain)

and the learned domain back in UP: ``learned_problem("RUN/learned-domain.pddl", translation)``.
"""

from __future__ import annotations

import importlib

from psalm_unified_planning.plugin import (
    ENVIRONMENT_PARAMETERS,
    PLANNER_PARAMETERS,
    build_environment,
    build_planner,
    psalm_register_environments,
    psalm_register_planners,
)

# Imported on first use (they import unified-planning; see .plugin).
_LAZY = {
    "UnifiedPlanningEnvironment": "environment",
    "UnifiedPlanningPlanner": "planner",
    "installed_planners": "planner",
    "Translation": "translation",
    "check_strips": "translation",
    "learned_problem": "translation",
    "psalm_translation": "translation",
    "read_problem": "translation",
    "translate": "translation",
    "up_problem": "translation",
}

__all__ = ["ENVIRONMENT_PARAMETERS", "PLANNER_PARAMETERS", "build_environment",
           "build_planner", "psalm_register_environments", "psalm_register_planners",
           *sorted(_LAZY)]


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)
