"""Hook specifications: how plugins add components and watch runs.

Registration hooks receive ``register(name, factory)``; ``factory(context, **params)`` builds the
component (see :mod:`psalm_core.components`). A duplicate name is an error. Observer hooks
return nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pluggy

hookspec = pluggy.HookspecMarker("psalm")
hookimpl = pluggy.HookimplMarker("psalm")

Register = Callable[[str, Callable[..., Any]], None]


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
def psalm_register_domains(register: Register) -> None:
    """Register bundled domains by name.

    :param register: call ``register(name, folder)`` where ``folder`` holds ``domain.pddl``
        and task files ``pNN.pddl``; ``folder`` may be a callable returning the path.
    """


@hookspec
def psalm_on_run_start(run: Any) -> None:
    """Called once before the first iteration of a run (also on resume).

    :param run: the :class:`psalm_core.loop.RunInfo` of the run.
    """


@hookspec
def psalm_on_iteration(record: Any) -> None:
    """Called after every finished iteration.

    :param record: the :class:`psalm_core.loop.IterationRecord` just written to the log.
    """


@hookspec
def psalm_on_run_end(summary: Any) -> None:
    """Called once when a run stops, whatever the reason.

    :param summary: the :class:`psalm_core.metrics.RunSummary` written to ``summary.json``.
    """


@hookspec
def psalm_cli_commands(subparsers: Any) -> None:
    """Add subcommands to ``psalm``; each sets ``func(args) -> exit code`` as its default.

    :param subparsers: the ``argparse`` subparsers action of the ``psalm`` parser.
    """


@hookspec
def psalm_cli_learn_arguments(parser: Any) -> None:
    """Add flags to ``psalm learn``.

    :param parser: the ``argparse`` parser of ``psalm learn``.
    """


@hookspec
def psalm_cli_learn_config(config: Any, args: Any) -> Any:
    """Adjust the configuration of a new ``psalm learn`` run from the plugin's flags.

    Implementations are applied in turn, each to the result of the one before; the core's own
    flags (seed, limits, environment) are applied after them.

    :param config: the :class:`psalm_core.config.LearnConfig` so far (``--config`` or the
        default; ``args.config`` is None when the user gave none).
    :param args: the parsed ``argparse`` namespace.
    :return: a new LearnConfig, or None to leave it as it is.
    """


@hookspec
def psalm_cli_resume(learner: Any, args: Any) -> None:
    """Adjust a resumed run from the plugin's flags (for example a larger budget).

    :param learner: the :class:`psalm_core.loop.Learner` about to continue.
    :param args: the parsed ``argparse`` namespace.
    """
