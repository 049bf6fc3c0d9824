"""The ``--llm`` flags of ``psalm learn`` and the ``psalm baseline`` command, for the core CLI
to wire in. Nothing here imports litellm.

In ``psalm_core/cli.py``::

    from psalm_plugins.llm.cli import add_baseline_parser, add_llm_arguments, apply_llm_arguments
    add_llm_arguments(learn)            # in build_parser, after the other learn flags
    add_baseline_parser(sub)            # in build_parser, beside the other commands
    config = apply_llm_arguments(config, args)          # cmd_learn, new run, before create
    apply_llm_arguments_on_resume(learner, args)        # cmd_learn, after Learner.resume
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from psalm_core.cli import non_negative_int, non_negative_number, positive_seconds
from psalm_core.errors import ConfigError


def add_llm_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("language model (the llm components)")
    group.add_argument("--llm", metavar="MODEL",
                       help="litellm model string for every llm component of the "
                            "configuration, e.g. openai/gpt-4o-mini, anthropic/claude-3-5-"
                            "sonnet-latest, ollama/llama3.1, hosted_vllm/NAME; with --llm and "
                            "no --config the configuration is paper-llm")
    group.add_argument("--api-base", help="URL of a local server (ollama, vLLM)")
    group.add_argument("--temperature", type=non_negative_number,
                       help="sampling temperature (default 0)")
    group.add_argument("--llm-param", action="append", default=[], metavar="KEY=VALUE",
                       help="another litellm parameter (JSON value), e.g. top_p=0.9; repeatable")
    _add_failure_arguments(group)
    group.add_argument("--max-llm-calls", type=non_negative_int,
                       help="stop the run cleanly after this many provider calls (cached "
                            "answers are free); --resume with a larger one continues")
    group.add_argument("--max-usd", type=non_negative_number,
                       help="stop the run cleanly at this cost")
    group.add_argument("--llm-cache", metavar="DIR|run|user|off",
                       help="response cache: a folder, the run directory's llm-cache/, the "
                            "user cache (default: $PSALM_CACHE_DIR/llm or ~/.cache/psalm/llm), "
                            "or off")


def _add_failure_arguments(group: Any) -> None:
    group.add_argument("--llm-timeout", type=positive_seconds, metavar="SECONDS",
                       help="seconds one request may take (default 120)")
    group.add_argument("--llm-retries", type=non_negative_int, metavar="N",
                       help="retries of a request on rate limits, timeouts, server and "
                            "connection errors (default 4); a call takes at most "
                            "timeout x (N + 1) plus the backoff between attempts")


def _extra_params(pairs: list[str]) -> dict[str, Any]:
    extra = {}
    for pair in pairs:
        if "=" not in pair:
            raise ConfigError(f"--llm-param wants KEY=VALUE; got {pair!r}")
        key, value = pair.split("=", 1)
        try:
            extra[key.strip()] = json.loads(value)
        except ValueError:
            extra[key.strip()] = value
    return extra


def llm_params(args: argparse.Namespace) -> dict[str, Any]:
    """The component parameters the flags give (absent flags give none)."""
    params: dict[str, Any] = {
        "api_base": getattr(args, "api_base", None),
        "temperature": getattr(args, "temperature", None),
        "timeout": getattr(args, "llm_timeout", None),
        "retries": getattr(args, "llm_retries", None),
        "max_calls": getattr(args, "max_llm_calls", None),
        "max_usd": getattr(args, "max_usd", None),
        "cache": getattr(args, "llm_cache", None),
    }
    extra = _extra_params(getattr(args, "llm_param", None) or [])
    if extra:
        params["params"] = extra
    return {k: v for k, v in params.items() if v is not None}


def apply_llm_arguments(config: Any, args: argparse.Namespace) -> Any:
    """``config`` with the model and flags injected into its llm components."""
    from psalm_plugins.llm.configs import with_model

    params = llm_params(args)
    if not getattr(args, "llm", None):
        if params:
            raise ConfigError("--api-base, --temperature, --llm-param, --llm-timeout, "
                              "--llm-retries, --max-llm-calls, --max-usd and --llm-cache need "
                              "--llm MODEL")
        return config
    return with_model(config, args.llm, **params)


def apply_llm_arguments_on_resume(learner: Any, args: argparse.Namespace) -> None:
    """A resumed run keeps its model; only its budgets, timeout and retries can change."""
    from psalm_plugins.llm.configs import set_budget, set_failure_handling

    if getattr(args, "max_llm_calls", None) is not None or getattr(args, "max_usd", None) \
            is not None:
        set_budget(learner, max_calls=args.max_llm_calls, max_usd=args.max_usd)
    if getattr(args, "llm_timeout", None) is not None or getattr(args, "llm_retries", None) \
            is not None:
        set_failure_handling(learner, timeout=args.llm_timeout, retries=args.llm_retries)


def add_baseline_parser(sub: Any) -> None:
    baseline = sub.add_parser("baseline", help="the paper's LLM baselines (no feedback)")
    kinds = baseline.add_subparsers(dest="baseline", required=True)
    for name, text in (("direct-plan", "the model writes each task's plan; VAL checks it"),
                       ("one-shot-domain", "the model writes the domain once; it is scored and "
                                           "evaluated on every task")):
        cmd = kinds.add_parser(name, help=text)
        cmd.add_argument("domain", help="bundled domain name or folder")
        cmd.add_argument("--llm", required=True, metavar="MODEL")
        cmd.add_argument("--api-base")
        cmd.add_argument("--temperature", type=non_negative_number)
        cmd.add_argument("--llm-param", action="append", default=[], metavar="KEY=VALUE")
        _add_failure_arguments(cmd)
        cmd.add_argument("--llm-cache", metavar="DIR|user|off")
        cmd.add_argument("--env", default="val", choices=["val", "simulator"])
        cmd.add_argument("--tasks", help="task numbers, e.g. 1,2,5 (default: all)")
        cmd.add_argument("--time-limit", type=positive_seconds, default=30.0,
                         help="planner seconds per task (one-shot-domain)")
        cmd.add_argument("--out", help="file for the JSON report")
        cmd.set_defaults(func=cmd_baseline)


def cmd_baseline(args: argparse.Namespace) -> int:
    from psalm_core.pddl_io import render_domain
    from psalm_core.problems import open_domain
    from psalm_plugins.llm.baselines import direct_plan, one_shot_domain

    folder = open_domain(args.domain)
    params = {k: v for k, v in llm_params(args).items() if k not in ("max_calls", "max_usd")}
    if args.baseline == "direct-plan":
        tasks = [int(t) for t in args.tasks.split(",")] if args.tasks else None
        report = direct_plan(folder, args.llm, tasks=tasks, environment=args.env, **params)
        for row in report.rows:
            print(f"{row['task']:<24} {row['status']:<12} {row['plan_length'] or '-':>5}  "
                  f"{row['message']}")
        print(f"direct plans valid: {report.tasks_solved}/{len(report.rows)}")
    else:
        report = one_shot_domain(folder, args.llm, environment=args.env,
                                 time_limit=args.time_limit, **params)
        print(f"one-shot domain: recall {report.recall:.3f}  precision {report.precision:.3f}  "
              f"f1 {report.f1:.3f}")
        if report.evaluation is not None:
            print(f"solved with it: {report.evaluation.tasks_solved_learned}/"
                  f"{report.evaluation.tasks_total} (true domain: "
                  f"{report.evaluation.tasks_solved_true})")
    usage = report.usage
    print(f"LLM calls {usage['llm_calls']} ({usage['cached_calls']} cached), "
          f"{usage['prompt_tokens']}+{usage['completion_tokens']} tokens, "
          f"${usage['llm_cost_usd']:.4f}")
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(report.to_json(), indent=2))
        if args.baseline == "one-shot-domain":
            out.with_suffix(".pddl").write_text(render_domain(report.learned))
        print(f"written: {out}")
    return 0
