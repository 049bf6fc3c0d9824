"""``psalm report``: the HTML page of real learning runs (bundled grippers, real Fast
Downward), its marks and escaping, its size on long runs, the CLI, and Chromium rendering it."""

from __future__ import annotations

import json
import os
import re
import shutil
import struct
import subprocess
from html import escape
from pathlib import Path

import attrs
import pytest

from psalm_core.cli import main
from psalm_core.compare import domain_differences
from psalm_core.config import LearnConfig
from psalm_core.loop import LOG_FILE, STATE_FILE, Learner, load_state
from psalm_core.problems import open_domain
from psalm_core.run_files import dump_state
from psalm_core.types import Literal
from psalm_plugins.report import (
    EVALUATION_FILE,
    REPORT_FILE,
    load_run,
    render_report,
    write_report,
)
from psalm_plugins.report.charts import belief_curves, render_chart
from psalm_plugins.report.page import DETAILED_HEAD, DETAILED_TAIL
from psalm_plugins.report.timeline import QuietSpan, build_timeline, visible_steps
from psalm_plugins.report.writer import _tasks_folder

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
NASTY_LABEL = '<script>alert("x")</script> & grippers'


def _learn(run_dir: Path, label: str = "grippers", **changes) -> Path:
    folder = open_domain("grippers")
    learner = Learner.create(LearnConfig(**changes), folder.domain.skeleton(), folder.task(1),
                             true_domain=folder.domain, run_dir=run_dir, domain_label=label)
    learner.run()
    return run_dir


def _rewrite_state(run_dir: Path, change) -> None:
    state = load_state(run_dir, "to alter")
    change(state)
    (run_dir / STATE_FILE).write_bytes(dump_state(state))


@pytest.fixture(scope="module")
def complete_run(tmp_path_factory) -> Path:
    return _learn(tmp_path_factory.mktemp("report") / "complete", seed=0)


@pytest.fixture(scope="module")
def altered_run(tmp_path_factory) -> tuple[Path, str, Literal, Literal]:
    """One iteration only (so literals are missed), with the true domain altered afterwards:
    a precondition the run learned is taken out (so it is extra) and one it cannot have
    learned is put in (so it is missed)."""
    run_dir = _learn(tmp_path_factory.mktemp("report") / "altered", seed=0, max_iterations=1)
    state = load_state(run_dir, "to read")
    learned = state.skeleton.with_semantics(state.components.memory.final())
    action = next(a for a in learned.actions if a.semantics.preconditions)
    removed = sorted(action.semantics.preconditions)[0]
    added = Literal.of("invented", *action.variables[:1])

    def alter(state) -> None:
        actions = []
        for schema in state.true_domain.actions:
            if schema.name == action.name:
                pre = (schema.semantics.preconditions - {removed}) | {added}
                schema = attrs.evolve(schema, semantics=attrs.evolve(schema.semantics,
                                                                     preconditions=pre))
            actions.append(schema)
        state.true_domain = attrs.evolve(state.true_domain, actions=actions)

    _rewrite_state(run_dir, alter)
    return run_dir, action.name, removed, added


def _marked(html: str, status: str) -> list[str]:
    """The literal texts the page marks with ``status``."""
    return re.findall(rf'<li class="lit {status}"[^>]*><code>([^<]*)</code>', html)


def test_a_complete_run_has_every_section_and_matches_the_true_domain(complete_run):
    html = render_report(complete_run)
    for section in ("summary", "domain", "evaluation", "beliefs", "timeline"):
        assert f'<section id="{section}">' in html
    summary = json.loads((complete_run / "summary.json").read_text())
    assert summary["success"] and summary["recall"] == 1.0
    assert "learned domain equals the true one" in html
    assert not _marked(html, "missed") and not _marked(html, "extra")
    assert len(_marked(html, "match")) == 2 * summary["true_literals"]  # both columns
    assert html.count('<svg class="chart"') == 3  # move, pick, drop
    assert "grippers-p01" in html and "paper-random" in html
    records = [json.loads(line) for line in (complete_run / LOG_FILE).read_text().splitlines()]
    failure = next(ex["failure"] for r in records for ex in r["executions"] if ex["failure"])
    assert f'failed at step {failure["step"] + 1}: {escape(failure["action"])}' in html
    assert all(escape(lit) in html for lit in failure["unsatisfied"])
    assert f'<li value="{failure["step"] + 1}" class="failed">' in html
    last = records[-1]["iteration"]
    assert f'<details class="iteration success" id="it-{last}" open>' in html
    assert f"No {EVALUATION_FILE}" in html
    assert "http://" not in html and "https://" not in html  # self-contained


