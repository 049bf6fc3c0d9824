"""The ``llm`` plugin: a trajectory sampler and a semantics generator driven by a language model
through litellm (PSALM sections 4.2, 4.3 and 5.4), with the paper's LLM baselines.

This module imports nothing heavy: litellm is imported on the first call to a model, so that a
``psalm`` command without an LLM starts as fast as before.
"""

from __future__ import annotations

from psalm_core.hookspecs import Register, hookimpl
from psalm_plugins.llm.client import LLMClient
from psalm_plugins.llm.components import (
    LLMSemanticsGenerator,
    LLMTrajectorySampler,
    build_llm_generator,
    build_llm_sampler,
)
from psalm_plugins.llm.configs import set_budget, with_model
from psalm_plugins.llm.parsing import ParseReport, parse_literals, parse_plan
from psalm_plugins.llm.prompting import PromptTemplates

__all__ = ["LLMClient", "LLMSemanticsGenerator", "LLMTrajectorySampler", "ParseReport",
           "PromptTemplates", "build_llm_generator", "build_llm_sampler", "parse_literals",
           "parse_plan", "set_budget", "with_model"]


@hookimpl
def psalm_register_trajectory_samplers(register: Register) -> None:
    from psalm_plugins.llm.explore import build_llm_explore

    register("llm", build_llm_sampler)
    register("llm-explore", build_llm_explore)


@hookimpl
def psalm_register_semantics_generators(register: Register) -> None:
    register("llm", build_llm_generator)


@hookimpl
def psalm_cli_learn_arguments(parser) -> None:
    from psalm_plugins.llm.cli import add_llm_arguments

    add_llm_arguments(parser)


@hookimpl
def psalm_cli_learn_config(args):
    """``--llm MODEL`` fills the model into every llm component; without ``--config`` it
    selects the paper's LLM configuration."""
    from psalm_core.config import named_config
    from psalm_plugins.llm.cli import apply_llm_arguments

    def change(config):
        if getattr(args, "llm", None) and not getattr(args, "config", None):
            config = named_config("paper-llm")
        return apply_llm_arguments(config, args)

    return change


@hookimpl
def psalm_cli_resume(learner, args) -> None:
    from psalm_plugins.llm.cli import apply_llm_arguments_on_resume

    apply_llm_arguments_on_resume(learner, args)


@hookimpl
def psalm_cli_commands(subparsers) -> None:
    from psalm_plugins.llm.cli import add_baseline_parser

    add_baseline_parser(subparsers)
