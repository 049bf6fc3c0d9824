"""Learn domains under each errors and resets mode and print one row per run.

    python benchmarks/feedback_modes.py [--modes all:always,none:never] [--task N]
        [--config explore] [--jobs 2] DOMAIN_FOLDER...

A mode is ``ERRORS:RESETS`` (see docs/feedback.md). Each run learns seed 0 on the domain's
training task (or ``--task``) in a process of its own, and prints NES, NR, iterations, the stop
reason, recall, precision, the literals left open without a proof, and seconds.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

_RUN = """
import json, logging, sys, tempfile, time
import structlog
structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR))
from psalm_core.config import named_config
from psalm_core.loop import Learner
from psalm_core.metrics import PROVEN_UNDECIDABLE, IMPLIED
from psalm_core.problems import open_domain
path, config, errors, resets, task, iterations = sys.argv[1:7]
folder = open_domain(path)
chosen = folder.task(int(task) if task else folder.training_task)
config = named_config(config).evolve(seed=0, errors=errors, resets=resets,
                                     max_iterations=int(iterations))
started = time.perf_counter()
learner = Learner.create(config, folder.domain.skeleton(), chosen, true_domain=folder.domain,
                         run_dir=tempfile.mkdtemp(prefix="psalm-modes-"),
                         domain_label=folder.name)
s = learner.run()
open_unproven = sum(1 for items in s.undecided.values() for reason in items.values()
                    if reason not in PROVEN_UNDECIDABLE | {IMPLIED})
print(json.dumps({"domain": folder.name, "task": chosen.name, "errors": errors,
                  "resets": resets, "nes": s.executed_steps, "nr": s.resets,
                  "iterations": s.iterations, "stop": s.stop_reason, "recall": s.recall,
                  "precision": s.precision, "open_unproven": open_unproven,
                  "seconds": round(time.perf_counter() - started, 1)}))
"""


def run(folder: str, config: str, errors: str, resets: str, task: str, iterations: int,
        timeout: float) -> str:
    command = [sys.executable, "-c", _RUN, folder, config, errors, resets, task,
               str(iterations)]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return json.dumps({"domain": folder, "errors": errors, "resets": resets,
                           "stop": f"not finished in {timeout:.0f} s"})
    if done.returncode != 0 or not done.stdout.strip():
        tail = done.stderr.strip().splitlines()[-1:] or ["no output"]
        return json.dumps({"domain": folder, "errors": errors, "resets": resets,
                           "stop": f"error: {tail[0]}"})
    return done.stdout.strip().splitlines()[-1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", metavar="DOMAIN_FOLDER")
    parser.add_argument("--modes", default="all:always,none:never",
                        help="comma-separated ERRORS:RESETS pairs")
    parser.add_argument("--config", default="explore")
    parser.add_argument("--task", default="", help="task number (default: the training task)")
    parser.add_argument("--iterations", type=int, default=300)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--timeout", type=float, default=1800.0,
                        help="seconds one run may take (a safety net; the row says so)")
    args = parser.parse_args(argv)
    modes = [tuple(mode.split(":")) for mode in args.modes.split(",")]
    cells = [(folder, errors, resets) for folder in args.folders for errors, resets in modes]
    with ThreadPoolExecutor(max(1, args.jobs)) as pool:
        rows = pool.map(lambda cell: run(cell[0], args.config, cell[1], cell[2], args.task,
                                         args.iterations, args.timeout), cells)
        for row in rows:
            print(row, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
