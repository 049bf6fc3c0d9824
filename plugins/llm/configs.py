"""Putting a model into a configuration, and changing a run's budget.

A named configuration (``paper-llm`` and its ablations) names its LLM components without a
model; ``with_model`` fills the model, and any client parameter, into every ``llm`` component,
which is what ``psalm learn --llm MODEL`` does.
"""

from __future__ import annotations

from typing import Any

import attrs

from psalm_core.config import ComponentSpec, LearnConfig
from psalm_core.errors import ConfigError

LLM_COMPONENT = "llm"
# Components that hold a model client and take the client's parameters.
LLM_COMPONENTS = frozenset({LLM_COMPONENT, "llm-explore"})


def _inject(value: Any, params: dict[str, Any]) -> tuple[Any, bool]:
    if isinstance(value, ComponentSpec) and value.name in LLM_COMPONENTS:
        return ComponentSpec(value.name, {**value.params, **params}), True
    return value, False


def with_model(config: LearnConfig, model: str | None = None, **params: Any) -> LearnConfig:
    """``config`` with ``model`` (and ``params``, e.g. ``api_base``, ``temperature``,
    ``max_calls``, ``max_usd``, ``cache``) set on every ``llm`` sampler and generator.

    Parameters whose value is None are left out, so CLI flags that were not given change
    nothing. A configuration without any LLM component is a ConfigError.
    """
    given = {k: v for k, v in {"model": model, **params}.items() if v is not None}
    sampler, in_sampler = _inject(config.sampler, given)
    generators, found = [], in_sampler
    for generator in config.generators:
        value, hit = _inject(generator, given)
        generators.append(value)
        found = found or hit
    if not found:
        raise ConfigError(f"configuration {config.name!r} uses no LLM component; --llm needs "
                          "one such as paper-llm")
    return attrs.evolve(config, sampler=sampler, generators=tuple(generators))


def llm_clients(components: Any) -> list[Any]:
    """The LLM clients of a run's built components (``learner.state.components``)."""
    from psalm_plugins.llm.client import LLMClient
    from psalm_plugins.llm.components import LLMSemanticsGenerator, LLMTrajectorySampler
    from psalm_plugins.llm.explore import LLMThenExplore

    model_backed = (LLMSemanticsGenerator, LLMTrajectorySampler, LLMThenExplore)
    found = []
    for component in (components.sampler, *components.generators):
        client = component.client if isinstance(component, model_backed) else None
        if isinstance(client, LLMClient):
            found.append(client)
    return found


def set_budget(learner: Any, max_calls: int | None = None, max_usd: float | None = None) -> int:
    """Change the budgets of every LLM component of a learner (e.g. one just resumed).

    The budgets count the provider calls and dollars of the whole run, so a resumed run
    continues with ``max_calls`` minus what it already spent. Returns how many clients changed.
    """
    clients = llm_clients(learner.state.components)
    for client in clients:
        client.set_budget(max_calls=max_calls, max_usd=max_usd)
    return len(clients)


def set_failure_handling(learner: Any, timeout: float | None = None,
                         retries: int | None = None) -> int:
    """Change the request timeout and retries of every LLM component of a learner (e.g. one
    resumed after its provider hung); ``None`` leaves one as it is. Returns how many clients
    changed."""
    clients = llm_clients(learner.state.components)
    for client in clients:
        client.set_failure_handling(timeout=timeout, retries=retries)
    return len(clients)
