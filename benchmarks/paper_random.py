"""Learn and evaluate the seven domains with a named configuration, and print one table.

    python benchmarks/paper_random.py [--config paper-random] [--seeds 0 1 2]
        [--domains barman ...] [--max-iterations 1000] [--time-limit 10] [--jobs 2]
        [--source reference|bundled] [--out benchmark-results]

Each cell learns from the paper's training task (reference set in ../shared) or from p01
(bundled domains), then plans every task with the learned domain and with the true one, under
the same planner and time limit. Results go to OUT/results.json and a Markdown table.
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


def reference_root() -> Path:
    from psalm_core.problems import find_reference_set

    root = find_reference_set(__file__)
    if root is None:
        raise SystemExit("the reference set ../shared/benchmarks/llmp was not found; "
                     "use --source bundled")
    return root


def run_cell(domain: str, seed: int, args: dict) -> dict:
    import structlog

    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR))
    from psalm_core.config import named_config
    from psalm_core.evaluation import evaluate
    from psalm_core.loop import Learner
    from psalm_core.problems import load_domain_folder, open_domain

    folder = (load_domain_folder(Path(args["root"]) / domain) if args["source"] == "reference"
              else open_domain(domain))
    config = named_config(args["config"]).evolve(seed=seed,
                                                 max_iterations=args["max_iterations"])
    run_dir = Path(args["out"]) / f"{domain}-s{seed}"
    started = time.perf_counter()
    if (run_dir / "summary.json").exists():
        summary = json.loads((run_dir / "summary.json").read_text())
    else:
        if run_dir.exists():
            learner = Learner.resume(run_dir)
        else:
            learner = Learner.create(config, folder.domain.skeleton(),
                                     folder.task(folder.training_task),
                                     true_domain=folder.domain, run_dir=run_dir,
                                     domain_label=domain)
        summary = learner.run().to_json()
    learn_seconds = time.perf_counter() - started
    from psalm_core.pddl_io import load_domain

    learned = load_domain(run_dir / "learned-domain.pddl", description="")
    report = evaluate(folder, learned, time_limit=args["time_limit"], jobs=1)
    (run_dir / "evaluation.json").write_text(json.dumps(report.to_json(), indent=2))
    failed_tasks = [row["task"] for row in report.rows
                    if row["true"]["solved"] and not row["learned"]["solved"]]
    return {"domain": domain, "seed": seed, "task": summary["task"],
            "success": summary["success"], "iterations": summary["iterations"],
            "resets": summary["resets"], "executed_steps": summary["executed_steps"],
            "recall": summary["recall"], "precision": summary["precision"],
            "tasks_solved_learned": report.tasks_solved_learned,
            "tasks_solved_true": report.tasks_solved_true, "tasks_total": report.tasks_total,
            "failed_tasks": failed_tasks, "missed_literals": summary["missed_literals"],
            "learn_seconds": round(summary["wall_seconds"], 1),
            "cell_seconds": round(time.perf_counter() - started, 1),
            "fresh_learn_seconds": round(learn_seconds, 1)}


def table(rows: list[dict]) -> str:
    head = ("| domain | seed | task | success | iterations | NR | NES | recall | precision "
            "| solved (learned/true/all) | learn s |")
    lines = [head, "|---" * (head.count("|") - 1) + "|"]
    for r in rows:
        lines.append(f"| {r['domain']} | {r['seed']} | {r['task']} | "
                     f"{'yes' if r['success'] else 'no'} | {r['iterations']} | {r['resets']} | "
                     f"{r['executed_steps']} | {r['recall']:.3f} | {r['precision']:.3f} | "
                     f"{r['tasks_solved_learned']}/{r['tasks_solved_true']}/{r['tasks_total']} "
                     f"| {r['learn_seconds']} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="paper-random")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--domains", nargs="+", default=list(DOMAINS))
    parser.add_argument("--max-iterations", type=int, default=1000)
    parser.add_argument("--time-limit", type=float, default=10.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--source", choices=["reference", "bundled"], default="reference")
    parser.add_argument("--out", default="benchmark-results")
    args = parser.parse_args()
    settings = {"config": args.config, "max_iterations": args.max_iterations,
                "time_limit": args.time_limit, "source": args.source, "out": args.out,
                "root": str(reference_root()) if args.source == "reference" else ""}
    Path(args.out).mkdir(parents=True, exist_ok=True)
    cells = [(d, s) for d in args.domains for s in args.seeds]
    started = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run_cell, d, s, settings) for d, s in cells]
        rows = []
        for future in futures:
            row = future.result()
            rows.append(row)
            print(f"done {row['domain']} seed {row['seed']}: success={row['success']} "
                  f"NES={row['executed_steps']} solved={row['tasks_solved_learned']}/"
                  f"{row['tasks_solved_true']} ({row['cell_seconds']} s)", file=sys.stderr,
                  flush=True)
    total = time.perf_counter() - started
    text = table(rows)
    notes = []
    for r in rows:
        if r["success"] and r["failed_tasks"]:
            notes.append(f"- {r['domain']} seed {r['seed']}: reached the goal but fails "
                         f"{len(r['failed_tasks'])} task(s) the true domain solves; missed: "
                         + "; ".join(f"{a}: {', '.join(m)}"
                                     for a, m in r["missed_literals"].items()))
        if not r["success"]:
            notes.append(f"- {r['domain']} seed {r['seed']}: did not reach the goal within "
                         f"{r['iterations']} iterations (NR {r['resets']}, NES "
                         f"{r['executed_steps']}, recall {r['recall']:.3f})")
    print(text)
    if notes:
        print("\n" + "\n".join(notes))
    print(f"\n{len(rows)} cells, {total:.0f} s wall with {args.jobs} workers "
          f"(config {args.config}, planner limit per evaluation task {args.time_limit:g} s)")
    (Path(args.out) / "results.json").write_text(json.dumps(
        {"config": args.config, "wall_seconds": round(total, 1), "rows": rows}, indent=2))
    (Path(args.out) / "table.md").write_text(text + "\n" + "\n".join(notes) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
