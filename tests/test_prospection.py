"""Prospection: proposals checked against a sampled hypothesis before execution."""

from __future__ import annotations

import random

from psalm_core.grounding import GroundingIndex, simulate
from psalm_core.prospection import prospect
from psalm_core.testing import actions
from psalm_core.types import Semantics, Trajectory


def _setup(reference):
    folder = reference("blocksworld")
    task = folder.task(2)
    return folder, task, GroundingIndex.build(folder.domain.skeleton(), task)


def test_valid_proposal_runs_unchanged(reference):
    folder, _task, index = _setup(reference)
    plan = actions("(unstack b1 b3)", "(putdown b1)", "(unstack b3 b2)")
    proposal = Trajectory(plan, source="test")
    checked = prospect(proposal, index, folder.domain.semantics, 10, random.Random(0))
    assert checked == proposal


def test_first_inapplicable_action_and_after_are_replaced_by_applicable_ones(reference):
    folder, task, index = _setup(reference)
    truth = folder.domain.semantics
    plan = actions("(unstack b1 b3)", "(pickup b2)", "(putdown b1)", "(putdown b1)")
    for seed in range(20):
        checked = prospect(Trajectory(plan, source="random"), index, truth, 6,
                           random.Random(seed))
        assert checked.actions[0] == plan[0]
        assert len(checked.actions) == 6
        assert checked.source == "random+prospection"
        # Under the hypothesis (here the true semantics) every step is applicable.
        _, failed_at = simulate(folder.domain, truth, task, checked.actions)
        assert failed_at is None


def test_window_covers_the_candidate_prefix_plus_v_steps(reference):
    folder, _task, index = _setup(reference)
    truth = folder.domain.semantics
    prefix = actions("(unstack b1 b3)", "(putdown b1)")
    proposal = Trajectory(prefix + actions("(stack b2 b2)"), source="random", prefix_length=2)
    checked = prospect(proposal, index, truth, 3, random.Random(1))
    assert checked.actions[:2] == prefix and len(checked.actions) == 5


def test_zero_steps_disables_prospection(reference):
    folder, _task, index = _setup(reference)
    proposal = Trajectory(actions("(stack b2 b2)"), source="random")
    assert prospect(proposal, index, folder.domain.semantics, 0, random.Random(0)) == proposal


def test_empty_hypothesis_accepts_everything(reference):
    _folder, _task, index = _setup(reference)
    proposal = Trajectory(actions("(stack b2 b2)", "(pickup b1)"), source="random")
    assert prospect(proposal, index, Semantics(), 10, random.Random(0)) == proposal
