"""psalm beside OLAM in OLAM's setting: online, failures without reasons, no language model.

    python benchmarks/olam_side_by_side.py [--task 1] [--evaluate 20] [--olam-python PATH]
        [--olam-steps 10000] [--olam-seconds 600] [--action-orders N]
        [--stop-when learned|settled] [DOMAIN_FOLDER...]

For each domain (default: the seven reference domains) psalm learns task ``--task`` with
``explore``, ``errors="none"`` and ``resets="never"`` (benchmarks/feedback_modes.py runs it), and
the row gives the actions it executed, the step its beliefs last changed at and the lower bound
beside them, psalm's precision and recall over literals, and the tasks its learned domain
solves beside those the true domain solves (Fast Downward and VAL, ``--evaluate`` seconds per
task). OLAM stops once nothing more can be learned and never seeks the goal; so does psalm's
run by default here (``--stop-when learned``). With ``--stop-when settled`` (``explore``'s own
rule) psalm's run also reaches the task's goal, and its beliefs are final from the step given
beside its actions on.

OLAM (Lamanna et al., IJCAI 2021) comes with AMLGym, whose dependencies (torch, and
up-fast-downward 0.5.2 where psalm pins 1.0.0) cannot share psalm's environment: give the
Python of an environment where ``amlgym`` is installed with ``--olam-python``. OLAM then learns
the same task there through unified-planning's SequentialSimulator, and both learned domains
are scored by AMLGym's syntactic precision and recall as well. Without it, the OLAM columns
are those measured with AMLGym 1.0.13 on task p01 (600 s cap), printed from the table below.

Where no grounding has succeeded yet, both learners break ties in an order of their own: psalm
takes actions in the order the domain declares them, OLAM in the reverse order of their names.
One domain file then favours one of them. ``--action-orders N`` learns copies of each domain
with its actions declared in N orders (every order where N is at least their number) and
renamed with a prefix of their place (``a-pickup``), so that OLAM's order is the reverse of
psalm's; the orders come in pairs, each with its reverse, so both learners meet the same ones.
A row per order and one with the means follow.
"""

from __future__ import annotations

import argparse
import itertools
import json
import random
import re
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

DOMAINS = ("barman", "blocksworld", "floortile", "grippers", "storage", "termes", "tyreworld")

# OLAM through AMLGym 1.0.13 on task p01, online without reasons, 600 s cap: actions executed,
# syntactic precision and recall, tasks solved by its learned domain and by the true one.
MEASURED_OLAM = {
    "barman": ("1101 (cap)", "0.72", "0.86", "0/12"),
    "blocksworld": ("22", "1.00", "1.00", "20/20"),
    "floortile": ("74", "0.83", "1.00", "3/3"),
    "grippers": ("1194 (cap)", "1.00", "1.00", "20/20"),
    "storage": ("31", "0.50", "0.69", "0/20"),
    "termes": ("246", "0.90", "0.93", "0/15"),
    "tyreworld": ("47", "0.48", "0.57", "0/12"),
}

# Run in the amlgym environment: OLAM on one task, then the syntactic scores of OLAM's and
# psalm's learned domains against the true one.
_OLAM = """
import json, re, sys, tempfile
from pathlib import Path
import unified_planning.shortcuts as up
from unified_planning.io import PDDLReader
from amlgym.algorithms import get_algorithm
from amlgym.metrics import syntactic_precision, syntactic_recall
from amlgym.util.util import empty_domain
from olam.modeling.PDDLenv import PDDLEnv
domain_path, problem_path, psalm_domain, steps = sys.argv[1:5]
up.get_environment().credits_stream = None
up.get_environment().error_used_name = False  # floortile, tyreworld: actions named like predicates
work = Path(tempfile.mkdtemp(prefix="olam-"))
def scores(path, name):
    # AMLGym's reader needs a (:types ...) section, would count floortile's action costs as
    # effects, and writes a copy beside the file it reads: score copies in work/, without costs,
    # an untyped domain given (:types object).
    copies = []
    for source, copy in ((path, work / f"{name}.pddl"), (domain_path, work / "true.pddl")):
        text = re.sub(r"\\(increase\\s*\\(total-cost\\)[^()]*\\)", "", Path(source).read_text(),
                      flags=re.I)
        if ":types" not in text.lower():
            text = re.sub(r"\\(:predicates", "(:types object)\\n(:predicates", text,
                          count=1, flags=re.I)
        copy.write_text(text)
        copies.append(str(copy))
    return [float(syntactic_precision(*copies)["mean"]),
            float(syntactic_recall(*copies)["mean"])]
row = {}
if psalm_domain:
    row["psalm_syntactic"] = scores(psalm_domain, "psalm")
# OLAM reads its plans' actions by the names unified-planning's writer gives them, and that
# renames an action named like a predicate (floortile's up, tyreworld's open): OLAM learns a copy
# with those actions renamed, and its learned domain gets their names back.
reference = PDDLReader().parse_problem(domain_path)
clashes = {a.name for a in reference.actions} & {f.name for f in reference.fluents}
text = Path(domain_path).read_text()
for name in clashes:
    text = re.sub(rf"(\\(:action\\s+){re.escape(name)}(?=[\\s(])", rf"\\1{name}-act", text,
                  flags=re.I)
(work / "olam-input.pddl").write_text(text)
problem = PDDLReader().parse_problem(str(work / "olam-input.pddl"), problem_path)
olam = get_algorithm("OLAM", input_domain_path=empty_domain(str(work / "olam-input.pddl"),
                                                           str(work / "empty.pddl")))
# every action OLAM tries, the failing ones too (its trajectory keeps only those that succeed)
tried = []
step = PDDLEnv.step
PDDLEnv.step = lambda self, action: tried.append(action) or step(self, action)
learned, trajectory = olam.learn(up.SequentialSimulator(problem=problem), max_steps=int(steps))
for name in clashes:
    learned = re.sub(rf"(\\(:action\\s+){re.escape(name)}-act\\b", rf"\\1{name}", learned,
                     flags=re.I)
out = work / "domain.pddl"
out.write_text(learned)
row.update({"olam_actions": len(tried), "olam_domain": str(out),
            "olam_syntactic": scores(str(out), "olam")})
print(json.dumps(row))
"""


