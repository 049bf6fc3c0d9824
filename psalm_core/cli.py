"""The ``psalm`` command: learn, evaluate, and list plugins and components."""

from __future__ import annotations

import argparse
import collections
import contextlib
import json
import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, NoReturn

import structlog

from psalm_core.config import DEFAULT_CONFIG, DEFAULT_OBSERVERS, ERROR_MODES, RESET_MODES
from psalm_core.errors import ConfigError, Interrupted, PsalmError
from psalm_core.metrics import EXIT_BACKEND_FAILED
from psalm_core.registry import default_registry
from psalm_core.stopping import STOP_RULES

log = structlog.get_logger(__name__)

# SIGTERM and SIGHUP stop psalm as Ctrl-C does (see _orderly_stop).
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


def _interrupted(exc: KeyboardInterrupt) -> tuple[str, int]:
    """How an interruption is named, and its exit code (128 + the signal, as a shell has it)."""
    signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
    name = "interrupted" if signum == signal.SIGINT else \
        f"stopped by {signal.Signals(signum).name}"
    return name, 128 + signum


@contextlib.contextmanager
def _orderly_stop() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`Interrupted` in the main thread, so that psalm stops
    as on Ctrl-C: every ``finally`` runs, no backend process or scratch folder is left, and a
    run directory keeps its last finished iteration. A second such signal ends psalm at once
    (the backends still die with it). A signal ignored when psalm started (nohup) stays so."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum: int, frame: Any) -> None:
        signal.signal(signum, signal.SIG_DFL)
        raise Interrupted(signum)

    previous = {}
    for signum in STOP_SIGNALS:
        if signal.getsignal(signum) is not signal.SIG_IGN:
            previous[signum] = signal.signal(signum, stop)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)


class _StderrLogger:
    """Writes to whatever ``sys.stderr`` is at the time of the call (tests swap it)."""

    def msg(self, message: str) -> None:
        with contextlib.suppress(BrokenPipeError):
            print(message, file=sys.stderr, flush=True)

    log = debug = info = warning = warn = error = critical = exception = msg


def _configure_logging(verbose: bool, debug: bool) -> None:
    level = logging.DEBUG if debug else logging.INFO if verbose else logging.WARNING
    structlog.configure(
        processors=[structlog.processors.add_log_level,
                    structlog.processors.TimeStamper(fmt="%H:%M:%S"),
                    structlog.dev.ConsoleRenderer(colors=False)],
        wrapper_class=structlog.make_filtering_bound_logger(level),
        logger_factory=lambda *args: _StderrLogger(),
        cache_logger_on_first_use=False)


def _default_out(domain: str, task: str, seed: int) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{domain}-{task}-s{seed}-{stamp}"


def run_outcome(summary: Any) -> str:
    """How a run ended, in the words of ``psalm learn``'s summary."""
    if summary.stop_reason == "goal_reached":
        return "reached the goal"
    if summary.stop_when == "learned" and summary.stop_reason in ("model_learned",
                                                                  "undecided_left"):
        what = ("learned all it can decide" if summary.stop_reason == "model_learned"
                else "stopped with literals open")
        return f"{what} ({summary.stop_reason}; the goal not sought)"
    if summary.success:
        return f"reached the goal, then stopped short ({summary.stop_reason})"
    return f"stopped without the goal ({summary.stop_reason})"


def undecided_line(summary: Any, summary_file: object = "summary.json") -> str | None:
    """The literals a run left open, counted by reason; None where it left none."""
    reasons: collections.Counter = collections.Counter()
    for items in (summary.undecided or {}).values():
        reasons.update(items.values())
    if not reasons:
        return None
    return (f"undecided: {sum(reasons.values())} literals ("
            + "; ".join(f"{n} {reason}" for reason, n in reasons.most_common())
            + f"); see {summary_file}")


