"""``psalm bench``: grids of learning runs (domains x configurations x seeds), their tables
and plots. See :mod:`.engine` for how a grid runs and :mod:`.grids` for the shipped ones."""

from __future__ import annotations

from typing import Any

from psalm_core.hookspecs import hookimpl
from psalm_plugins.bench.engine import GridResult, load_grid, run_grid
from psalm_plugins.bench.spec import ConfigEntry, Grid

__all__ = ["ConfigEntry", "Grid", "GridResult", "load_grid", "run_grid"]


@hookimpl
def psalm_cli_commands(subparsers: Any) -> None:
    from psalm_plugins.bench.cli import add_bench_parser

    add_bench_parser(subparsers)
