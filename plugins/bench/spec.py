"""What a grid is: domains x configurations x seeds, and each configuration's changes."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import attrs
from attrs import field, frozen

from psalm_core.config import LearnConfig, named_config
from psalm_core.errors import ConfigError


@frozen
class ConfigEntry:
    """One configuration of a grid: a named configuration with changes.

    ``series`` and ``x`` place the entry on an ablation curve (``series`` "random", ``x`` 5
    for the random sampler with v=5); ``needs_model`` marks entries with LLM components,
    which run only when a model is given.
    """

    label: str
    base: str
    overrides: dict = field(factory=dict, converter=dict)
    needs_model: bool = False
    series: str = ""
    x: float | None = None

    def build(self) -> LearnConfig:
        try:
            return named_config(self.base).evolve(name=self.label, **self.overrides)
        except TypeError as exc:
            raise ConfigError(f"configuration {self.label!r}: {exc}") from None


def _entries(values: Iterable[Any]) -> tuple[ConfigEntry, ...]:
    return tuple(v if isinstance(v, ConfigEntry) else ConfigEntry(label=v, base=v)
                 for v in values)


@frozen
class Grid:
    """Domains x configurations x seeds. ``tasks`` maps a domain to its training task (the
    paper's by default); ``chain`` learns a domain from several tasks in turn, each stage
    starting from the memory of the one before (the paper's continual learning)."""

    name: str
    domains: tuple[str, ...] = field(converter=tuple)
    configs: tuple[ConfigEntry, ...] = field(converter=_entries)
    seeds: tuple[int, ...] = field(default=(0, 1, 2), converter=tuple)
    time_limit: float = 10.0
    evaluate: bool = True
    max_iterations: int | None = None
    tasks: dict = field(factory=dict, converter=dict)
    chain: tuple[int, ...] = field(default=(), converter=tuple)
    description: str = ""
    # Published executed-step counts to compare with, per domain (a row of the NES table).
    anchors: dict = field(factory=dict, converter=dict)

    def evolve(self, **changes: Any) -> Grid:
        return attrs.evolve(self, **changes)
