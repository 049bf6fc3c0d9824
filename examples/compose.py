"""Compose a learning run in Python: registered names with parameters, plus one built object.

    python examples/compose.py [--domain blocksworld] [--seed 0] [--out DIR]

Learns the domain's action semantics from its training task, prints the run's measures, then
plans every task with the learned domain (Fast Downward, each plan checked by VAL).
"""

from __future__ import annotations

import argparse
import collections
import logging
import tempfile
from pathlib import Path

import attrs
import structlog

from psalm_core.config import ComponentSpec, LearnConfig
from psalm_core.evaluation import evaluate
from psalm_core.loop import Learner
from psalm_core.problems import open_domain


@attrs.define
class FailureCounter:
    """An observer built in code: how often each action schema failed in the environment."""

    failures: collections.Counter = attrs.field(factory=collections.Counter)

    def psalm_on_iteration(self, record) -> None:
        for execution in record.executions:
            if execution.failure is not None:
                # "(unstack b1 b2)" -> "unstack"
                self.failures[execution.failure["action"].strip("()").split()[0]] += 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", default="blocksworld")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", help="run directory (default: a temporary one)")
    args = parser.parse_args(argv)
    # The library only logs; an application decides what is shown (here: warnings and up).
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.WARNING))

    folder = open_domain(args.domain)
    task = folder.task(folder.training_task)
    counter = FailureCounter()
    config = LearnConfig(
        name="compose-example",
        planner=ComponentSpec("fast_downward", {"alias": "lama-first"}),
        memory=ComponentSpec("forgetting", {"gamma": 0.9}),
        sampler="random",
        observers=(counter,),
        max_iterations=300,
        planner_time_limit=10,
        seed=args.seed,
    )
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="psalm-")) / "run"
    learner = Learner.create(config, folder.domain.skeleton(), task, true_domain=folder.domain,
                             run_dir=out, domain_label=folder.name)
    summary = learner.run()

    print(f"domain: {summary.domain}  task: {summary.task}  seed: {summary.seed}")
    print(f"goal reached: {summary.success} ({summary.stop_reason})")
    print(f"iterations: {summary.iterations}  resets: {summary.resets}  "
          f"executed steps: {summary.executed_steps}")
    print(f"recall: {summary.recall}  precision: {summary.precision}  f1: {summary.f1}")
    print("failures per action: " + ", ".join(
        f"{name}={n}" for name, n in sorted(counter.failures.items())))
    print(f"run directory: {out}")

    report = evaluate(folder, learner.learned_domain(), time_limit=10)
    print(f"solved with the learned domain: {report.tasks_solved_learned}/{report.tasks_total}")
    print(f"solved with the true domain: {report.tasks_solved_true}/{report.tasks_total}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