def _summary_lines(summary: Any, out: Path | None) -> list[str]:
    outcome = run_outcome(summary)
    lines = [f"{summary.domain} {summary.task}: {outcome} after {summary.iterations} "
             f"iterations, {summary.resets} resets, {summary.executed_steps} executed steps, "
             f"{summary.wall_seconds:.1f} s"]
    if summary.goal_seen_at:
        iteration, steps = summary.goal_seen_at
        lines.append(f"goal first reached in iteration {iteration}, after {steps} steps of its "
                     "execution")
    if summary.recall is not None:
        lines.append(f"literals: recall {summary.recall:.3f}  precision {summary.precision:.3f}  "
                     f"f1 {summary.f1:.3f}  ({summary.learned_literals} learned, "
                     f"{summary.true_literals} true)")
    undecided = undecided_line(summary)
    if undecided:
        lines.append(undecided)
    if summary.llm_calls or summary.llm_requests:
        line = (f"LLM: {summary.llm_calls} calls ({summary.cached_calls} cached), "
                f"{summary.prompt_tokens}+{summary.completion_tokens} tokens, "
                f"${summary.llm_cost_usd:.4f}")
        if summary.llm_failed_calls or summary.llm_retries:
            line += (f"; {summary.llm_requests} requests, {summary.llm_retries} retried, "
                     f"{summary.llm_failed_calls} calls failed")
        lines.append(line)
    if out is not None:
        lines.append(f"learned domain: {out / 'learned-domain.pddl'}")
    return lines


def cmd_learn(args: argparse.Namespace) -> int:
    from psalm_core.config import ComponentSpec, named_config
    from psalm_core.loop import Learner
    from psalm_core.problems import open_domain

    pm, _ = default_registry()
    if args.resume:
        fixed = [flag for flag, value in (("--errors", args.errors), ("--resets", args.resets),
                                          ("--stop-when", args.stop_when))
                 if value is not None]
        if fixed:
            raise ConfigError(f"{' and '.join(fixed)} cannot change a run being resumed: it "
                              "keeps what it was started with")
        learner = Learner.resume(args.resume, max_iterations=args.max_iterations)
        out = Path(args.resume)
        pm.hook.psalm_cli_resume(learner=learner, args=args)
        if not args.quiet and not learner.observers:
            learner.observers = _observers(learner, args.observe or DEFAULT_OBSERVERS)
    else:
        if not args.domain:
            raise PsalmError("psalm learn needs a DOMAIN (or --resume DIR)")
        folder = open_domain(args.domain)
        task_ref = args.task if args.task is not None else folder.training_task
        task = folder.task(task_ref)
        flags = args
        if args.continue_from and not args.config:
            config = _earlier_config(Path(args.continue_from))
            # the plugins adjust the earlier configuration, as if it had been named
            flags = argparse.Namespace(**{**vars(args), "config": config.name})
        else:
            config = named_config(args.config or DEFAULT_CONFIG)
        config = plugin_config(pm, config, flags)
        seed = args.seed if args.seed is not None else (
            config.seed if args.continue_from and not args.config else 0)
        changes: dict[str, Any] = {"seed": seed}
        if args.max_iterations is not None:
            changes["max_iterations"] = args.max_iterations
        if args.env:
            changes["environment"] = ComponentSpec(args.env)
        if args.planner_time_limit is not None:
            changes["planner_time_limit"] = args.planner_time_limit
        if args.errors is not None:
            changes["errors"] = args.errors
        if args.resets is not None:
            changes["resets"] = args.resets
        if args.stop_when is not None:
            changes["stop_when"] = args.stop_when
        if args.val_time_limit is not None:
            changes["environment"] = _with_val_time_limit(
                changes.get("environment", config.environment), args.val_time_limit)
        if not args.quiet:
            changes["observers"] = tuple(ComponentSpec(name)
                                         for name in args.observe or DEFAULT_OBSERVERS)
        config = config.evolve(**changes)
        out = Path(args.out) if args.out else _default_out(folder.name, task.name, seed)
        learner = Learner.create(config, folder.domain.skeleton(), task,
                                 true_domain=folder.domain, run_dir=out,
                                 domain_label=folder.name, continue_from=args.continue_from,
                                 domain_folder=folder.path)
    try:
        summary = learner.run()
    except KeyboardInterrupt as exc:
        name, code = _interrupted(exc)
        print(f"\n{name} after iteration {learner.state.iteration}; continue with: "
              f"psalm learn --resume {out}", file=sys.stderr)
        return code
    for line in _summary_lines(summary, out):
        print(line)
    code = summary.exit_code
    if summary.stop_reason == "max_iterations":
        print(f"the run's iterations ran out; continue with more: "
              f"psalm learn --resume {out} --max-iterations N", file=sys.stderr)
    elif summary.stop_reason == "budget":
        print(f"the run's model budget is used up; continue with a larger one: "
              f"psalm learn --resume {out} --max-llm-calls N (or --max-usd X)", file=sys.stderr)
    elif summary.stop_reason in ("nothing_to_settle", "stuck") and summary.stop_detail:
        print(f"psalm: {summary.stop_detail}", file=sys.stderr)
    elif code == EXIT_BACKEND_FAILED:
        if summary.stop_detail:
            print(f"psalm: error: {summary.stop_detail}", file=sys.stderr)
        print(f"a backend failed (see {out / 'log.jsonl'}); what was learned is kept; once it "
              f"is mended, go on with: psalm learn --resume {out}", file=sys.stderr)
    # A run that stopped short never looks like a result.
    return code


