"""NES and NR of the paper's LLM configuration against the noise of the model's answers.

    python benchmarks/llm_noise.py [--noise 0 0.1 0.3] [--seeds 0] [--domains barman ...]
        [--config paper-llm] [--baseline paper-random] [--source reference|bundled]
        [--cache off|run] [--evaluate] [--jobs 4] [--out benchmark-llm-noise]

The model is the oracle of :mod:`psalm_plugins.llm.testing`, served through litellm as a
custom provider (no network): it answers with the true domain's literals for the asked action,
and with a Fast Downward plan of the true domain for plan prompts, under
``OracleNoise.level(noise)``: each true literal dropped and a wrong literal added with
probability ``noise``, malformed answers with ``noise/2``, server errors and timeouts with
``noise/4`` each. The response cache is off by default so every call draws its noise afresh
(with the cache, an identical prompt repeats its earlier mistake, as a model at temperature 0
would). Beside it, the non-LLM default (``paper-random``). With ``--evaluate`` every learned
domain plans all tasks, as ``psalm bench`` does.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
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


def run_cell(domain: str, noise: float | None, seed: int, args: dict) -> dict:
    import structlog

    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR))
    logging.getLogger("LiteLLM").setLevel(logging.ERROR)
    import psalm_plugins.llm as llm
    from psalm_core.components import BuildContext
    from psalm_core.config import ComponentSpec, named_config
    from psalm_core.evaluation import evaluate
    from psalm_core.loop import Learner
    from psalm_core.problems import load_domain_folder, open_domain
    from psalm_core.registry import Registry, get_plugin_manager
    from psalm_plugins.llm.testing import OracleModel, OracleNoise, script_provider

    pm = get_plugin_manager()
    if pm.get_plugin("llm") is None:
        pm.register(llm, name="llm")
    registry = Registry.from_plugin_manager(pm)
    folder = (load_domain_folder(Path(args["root"]) / domain) if args["source"] == "reference"
              else open_domain(domain))
    task = folder.task(folder.training_task)
    label = "baseline" if noise is None else f"noise{noise:g}"
    run_dir = Path(args["out"]) / f"{domain}-{label}-s{seed}"
    if run_dir.exists():
        import shutil

        shutil.rmtree(run_dir)
    started = time.perf_counter()
    limit = {"planner_time_limit": args["planner_time_limit"]} \
        if args["planner_time_limit"] is not None else {}
    if noise is None:
        config = named_config(args["baseline"]).evolve(
            seed=seed, max_iterations=args["baseline_max_iterations"], **limit)
        learner = Learner.create(config, folder.domain.skeleton(), task,
                                 true_domain=folder.domain, run_dir=run_dir, registry=registry,
                                 domain_label=domain)
        summary = learner.run()
    else:
        context = BuildContext(skeleton=folder.domain.skeleton(), task=task)
        planner = registry.factory("planner", "fast_downward")(context)
        oracle = OracleModel(folder.domain, task, OracleNoise.level(noise), seed=seed,
                             planner=planner)
        config = llm.with_model(named_config(args["config"]), "psalm-script/oracle",
                                cache=args["cache"], backoff=0).evolve(seed=seed, **limit)
        if args["actions"] != "all":
            config = config.evolve(generators=tuple(
                ComponentSpec(g.name, {**g.params, "actions": args["actions"]})
                if isinstance(g, ComponentSpec) and g.name == "llm" else g
                for g in config.generators))
        with script_provider({"oracle": oracle}):
            learner = Learner.create(config, folder.domain.skeleton(), task,
                                     true_domain=folder.domain, run_dir=run_dir,
                                     registry=registry, domain_label=domain)
            summary = learner.run()
    row = {"domain": domain, "setting": args["baseline"] if noise is None else
           f"{args['config']} noise {noise:g}", "noise": noise, "seed": seed,
           "success": summary.success, "iterations": summary.iterations, "NR": summary.resets,
           "NES": summary.executed_steps, "recall": summary.recall,
           "precision": summary.precision, "llm_calls": summary.llm_calls,
           "seconds": round(time.perf_counter() - started, 1), "solved": None}
    if args["evaluate"]:
        report = evaluate(folder, learner.learned_domain(), time_limit=args["time_limit"],
                          jobs=1, registry=registry)
        row["solved"] = f"{report.tasks_solved_learned}/{report.tasks_solved_true}/" \
                        f"{report.tasks_total}"
    return row


def table(rows: list[dict]) -> str:
    head = ("| domain | setting | success | iterations | NR | NES | recall | precision | "
            "LLM calls | solved (learned/true/all) | s |")
    lines = [head, "|---" * (head.count("|") - 1) + "|"]
    for r in rows:
        lines.append(f"| {r['domain']} | {r['setting']} | {'yes' if r['success'] else 'no'} | "
                     f"{r['iterations']} | {r['NR']} | {r['NES']} | {r['recall']:.3f} | "
                     f"{r['precision']:.3f} | {r['llm_calls']} | {r['solved'] or '-'} | "
                     f"{r['seconds']} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--noise", type=float, nargs="*", default=[0.0, 0.1, 0.3])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--domains", nargs="+", default=list(DOMAINS))
    parser.add_argument("--config", default="paper-llm")
    parser.add_argument("--baseline", default="paper-random",
                        help="non-LLM configuration beside it ('none' to skip)")
    parser.add_argument("--baseline-max-iterations", type=int, default=1000)
    parser.add_argument("--source", choices=["reference", "bundled"], default="reference")
    parser.add_argument("--cache", default="off", help="off, run, or a folder")
    parser.add_argument("--evaluate", action="store_true", help="plan every task afterwards")
    parser.add_argument("--actions", choices=["feedback", "all"], default="all",
                        help="which actions the LLM generator asks about after an execution")
    parser.add_argument("--planner-time-limit", type=float,
                        help="W in seconds (default: the configuration's, 30)")
    parser.add_argument("--time-limit", type=float, default=10.0)
    parser.add_argument("--jobs", type=int, default=max(1, min(4, os.cpu_count() or 1)))
    parser.add_argument("--out", default="benchmark-llm-noise")
    args = parser.parse_args()
    settings = {"config": args.config, "baseline": args.baseline, "cache": args.cache,
                "actions": args.actions, "planner_time_limit": args.planner_time_limit,
                "baseline_max_iterations": args.baseline_max_iterations,
                "source": args.source, "evaluate": args.evaluate, "time_limit": args.time_limit,
                "out": args.out,
                "root": str(reference_root()) if args.source == "reference" else ""}
    Path(args.out).mkdir(parents=True, exist_ok=True)
    levels: list[float | None] = list(args.noise)
    if args.baseline != "none":
        levels.append(None)
    cells = [(d, n, s) for d in args.domains for n in levels for s in args.seeds]
    started = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run_cell, d, n, s, settings) for d, n, s in cells]
        for future in futures:
            row = future.result()
            rows.append(row)
            print(f"done {row['domain']} {row['setting']} seed {row['seed']}: "
                  f"success={row['success']} NR={row['NR']} NES={row['NES']} "
                  f"({row['seconds']} s)", file=sys.stderr, flush=True)
    text = table(rows)
    print(text)
    print(f"\n{len(rows)} cells, {time.perf_counter() - started:.0f} s wall with {args.jobs} "
          f"workers; oracle noise per OracleNoise.level, cache {args.cache}, generator "
          f"actions {args.actions}")
    (Path(args.out) / "results.json").write_text(json.dumps({"rows": rows}, indent=2))
    (Path(args.out) / "table.md").write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
