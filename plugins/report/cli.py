"""``psalm report RUN_DIR``, added to the core CLI through ``psalm_cli_commands``."""

from __future__ import annotations

import argparse
from typing import Any


def add_report_parser(subparsers: Any) -> None:
    from psalm_core.cli import positive_int, positive_seconds

    report = subparsers.add_parser(
        "report", help="one self-contained HTML page for a learning run",
        description="Write RUN_DIR/report.html: the summary, the learned domain beside the "
                    "true one, the evaluation (RUN_DIR/evaluation.json, if there), belief "
                    "curves and the timeline of iterations.")
    report.add_argument("run_dir", metavar="RUN_DIR", help="directory of a psalm learn run")
    report.add_argument("--out", metavar="FILE", help="where to write the page "
                                                      "(default RUN_DIR/report.html)")
    report.add_argument("--evaluate", action="store_true",
                        help="first plan every task of the domain with the learned domain and "
                             "save RUN_DIR/evaluation.json")
    report.add_argument("--domain", help="domain folder or bundled name to evaluate on "
                                         "(default: the run's domain)")
    report.add_argument("--time-limit", type=positive_seconds, default=30.0,
                        help="planner seconds per task with --evaluate (default 30)")
    report.add_argument("--jobs", type=positive_int, default=2, help="tasks planned in parallel")
    report.set_defaults(func=cmd_report)


def cmd_report(args: argparse.Namespace) -> int:
    from psalm_core.errors import ConfigError
    from psalm_plugins.report.writer import evaluate_run, write_report

    if args.domain and not args.evaluate:
        raise ConfigError("--domain is the domain to evaluate on; it needs --evaluate")
    if args.evaluate:
        evaluation = evaluate_run(args.run_dir, domain=args.domain, time_limit=args.time_limit,
                                  jobs=args.jobs)
        print(f"written: {evaluation}")
    print(f"written: {write_report(args.run_dir, args.out)}")
    return 0
