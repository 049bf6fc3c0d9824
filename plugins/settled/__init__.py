"""The ``settled`` memory policy and its companion ``settling`` semantics generator.

The generator sees the raw feedback and settles candidate literals (confirmed, ruled out);
the memory folds its predictions, keeps what is still open, and tells samplers each literal's
status (:class:`~psalm_core.components.ReportsStatuses`). See :mod:`.generator` and
:mod:`.memory`.
"""

from __future__ import annotations

from psalm_core.hookspecs import Register, hookimpl
from psalm_plugins.settled.generator import SettlingGenerator, build_settling
from psalm_plugins.settled.memory import SettledMemory, build_settled

__all__ = ["SettledMemory", "SettlingGenerator", "build_settled", "build_settling"]


@hookimpl
def psalm_register_semantics_generators(register: Register) -> None:
    register("settling", build_settling)


@hookimpl
def psalm_register_memory_policies(register: Register) -> None:
    register("settled", build_settled)
