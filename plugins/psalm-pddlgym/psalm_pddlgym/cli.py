"""``psalm pddlgym learn ENV_ID`` and ``psalm pddlgym list``, added to psalm's CLI through
``psalm_cli_commands``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from psalm_core.config import ERROR_MODES, RESET_MODES


def add_pddlgym_parser(subparsers: Any) -> None:
    from psalm_core.cli import non_negative_int, positive_int

    pddlgym = subparsers.add_parser("pddlgym", help="learn a PDDLGym environment's domain from "
                                                    "its steps")
    commands = pddlgym.add_subparsers(dest="pddlgym_command", required=True)
    learn = commands.add_parser(
        "learn", help="learn from one problem of a PDDLGym environment",
        description="Learn the action semantics of a PDDLGym environment from one of its "
                    "problems, executing every plan with the env's step; the summary compares "
                    "what was learned with the environment's own operators.")
    learn.add_argument("env_id", metavar="ENV_ID", help="a PDDLGym id, e.g. PDDLEnvBlocks-v0")
    learn.add_argument("--problem", type=non_negative_int, default=0,
                       help="problem index, in the order of its files' names (default 0)")
    learn.add_argument("--config", default="explore", help="named configuration (default "
                                                           "explore)")
    learn.add_argument("--errors", choices=ERROR_MODES, default="none",
                       help="what the run expects a failure to say (default none: PDDLGym "
                            "says only that a step failed)")
    learn.add_argument("--resets", choices=RESET_MODES, default="never",
                       help="reset the env to the problem before each plan (always) or go on "
                            "from where it is (never, the default)")
    learn.add_argument("--seed", type=int, default=0)
    learn.add_argument("--max-iterations", type=positive_int)
    learn.add_argument("--out", help="run directory (default: runs/ENV_ID-pN-sSEED-TIME)")
    learn.add_argument("--quiet", action="store_true", help="no progress lines")
    learn.set_defaults(func=cmd_learn)
    listing = commands.add_parser("list", help="the PDDLGym environments and whether psalm "
                                               "reads them")
    listing.set_defaults(func=cmd_list)


def cmd_learn(args: argparse.Namespace) -> int:
    from psalm_core.cli import run_outcome, undecided_line
    from psalm_core.config import ComponentSpec, named_config
    from psalm_core.loop import Learner
    from psalm_pddlgym import skeleton_and_task, true_domain

    skeleton, task = skeleton_and_task(args.env_id, args.problem)
    changes: dict[str, Any] = {
        "environment": ComponentSpec("pddlgym", {"env_id": args.env_id,
                                                 "problem_index": args.problem}),
        "errors": args.errors, "resets": args.resets, "seed": args.seed,
        "observers": () if args.quiet else (ComponentSpec("progress"),)}
    if args.max_iterations is not None:
        changes["max_iterations"] = args.max_iterations
    config = named_config(args.config).evolve(**changes)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = Path(args.out) if args.out else Path("runs") / (
        f"{args.env_id}-p{args.problem}-s{args.seed}-{stamp}")
    learner = Learner.create(config, skeleton, task, true_domain=true_domain(args.env_id),
                             run_dir=out, domain_label=args.env_id)
    summary = learner.run()
    print(f"{args.env_id} problem {args.problem} ({task.name}): {run_outcome(summary)} after "
          f"{summary.iterations} iterations, {summary.resets} resets, "
          f"{summary.executed_steps} executed steps, {summary.wall_seconds:.1f} s")
    print(f"literals: recall {summary.recall:.3f}  precision {summary.precision:.3f}  "
          f"({summary.learned_literals} learned, {summary.true_literals} true)")
    undecided = undecided_line(summary, out / "summary.json")
    if undecided:
        print(undecided)
    print(f"learned domain: {out / 'learned-domain.pddl'}")
    return summary.exit_code


def cmd_list(args: argparse.Namespace) -> int:
    from psalm_core.errors import PsalmError
    from psalm_pddlgym import pddlgym_ids, true_domain

    for env_id in pddlgym_ids():
        try:
            domain = true_domain(env_id)
        except PsalmError as exc:
            print(f"{env_id:<44} refused: {str(exc).removeprefix(env_id + ': ')}")
        else:
            print(f"{env_id:<44} reads: {', '.join(a.signature() for a in domain.actions)}")
    return 0
