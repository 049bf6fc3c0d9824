"""End to end: the ``explore`` configuration learns blocksworld, grippers and storage exactly
from the reference training tasks, on the simulator, with the real Fast Downward."""

from __future__ import annotations

import pytest

from psalm_core.config import LearnConfig, named_config
from psalm_core.errors import ConfigError
from psalm_core.loop import Learner
from psalm_core.problems import PAPER_TRAINING_TASK
from psalm_plugins.settled import NEVER_FALSIFIABLE

# The largest NES seen over seeds 0-2 (benchmarks/explore.py), with a little room; the issue's
# anchors (blocksworld 20, grippers 11, storage 14) are printed by the benchmark beside them.
NES_LIMIT = {"blocksworld": 40, "grippers": 30, "storage": 45}


@pytest.mark.slow
@pytest.mark.parametrize("domain", sorted(NES_LIMIT))
@pytest.mark.parametrize("seed", [0, 1])
def test_explore_learns_the_domain_exactly(reference, domain, seed):
    folder = reference(domain)
    learner = Learner.create(named_config("explore").evolve(seed=seed),
                             folder.domain.skeleton(), folder.task(PAPER_TRAINING_TASK[domain]),
                             true_domain=folder.domain, domain_label=domain)
    summary = learner.run()
    assert summary.success and summary.stop_reason == "goal_reached"
    assert summary.llm_calls == 0
    # Exact over what executions can decide: whatever is open must be proven undecidable.
    undecidable = {a: [k for k, reason in items.items() if reason != NEVER_FALSIFIABLE]
                   for a, items in summary.undecided.items()}
    assert not any(undecidable.values()), undecidable
    assert summary.recall == 1.0 and summary.precision == 1.0, (
        summary.missed_literals, summary.extra_literals)
    assert summary.executed_steps <= NES_LIMIT[domain]
    assert summary.wall_seconds < 20


def test_an_interrupted_explore_run_resumes_to_the_same_result(reference, tmp_path):
    folder = reference("blocksworld")
    task = folder.task(PAPER_TRAINING_TASK["blocksworld"])
    config = named_config("explore")
    whole = Learner.create(config, folder.domain.skeleton(), task,
                           true_domain=folder.domain).run()
    first = Learner.create(config.evolve(max_iterations=6), folder.domain.skeleton(), task,
                           true_domain=folder.domain, run_dir=tmp_path / "run")
    assert not first.run().success
    resumed = Learner.resume(tmp_path / "run", max_iterations=config.max_iterations).run()
    assert resumed.success
    assert (resumed.executed_steps, resumed.resets, resumed.recall, resumed.precision) == (
        whole.executed_steps, whole.resets, whole.recall, whole.precision)


def test_stop_rule_is_validated_and_reported(reference, tmp_path):
    with pytest.raises(ConfigError, match="stop_when"):
        LearnConfig(stop_when="never")
    folder = reference("grippers")
    config = named_config("explore")
    assert config.stop_when == "settled"
    learner = Learner.create(config, folder.domain.skeleton(), folder.task(2),
                             true_domain=folder.domain, run_dir=tmp_path / "run")
    summary = learner.run()
    assert summary.stop_when == "settled" and summary.success
    records = (tmp_path / "run" / "log.jsonl").read_text().splitlines()
    # While the sampler still proposes, the planner is not asked; the last iteration plans.
    assert '"status": "skipped"' in records[0]
    assert '"status": "solved"' in records[-1]
