"""Hook specifications: how plugins add components and watch runs.

Registration hooks receive ``register(name, factory)``; ``factory(context, **params)`` builds the
component (see :mod:`psalm_core.components`). A duplicate name is an error. Observer hooks
return nothing.

Hooks are called in pluggy's order: the plugin registered last first, with ``tryfirst`` and
``trylast`` on a ``hookimpl`` to move an implementation to the front or the back. Entry-point
plugins are registered in the order of their entry points, plugins given in Python after them.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import pluggy

if TYPE_CHECKING:
    from psalm_core.components import BuildContext
    from psalm_core.config import LearnConfig
    from psalm_core.loop import IterationRecord, Learner, RunInfo
    from psalm_core.metrics import RunSummary

hookspec = pluggy.HookspecMarker("psalm")
hookimpl = pluggy.HookimplMarker("psalm")


class ComponentFactory(Protocol):
    """Builds one component for one run: ``factory(context, **params)``, where ``params`` are
    the keyword parameters of the configuration's spec (a :class:`ConfigError` names any it
    does not know)."""

    def __call__(self, context: BuildContext, /, **params: Any) -> object: ...


Register = Callable[[str, ComponentFactory], None]
"""``register(name, factory)``: what a component registration hook is given."""

RegisterDomain = Callable[[str, "Path | Callable[[], Path]"], None]
"""``register(name, folder)``: what :func:`psalm_register_domains` is given."""

ConfigChange = Callable[["LearnConfig"], "LearnConfig"]
"""A change to a configuration: the old one in, the new one out."""


@hookspec
def psalm_register_environments(register: Register) -> None:
    """Register environments that execute plans and report Feedback.

    :param register: call ``register(name, factory)`` once per environment.
    """


@hookspec
def psalm_register_planners(register: Register) -> None:
    """Register planners that plan on a hypothesised domain.

    :param register: call ``register(name, factory)`` once per planner.
    """


@hookspec
def psalm_register_trajectory_samplers(register: Register) -> None:
    """Register trajectory samplers that propose plans to execute.

    :param register: call ``register(name, factory)`` once per sampler.
    """


@hookspec
def psalm_register_semantics_generators(register: Register) -> None:
    """Register semantics generators that predict preconditions and effects from feedback.

    :param register: call ``register(name, factory)`` once per generator.
    """


@hookspec
def psalm_register_memory_policies(register: Register) -> None:
    """Register memory policies that hold beliefs and sample hypothesised domains.

    :param register: call ``register(name, factory)`` once per memory policy.
    """


@hookspec
def psalm_register_observers(register: Register) -> None:
    """Register observers; a built observer is an object with ``psalm_on_*`` hook methods.

    :param register: call ``register(name, factory)`` once per observer.
    """


@hookspec
def psalm_register_domains(register: RegisterDomain) -> None:
    """Register bundled domains by name.

    :param register: call ``register(name, folder)`` where ``folder`` holds ``domain.pddl``
        and task files ``pNN.pddl``; ``folder`` may be a callable returning the path.
    """


@hookspec
def psalm_on_run_start(run: RunInfo) -> None:
    """Called once before the first iteration of a run (also on resume).

    :param run: the :class:`psalm_core.loop.RunInfo` of the run.
    """


@hookspec
def psalm_on_iteration(record: IterationRecord) -> None:
    """Called after every finished iteration.

    :param record: the :class:`psalm_core.loop.IterationRecord` just written to the log.
    """


@hookspec
def psalm_on_run_end(summary: RunSummary) -> None:
    """Called once when a run stops, whatever the reason.

    :param summary: the :class:`psalm_core.metrics.RunSummary` written to ``summary.json``.
    """


@hookspec
def psalm_cli_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add subcommands to ``psalm``; each sets ``func(args) -> exit code`` as its default.

    :param subparsers: the ``argparse`` subparsers action of the ``psalm`` parser.
    """


@hookspec
def psalm_cli_learn_arguments(parser: argparse.ArgumentParser) -> None:
    """Add flags to ``psalm learn``.

    :param parser: the ``argparse`` parser of ``psalm learn``.
    """


@hookspec
def psalm_cli_learn_config(args: argparse.Namespace) -> ConfigChange | None:
    """A change the plugin's flags make to the configuration of a new ``psalm learn`` run, or
    None. (``psalm bench`` applies the changes, with ``--llm``, to the cells whose configuration
    needs a model.)

    psalm applies the changes in hook order (see the module docstring), each to the result of
    the one before, starting from ``--config`` (or the default, or the configuration of the
    run continued from); the core's own flags (seed, limits, environment) come after them.

    :param args: the parsed ``argparse`` namespace; ``args.config`` is the configuration's
        name, or None when the user named none.
    """


@hookspec
def psalm_cli_resume(learner: Learner, args: argparse.Namespace) -> None:
    """Adjust a resumed run from the plugin's flags (for example a larger budget).

    :param learner: the :class:`psalm_core.loop.Learner` about to continue.
    :param args: the parsed ``argparse`` namespace.
    """