def _with_val_time_limit(environment: Any, seconds: float) -> Any:
    """The val environment's spec with ``timeout`` set; an error for any other environment."""
    from psalm_core.config import ComponentSpec

    if not (isinstance(environment, ComponentSpec) and environment.name == "val"):
        raise ConfigError(f"--val-time-limit sets the val environment's limit; this run's "
                          f"environment is {environment} (add --env val)")
    return ComponentSpec("val", {**environment.params, "timeout": seconds})


def _earlier_config(run_dir: Path) -> Any:
    """The configuration of the run in ``run_dir``, which a continuing run keeps."""
    from psalm_core.loop import load_state

    return load_state(run_dir, "to continue from").config.evolve(observers=())


def plugin_config(pm: Any, config: Any, args: argparse.Namespace) -> Any:
    """``config`` with the changes of the plugins' ``psalm_cli_learn_config`` hooks, applied
    in hook order, each to the result of the one before."""
    for change in pm.hook.psalm_cli_learn_config(args=args):
        config = change(config)
    return config


def _observers(learner: Any, names: Sequence[str]) -> list[Any]:
    """The named observers, built for a resumed run (a new run's come from its config)."""
    from psalm_core.components import BuildContext

    _, registry = default_registry()
    s = learner.state
    context = BuildContext(skeleton=s.skeleton, task=s.task, registry=registry)
    return [context.build("observer", name) for name in names]


def cmd_evaluate(args: argparse.Namespace) -> int:
    from psalm_core.config import ComponentSpec
    from psalm_core.evaluation import EVALUATION_PLANNER, evaluate
    from psalm_core.pddl_io import load_domain
    from psalm_core.problems import open_domain

    folder = open_domain(args.domain)
    learned = load_domain(args.learned, description="")
    out = Path(args.out) if args.out else Path(args.learned).resolve().parent
    _refuse_overwrite(out / "evaluation.json", folder.name, Path(args.learned), args.force)
    planner = EVALUATION_PLANNER if not args.alias else ComponentSpec(
        EVALUATION_PLANNER.name, {**EVALUATION_PLANNER.params, "alias": args.alias})
    environment = ComponentSpec("val") if args.val_time_limit is None else \
        _with_val_time_limit(ComponentSpec("val"), args.val_time_limit)
    report = evaluate(folder, learned, time_limit=args.time_limit, planner=planner,
                      environment=environment, jobs=args.jobs, learned_file=str(args.learned))
    width = max((len(row["task"]) for row in report.rows), default=4)
    print(f"{'task':<{width}}  learned          true")
    for row in report.rows:
        learned_cell = f"{row['learned']['status']:<8} {row['learned']['plan_length'] or '-':>5}"
        true_cell = f"{row['true']['status']:<8} {row['true']['plan_length'] or '-':>5}"
        print(f"{row['task']:<{width}}  {learned_cell}   {true_cell}")
    print(f"solved with the learned domain: {report.tasks_solved_learned}/{report.tasks_total}; "
          f"with the true domain: {report.tasks_solved_true}/{report.tasks_total} "
          f"(same planner, {args.time_limit:g} s limit)")
    out.mkdir(parents=True, exist_ok=True)
    (out / "evaluation.json").write_text(json.dumps(report.to_json(), indent=2))
    print(f"written: {out / 'evaluation.json'}")
    failures = report.backend_errors()
    for task, side, message in failures[:5]:
        print(f"psalm: error: {task} ({side} domain): {message}", file=sys.stderr)
    if len(failures) > 5:
        print(f"psalm: error: and {len(failures) - 5} more backend failures; see "
              f"{out / 'evaluation.json'}", file=sys.stderr)
    # A task a backend failed on counts as unsolved: such numbers never pass for a result.
    return EXIT_BACKEND_FAILED if failures else 0