def olam_row(python: str, folder, task_file: Path, psalm_domain: str, steps: int,
             seconds: float) -> dict:
    command = [python, "-c", _OLAM, str(folder.path / "domain.pddl"), str(task_file),
               psalm_domain, str(steps)]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=seconds)
    except subprocess.TimeoutExpired:
        return {"olam_actions": f"not finished in {seconds:.0f} s"}
    if done.returncode != 0 or not done.stdout.strip():
        tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
        return {"olam_actions": f"error: {tail}"}
    return json.loads(done.stdout.strip().splitlines()[-1])


def action_forms(text: str) -> tuple[str, list[str], str]:
    """A domain's text split at its ``(:action ...)`` forms: what comes before the first, the
    forms, and what follows the last (text between two forms is dropped)."""
    forms: list[tuple[int, int]] = []
    depth, start, index = 0, -1, 0
    while index < len(text):
        char = text[index]
        if char == ";":
            newline = text.find("\n", index)
            index = len(text) if newline < 0 else newline
            continue
        if char == "(":
            if depth == 1 and re.match(r"\(\s*:action\b", text[index:index + 40], re.I):
                start = index
            depth += 1
        elif char == ")":
            depth -= 1
            if depth == 1 and start >= 0:
                forms.append((start, index + 1))
                start = -1
        index += 1
    if not forms:
        raise ValueError("no (:action ...) form at the top level of the domain")
    return (text[:forms[0][0]], [text[a:b] for a, b in forms], text[forms[-1][1]:])


def _prefix(position: int, count: int) -> str:
    """Letters that sort as the positions do: a, b, ... or aa, ab, ... past 26 actions."""
    width = 1
    while 26 ** width < count:
        width += 1
    letters = []
    for _ in range(width):
        position, digit = divmod(position, 26)
        letters.append(chr(ord("a") + digit))
    return "".join(reversed(letters))


def reordered(text: str, order: Sequence[int]) -> str:
    """The domain with its actions declared in ``order`` (indices into the declared order),
    each renamed with a prefix of its new place, so that names sort as the new order does."""
    head, forms, tail = action_forms(text)
    placed = [re.sub(r"^\(\s*:action\s+", f"(:action {_prefix(place, len(order))}-",
                     forms[index], count=1, flags=re.I)
              for place, index in enumerate(order)]
    return head + "\n\n".join(placed) + tail


def tie_orders(count: int, wanted: int, seed: int = 0) -> list[tuple[int, ...]]:
    """Every order of ``count`` actions where there are at most ``wanted``; else ``wanted``
    (rounded down to an even number) drawn in pairs, each with its reverse, the declared
    order and its reverse first."""
    every = list(itertools.permutations(range(count)))
    if wanted >= len(every):
        return every
    rng = random.Random(seed)
    picked: list[tuple[int, ...]] = []
    candidates = [every[0], *rng.sample(every[1:], len(every) - 1)]
    for order in candidates:
        if len(picked) + 2 > max(2, wanted - wanted % 2):
            break
        if order not in picked:
            picked += [order, tuple(reversed(order))]
    return picked


def ordered_copies(folder, wanted: int, scratch: Path) -> list[tuple[str, Path]]:
    """Copies of a domain folder's domain and tasks, one per order of its actions."""
    text = (folder.path / "domain.pddl").read_text()
    names = [action.name for action in folder.domain.actions]
    copies = []
    for number, order in enumerate(tie_orders(len(names), wanted)):
        target = scratch / f"{folder.name}-order{number:02d}"
        target.mkdir(parents=True)
        (target / "domain.pddl").write_text(reordered(text, order))
        for task in folder.task_files:
            (target / task.name).write_text(task.read_text())
        copies.append((" ".join(names[index] for index in order), target))
    return copies


