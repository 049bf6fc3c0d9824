"""psalm on PDDLGym: the ``pddlgym`` environment, and psalm's skeleton, task and true domain
read from a PDDLGym environment's own parsed domain and problems.

    skeleton, task = skeleton_and_task("PDDLEnvBlocks-v0", 0)
    config = named_config("explore").evolve(
        environment=ComponentSpec("pddlgym", {"env_id": "PDDLEnvBlocks-v0", "problem_index": 0}),
        errors="none", resets="never")
"""

from __future__ import annotations

from typing import Any

from psalm_core.components import BuildContext
from psalm_core.config import check_parameters
from psalm_core.errors import ConfigError
from psalm_core.hookspecs import Register, hookimpl
from psalm_core.types import Domain, Task
from psalm_pddlgym.convert import make_env, pddlgym_ids, translate, translate_task
from psalm_pddlgym.environment import PddlGymEnvironment

__all__ = ["PddlGymEnvironment", "build_pddlgym", "pddlgym_ids", "skeleton_and_task",
           "true_domain"]

PARAMETERS = ("env_id", "problem_index")


def true_domain(env_id: str) -> Domain:
    """The PDDLGym environment's domain with its semantics, for measuring what was learned."""
    return translate(env_id, make_env(env_id)).domain


def skeleton_and_task(env_id: str, problem_index: int = 0) -> tuple[Domain, Task]:
    """What the learner is given: the domain without semantics (types, constants, predicates,
    actions with typed parameters and a description) and problem ``problem_index`` (PDDLGym's
    order: its problem files sorted by name)."""
    env = make_env(env_id)
    domain = translate(env_id, env).domain
    return domain.skeleton(), translate_task(env_id, env, problem_index, domain)


def build_pddlgym(context: BuildContext, **params: Any) -> PddlGymEnvironment:
    """Factory of the ``pddlgym`` environment.

    :param env_id: a PDDLGym environment id, e.g. ``PDDLEnvBlocks-v0``.
    :param problem_index: which of its problems (default 0), in PDDLGym's order.
    """
    check_parameters("the pddlgym environment", params, PARAMETERS)
    if "env_id" not in params:
        raise ConfigError("the pddlgym environment needs env_id, a PDDLGym environment id "
                          "such as PDDLEnvBlocks-v0")
    environment = PddlGymEnvironment(params["env_id"], params.get("problem_index", 0),
                                     resets=context.resets)
    given, own = context.task, environment.task
    if (set(given.objects), given.init, set(given.goal)) != (
            set(own.objects), own.init, set(own.goal)):
        raise ConfigError(f"the run's task {given.name} is not problem "
                          f"{environment.problem_index} of {environment.env_id} ({own.name}); "
                          "give the task skeleton_and_task returns")
    return environment


@hookimpl
def psalm_register_environments(register: Register) -> None:
    register("pddlgym", build_pddlgym)


@hookimpl
def psalm_cli_commands(subparsers: Any) -> None:
    from psalm_pddlgym.cli import add_pddlgym_parser

    add_pddlgym_parser(subparsers)