def _refuse_overwrite(path: Path, domain: str, learned: Path, force: bool) -> None:
    """An evaluation already at ``path`` of another domain, or of another learned domain
    file, is kept unless ``force``."""
    if force or not path.is_file():
        return
    try:
        earlier = json.loads(path.read_text(encoding="utf-8"))
        earlier_domain, earlier_file = earlier.get("domain"), earlier.get("learned_file")
    except (OSError, ValueError, AttributeError):
        earlier_domain = earlier_file = None
    if earlier_domain != domain:
        raise ConfigError(f"{path} holds an evaluation of {earlier_domain or 'something else'}, "
                          f"not of {domain}; give --out elsewhere, or --force to replace it")
    if isinstance(earlier_file, str) and earlier_file \
            and Path(earlier_file).resolve() != learned.resolve():
        raise ConfigError(f"{path} holds the evaluation of another learned domain, "
                          f"{earlier_file}; give --out elsewhere, or --force to replace it")


def cmd_plugins(args: argparse.Namespace) -> int:
    from psalm_core.registry import plugin_versions

    pm, _ = default_registry()
    rows = plugin_versions(pm)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    for row in rows:
        version = f"{row['distribution']} {row['version']}".strip()
        print(f"{row['name']:<16} {version:<24} {', '.join(row['hooks'])}")
    return 0


def cmd_components(args: argparse.Namespace) -> int:
    from psalm_core.registry import REGISTRATION_HOOKS

    _, registry = default_registry()
    listing = {kind: registry.names(kind) for kind in REGISTRATION_HOOKS}
    if args.json:
        print(json.dumps(listing, indent=2))
        return 0
    for kind, names in listing.items():
        print(f"{kind:<20} {', '.join(names) or '-'}")
    return 0


def cmd_trust(args: argparse.Namespace) -> int:
    from psalm_core.loop import STATE_FILE
    from psalm_core.run_files import trust_state

    path = Path(args.run_dir) / STATE_FILE
    if not path.is_file():
        raise ConfigError(f"{args.run_dir} holds no run state (no {STATE_FILE})")
    try:
        changed = trust_state(path)
    except OSError as exc:
        raise ConfigError(f"cannot sign {path}: {exc.strerror}") from exc
    print(f"{path} {'is now signed with your key' if changed else 'was signed with your key'}"
          "; psalm learn --resume, --continue-from and psalm report load it")
    return 0


class _Parser(argparse.ArgumentParser):
    """Usage errors as every other bad input: one line, exit code 1."""

    def error(self, message: str) -> NoReturn:
        self.exit(1, f"psalm: error: {self.prog}: {message} (see {self.prog} --help)\n")


def number_argument(convert: Callable[[str], Any], accept: Callable[[Any], bool],
                    expected: str) -> Callable[[str], Any]:
    """An argparse ``type``: ``convert(text)`` where ``accept`` takes it, else the usage error
    "expected EXPECTED, got 'TEXT'" (one line, exit 1, as every other bad input)."""

    def parse(text: str) -> Any:
        try:
            value = convert(text)
        except ValueError:
            value = None
        if value is None or not accept(value):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return value

    return parse


positive_seconds = number_argument(float, lambda v: v > 0 and not math.isinf(v),
                                    "a positive number of seconds")
