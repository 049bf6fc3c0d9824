"""The report's Python API: render a run directory, write the page, evaluate the run."""

from __future__ import annotations

import json
from pathlib import Path

from psalm_core.compare import semantically_equal
from psalm_core.errors import ConfigError, PsalmError
from psalm_core.loop import LEARNED_FILE
from psalm_core.problems import DomainFolder, find_reference_set, open_domain
from psalm_plugins.report.page import render_page
from psalm_plugins.report.run import EVALUATION_FILE, REPORT_FILE, RunData, load_run


def render_report(run_dir: str | Path) -> str:
    """The HTML page of the run in ``run_dir``."""
    return render_page(load_run(run_dir))


def write_report(run_dir: str | Path, out: str | Path | None = None) -> Path:
    """Write the page to ``out`` (default ``RUN_DIR/report.html``) and return its path."""
    html = render_report(run_dir)
    path = Path(out) if out is not None else Path(run_dir) / REPORT_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html, encoding="utf-8")
    return path


def _tasks_folder(run: RunData, domain: str | Path | None) -> DomainFolder:
    """The domain folder to evaluate on: ``domain``; or the folder the run recorded; or the
    first of the run's domain label (a bundled name) and that name in the reference set
    whose true domain is the run's and which holds the task the run learned from."""
    if domain is not None:
        candidates = [domain]
    else:
        label = run.state.domain_label
        recorded = getattr(run.state, "domain_folder", "")
        candidates = [recorded, label] if recorded else [label]
        reference_set = find_reference_set(__file__)
        if reference_set is not None and (reference_set / label).is_dir():
            candidates.append(reference_set / label)
    problems = []
    for candidate in candidates:
        try:
            folder = open_domain(candidate)
        except PsalmError as exc:
            problems.append(str(exc))
            continue
        if run.true_domain is not None and not semantically_equal(folder.domain,
                                                                  run.true_domain):
            problems.append(f"{folder.path} holds another domain than the run's")
        elif domain is None and run.state.task not in folder.tasks():
            problems.append(f"{folder.path} does not hold the run's task {run.state.task.name}")
        else:
            return folder
    raise ConfigError("cannot find the run's tasks to evaluate on (" + "; ".join(problems)
                      + "); give the domain folder with --domain FOLDER")


def evaluate_run(run_dir: str | Path, *, domain: str | Path | None = None,
                 time_limit: float = 30.0, jobs: int = 2) -> Path:
    """Plan every task of the run's domain with its learned domain (as ``psalm evaluate``
    does) and write ``RUN_DIR/evaluation.json``; return its path.

    :param domain: the domain folder or bundled name to evaluate on; by default it is found
        from the run (see :func:`_tasks_folder`).
    """
    from psalm_core.evaluation import evaluate
    from psalm_core.pddl_io import load_domain

    run = load_run(run_dir)
    folder = _tasks_folder(run, domain)
    learned_file = run.path / LEARNED_FILE
    if not learned_file.is_file():
        raise ConfigError(f"{run.path} has no {LEARNED_FILE} to evaluate")
    learned = load_domain(learned_file, description="")
    report = evaluate(folder, learned, time_limit=time_limit, jobs=jobs,
                      learned_file=str(learned_file))
    path = run.path / EVALUATION_FILE
    path.write_text(json.dumps(report.to_json(), indent=2), encoding="utf-8")
    return path
