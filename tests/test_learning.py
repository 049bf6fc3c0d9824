"""End to end: learning with real Fast Downward, on the simulator and on VAL."""

from __future__ import annotations

import json

import pytest

from psalm_core.config import ComponentSpec, LearnConfig
from psalm_core.loop import Learner
from psalm_core.pddl_io import load_domain
from psalm_core.testing import RecordingObserver


def _learn(folder, task_number, tmp_path, **changes):
    config = LearnConfig(max_iterations=200, **changes)
    learner = Learner.create(config, folder.domain.skeleton(), folder.task(task_number),
                             true_domain=folder.domain, run_dir=tmp_path / "run",
                             domain_label=folder.name)
    return learner, learner.run()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_blocksworld_reaches_the_goal_on_the_simulator(reference, tmp_path, seed):
    folder = reference("blocksworld")
    learner, summary = _learn(folder, 2, tmp_path, seed=seed)
    assert summary.success and summary.stop_reason == "goal_reached"
    assert summary.precision == 1.0  # rules never guess
    assert summary.recall >= 0.8
    assert summary.executed_steps >= summary.iterations
    assert summary.resets == summary.iterations  # every iteration but the last plan fails once
    written = json.loads((tmp_path / "run" / "summary.json").read_text())
    for key in ("domain", "task", "seed", "success", "iterations", "resets", "executed_steps",
                "recall", "precision", "f1", "llm_calls", "llm_cost_usd", "wall_seconds"):
        assert key in written
    assert written["llm_calls"] == 0
    lines = (tmp_path / "run" / "log.jsonl").read_text().splitlines()
    assert len(lines) == summary.iterations
    assert json.loads(lines[-1])["success"] is True
    learned = load_domain(tmp_path / "run" / "learned-domain.pddl", description="")
    final = learner.state.components.memory.final()
    assert all(action.semantics == final[action.name] for action in learned.actions)
    assert learned.semantics.literal_count() == summary.learned_literals


def test_grippers_reaches_the_goal_with_val_as_environment(reference, tmp_path):
    folder = reference("grippers")
    observer = RecordingObserver()
    _, summary = _learn(folder, 2, tmp_path, environment=ComponentSpec("val"),
                        observers=(observer,))
    assert summary.success
    assert summary.recall >= 0.8 and summary.precision == 1.0
    assert len(observer.runs) == 1 and len(observer.summaries) == 1
    assert [r.iteration for r in observer.records] == list(range(1, summary.iterations + 1))
    assert observer.records[-1].executed_steps == summary.executed_steps


def test_val_and_simulator_runs_agree(reference, tmp_path):
    folder = reference("grippers")
    _, on_sim = _learn(folder, 2, tmp_path / "sim", seed=3)
    _, on_val = _learn(folder, 2, tmp_path / "val", seed=3, environment=ComponentSpec("val"))
    assert (on_sim.iterations, on_sim.resets, on_sim.executed_steps, on_sim.recall) == (
        on_val.iterations, on_val.resets, on_val.executed_steps, on_val.recall)


@pytest.mark.parametrize("name", ["blocksworld", "grippers"])
def test_bundled_domains_learn_without_the_reference_set(name, tmp_path):
    from psalm_core.problems import open_domain

    folder = open_domain(name)
    assert folder.bundled and folder.training_task == 1
    for seed in range(3):
        _, summary = _learn(folder, 1, tmp_path / f"s{seed}", seed=seed)
        assert summary.success, (seed, summary)
        assert summary.precision == 1.0
