"""The ``fast_downward`` planner plugin: the real Fast Downward on hypothesised domains.

Registered through the ``psalm`` entry-point group like any third-party plugin.
"""

from __future__ import annotations

from typing import Any

import attrs

from psalm_core.components import BuildContext
from psalm_core.config import check_parameters
from psalm_core.hookspecs import Register, hookimpl
from psalm_plugins.fast_downward.planner import (
    FastDownwardPlanner,
    FdOutcome,
    find_driver,
    parse_plan,
)

__all__ = ["PARAMETERS", "FastDownwardPlanner", "FdOutcome", "factory", "find_driver",
           "parse_plan", "psalm_register_planners"]

PARAMETERS: tuple[str, ...] = tuple(a.name for a in attrs.fields(FastDownwardPlanner) if a.init)


def factory(context: BuildContext | None = None, **params: Any) -> FastDownwardPlanner:
    """Build the planner from configuration parameters; the build context is not needed."""
    check_parameters("the fast_downward planner", params, PARAMETERS)
    return FastDownwardPlanner(**params)


@hookimpl
def psalm_register_planners(register: Register) -> None:
    register("fast_downward", factory)