def test_missed_and_extra_literals_are_marked_where_they_differ(altered_run):
    run_dir, action, removed, added = altered_run
    html = render_report(run_dir)
    assert _marked(html, "extra") == [str(removed)]
    assert str(added) in _marked(html, "missed")
    state = load_state(run_dir, "to read")
    learned = state.skeleton.with_semantics(state.components.memory.final())
    literal_lines = [line for line in domain_differences(state.true_domain, learned)
                     if line.endswith((" missing", " extra"))]
    assert len(literal_lines) == len(_marked(html, "missed")) + len(_marked(html, "extra"))
    assert f"{len(literal_lines)} differences" in html
    cards = dict(re.findall(r'<div class="action" id="action-([^"]+)">(.*?)(?=<div class="action"'
                            r'|</section>)', html))
    assert '<span class="badge extra">1 extra</span>' in cards[action]
    assert (f'<li class="lit missed" title="never predicted"><code>{added}</code>'
            in cards[action])
    assert "stopped: max_iterations" in html


def test_without_a_true_domain_only_the_learned_domain_is_shown(complete_run, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(complete_run, run_dir)
    _rewrite_state(run_dir, lambda state: setattr(state, "true_domain", None))
    html = render_report(run_dir)
    assert "has no true domain" in html
    assert '<div class="column true">' not in html
    assert _marked(html, "learned") and not _marked(html, "match")


def test_an_unfinished_run_shows_its_measures_so_far(complete_run, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(complete_run, run_dir)
    (run_dir / "summary.json").unlink()
    html = render_report(run_dir)
    assert "The run has not finished" in html
    assert "learned domain equals the true one" in html


def test_all_text_from_the_run_is_escaped(tmp_path):
    html = render_report(_learn(tmp_path / "run", label=NASTY_LABEL, max_iterations=2))
    assert NASTY_LABEL not in html
    assert escape(NASTY_LABEL) in html
    assert html.count("<script>") == 1  # the page's own


def _write_long_log(run_dir: Path, eventful_every: int) -> tuple[list[dict], int]:
    """Stretch the run's log to 1000 iterations by repeating its second-to-last one; every
    ``eventful_every``-th repetition claims to have learned something. Returns the records
    and the number of the first repetition."""
    records = [json.loads(line) for line in (run_dir / LOG_FILE).read_text().splitlines()]
    template = {**records[-2], "planner": {"status": "unsolvable"}, "success": False}
    lines = records[:-1]
    for n in range(len(records), 1000):
        learned = {"pick": ["pre (x)"]} if n % eventful_every == 0 else {}
        lines.append({**template, "iteration": n, "executions": [
            {**ex, "learned": learned} for ex in template["executions"]]})
    lines.append({**records[-1], "iteration": 1000})
    (run_dir / LOG_FILE).write_text("".join(json.dumps(r) + "\n" for r in lines))
    return lines, len(records)


def test_a_thousand_quiet_iterations_fold_into_one_span(complete_run, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(complete_run, run_dir)
    lines, first_quiet = _write_long_log(run_dir, eventful_every=10_000)
    html = render_report(run_dir)
    assert len(html) < 200_000
    assert f"iterations {first_quiet}–999: {1000 - first_quiet} quiet iterations" in html
    assert 'id="it-1000"' in html
    assert sum(isinstance(item, QuietSpan) for item in build_timeline(lines, 0.5)) == 1


def test_a_thousand_eventful_iterations_keep_the_page_small(complete_run, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(complete_run, run_dir)
    _write_long_log(run_dir, eventful_every=1)
    html = render_report(run_dir)
    assert len(html) < 1_500_000
    assert html.count('<details class="iteration') == DETAILED_HEAD + DETAILED_TAIL
    assert "details left out to keep the page small" in html
    assert 'id="it-500"' in html and 'id="it-1000"' in html


def test_belief_curves_tell_literals_ending_true_from_false():
    records = [{"iteration": 1, "beliefs": {"a": {"pre": {"(p ?x)": 1.0, "(q ?x)": 0.6}}}},
               {"iteration": 2, "beliefs": {"a": {"pre": {"(p ?x)": 1.0, "(q ?x)": 0.48}}}},
               {"iteration": 3, "beliefs": {"a": {"pre": {"(p ?x)": 1.0, "(q ?x)": 0.38}}}}]
    curves = belief_curves(records, final={("a", "pre", "(p ?x)")})["a"]
    p, q = curves
    assert (p.ends_true, q.ends_true) == (True, False)
    assert p.points == ((1, 1.0),) and q.points == ((1, 0.6), (2, 0.48), (3, 0.38))
    svg = render_chart("a", curves, 3, threshold=0.5)
    assert svg.count('class="curve ends-true"') == 1 and svg.count('class="curve ends-false"') == 1
    assert "pre (q ?x): 0.38" in svg and 'class="threshold"' in svg


def test_long_plans_keep_the_failing_step_in_view():
    shown = visible_steps(100, failed_step=60, limit=40)
    assert 60 in shown and 0 in shown and 99 in shown and None in shown
    assert len([i for i in shown if i is not None]) < 40
    assert visible_steps(5, failed_step=None, limit=40) == [0, 1, 2, 3, 4]


def test_the_cli_writes_the_page_and_evaluates(complete_run, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PSALM_CACHE_DIR", str(tmp_path / "cache"))
    run_dir = tmp_path / "run"
    shutil.copytree(complete_run, run_dir)
    out = tmp_path / "pages" / "grippers.html"
    assert main(["report", str(run_dir), "--out", str(out)]) == 0
    assert out.is_file() and not (run_dir / REPORT_FILE).exists()
    assert main(["report", str(run_dir), "--evaluate", "--time-limit", "10"]) == 0
    evaluation = json.loads((run_dir / EVALUATION_FILE).read_text())
    assert evaluation["tasks_total"] == 10
    assert evaluation["tasks_solved_learned"] == evaluation["tasks_solved_true"] == 10
    html = (run_dir / REPORT_FILE).read_text()
    assert "<b>10/10</b>" in html and html.count('<th>grippers-p') == 10
    assert f"written: {run_dir / REPORT_FILE}" in capsys.readouterr().out


def test_evaluation_finds_the_folder_that_holds_the_runs_task(reference, complete_run,
                                                             tmp_path):
    folder = reference("grippers")
    learner = Learner.create(LearnConfig(), folder.domain.skeleton(), folder.task(2),
                             true_domain=folder.domain, run_dir=tmp_path / "run",
                             domain_label=folder.name)
    learner.run()
    # The bundled grippers has the same domain but other tasks; the reference set holds p02.
    assert _tasks_folder(load_run(tmp_path / "run"), None).path == folder.path
    assert _tasks_folder(load_run(complete_run), None).bundled


@pytest.mark.parametrize("damage", ["missing", "no_state", "corrupt_log", "corrupt_state",
                                    "wrong_domain"])
def test_a_bad_run_directory_gives_one_line_and_exit_code_1(complete_run, tmp_path, capsys,
                                                             damage):
    run_dir = tmp_path / "run"
    if damage != "missing":
        shutil.copytree(complete_run, run_dir)
    args = ["report", str(run_dir)]
    if damage == "no_state":
        (run_dir / STATE_FILE).unlink()
    elif damage == "corrupt_log":
        with open(run_dir / LOG_FILE, "a") as handle:
            handle.write('{"iteration": 9, "executi\n')
    elif damage == "corrupt_state":
        (run_dir / STATE_FILE).write_bytes(b"not a pickle")
    elif damage == "wrong_domain":
        args += ["--evaluate", "--domain", "blocksworld"]
    assert main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("psalm: error: ")
    assert not (run_dir / REPORT_FILE).exists()


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def _pixel_variety(path: Path) -> tuple[int, float]:
    """Distinct colours, and the share of pixels that are not the page's white."""
    import numpy as np
    from matplotlib import image

    pixels = (image.imread(path)[..., :3] * 255).astype(np.uint32).reshape(-1, 3)
    colours = len(np.unique(pixels @ np.array([1 << 16, 1 << 8, 1], dtype=np.uint32)))
    return colours, float((pixels.min(axis=1) < 250).mean())


def _chromium(*args: str, user_data: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", f"--user-data-dir={user_data}", *args],
        capture_output=True, text=True, timeout=90)


# CI (.ci/run) installs Chromium and sets PSALM_REQUIRE_BROWSER, so the test never skips there.
@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("PSALM_REQUIRE_BROWSER"),
                    reason="Chromium is not installed (apt-get install chromium)")
def test_chromium_renders_the_page_and_runs_its_script(complete_run, tmp_path):
    assert CHROMIUM, "PSALM_REQUIRE_BROWSER is set but chromium is not on PATH"
    page = write_report(complete_run, tmp_path / "report.html")
    url = page.resolve().as_uri()
    shot = tmp_path / "shot.png"
    _chromium(f"--screenshot={shot}", "--window-size=1280,2000", url,
              user_data=tmp_path / "profile-shot")
    data = shot.read_bytes()
    assert _png_size(data) == (1280, 2000)
    assert len(data) > 20_000
    colours, inked = _pixel_variety(shot)
    assert colours > 50 and inked > 0.05  # text, badges and curves, not a blank page
    dom = _chromium("--dump-dom", url, user_data=tmp_path / "profile-dom").stdout
    assert 'id="report-script-ready"' in dom and 'data-report-script="ready"' in dom
    assert 'id="report-script-error"' not in dom
    assert ">expand all</button>" in dom  # made by the script
    assert dom.count('<svg class="chart"') == 3 and 'id="timeline"' in dom
