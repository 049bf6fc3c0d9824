"""``psalm bench``: grids of learning runs, resumable, with tables, plots and a Dask engine."""

from __future__ import annotations

import csv
import json
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from psalm_core.cli import main
from psalm_core.config import DEFAULT_CONFIG
from psalm_core.errors import ConfigError
from psalm_core.metrics import unproven_missed
from psalm_plugins.bench.engine import (
    COLUMNS,
    MEMORY_COLUMNS,
    ConfigEntry,
    Grid,
    comparable,
    load_grid,
    plan_cells,
    read_results,
    run_grid,
)
from psalm_plugins.bench.grids import IPC_DEV_DOMAINS, PAPER_DOMAINS, SHIPPED_GRIDS
from psalm_plugins.bench.plots import write_plots
from psalm_plugins.bench.tables import gaps_and_cost, grid_tables

SMALL = Grid(name="small", domains=("grippers", "blocksworld"), configs=("explore",),
             seeds=(0,), time_limit=5.0)


def _png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def small_grid(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "small"
    return out, run_grid(SMALL, out, engine="serial", plots=True)


def test_grid_writes_one_row_per_cell_with_the_measures(small_grid):
    out, result = small_grid
    assert [row["cell"] for row in result.rows] == ["grippers__explore__s0",
                                                   "blocksworld__explore__s0"]
    for row in result.rows:
        assert row["status"] == "ok", row["error"]
        assert row["success"] and row["recall"] == 1.0 and row["precision"] == 1.0
        assert row["tasks_total"] == 10 and row["solved_learned"] == row["solved_true"] == 10
        assert row["nes"] > 0 and row["iterations"] > 0 and row["learn_seconds"] > 0
        assert row["llm_calls"] == 0
        run_dir = out / "runs" / row["cell"]
        summary = json.loads((run_dir / "summary.json").read_text())
        assert summary["executed_steps"] == row["nes"] and summary["resets"] == row["nr"]
        assert json.loads((run_dir / "evaluation.json").read_text())["tasks_solved_learned"] == 10
    with open(out / "rows.csv", newline="") as handle:
        csv_rows = list(csv.DictReader(handle))
    assert list(csv_rows[0]) == list(COLUMNS)
    assert [int(r["nes"]) for r in csv_rows] == [r["nes"] for r in result.rows]
    assert json.loads((out / "rows.json").read_text())[1]["domain"] == "blocksworld"


def test_tables_follow_the_paper_layout(small_grid):
    out, result = small_grid
    text = (out / "tables.md").read_text()
    assert "| config | grippers | blocksworld |" in text
    assert "| explore | 100 | 100 |" in text  # plan success rate, table 2
    assert "| true domain | 100 | 100 |" in text
    nes = {row["domain"]: row["nes"] for row in result.rows}
    assert f"| explore | {nes['grippers']} | {nes['blocksworld']} |" in text


def test_plots_are_pngs(small_grid):
    out, _ = small_grid
    for name in ("nes.png", "nr.png"):
        width, height = _png_size(out / name)
        assert width >= 600 and height >= 400
        assert (out / name).stat().st_size > 10_000


def test_a_finished_grid_is_not_run_again(small_grid):
    out, first = small_grid
    again = run_grid(SMALL, out, engine="serial")
    assert (again.ran, again.reused) == (0, 2)
    assert [comparable(r) for r in again.rows] == [comparable(r) for r in first.rows]


def test_a_lost_row_is_rebuilt_from_the_run_directory(small_grid, tmp_path):
    out, first = small_grid
    results = out / "results.jsonl"
    saved = results.read_text()
    lines = saved.splitlines()
    results.write_text(lines[0] + "\n" + lines[1][:20])  # the second row torn mid-write
    log_before = (out / "runs" / "blocksworld__explore__s0" / "log.jsonl").read_text()
    try:
        again = run_grid(SMALL, out, engine="serial")
        assert (again.ran, again.reused) == (1, 1)
        assert comparable(again.rows[1]) == comparable(first.rows[1])
        # resumed from its saved state, which had finished: no iteration ran again
        assert (out / "runs" / "blocksworld__explore__s0" / "log.jsonl").read_text() \
            == log_before
    finally:
        results.write_text(saved)


def test_a_failed_cell_is_recorded_and_the_grid_goes_on(tmp_path):
    grid = Grid(name="faulty", domains=("grippers",), seeds=(0,), evaluate=False,
                configs=(ConfigEntry("broken", "paper-random", {"sampler": "no-such"}),
                         ConfigEntry("explore", "explore")))
    result = run_grid(grid, tmp_path, engine="serial")
    broken, fine = result.rows
    assert broken["status"] == "error"
    assert "no-such" in broken["error"] and "trajectory sampler" in broken["error"]
    assert (tmp_path / "runs" / broken["cell"] / "error.txt").read_text().startswith(
        "Traceback")
    assert fine["status"] == "ok" and fine["success"]
    assert "## Failed cells" in (tmp_path / "tables.md").read_text()
    # a failed cell is tried again when the grid is restarted
    again = run_grid(grid, tmp_path, engine="serial")
    assert (again.ran, again.reused) == (1, 1)


def test_a_changed_configuration_reruns_its_cells(tmp_path):
    grid = Grid(name="g", domains=("grippers",), configs=("explore",), seeds=(0,),
                evaluate=False)
    run_grid(grid, tmp_path, engine="serial")
    changed = grid.evolve(max_iterations=3)
    result = run_grid(changed, tmp_path, engine="serial")
    assert result.ran == 1
    assert result.rows[0]["max_iterations"] == 3 and result.rows[0]["iterations"] <= 3
    assert run_grid(changed, tmp_path, engine="serial").ran == 0
    again = run_grid(changed, tmp_path, engine="serial", rerun=True)
    assert again.ran == 1 and comparable(again.rows[0]) == comparable(result.rows[0])


def test_new_evaluation_settings_evaluate_again_without_relearning(tmp_path):
    grid = Grid(name="g", domains=("grippers",), configs=("explore",), seeds=(0,),
                evaluate=False)
    first = run_grid(grid, tmp_path, engine="serial")
    log = tmp_path / "runs" / "grippers__explore__s0" / "log.jsonl"
    learned = log.read_text()
    evaluated = run_grid(grid.evolve(evaluate=True, time_limit=5.0), tmp_path, engine="serial")
    assert evaluated.ran == 1 and log.read_text() == learned
    row = evaluated.rows[0]
    assert row["solved_learned"] == row["tasks_total"] == 10
    assert row["nes"] == first.rows[0]["nes"]


@pytest.mark.long
def test_dask_local_cluster_gives_identical_rows(small_grid, tmp_path):
    pytest.importorskip("dask.distributed")
    _, serial = small_grid
    result = run_grid(SMALL, tmp_path, engine="dask", jobs=2)
    assert [comparable(r) for r in result.rows] == [comparable(r) for r in serial.rows]


def test_local_process_pool_gives_identical_rows(small_grid, tmp_path):
    _, serial = small_grid
    result = run_grid(SMALL, tmp_path, engine="local", jobs=2)
    assert [comparable(r) for r in result.rows] == [comparable(r) for r in serial.rows]


def test_continual_chain_starts_each_stage_from_the_last(tmp_path):
    grid = Grid(name="chain", domains=("storage",), configs=("paper-random",), seeds=(0,),
                chain=(1, 2, 3), evaluate=False)
    result = run_grid(grid, tmp_path, engine="serial")
    first, second, third = result.rows
    assert [r["task"][-1] for r in result.rows] == ["1", "2", "3"]
    assert first["continued_from"] == "" and second["continued_from"] == first["cell"]
    assert third["continued_from"] == second["cell"]
    # each stage knows at least what the one before learned
    assert first["recall"] <= second["recall"] <= third["recall"]
    log = (tmp_path / "runs" / second["cell"] / "log.jsonl").read_text().splitlines()
    assert json.loads(log[0])["learned_literals"] >= first["learned_literals"]
    assert "| paper-random (task 2) |" in grid_tables(result.rows)


@pytest.mark.litellm
@pytest.mark.long
def test_llm_cells_run_only_with_a_model(tmp_path):
    from psalm_core.problems import open_domain
    from psalm_plugins.llm import with_model
    from psalm_plugins.llm.testing import OracleModel, script_provider

    grid = Grid(name="llm", domains=("grippers",), seeds=(0,), evaluate=False,
                configs=(ConfigEntry("PSALM", "paper-llm", needs_model=True),
                         ConfigEntry("explore", "explore")))
    without = run_grid(grid, tmp_path / "without", engine="serial")
    assert [r["config"] for r in without.rows] == ["explore"]
    assert without.skipped_needing_model == 1
    folder = open_domain("grippers")
    oracle = OracleModel(folder.domain, folder.task(1))
    with script_provider({"oracle": oracle}):
        result = run_grid(grid, tmp_path / "with", engine="serial",
                          model_config=lambda c: with_model(c, "psalm-script/oracle",
                                                            cache="off", backoff=0))
    psalm = result.rows[0]
    assert psalm["config"] == "PSALM" and psalm["status"] == "ok", psalm["error"]
    assert psalm["success"] and psalm["llm_calls"] == sum(oracle.answered.values()) > 0
    assert "## LLM calls" in (tmp_path / "with" / "tables.md").read_text()


def test_ablation_rows_get_a_curve(tmp_path):
    rows = []
    for x, nes in ((0, 40), (5, 20), (10, 10)):
        rows.append(dict.fromkeys(COLUMNS) | {
            "cell": f"grippers__v={x}", "domain": "grippers", "config": f"random v={x}",
            "series": "random", "x": x, "seed": 0, "status": "ok", "success": True,
            "nes": nes, "nr": 1})
    written = write_plots(rows, tmp_path)
    assert [p.name for p in written] == ["nes.png", "nr.png", "ablation-nes.png"]
    assert _png_size(tmp_path / "ablation-nes.png")[0] > 200


def test_shipped_grids_cover_the_paper():
    assert SHIPPED_GRIDS["default"].configs[0].base == "explore"
    assert {"default", "explore", "table2", "figure4", "ablation-v", "ablation-l", "ablation-k",
            "ablation-g", "continual-storage"} <= set(SHIPPED_GRIDS)
    figure4 = SHIPPED_GRIDS["figure4"]
    assert len([e for e in figure4.configs if e.needs_model]) == 5
    assert [e.x for e in SHIPPED_GRIDS["ablation-v"].configs if e.series == "random"] == [
        0, 1, 5, 10]
    for grid in SHIPPED_GRIDS.values():
        for entry in grid.configs:
            entry.build()  # every entry names a known configuration and valid fields


def test_domains_by_path_and_by_name(tmp_path, llmp):
    from psalm_core.problems import bundled_domains

    # One iteration per cell: which domain and task a cell learns from is what is tested.
    bundled = Grid(name="g", domains=("grippers",), configs=("explore",), seeds=(0,),
                   evaluate=False, max_iterations=1)
    first = run_grid(bundled, tmp_path, engine="serial")
    assert first.rows[0]["task"] == "1"  # a bundled domain learns from its first task
    # the same name in another folder is another domain: its cells run again
    reference = run_grid(bundled, tmp_path, engine="serial", domains_root=llmp)
    assert reference.ran == 1 and reference.rows[0]["task"] == "2"
    with pytest.raises(ConfigError, match="not found in"):
        run_grid(bundled, tmp_path, engine="serial", domains_root=tmp_path,
                 require_root=True)
    by_path = bundled.evolve(domains=(str(bundled_domains()["grippers"]),))
    result = run_grid(by_path, tmp_path / "p", engine="serial")
    assert result.rows[0]["cell"] == "grippers__explore__s0"
    assert (tmp_path / "p" / "runs" / "grippers__explore__s0" / "summary.json").exists()


def test_labels_that_name_the_same_cell_are_refused(tmp_path):
    grid = Grid(name="clash", domains=("grippers",), seeds=(0,),
                configs=(ConfigEntry("w/o x", "explore"), ConfigEntry("w-o x", "explore")))
    with pytest.raises(ConfigError, match="grippers__w-o-x__s0"):
        run_grid(grid, tmp_path, engine="serial")


def test_toml_grid_file(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text('name = "mine"\ndomains = ["grippers"]\nseeds = [3]\n'
                    '[[configs]]\nlabel = "v5"\nbase = "paper-random"\n'
                    'overrides = { prospection_steps = 5 }\nseries = "random"\nx = 5\n')
    grid = load_grid(path)
    assert grid.seeds == (3,) and grid.configs[0].build().prospection_steps == 5
    assert grid.configs[0].x == 5


@pytest.mark.parametrize("text, expected", [
    ('name = "g"\ndomains = ["grippers"]\nconfigs = ["explore"]\nsede = [1]\n',
     "grid.toml:4:1: unknown grid key 'sede'"),
    ('name = "g"\ndomains = ["grippers"]\n[[configs]]\nlabel = "a"\nbase = "nope"\n',
     "grid.toml:5:8: unknown configuration 'nope'"),
    ('name = "g"\ndomains = ["grippers"\n', "grid.toml:2:22: Unclosed array at the end"),
])
def test_bad_grid_file_is_one_line_and_exit_1(tmp_path, capsys, text, expected):
    path = tmp_path / "grid.toml"
    path.write_text(text)
    with pytest.raises(ConfigError):
        load_grid(path)
    assert main(["bench", str(path), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err


def test_python_grid_file_and_cli(tmp_path, capsys):
    path = tmp_path / "grid.py"
    path.write_text("from psalm_plugins.bench.engine import Grid\n"
                    "GRID = Grid(name='py', domains=['grippers'], configs=['explore'], "
                    "seeds=[0], evaluate=False)\n")
    assert main(["bench", str(path), "--out", str(tmp_path / "out"), "--quiet",
                 "--no-plots", "--engine", "serial"]) == 0
    out = capsys.readouterr().out
    assert "| explore | 100.0 |" in out and "1 cells (1 run now, 0 from an earlier run" in out
    assert read_results(tmp_path / "out")["grippers__explore__s0"]["status"] == "ok"
    assert main(["bench", "--list"]) == 0
    assert "continual-storage" in capsys.readouterr().out


@pytest.mark.litellm
def test_cli_gives_the_model_to_the_cells_that_need_one(tmp_path, capsys):
    from psalm_core.problems import open_domain
    from psalm_plugins.llm.testing import OracleModel, script_provider

    path = tmp_path / "grid.toml"
    path.write_text('name = "llm"\ndomains = ["grippers"]\nseeds = [0]\nevaluate = false\n'
                    '[[configs]]\nlabel = "PSALM"\nbase = "paper-llm"\nneeds_model = true\n')
    args = ["bench", str(path), "--out", str(tmp_path / "out"), "--engine", "serial",
            "--quiet", "--no-plots"]
    assert main(args) == 0
    assert "1 cells need a language model and were left out" in capsys.readouterr().out
    folder = open_domain("grippers")
    oracle = OracleModel(folder.domain, folder.task(1))
    with script_provider({"oracle": oracle}):
        assert main([*args, "--llm", "psalm-script/oracle", "--llm-cache", "off",
                     "--max-llm-calls", "500"]) == 0
    row = read_results(tmp_path / "out")["grippers__PSALM__s0"]
    assert row["status"] == "ok" and row["success"]
    assert row["llm_calls"] == sum(oracle.answered.values()) > 0


# ---------------------------------------------------------------------------- two benchmark sets

TWO_SETS = Grid(name="two-sets", domains=("alpha/grippers-mini", "beta/blocks-mini"),
                configs=(DEFAULT_CONFIG,), seeds=(0,), time_limit=5.0)


@pytest.fixture(scope="module")
def benchmark_sets(tmp_path_factory):
    """Two sets of one domain each, two tasks per domain, made from bundled domains."""
    from psalm_core.problems import bundled_domains

    sets = tmp_path_factory.mktemp("benchmarks")
    for name, source in (("alpha/grippers-mini", "grippers"), ("beta/blocks-mini", "blocksworld")):
        folder = sets / name
        folder.mkdir(parents=True)
        for file in ("domain.pddl", "p01.pddl", "p02.pddl"):
            (folder / file).write_text((bundled_domains()[source] / file).read_text())
    return sets


@pytest.fixture(scope="module")
def two_sets_serial(benchmark_sets, tmp_path_factory):
    # The root is one set, as the default shared/benchmarks/llmp is; the other lies beside it.
    out = tmp_path_factory.mktemp("two-sets")
    return run_grid(TWO_SETS, out, engine="serial", domains_root=benchmark_sets / "alpha")


def test_a_grid_takes_domains_from_two_sets_with_gaps_and_cost(two_sets_serial):
    result = two_sets_serial
    assert [row["cell"] for row in result.rows] == ["grippers-mini__explore__s0",
                                                   "blocks-mini__explore__s0"]
    for row in result.rows:
        assert row["status"] == "ok", row["error"]
        assert row["task"] == "1" and row["success"] and row["recall"] == 1.0
        assert row["solved_learned"] == row["solved_true"] == row["tasks_total"] == 2
        summary = json.loads((result.out / "runs" / row["cell"] / "summary.json").read_text())
        unproven = unproven_missed(summary["missed_literals"], summary["undecided"])
        assert row["missed_unproven"] == sum(map(len, unproven.values())) == 0
        assert row["time_limits_hit"] == sum(summary["time_limits_hit"].values())
        assert isinstance(row["missed_unproven"], int) and isinstance(row["time_limits_hit"], int)
        # an interpreter with psalm loaded holds more than 10 MB; a shared process does not
        # know which subprocesses were this cell's
        assert row["learn_peak_mb"] > 10 and row["learn_subprocess_peak_mb"] is None
    with open(result.out / "rows.csv", newline="") as handle:
        header = next(csv.reader(handle))
    assert {"missed_unproven", "time_limits_hit", *MEMORY_COLUMNS} <= set(header)
    text = (result.out / "tables.md").read_text()
    nes = {row["domain"]: row["nes"] for row in result.rows}
    assert (f"| grippers-mini | explore | 1/1 | {nes['grippers-mini']} | 0 | 2/2/2 |"
            in text)
    assert "| blocks-mini | explore | 1/1 |" in text


def test_local_pool_runs_each_cell_in_a_process_of_its_own(two_sets_serial, benchmark_sets,
                                                          tmp_path):
    # The root may also be the folder holding the sets.
    result = run_grid(TWO_SETS, tmp_path, engine="local", jobs=2, domains_root=benchmark_sets)
    assert [comparable(r) for r in result.rows] == [comparable(r) for r in two_sets_serial.rows]
    for row in result.rows:
        assert row["learn_peak_mb"] > 10 and row["learn_subprocess_peak_mb"] >= 0


@pytest.mark.long
def test_dask_gives_the_same_rows_over_two_sets(two_sets_serial, benchmark_sets, tmp_path):
    pytest.importorskip("dask.distributed")
    result = run_grid(TWO_SETS, tmp_path, engine="dask", jobs=2,
                      domains_root=benchmark_sets / "alpha")
    assert [comparable(r) for r in result.rows] == [comparable(r) for r in two_sets_serial.rows]
    assert all(row["learn_peak_mb"] > 10 for row in result.rows)


def test_a_bare_name_of_a_domain_in_another_set_gets_a_hint(benchmark_sets, tmp_path):
    grid = TWO_SETS.evolve(domains=("blocks-mini",))
    with pytest.raises(ConfigError, match="did you mean beta/blocks-mini"):
        run_grid(grid, tmp_path, engine="serial", domains_root=benchmark_sets / "alpha",
                 require_root=True)


def test_the_peak_memory_of_a_cell_leaves_out_what_ran_before():
    from psalm_plugins.bench.engine import _reset_peak_memory

    if not _reset_peak_memory():
        pytest.skip("this system cannot reset a process's peak memory")
    # In a fresh process: the suite's own heap, freed but resident, would hide the drop.
    script = (
        "from psalm_plugins.bench.engine import _peak_memory_mb, _reset_peak_memory\n"
        "_reset_peak_memory()\n"
        "held = bytearray(100 * 2**20)\n"
        "held[::4096] = b'\\x01' * len(held[::4096])\n"
        "before = _peak_memory_mb()\n"
        "del held\n"
        "_reset_peak_memory()\n"
        "print(before, _peak_memory_mb())\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60, check=True)
    before, after = map(float, done.stdout.split())
    assert after < before - 80


def test_gaps_and_cost_table_sums_and_takes_the_largest():
    rows = [dict.fromkeys(COLUMNS) | {
        "cell": f"d__c__s{seed}", "domain": "d", "config": "c", "seed": seed, "status": "ok",
        "success": success, "nes": nes, "missed_unproven": missed, "tasks_total": 10,
        "solved_learned": 5, "solved_true": 10, "learn_seconds": seconds,
        "learn_peak_mb": peak, "time_limits_hit": hits}
        for seed, (success, nes, missed, seconds, peak, hits) in enumerate(
            ((True, 8, 0, 1.5, 100.0, 0), (True, 10, 1, 4.0, 120.46, 2),
             (False, 12, 2, 2.0, 90.0, 0)))]
    assert gaps_and_cost(rows).splitlines()[2] == (
        "| d | c | 2/3 | 10 (8-12)* | 3 | 5/10/10 | 4.0 | 120.5 | - | 2 |")
    rows[0] |= {"status": "error"}
    assert "| d | c | 1/2 | 11 (10-12)* | 3 |" in gaps_and_cost(rows)


def test_the_generality_grid_spans_both_sets():
    grid = SHIPPED_GRIDS["generality"]
    assert [entry.base for entry in grid.configs] == [DEFAULT_CONFIG]
    assert grid.seeds == (0, 1, 2)
    assert grid.domains == (*(f"llmp/{d}" for d in PAPER_DOMAINS),
                            *(f"ipc-dev/{d}" for d in IPC_DEV_DOMAINS))
    assert len(grid.domains) == 17


def test_the_generality_grid_finds_its_domains_and_training_tasks(llmp, tmp_path):
    from conftest import TRAINING_TASK

    if not (llmp.parent / "ipc-dev").is_dir():
        pytest.skip("the benchmark set ../shared/benchmarks/ipc-dev is not present")
    for root in (llmp, llmp.parent):
        cells = plan_cells(SHIPPED_GRIDS["generality"], tmp_path, root, require_root=True)
        assert len(cells) == 17 * 3
        found = {(Path(c.domain_path).parent.name, c.domain, c.task) for c in cells}
        assert found == ({("llmp", d, str(TRAINING_TASK[d])) for d in PAPER_DOMAINS}
                         | {("ipc-dev", d, "1") for d in IPC_DEV_DOMAINS})
