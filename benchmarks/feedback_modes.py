"""Learn domains under each errors and resets mode and print one row per run.

    python benchmarks/feedback_modes.py [--modes all:always,none:never] [--task N]
        [--config explore] [--stop-when learned] [--jobs 2] DOMAIN_FOLDER...

A mode is ``ERRORS:RESETS`` (see docs/feedback.md). Each run learns seed 0 on the domain's
training task (or ``--task``) in a process of its own, and prints NES, NR, iterations, the stop
reason, recall, precision, the literals left open without a proof, the steps executed when the
beliefs last changed (``learned_by``), and seconds. Without
reasons it also prints the lower bound of ``benchmarks/lower_bound.py`` (``reasonless_bound``)
for the mode and the literals the run got wrong among those decidable there
(``wrong_decidable``). Where the task has more reachable states than ``--bound-states``, both
come from the states met first (``bound_states``), and the bound reads ">= N": fewer
literals are known decidable there, so it is lower still. ``--evaluate SECONDS`` plans
every task of the domain with the learned and the true domain (Fast Downward, VAL) and adds
the tasks each solves. ``--stop-when`` sets the configuration's stop rule (``learned``: the
run ends once nothing is left to try, the goal not sought).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

_RUN = """
import json, logging, sys, tempfile, time
import structlog
structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR))
from psalm_core.config import named_config
from psalm_core.loop import LOG_FILE, Learner
from psalm_core.metrics import PROVEN_UNDECIDABLE, IMPLIED
from psalm_core.problems import open_domain
path, config, errors, resets, task, iterations, evaluate, bench_dir, states, stop = sys.argv[1:11]
folder = open_domain(path)
chosen = folder.task(int(task) if task else folder.training_task)
config = named_config(config).evolve(seed=0, errors=errors, resets=resets,
                                     max_iterations=int(iterations))
if stop:
    config = config.evolve(stop_when=stop)
started = time.perf_counter()
run_dir = tempfile.mkdtemp(prefix="psalm-modes-")
learner = Learner.create(config, folder.domain.skeleton(), chosen, true_domain=folder.domain,
                         run_dir=run_dir, domain_label=folder.name)
s = learner.run()
open_unproven = sum(1 for items in s.undecided.values() for reason in items.values()
                    if reason not in PROVEN_UNDECIDABLE | {IMPLIED})
row = {"domain": folder.name, "task": chosen.name, "errors": errors, "resets": resets,
       "nes": s.executed_steps, "nr": s.resets, "iterations": s.iterations,
       "stop": s.stop_reason, "recall": s.recall, "precision": s.precision,
       "open_unproven": open_unproven, "seconds": round(time.perf_counter() - started, 1),
       "run_dir": run_dir}
# The steps executed when the beliefs last changed: what the learned domain was learned by
# (the rest reached the goal, or showed that nothing more could be learned).
previous = None
with open(run_dir + "/" + LOG_FILE) as log:
    for line in log:
        record = json.loads(line)
        if record["beliefs"] != previous:
            row["learned_by"], previous = record["executed_steps"], record["beliefs"]
if errors == "none":
    sys.path.insert(0, bench_dir)
    from lower_bound import decidable_mismatches, reasonless_bound
    # Past the states allowed, what the first of them show: a lower bound still.
    found = reasonless_bound(folder.domain, chosen, int(states), partial=True)
    if found is None:  # too many ground actions to look at in each state
        row["lower_bound"] = None
    else:
        bound = found["online" if resets == "never" else "resets"]
        row["lower_bound"] = bound if found["complete"] else f">= {bound}"
        row["bound_states"] = found["states"]
        row["wrong_decidable"] = decidable_mismatches(
            found, learner.state.components.memory.final(), folder.domain.semantics)
if float(evaluate) > 0:
    from psalm_core.evaluation import evaluate as plan_all
    report = plan_all(folder, learner.learned_domain(), time_limit=float(evaluate))
    row["solved"] = f"{report.tasks_solved_learned}/{report.tasks_solved_true}"
print(json.dumps(row))
"""


def run(folder: str, config: str, errors: str, resets: str, task: str, iterations: int,
        timeout: float, evaluate: float, states: int, stop_when: str = "") -> str:
    command = [sys.executable, "-c", _RUN, folder, config, errors, resets, task,
               str(iterations), str(evaluate), str(Path(__file__).resolve().parent),
               str(states), stop_when]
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
    parser.add_argument("--evaluate", type=float, default=0.0, metavar="SECONDS",
                        help="plan every task with the learned domain, SECONDS per task")
    parser.add_argument("--bound-states", type=int, default=30_000,
                        help="reachable states up to which the lower bound is computed")
    parser.add_argument("--timeout", type=float, default=1800.0,
                        help="seconds one run may take (a safety net; the row says so)")
    parser.add_argument("--stop-when", default="", choices=("", "goal", "settled", "learned"),
                        help="the stop rule (default: the configuration's)")
    args = parser.parse_args(argv)
    modes = [tuple(mode.split(":")) for mode in args.modes.split(",")]
    cells = [(folder, errors, resets) for folder in args.folders for errors, resets in modes]
    with ThreadPoolExecutor(max(1, args.jobs)) as pool:
        rows = pool.map(lambda cell: run(cell[0], args.config, cell[1], cell[2], args.task,
                                         args.iterations, args.timeout, args.evaluate,
                                         args.bound_states, args.stop_when), cells)
        for row in rows:
            print(row, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
