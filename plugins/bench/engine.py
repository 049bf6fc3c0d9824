"""Grids of learning runs: domains x configurations x seeds, one result row per cell.

A cell learns from the domain's training task and evaluates the learned domain on all tasks.
Rows go to ``results.jsonl`` as cells finish, so an interrupted grid continues where it
stopped; ``rows.csv``, ``rows.json`` and ``tables.md`` are rewritten at the end. Each cell
keeps its run directory (``runs/CELL``), which ``psalm learn --resume`` and ``psalm report``
read.

A domain entry is a bundled domain's name, a folder, or a folder in the domains root; an entry
that names its benchmark set (``ipc-dev/tsp``) is also looked up beside the root, so one grid
may take domains from several sets whether the root is a set (``shared/benchmarks/llmp``) or
the folder holding the sets (``shared/benchmarks``).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import logging
import os
import re
import runpy
import sys
import time
import tomllib
import traceback
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import attrs
from attrs import frozen

from psalm_core.config import LearnConfig
from psalm_core.errors import ConfigError, PsalmError
from psalm_plugins.bench.grids import SHIPPED_GRIDS
from psalm_plugins.bench.spec import ConfigEntry, Grid

RESULTS_FILE = "results.jsonl"
ROWS_CSV = "rows.csv"
ROWS_JSON = "rows.json"
TABLES_FILE = "tables.md"
EVALUATION_FILE = "evaluation.json"
CELL_FILE = "cell.txt"
# Runs that stopped for these reasons are continued (resumed) when the grid is restarted.
UNFINISHED_STOPS = ("budget", "backend_error", "interrupted")
ENGINES = ("local", "dask", "serial")
WORKER_STOP_SECONDS = 20.0  # how long a stopped bench waits for its workers to clean up

# Columns whose values depend on the machine's speed and load; everything else in a row is
# a function of the cell alone (see ``comparable``).
TIMING_COLUMNS = ("learn_seconds", "eval_seconds", "wall_seconds")
# Peak resident memory (MB) of the process while it learned, and of the largest subprocess
# (planner, VAL) the learn run waited for; machine-dependent like the timings.
MEMORY_COLUMNS = ("learn_peak_mb", "learn_subprocess_peak_mb")

COLUMNS = (
    "cell", "domain", "config", "series", "x", "seed", "task", "task_name", "status", "error",
    "success", "stop_reason", "exit_code", "stop_when", "errors", "reset_mode",
    "time_limits_hit",
    "iterations", "nr",
    "nes",
    "recall", "precision", "f1", "learned_literals", "true_literals", "undecided", "missed",
    "missed_unproven", "extra",
    "missed_detail", "extra_detail",
    "tasks_total", "solved_learned", "solved_true", "llm_calls", "cached_calls",
    "prompt_tokens", "completion_tokens", "llm_cost_usd", "prospection_steps",
    "trajectories_per_iteration", "candidate_trajectories", "failed_trajectories",
    "max_iterations", "time_limit", "continued_from", *TIMING_COLUMNS, *MEMORY_COLUMNS)


@frozen
class Cell:
    """One run of a grid, with everything a worker process needs."""

    domain: str
    domain_path: str
    entry: ConfigEntry
    config: LearnConfig
    seed: int
    task: str
    time_limit: float
    evaluate: bool
    run_dir: str
    chained: bool = False
    continue_from: str = ""
    continues_fingerprint: str = ""  # of the stage continued from: a changed stage reruns this
    fresh: bool = False  # start over even if the run directory holds this cell's run
    source: str = ""  # digest of the domain and task files

    @property
    def key(self) -> str:
        stage = f"__t{self.task}" if self.chained else ""
        domain, label = (re.sub(r"[^A-Za-z0-9._=+-]+", "-", text).strip("-.")
                         for text in (self.domain, self.entry.label))
        return f"{domain}__{label}__s{self.seed}{stage}"

    @property
    def learn_fingerprint(self) -> str:
        """Changes when anything that decides the learning run changes."""
        text = json.dumps([self.domain, self.source, self.config.describe(), self.task,
                           self.continues_fingerprint], sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @property
    def fingerprint(self) -> str:
        """Changes when anything that decides the cell's row changes; when only the
        evaluation settings change, the finished run is evaluated again, not relearned."""
        text = json.dumps([self.learn_fingerprint, self.time_limit, self.evaluate])
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------- grid files


def load_grid(ref: str | Path) -> Grid:
    """A shipped grid by name, a ``.toml`` file, or a ``.py`` file that defines ``GRID``."""
    path = Path(ref)
    if path.suffix == ".toml":
        return _grid_from_toml(path)
    if path.suffix == ".py":
        if not path.exists():
            raise ConfigError(f"grid file {path} does not exist")
        grid = runpy.run_path(str(path)).get("GRID")
        if not isinstance(grid, Grid):
            raise ConfigError(f"{path}: expected a variable GRID holding a "
                              "psalm_plugins.bench.Grid")
        return grid
    if str(ref) in SHIPPED_GRIDS:
        return SHIPPED_GRIDS[str(ref)]
    from psalm_core.errors import UnknownComponentError

    raise UnknownComponentError("grid", str(ref), SHIPPED_GRIDS)


_GRID_KEYS = {a.name for a in attrs.fields(Grid)}
_ENTRY_KEYS = {a.name for a in attrs.fields(ConfigEntry)}


def _grid_from_toml(path: Path) -> Grid:
    if not path.exists():
        raise ConfigError(f"grid file {path} does not exist")
    text = path.read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"(.*) \(at line (\d+), column (\d+)\)", str(exc))
        if found:
            raise ConfigError(f"{path}:{found[2]}:{found[3]}: {found[1]}") from None
        lines = text.splitlines() or [""]
        message = str(exc).replace(" (at end of document)", "")
        raise ConfigError(f"{path}:{len(lines)}:{len(lines[-1]) + 1}: {message} at the end "
                          "of the file") from None
    unknown = set(data) - _GRID_KEYS
    if unknown:
        raise ConfigError(f"{_where(path, text, sorted(unknown)[0])}: unknown grid key "
                          f"{sorted(unknown)[0]!r}; expected one of "
                          f"{', '.join(sorted(_GRID_KEYS))}")
    for key in ("name", "domains", "configs"):
        if key not in data:
            raise ConfigError(f"{path}: the grid needs {key!r}")
    entries = []
    for raw in data["configs"]:
        if isinstance(raw, str):
            entries.append(ConfigEntry(label=raw, base=raw))
            continue
        bad = set(raw) - _ENTRY_KEYS
        if bad or "label" not in raw:
            name = sorted(bad)[0] if bad else "label"
            raise ConfigError(f"{_where(path, text, name)}: a [[configs]] entry needs 'label' "
                              f"and 'base' and may have {', '.join(sorted(_ENTRY_KEYS))}; "
                              f"got {name!r}")
        entries.append(ConfigEntry(**{"base": raw["label"], **raw}))
    data["configs"] = entries
    try:
        grid = Grid(**data)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: a grid key has a value of the wrong type ({exc})") from None
    from psalm_core.config import NAMED_CONFIGS

    for entry in grid.configs:
        try:
            entry.build()
        except PsalmError as exc:
            needle = entry.base if entry.base not in NAMED_CONFIGS else entry.label
            raise ConfigError(f"{_where(path, text, repr(needle)[1:-1], quoted=True)}: "
                              f"{exc}") from None
    return grid


def _where(path: Path, text: str, needle: str, quoted: bool = False) -> str:
    """``path:line:column`` of the first mention of ``needle`` (as a TOML string when
    ``quoted``), or just ``path``."""
    for number, line in enumerate(text.splitlines(), start=1):
        column = max(line.find(f'"{needle}"'), line.find(f"'{needle}'")) if quoted \
            else line.find(needle)
        if column >= 0:
            return f"{path}:{number}:{column + 1}"
    return str(path)


# ---------------------------------------------------------------------------- planning a grid


def resolve_domain(name: str, domains_root: Path | None, require_root: bool = False
                   ) -> tuple[Path, bool]:
    """The folder of domain ``name`` and whether it is a bundled one: in ``domains_root`` (or
    beside it, for an entry ``SET/NAME``), a folder path, or a bundled domain (not when
    ``require_root``)."""
    from psalm_core.problems import bundled_domains

    if domains_root is not None:
        roots = [domains_root, domains_root.parent] if "/" in name else [domains_root]
        for root in roots:
            if (root / name / "domain.pddl").exists():
                return (root / name).resolve(), False
    if require_root:
        raise ConfigError(f"domain {name!r} not found in {domains_root}"
                          f"{_set_hint(name, domains_root)}")
    path = Path(name)
    if (path / "domain.pddl").exists():
        return path.resolve(), False
    bundled = bundled_domains()
    if name in bundled:
        return Path(bundled[name]), True
    where = f" in {domains_root} or" if domains_root else ""
    raise ConfigError(f"domain {name!r} not found{where} among the bundled domains "
                      f"({', '.join(sorted(bundled))}){_set_hint(name, domains_root)}")


def _set_hint(name: str, domains_root: Path | None) -> str:
    """"; did you mean ipc-dev/hanoi?" when a benchmark set in or beside the root has it."""
    if domains_root is None or "/" in name:
        return ""
    found = sorted({f"{folder.parent.name}/{name}"
                    for root in (domains_root, domains_root.parent)
                    for folder in root.glob(f"*/{name}") if (folder / "domain.pddl").exists()})
    return f"; did you mean {' or '.join(found)}?" if found else ""


def _digest(*paths: Path) -> str:
    data = hashlib.sha256()
    for path in paths:
        data.update(path.read_bytes())
    return data.hexdigest()[:16]


def plan_cells(grid: Grid, out: Path, domains_root: Path | None,
               model_config: Callable[[LearnConfig], LearnConfig] | None = None,
               require_root: bool = False) -> list[Cell]:
    """The grid's cells in order. Entries that need a model are left out without one."""
    from psalm_core.problems import open_domain

    cells = []
    for domain in grid.domains:
        path, bundled = resolve_domain(domain, domains_root, require_root)
        folder = open_domain(domain if bundled else path)
        label = folder.name
        for entry in grid.configs:
            if entry.needs_model and model_config is None:
                continue
            config = entry.build()
            if entry.needs_model:
                config = model_config(config)
            if grid.max_iterations is not None:
                config = config.evolve(max_iterations=grid.max_iterations)
            for seed in grid.seeds:
                seeded = config.evolve(seed=seed)
                tasks = grid.chain or (grid.tasks.get(domain, folder.training_task),)
                previous, previous_fingerprint = "", ""
                for task in tasks:
                    source = _digest(path / "domain.pddl", folder.task_path(task))
                    cell = Cell(domain=label, domain_path=str(path), entry=entry,
                                config=seeded, seed=seed, task=str(task), source=source,
                                time_limit=grid.time_limit, evaluate=grid.evaluate,
                                run_dir="", chained=bool(grid.chain),
                                continue_from=previous,
                                continues_fingerprint=previous_fingerprint)
                    cell = attrs.evolve(cell, run_dir=str(out / "runs" / cell.key))
                    cells.append(cell)
                    previous = cell.run_dir if grid.chain else ""
                    previous_fingerprint = cell.fingerprint if grid.chain else ""
    keys = [cell.key for cell in cells]
    clash = sorted({key for key in keys if keys.count(key) > 1})
    if clash:
        raise ConfigError(f"grid {grid.name!r}: configuration labels or domains that differ "
                          f"only in punctuation give the same cell name {clash[0]!r}")
    return cells


