"""Learn the seven reference domains with the ``explore`` configuration and print one table.

    python benchmarks/explore.py [--seeds 0 1 2] [--domains barman ...] [--config explore]
        [--time-limit 10] [--jobs 2] [--max-iterations N] [--out benchmark-explore]

Per domain and seed: NES, NR, recall, precision, undecided literals (open when the run ended;
``proven`` of them shown never falsifiable from reachable states), tasks solved by the learned
domain beside the true one (same planner and limit), and the anchor NES of issue 4 (the best
published figure known: OLAM for barman, PSALM with GPT-4 for storage, ...). Learning runs on
the simulator environment from the paper's training task of the reference set in ../shared.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

DOMAINS = ("barman", "blocksworld", "floortile", "grippers", "storage", "termes", "tyreworld")
ANCHOR_NES = {"barman": 781, "blocksworld": 20, "floortile": 85, "grippers": 11, "storage": 14,
              "termes": None, "tyreworld": None}


def reference_root() -> Path:
    from psalm_core.problems import find_reference_set

    root = find_reference_set(__file__)
    if root is None:
        raise SystemExit("the reference set ../shared/benchmarks/llmp was not found")
    return root


def run_cell(domain: str, seed: int, args: dict) -> dict:
    import structlog

    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR))
    from psalm_core.config import named_config
    from psalm_core.evaluation import evaluate
    from psalm_core.loop import Learner
    from psalm_core.problems import PAPER_TRAINING_TASK, load_domain_folder
    from psalm_plugins.settled import NEVER_FALSIFIABLE

    folder = load_domain_folder(Path(args["root"]) / domain)
    config = named_config(args["config"]).evolve(seed=seed)
    if args["max_iterations"]:
        config = config.evolve(max_iterations=args["max_iterations"])
    started = time.perf_counter()
    learner = Learner.create(config, folder.domain.skeleton(),
                             folder.task(PAPER_TRAINING_TASK[domain]),
                             true_domain=folder.domain, domain_label=domain)
    summary = learner.run()
    learn_seconds = time.perf_counter() - started
    report = evaluate(folder, learner.learned_domain(), time_limit=args["time_limit"], jobs=1)
    undecided = [(action, key, reason) for action, items in summary.undecided.items()
                 for key, reason in items.items()]
    return {"domain": domain, "seed": seed, "success": summary.success,
            "stop_reason": summary.stop_reason, "iterations": summary.iterations,
            "nes": summary.executed_steps, "nr": summary.resets, "recall": summary.recall,
            "precision": summary.precision, "undecided": len(undecided),
            "proven": sum(reason == NEVER_FALSIFIABLE for _, _, reason in undecided),
            "undecided_not_proven": [f"{a}: {k} ({r})" for a, k, r in undecided
                                     if r != NEVER_FALSIFIABLE][:20],
            "missed": summary.missed_literals, "extra": summary.extra_literals,
            "solved_learned": report.tasks_solved_learned,
            "solved_true": report.tasks_solved_true, "tasks": report.tasks_total,
            "learn_seconds": round(learn_seconds, 1), "anchor_nes": ANCHOR_NES.get(domain)}


def table(rows: list[dict]) -> str:
    head = ("| domain | seed | NES | anchor NES | NR | recall | precision | undecided (proven) "
            "| solved learned/true/all | learn s |")
    lines = [head, "|---" * (head.count("|") - 1) + "|"]
    for r in rows:
        anchor = "-" if r["anchor_nes"] is None else str(r["anchor_nes"])
        lines.append(f"| {r['domain']} | {r['seed']} | {r['nes']} | {anchor} | {r['nr']} | "
                     f"{r['recall']:.3f} | {r['precision']:.3f} | "
                     f"{r['undecided']} ({r['proven']}) | "
                     f"{r['solved_learned']}/{r['solved_true']}/{r['tasks']} | "
                     f"{r['learn_seconds']} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="explore")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--domains", nargs="+", default=list(DOMAINS))
    parser.add_argument("--max-iterations", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=10.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default="benchmark-explore")
    args = parser.parse_args()
    settings = {"config": args.config, "max_iterations": args.max_iterations,
                "time_limit": args.time_limit, "root": str(reference_root())}
    cells = [(d, s) for d in args.domains for s in args.seeds]
    started = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run_cell, d, s, settings) for d, s in cells]
        rows = []
        for future in futures:
            row = future.result()
            rows.append(row)
            print(f"done {row['domain']} seed {row['seed']}: NES={row['nes']} "
                  f"recall={row['recall']} precision={row['precision']} "
                  f"solved={row['solved_learned']}/{row['solved_true']} "
                  f"({row['learn_seconds']} s)", file=sys.stderr, flush=True)
    notes = []
    for r in rows:
        if r["missed"] or r["extra"]:
            notes.append(f"- {r['domain']} seed {r['seed']}: missed {r['missed']}, "
                         f"extra {r['extra']}")
        if r["undecided_not_proven"]:
            notes.append(f"- {r['domain']} seed {r['seed']}: open, not proven undecidable: "
                         + "; ".join(r["undecided_not_proven"]))
        if not r["success"]:
            notes.append(f"- {r['domain']} seed {r['seed']}: stopped ({r['stop_reason']}) "
                         f"after {r['iterations']} iterations without reaching the goal")
    text = table(rows)
    print(text)
    if notes:
        print("\n" + "\n".join(notes))
    print(f"\n{len(rows)} cells, {time.perf_counter() - started:.0f} s wall with {args.jobs} "
          f"workers (config {args.config}, evaluation limit {args.time_limit:g} s per task)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps({"config": args.config, "rows": rows},
                                                 indent=2))
    (out / "table.md").write_text(text + "\n" + "\n".join(notes) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
