"""One self-contained HTML page for a learning run (``psalm report RUN_DIR``): the summary,
the learned domain beside the true one, the evaluation, belief curves and the timeline."""

from __future__ import annotations

from psalm_core.hookspecs import hookimpl
from psalm_plugins.report.run import EVALUATION_FILE, REPORT_FILE, RunData, load_run
from psalm_plugins.report.writer import evaluate_run, render_report, write_report

__all__ = ["EVALUATION_FILE", "REPORT_FILE", "RunData", "evaluate_run", "load_run",
           "render_report", "write_report"]


@hookimpl
def psalm_cli_commands(subparsers) -> None:
    from psalm_plugins.report.cli import add_report_parser

    add_report_parser(subparsers)