def solved_by(folder, domain_file: str, seconds: float) -> str:
    from psalm_core.errors import PsalmError
    from psalm_core.evaluation import evaluate
    from psalm_core.pddl_io import parse_domain, read_text

    try:
        learned = parse_domain(read_text(domain_file), file=domain_file)
        report = evaluate(folder, learned, time_limit=seconds)
    except PsalmError as error:
        return f"unreadable ({str(error).splitlines()[0][:60]})"
    return f"{report.tasks_solved_learned}/{report.tasks_solved_true}"


def print_row(args, folder, label: str) -> dict[str, object]:
    """Learn ``folder``'s task with psalm (and OLAM where it is installed), print the row, and
    return the actions each executed."""
    from feedback_modes import run

    path = str(folder.path)
    row = json.loads(run(path, "explore", "none", "never", str(args.task), 300,
                         args.timeout, args.evaluate, 30_000, args.stop_when))
    if "nes" not in row:
        print(f"| {label} | {row['stop']} | | | | | |", flush=True)
        return {}
    psalm = (f"{row['nes']} ({row['learned_by']}; {row.get('lower_bound', '-')})",
             f"{row['precision']:.2f} / {row['recall']:.2f}", row.get("solved", "-"))
    executed: dict[str, object] = {"psalm": row["nes"]}
    if args.olam_python:
        learned = str(Path(row["run_dir"]) / "learned-domain.pddl")
        found = olam_row(args.olam_python, folder, folder.task_path(args.task), learned,
                         args.olam_steps, args.olam_seconds)
        executed["OLAM"] = found["olam_actions"]
        if "psalm_syntactic" in found:
            p, r = found["psalm_syntactic"]
            psalm = (psalm[0], f"{psalm[1]} (syntactic {p:.2f} / {r:.2f})", psalm[2])
        if "olam_domain" in found:
            p, r = found["olam_syntactic"]
            olam = (str(found["olam_actions"]), f"{p:.2f} / {r:.2f}",
                    solved_by(folder, found["olam_domain"], args.evaluate))
        else:
            olam = (str(found["olam_actions"]), "-", "-")
    else:
        measured = MEASURED_OLAM.get(folder.name)
        olam = ((f"{measured[0]} (measured)", f"{measured[1]} / {measured[2]}",
                 measured[3]) if measured else ("-", "-", "-"))
    print(f"| {label} | {' | '.join(psalm)} | {' | '.join(olam)} |", flush=True)
    return executed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="*", metavar="DOMAIN_FOLDER")
    parser.add_argument("--task", type=int, default=1)
    parser.add_argument("--evaluate", type=float, default=20.0, metavar="SECONDS")
    parser.add_argument("--olam-python", help="python of an environment with amlgym")
    parser.add_argument("--olam-steps", type=int, default=10_000)
    parser.add_argument("--olam-seconds", type=float, default=600.0)
    parser.add_argument("--timeout", type=float, default=1800.0,
                        help="seconds one psalm run may take (a safety net; the row says so)")
    parser.add_argument("--stop-when", default="learned", choices=("learned", "settled"),
                        help="psalm's stop rule: learning only, as OLAM (learned), or "
                             "explore's own, which also reaches the goal (settled)")
    parser.add_argument("--action-orders", type=int, default=0, metavar="N",
                        help="learn copies with the actions declared in N orders (see above)")
    args = parser.parse_args(argv)
    import logging

    import structlog

    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR))
    from psalm_core.problems import find_reference_set, open_domain

    folders = args.folders
    if not folders:
        root = find_reference_set(__file__)
        if root is None:
            raise SystemExit("the reference set ../shared/benchmarks/llmp was not found; "
                             "name the domain folders")
        folders = [str(root / name) for name in DOMAINS]
    print("| domain | psalm actions (learned by; lower bound) | psalm precision / recall | "
          "solved by psalm's domain / true | OLAM actions | OLAM syntactic precision / "
          "recall | solved by OLAM's domain / true |")
    print("|---|---:|---|---|---:|---|---|")
    for path in folders:
        folder = open_domain(path)
        if not args.action_orders:
            print_row(args, folder, folder.name)
            continue
        scratch = Path(tempfile.mkdtemp(prefix="psalm-orders-"))
        counts: dict[str, list[int]] = {"psalm": [], "OLAM": []}
        copies = ordered_copies(folder, args.action_orders, scratch)
        for order, copy in copies:
            found = print_row(args, open_domain(copy), f"{folder.name}, {order}")
            for learner, actions in found.items():
                if isinstance(actions, int):
                    counts[learner].append(actions)
        means = {learner: (f"{sum(found) / len(found):.1f} (of {len(found)}; "
                           f"{min(found)} to {max(found)})" if found else "-")
                 for learner, found in counts.items()}
        print(f"| {folder.name}, mean over {len(copies)} orders | {means['psalm']} | | "
              f"| {means['OLAM']} | | |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
