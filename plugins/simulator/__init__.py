"""The ``simulator`` environment: the true domain's semantics in process, with VAL's feedback.

It gives the same :class:`~psalm_core.types.Feedback` as the ``val`` environment for every plan
(the test suite checks this against real VAL on all seven benchmark domains), about a thousand
times faster.
"""

from __future__ import annotations

from typing import Any

from psalm_core.components import BuildContext
from psalm_core.config import check_parameters
from psalm_core.errors import InvalidPlanError
from psalm_core.hookspecs import Register, hookimpl
from psalm_core.plan_checking import PlanChecker
from psalm_plugins.simulator.environment import SimulatorEnvironment

__all__ = ["InvalidPlanError", "PlanChecker", "SimulatorEnvironment", "build_simulator"]


def build_simulator(context: BuildContext, **params: Any) -> SimulatorEnvironment:
    """Factory of the ``simulator`` environment; it takes no parameters."""
    check_parameters("the simulator environment", params, ())
    return SimulatorEnvironment(context.require_true_domain("the simulator environment"),
                                context.task, resets=context.resets)


@hookimpl
def psalm_register_environments(register: Register) -> None:
    register("simulator", build_simulator)
