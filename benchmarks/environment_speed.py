"""Time the ``val`` and ``simulator`` environments on the same random plans.

For each of the seven benchmark domains (on the paper's training task) this makes random plans
of 1 to 15 steps (uniformly random well-typed actions, walks over applicable actions, and walks
that end in random actions), executes each in both environments, checks that the Feedback is
the same, and prints the time per execution::

    python benchmarks/environment_speed.py [--plans N] [--seed S]

The simulator is timed after one untimed pass over the plans (it compiles each ground action on
first use), repeated until it has run for at least ``--min-seconds``.
"""

from __future__ import annotations

import argparse
import logging
import random
import sys
import time
from pathlib import Path

import structlog

from psalm_core.grounding import binding, enumerate_ground_actions, ground_effects, ground_literals
from psalm_core.pddl_io import adopt_constant_types, load_domain, load_task
from psalm_core.types import Atom, Domain, GroundAction, Task
from psalm_plugins.simulator import SimulatorEnvironment
from psalm_plugins.val import ValEnvironment

DEFAULT_BENCHMARKS = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "llmp"
TRAINING_TASKS = {"barman": "p01", "blocksworld": "p02", "floortile": "p01", "grippers": "p02",
                  "storage": "p03", "termes": "p01", "tyreworld": "p01"}


def load(folder: Path, task_name: str) -> tuple[Domain, Task]:
    domain = load_domain(folder / "domain.pddl")
    domain = adopt_constant_types(domain, (folder / f"{task_name}.pddl").read_text())
    return domain, load_task(folder / f"{task_name}.pddl", domain)


def random_plans(domain: Domain, task: Task, rng: random.Random,
                 count: int) -> list[list[GroundAction]]:
    table = []
    for action in enumerate_ground_actions(domain, task):
        schema = domain.action(action.name)
        pre = ground_literals(schema.semantics.preconditions, binding(schema, action))
        added, deleted = ground_effects(schema.semantics, schema, action)
        table.append((action, frozenset(p.atom for p in pre if p.positive),
                      frozenset(p.atom for p in pre if not p.positive), added, deleted))
    effects = {row[0]: row[3:] for row in table}
    everything = [row[0] for row in table]
    plans = []
    for k in range(count):
        length = rng.randint(1, 15)
        walk = {0: 0, 1: length, 2: rng.randint(0, length - 1)}[k % 3]
        state: frozenset[Atom] = frozenset(task.init)
        plan = []
        for step in range(length):
            options = [a for a, need, forbid, _, _ in table
                       if need <= state and state.isdisjoint(forbid)] if step < walk else []
            action = rng.choice(options or everything)
            added, deleted = effects[action]
            state = (state - deleted) | added
            plan.append(action)
        plans.append(plan)
    return plans


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plans", type=int, default=100, help="random plans per domain")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--min-seconds", type=float, default=0.2,
                        help="run the simulator's timing loop at least this long per domain")
    parser.add_argument("--benchmarks", type=Path, default=DEFAULT_BENCHMARKS,
                        help="folder holding the llmp benchmark domains")
    args = parser.parse_args(argv)
    if args.plans < 1:
        parser.error("--plans must be at least 1")
    if not args.benchmarks.is_dir():
        parser.error(f"benchmark domains not found at {args.benchmarks}")
    # The benchmark files' normalised quirks are warned about on every load; not news here.
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR))

    header = f"{'domain':<12} {'plans':>6} {'steps':>6} {'VAL ms/exec':>12} " \
             f"{'sim ms/exec':>12} {'ratio':>8}  agree"
    print(header)
    print("-" * len(header))
    ratios = []
    for name, task_name in TRAINING_TASKS.items():
        domain, task = load(args.benchmarks / name, task_name)
        plans = random_plans(domain, task, random.Random(f"{args.seed}-{name}"), args.plans)
        val, sim = ValEnvironment(domain, task), SimulatorEnvironment(domain, task)

        started = time.perf_counter()
        expected = [val.execute(plan) for plan in plans]
        val_ms = (time.perf_counter() - started) * 1000 / len(plans)

        actual = [sim.execute(plan) for plan in plans]  # warm-up, and the agreement check
        agree = sum(a == e for a, e in zip(actual, expected, strict=True))
        rounds, started = 0, time.perf_counter()
        while rounds == 0 or time.perf_counter() - started < args.min_seconds:
            for plan in plans:
                sim.execute(plan)
            rounds += 1
        sim_ms = (time.perf_counter() - started) * 1000 / (rounds * len(plans))

        steps = sum(f.executed_steps for f in expected)
        ratios.append(val_ms / sim_ms)
        print(f"{name:<12} {len(plans):>6} {steps:>6} {val_ms:>12.3f} {sim_ms:>12.4f} "
              f"{val_ms / sim_ms:>7.0f}x  {agree}/{len(plans)}")
    print(f"\nsteps: executed steps (NES) over all plans; ratio: VAL time / simulator time "
          f"(geometric mean {_geometric_mean(ratios):.0f}x)")
    return 0


def _geometric_mean(values: list[float]) -> float:
    product = 1.0
    for value in values:
        product *= value
    return product ** (1 / len(values))


if __name__ == "__main__":
    sys.exit(main())