positive_int = number_argument(int, lambda v: v >= 1, "an integer >= 1")
non_negative_int = number_argument(int, lambda v: v >= 0, "an integer >= 0")
non_negative_number = number_argument(float, lambda v: v >= 0 and not math.isinf(v),
                                      "a number >= 0")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="psalm", description="Learn the action semantics of a planning domain from "
                                  "environment feedback.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logs")
    parser.add_argument("--verbose", action="store_true", help="show info logs")
    sub = parser.add_subparsers(dest="command", required=True)

    learn = sub.add_parser("learn", help="learn a domain's action semantics from one task")
    learn.add_argument("domain", nargs="?", help="bundled domain name or folder with "
                                                 "domain.pddl and pNN.pddl")
    learn.add_argument("--task", help="task number (1 = first task file) or path")
    learn.add_argument("--seed", type=int,
                       help="default 0, or the earlier run's with --continue-from")
    learn.add_argument("--out", help="run directory (default: runs/DOMAIN-TASK-sSEED-TIME)")
    learn.add_argument("--max-iterations", type=positive_int)
    learn.add_argument("--env", metavar="NAME",
                       help="environment: val, simulator or one a plugin registers, such as "
                            "unified_planning (default: the configuration's, simulator)")
    learn.add_argument("--config", help=f"named configuration (default {DEFAULT_CONFIG})")
    learn.add_argument("--planner-time-limit", type=positive_seconds,
                       help="seconds per planner call (W)")
    learn.add_argument("--errors", choices=ERROR_MODES,
                       help="what a failing action says: every unsatisfied precondition "
                            "(all, the default), the first of them, or nothing (none)")
    learn.add_argument("--resets", choices=RESET_MODES,
                       help="whether the environment returns to the initial state after a "
                            "failure and at the end of a trajectory (always, the default) or "
                            "goes on from where it is (never: online learning)")
    learn.add_argument("--stop-when", choices=tuple(STOP_RULES),
                       help="end the run at the first execution that reaches the goal (goal), "
                            "once nothing is left to try and the goal is reached (settled), "
                            "or once nothing is left to try, the goal not sought (learned); "
                            "default: the configuration's")
    learn.add_argument("--val-time-limit", type=positive_seconds, metavar="SECONDS",
                       help="seconds one VAL run may take before it is killed and counts as "
                            "a backend error (default 60; with --env val)")
    learn.add_argument("--resume", help="continue the run in this directory")
    learn.add_argument("--continue-from", metavar="RUN_DIR",
                       help="start from the memory of the earlier run in RUN_DIR and learn "
                            "from another task (continual learning); the configuration is "
                            "that run's unless --config is given")
    learn.add_argument("--observe", action="append", metavar="OBSERVER",
                       help="an observer to watch the run (repeatable; default: "
                            f"{', '.join(DEFAULT_OBSERVERS)}; see psalm components)")
    learn.add_argument("--quiet", action="store_true", help="no observers, no progress lines")
    learn.set_defaults(func=cmd_learn)
    pm, _ = default_registry()
    pm.hook.psalm_cli_learn_arguments(parser=learn)

    evaluate = sub.add_parser("evaluate", help="plan every task with a learned domain")
    evaluate.add_argument("domain")
    evaluate.add_argument("--learned", required=True, help="learned domain PDDL file")
    evaluate.add_argument("--time-limit", type=positive_seconds, default=30.0)
    evaluate.add_argument("--val-time-limit", type=positive_seconds, metavar="SECONDS",
                          help="seconds one VAL run may take (default 60)")
    evaluate.add_argument("--alias", help="Fast Downward alias (default lama-first)")
    evaluate.add_argument("--jobs", type=positive_int, default=2, help="tasks planned in parallel")
    evaluate.add_argument("--out", help="folder for evaluation.json (default: beside --learned)")
    evaluate.add_argument("--force", action="store_true",
                          help="replace an evaluation of another domain, or of another learned "
                               "domain file, in that folder")
    evaluate.set_defaults(func=cmd_evaluate)

    plugins = sub.add_parser("plugins", help="loaded plugins, versions and hooks")
    plugins.add_argument("--json", action="store_true")
    plugins.set_defaults(func=cmd_plugins)

    components = sub.add_parser("components", help="registered component names per kind")
    components.add_argument("--json", action="store_true")
    components.set_defaults(func=cmd_components)

    trust = sub.add_parser("trust", help="sign a run state you trust (copied from another "
                                         "machine, or written by an older psalm)")
    trust.add_argument("run_dir")
    trust.set_defaults(func=cmd_trust)
    pm.hook.psalm_cli_commands(subparsers=sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        parser = build_parser()
    except PsalmError as exc:  # a broken plugin, found while loading
        print(f"psalm: error: {exc}", file=sys.stderr)
        return 1
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a usage error (one line printed) or --help
        return int(exc.code or 0)
    _configure_logging(args.verbose, args.debug)
    from psalm_core.processes import sweep

    sweep()  # the scratch folders of psalm processes that were killed
    try:
        with _orderly_stop():
            return args.func(args)
    except KeyboardInterrupt as exc:
        name, code = _interrupted(exc)
        print(f"\npsalm: {name}", file=sys.stderr)
        return code
    except BrokenPipeError:
        # The reader of stdout went away (``| head``); the run directory is complete.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except PsalmError as exc:
        if args.debug:
            raise
        print(f"psalm: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