def cells_needing_model(grid: Grid) -> int:
    entries = sum(entry.needs_model for entry in grid.configs)
    return entries * len(grid.domains) * len(grid.seeds) * max(1, len(grid.chain))


# ---------------------------------------------------------------------------- one cell


def run_cell(cell: Cell, own_process: bool = False) -> dict:
    """Learn, then evaluate; never raises: a failure becomes a row with status "error".

    ``own_process`` says that the process runs this cell alone (the local engine's), so that
    the peak memory of the subprocesses it waited for is the learn run's."""
    import structlog

    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR),
                        cache_logger_on_first_use=False)
    started = time.perf_counter()
    row = _base_row(cell)
    try:
        row.update(_learn_and_evaluate(cell, own_process))
        row["status"] = "ok"
    except Exception as exc:  # a grid goes on past a failed cell; the row says why
        row["status"] = "error"
        row["exit_code"] = 1
        row["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0][:500]
        run_dir = Path(cell.run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "error.txt").write_text(traceback.format_exc())
    row["wall_seconds"] = round(time.perf_counter() - started, 2)
    return row


def _base_row(cell: Cell) -> dict:
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    config = cell.config
    row.update(cell=cell.key, domain=cell.domain, config=cell.entry.label,
               series=cell.entry.series, x=cell.entry.x, seed=cell.seed, task=cell.task,
               error="", prospection_steps=config.prospection_steps,
               trajectories_per_iteration=config.trajectories_per_iteration,
               candidate_trajectories=config.candidate_trajectories,
               failed_trajectories=config.failed_trajectories,
               max_iterations=config.max_iterations, time_limit=cell.time_limit,
               continued_from=Path(cell.continue_from).name if cell.continue_from else "",
               fingerprint=cell.fingerprint)
    return row


def _learn_and_evaluate(cell: Cell, own_process: bool = False) -> dict:
    from psalm_core.evaluation import evaluate
    from psalm_core.loop import STATE_FILE, Learner
    from psalm_core.metrics import unproven_missed
    from psalm_core.problems import open_domain

    folder = open_domain(cell.domain_path)
    run_dir = Path(cell.run_dir)
    peak_measured = _reset_peak_memory() or own_process
    started = time.perf_counter()
    marker = run_dir / CELL_FILE
    same_cell = (not cell.fresh and marker.exists()
                 and marker.read_text().strip() == cell.learn_fingerprint)
    if same_cell and (run_dir / STATE_FILE).exists():
        # Interrupted, or finished without its row written: the run goes on from its state
        # (a finished one stops at once).
        learner = Learner.resume(run_dir)
    else:
        if run_dir.exists():
            _clear_run(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        marker.write_text(cell.learn_fingerprint + "\n")
        task = folder.task(cell.task)
        learner = Learner.create(cell.config, folder.domain.skeleton(), task,
                                 true_domain=folder.domain, run_dir=run_dir,
                                 domain_label=cell.domain,
                                 continue_from=cell.continue_from or None,
                                 domain_folder=folder.path)
    summary = learner.run()
    learn_seconds = time.perf_counter() - started
    peak_mb = _peak_memory_mb() if peak_measured else None
    subprocess_peak_mb = _max_rss_mb(children=True) if own_process else None
    row: dict[str, Any] = {
        "task_name": summary.task, "success": summary.success,
        "stop_reason": summary.stop_reason, "exit_code": summary.exit_code,
        "stop_when": summary.stop_when,
        "errors": summary.errors,
        "reset_mode": summary.reset_mode,
        "time_limits_hit": sum((summary.time_limits_hit or {}).values()),
        "iterations": summary.iterations,
        "nr": summary.resets, "nes": summary.executed_steps, "recall": summary.recall,
        "precision": summary.precision, "f1": summary.f1,
        "learned_literals": summary.learned_literals, "true_literals": summary.true_literals,
        "undecided": sum(len(items) for items in summary.undecided.values()),
        "missed": _count(summary.missed_literals), "extra": _count(summary.extra_literals),
        "missed_unproven": _count(unproven_missed(summary.missed_literals, summary.undecided)),
        "missed_detail": _detail(summary.missed_literals),
        "extra_detail": _detail(summary.extra_literals),
        "llm_calls": summary.llm_calls, "cached_calls": summary.cached_calls,
        "prompt_tokens": summary.prompt_tokens, "completion_tokens": summary.completion_tokens,
        "llm_cost_usd": summary.llm_cost_usd, "learn_seconds": round(learn_seconds, 2),
        "learn_peak_mb": _round(peak_mb), "learn_subprocess_peak_mb": _round(subprocess_peak_mb)}
    if cell.evaluate:
        started = time.perf_counter()
        report = evaluate(folder, learner.learned_domain(), time_limit=cell.time_limit, jobs=1,
                          learned_file=str(run_dir / "learned-domain.pddl"))
        (run_dir / EVALUATION_FILE).write_text(json.dumps(report.to_json(), indent=2))
        row.update(tasks_total=report.tasks_total, solved_learned=report.tasks_solved_learned,
                   solved_true=report.tasks_solved_true,
                   eval_seconds=round(time.perf_counter() - started, 2))
    return row


def _reset_peak_memory() -> bool:
    """Set this process's peak resident memory back to its current size, so that a peak read
    later is that of what ran in between; False where the system cannot."""
    # NOTE: writing 5 to clear_refs resets VmHWM (Linux 4.0 and later); ru_maxrss cannot be reset.
    try:
        with open("/proc/self/clear_refs", "w") as handle:
            handle.write("5")
    except OSError:
        return False
    return True


def _peak_memory_mb() -> float | None:
    """This process's peak resident memory: VmHWM where Linux has it, else ru_maxrss."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return _max_rss_mb(children=False)


def _max_rss_mb(children: bool) -> float | None:
    """``ru_maxrss`` of this process, or of its largest waited-for subprocess."""
    try:
        import resource
    except ImportError:  # not on Windows
        return None
    usage = resource.getrusage(resource.RUSAGE_CHILDREN if children else resource.RUSAGE_SELF)
    # NOTE: macOS counts ru_maxrss in bytes, Linux in KiB.
    return usage.ru_maxrss / (2**20 if sys.platform == "darwin" else 1024)


def _round(megabytes: float | None) -> float | None:
    return None if megabytes is None else round(megabytes, 1)


def _count(literals: dict) -> int:
    return sum(len(items) for items in literals.values())


def _detail(literals: dict, limit: int = 400) -> str:
    text = "; ".join(f"{action}: {', '.join(items)}" for action, items in literals.items())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _clear_run(run_dir: Path) -> None:
    for path in run_dir.iterdir():
        if path.is_file():
            path.unlink()


# ---------------------------------------------------------------------------- engines


def _serial(cells: Sequence[Cell], jobs: int, scheduler: str | None) -> Iterator[dict]:
    for cell in cells:
        yield run_cell(cell)


def _local(cells: Sequence[Cell], jobs: int, scheduler: str | None) -> Iterator[dict]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from psalm_core.processes import die_with_parent

    # A fresh process per cell, so that a row's peak memory is that cell's alone. A worker
    # ends with psalm bench, however that ends, and ends its own backends on the way out.
    pool = ProcessPoolExecutor(max_workers=max(1, jobs), max_tasks_per_child=1,
                               mp_context=multiprocessing.get_context("spawn"),
                               initializer=die_with_parent, initargs=(os.getpid(),))
    try:
        futures = [pool.submit(run_cell, cell, True) for cell in cells]
        for future in as_completed(futures):
            yield future.result()
    except BaseException:
        # Ctrl-C or SIGTERM: the cells running stop at once (their run directories keep
        # their last finished iteration, which the next run of the grid resumes).
        # Each is waited for while it ends its backends and removes its scratch folder: the
        # death signal that psalm's own exit sends would cut that short.
        workers = [w for w in (getattr(pool, "_processes", None) or {}).values() if w.is_alive()]
        for worker in workers:
            worker.terminate()
        deadline = time.monotonic() + WORKER_STOP_SECONDS
        for worker in workers:
            worker.join(max(0.0, deadline - time.monotonic()))
            if worker.is_alive():
                worker.kill()  # its scratch folder is swept by the next psalm start
        raise
    finally:
        # The queued cells are dropped, not run; the rows written so far stay.
        pool.shutdown(wait=False, cancel_futures=True)


def _dask(cells: Sequence[Cell], jobs: int, scheduler: str | None) -> Iterator[dict]:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError("--engine dask needs Dask distributed: pip install "
                          "'psalm-planning[cluster]'") from None
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        # NOTE: pure=False gives each submission a key of its own, so two grids on one
        # scheduler never share a result.
        futures = [client.submit(run_cell, cell, pure=False) for cell in cells]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.cancel([f for f in futures if not f.done()])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


_ENGINE_FUNCTIONS = {"serial": _serial, "local": _local, "dask": _dask}


# ---------------------------------------------------------------------------- running a grid


@frozen
class GridResult:
    out: Path
    rows: tuple[dict, ...]
    ran: int
    reused: int
    skipped_needing_model: int
    seconds: float

    @property
    def failed(self) -> tuple[dict, ...]:
        return tuple(row for row in self.rows if row["status"] != "ok")


def read_results(out: Path) -> dict[str, dict]:
    """The latest row per cell in ``results.jsonl`` (a torn last line is ignored)."""
    rows: dict[str, dict] = {}
    path = out / RESULTS_FILE
    if not path.exists():
        return rows
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        rows[row["cell"]] = row
    return rows


def run_grid(grid: Grid, out: str | Path, *, jobs: int = 2, engine: str = "local",
             scheduler: str | None = None, domains_root: str | Path | None = None,
             model_config: Callable[[LearnConfig], LearnConfig] | None = None,
             progress: bool = False, plots: bool = False, rerun: bool = False,
             require_root: bool = False) -> GridResult:
    """Run the cells of ``grid`` not yet finished in ``out`` (all of them with ``rerun``)
    and write rows and tables."""
    if engine not in ENGINES:
        raise ConfigError(f"engine must be one of {', '.join(ENGINES)}; got {engine!r}")
    started = time.perf_counter()
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    root = Path(domains_root) if domains_root is not None else None
    cells = plan_cells(grid, out, root, model_config, require_root)
    (out / "grid.json").write_text(json.dumps(_describe(grid, cells), indent=2))
    done = {} if rerun else read_results(out)
    finished = {cell.key for cell in cells
                if done.get(cell.key, {}).get("status") == "ok"
                and done[cell.key].get("stop_reason") not in UNFINISHED_STOPS
                and done[cell.key].get("fingerprint") == cell.fingerprint}
    pending = [attrs.evolve(cell, fresh=rerun) for cell in cells if cell.key not in finished]
    # A chain's later stages need the earlier ones: they run stage by stage.
    waves = _waves(pending)
    bar = _progress_bar(len(cells), len(finished), progress)
    with open(out / RESULTS_FILE, "a", encoding="utf-8") as results:
        for wave in waves:
            for row in _ENGINE_FUNCTIONS[engine](wave, jobs, scheduler):
                results.write(json.dumps(row, sort_keys=True) + "\n")
                results.flush()
                done[row["cell"]] = row
                if bar is not None:
                    bar.set_postfix_str(f"{row['cell']} {row['status']}", refresh=False)
                    bar.update(1)
    if bar is not None:
        bar.close()
    rows = tuple(done[cell.key] for cell in cells if cell.key in done)
    write_rows(out, rows)
    from psalm_plugins.bench.tables import grid_tables

    (out / TABLES_FILE).write_text(grid_tables(rows, title=grid.name, anchors=grid.anchors))
    if plots:
        from psalm_plugins.bench.plots import write_plots

        write_plots(rows, out)
    return GridResult(out=out, rows=rows, ran=len(pending), reused=len(finished),
                      skipped_needing_model=0 if model_config else cells_needing_model(grid),
                      seconds=time.perf_counter() - started)


def _waves(cells: list[Cell]) -> list[list[Cell]]:
    """Cells grouped so that a chain stage runs after the stage it continues."""
    waves: list[list[Cell]] = []
    depth: dict[str, int] = {}
    for cell in cells:
        level = depth.get(cell.continue_from, -1) + 1 if cell.continue_from else 0
        depth[cell.run_dir] = level
        while len(waves) <= level:
            waves.append([])
        waves[level].append(cell)
    return waves


def _progress_bar(total: int, initial: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="cell", file=sys.stderr, dynamic_ncols=True)


def _describe(grid: Grid, cells: Sequence[Cell]) -> dict:
    return {"name": grid.name, "description": grid.description, "domains": list(grid.domains),
            "seeds": list(grid.seeds), "time_limit": grid.time_limit,
            "evaluate": grid.evaluate, "chain": list(grid.chain), "anchors": grid.anchors,
            "configs": [attrs.asdict(entry) for entry in grid.configs],
            "cells": [{"cell": c.key, "fingerprint": c.fingerprint,
                       "config": c.config.describe()} for c in cells]}


def write_rows(out: Path, rows: Sequence[dict]) -> None:
    columns = list(COLUMNS)
    (out / ROWS_JSON).write_text(json.dumps(
        [{column: row.get(column) for column in columns} for row in rows], indent=2))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: "" if row.get(k) is None else row.get(k) for k in columns})
    (out / ROWS_CSV).write_text(buffer.getvalue())


def comparable(row: dict) -> dict:
    """A row without the columns that depend on the machine: its speed, load and memory."""
    return {k: v for k, v in row.items() if k not in TIMING_COLUMNS + MEMORY_COLUMNS}
