"""``psalm bench``: run a grid, then print its tables."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from psalm_core.cli import plugin_config, positive_int, positive_seconds
from psalm_core.problems import find_reference_set
from psalm_core.registry import default_registry


def add_bench_parser(subparsers: Any) -> None:
    pm, _ = default_registry()
    bench = subparsers.add_parser("bench", help="run a grid of domains x configurations x seeds")
    bench.add_argument("grid", nargs="?", help="shipped grid name (see --list), or a .toml "
                                               "or .py grid file")
    bench.add_argument("--list", action="store_true", help="list the shipped grids")
    bench.add_argument("--out", help="results folder (default bench/GRID); a grid run again "
                                     "there skips the cells that finished")
    bench.add_argument("--jobs", type=positive_int, default=2, help="cells run in parallel")
    bench.add_argument("--engine", default="local", choices=["local", "dask", "serial"],
                       help="local process pool, a Dask cluster, or one cell at a time")
    bench.add_argument("--scheduler", metavar="ADDRESS",
                       help="Dask scheduler to use (default: start a local cluster)")
    bench.add_argument("--domains", nargs="+",
                       help="only these domains, as the grid names them (e.g. ipc-dev/tsp)")
    bench.add_argument("--seeds", nargs="+", type=int, help="these seeds")
    bench.add_argument("--time-limit", type=positive_seconds,
                       help="planner seconds per evaluated task")
    bench.add_argument("--max-iterations", type=positive_int)
    bench.add_argument("--no-evaluate", action="store_true", help="learn only")
    bench.add_argument("--domains-root", type=Path,
                       help="folder of domain folders; entries SET/NAME are also looked up "
                            "beside it (default: shared/benchmarks/llmp found beside the "
                            "working directory, else the bundled domains)")
    bench.add_argument("--no-plots", action="store_true", help="tables only, no PNG plots")
    bench.add_argument("--rerun", action="store_true",
                       help="run every cell again, even those finished in --out")
    bench.add_argument("--quiet", action="store_true", help="no progress bar")
    bench.set_defaults(func=cmd_bench)
    pm.hook.psalm_cli_learn_arguments(parser=bench)


def cmd_bench(args: argparse.Namespace) -> int:
    from psalm_plugins.bench.engine import load_grid, run_grid
    from psalm_plugins.bench.grids import SHIPPED_GRIDS

    if args.list or not args.grid:
        for name, grid in SHIPPED_GRIDS.items():
            print(f"{name:<18} {grid.description}")
        return 0
    grid = load_grid(args.grid)
    changes: dict[str, Any] = {}
    for key in ("domains", "seeds", "time_limit", "max_iterations"):
        if getattr(args, key) is not None:
            changes[key] = getattr(args, key)
    if args.no_evaluate:
        changes["evaluate"] = False
    grid = grid.evolve(**changes)
    root = args.domains_root or find_reference_set(Path.cwd() / "grid") or find_reference_set(
        __file__)
    pm, _ = default_registry()
    model_config = None
    if getattr(args, "llm", None):
        def model_config(config: Any) -> Any:
            return plugin_config(pm, config,
                                  argparse.Namespace(**{**vars(args), "config": config.name}))
    out = Path(args.out) if args.out else Path("bench") / grid.name
    result = run_grid(grid, out, jobs=args.jobs, engine=args.engine, scheduler=args.scheduler,
                      domains_root=root, model_config=model_config, progress=not args.quiet,
                      plots=not args.no_plots, rerun=args.rerun,
                      require_root=args.domains_root is not None)
    print((out / "tables.md").read_text(), end="")
    print(f"\n{len(result.rows)} cells ({result.ran} run now, {result.reused} from an earlier "
          f"run, {len(result.failed)} failed) in {result.seconds:.0f} s with {args.engine} "
          f"engine, {args.jobs} workers; rows in {out / 'rows.csv'}")
    if result.skipped_needing_model:
        print(f"{result.skipped_needing_model} cells need a language model and were left out: "
              "give --llm MODEL to run them")
    return 0
