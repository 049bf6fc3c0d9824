"""Evaluation: each task planned within its limit, with the real Fast Downward and VAL."""

from __future__ import annotations

import attrs
import pytest

from psalm_core.errors import ConfigError
from psalm_core.evaluation import EVALUATION_PLANNER, evaluate
from psalm_core.testing import write_domain_folder
from psalm_core.types import Literal, Semantics
from psalm_plugins.fast_downward import FastDownwardPlanner, factory

# join has six untyped parameters over 13 objects: 13**6 = 4 826 809 ground actions, of which
# Fast Downward's own grounding keeps one (only o1 is selected).
DOMAIN = """(define (domain wide) (:requirements :strips :negative-preconditions)
  (:predicates (sel ?x) (done) (marked))
  (:action mark :parameters () :precondition (and) :effect (marked))
  (:action join :parameters (?a ?b ?c ?d ?e ?f)
    :precondition (and (sel ?a) (sel ?b) (sel ?c) (sel ?d) (sel ?e) (sel ?f))
    :effect (done)))"""
TASK = """(define (problem wide-1) (:domain wide)
  (:objects o1 o2 o3 o4 o5 o6 o7 o8 o9 o10 o11 o12 o13)
  (:init (sel o1)) (:goal (and (done) (marked))))"""


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setenv("PSALM_CACHE_DIR", str(tmp_path / "cache"))
    return write_domain_folder(tmp_path / "wide", DOMAIN, TASK)


def test_a_task_with_millions_of_ground_actions_is_planned_without_grounding(folder):
    planner = FastDownwardPlanner()
    report = evaluate(folder, folder.domain, time_limit=10, planner=planner, jobs=1)
    row = report.rows[0]
    for side in ("learned", "true"):
        assert (row[side]["status"], row[side]["plan_length"]) == ("valid", 2)
    # The Python check saw 13**6 ground actions and enumerated none; the true domain, the
    # same text here, came from the memo.
    assert planner._relaxed.ground_actions(folder.domain, folder.tasks()[0]) == 13 ** 6 + 1
    assert planner._relaxed.enumerated == 0
    assert (planner.relaxed_skipped, planner.fd_calls, planner.memo_hits) == (1, 1, 1)


def test_evaluation_plans_for_the_plan_alone(folder):
    # join needs sel and not sel: relaxed-reachable, and Fast Downward proves it unsolvable.
    # A learning run would then search for subgoals; evaluation, within the task's limit,
    # does not.
    join = folder.domain.action("join").semantics
    contradiction = attrs.evolve(join, preconditions=join.preconditions | {
        Literal.of("sel", "?a", positive=False)})
    learned = folder.domain.with_semantics(Semantics(
        {**folder.domain.semantics.by_action, "join": contradiction}))
    counts = {}
    for name, params in (("learning", {}), ("evaluation", EVALUATION_PLANNER.params)):
        planner = factory(None, **params)
        report = evaluate(folder, learned, time_limit=10, planner=planner, jobs=1)
        assert report.rows[0]["learned"]["status"] == "unsolvable"
        assert report.rows[0]["true"]["status"] == "valid"
        counts[name] = planner.fd_calls
    # The learned domain's full goal, its subgoals (done) and (marked), then the true domain.
    assert counts == {"learning": 4, "evaluation": 2}


def test_the_default_planner_goes_through_the_registry_and_its_cache(folder):
    first = evaluate(folder, folder.domain, time_limit=10, jobs=1)
    assert first.tasks_solved_learned == first.tasks_solved_true == 1
    assert EVALUATION_PLANNER.name == "fast_downward"
    again = evaluate(folder, folder.domain, time_limit=10, jobs=1)
    assert again.rows == first.rows  # from the disk cache, seconds included


def test_the_time_limit_must_be_positive(folder):
    with pytest.raises(ConfigError):
        evaluate(folder, folder.domain, time_limit=0, jobs=1)
