"""Learning domains a user brings, on the simulator with the real Fast Downward: an action
whose groundings are far too many to list, a goal behind a chain of other actions, domain
constants, facts no execution can change, negated equality, a goal that holds from the start,
and counters that do not depend on how fast the machine is."""

from __future__ import annotations

import time

import attrs
import pytest

import psalm_core.grounding
from psalm_core.config import named_config
from psalm_core.grounding import GroundingIndex
from psalm_core.loop import Learner
from psalm_core.metrics import INDISTINGUISHABLE, NEVER_FALSIFIABLE, unproven_missed
from psalm_core.pddl_io import parse_domain, parse_task
from psalm_plugins.fast_downward.planner import FastDownwardPlanner

# A rover must drive out, sample, and drive back to the base (a domain constant) to send.
# With one rover its equipment never changes: no execution can show whether it is needed.
SURVEY = """
(define (domain survey)
 (:requirements :strips :typing)
 (:types rover waypoint)
 (:constants base - waypoint)
 (:predicates (at ?r - rover ?w - waypoint) (road ?a - waypoint ?b - waypoint)
   (soil ?w - waypoint) (equipped ?r - rover) (holding ?r - rover ?w - waypoint)
   (sent ?w - waypoint) (empty ?r - rover))
 (:action drive :parameters (?r - rover ?from - waypoint ?to - waypoint)
   :precondition (and (at ?r ?from) (road ?from ?to))
   :effect (and (at ?r ?to) (not (at ?r ?from))))
 (:action sample :parameters (?r - rover ?w - waypoint)
   :precondition (and (at ?r ?w) (soil ?w) (equipped ?r) (empty ?r))
   :effect (and (holding ?r ?w) (not (empty ?r)) (not (soil ?w))))
 (:action send :parameters (?r - rover ?w - waypoint)
   :precondition (and (holding ?r ?w) (at ?r base))
   :effect (and (sent ?w) (empty ?r) (not (holding ?r ?w)))))
"""
SURVEY_TASK = """
(define (problem survey-1) (:domain survey)
 (:objects r1 - rover w1 w2 w3 - waypoint)
 (:init (at r1 base) (road base w1) (road w1 base) (road w1 w2) (road w2 w1) (road w2 w3)
   (road w3 w2) (soil w3) (equipped r1) (empty r1))
 (:goal (sent w3)))
"""

# Six untyped parameters over 13 objects: 4,826,809 groundings.
WIDE = """
(define (domain wide) (:requirements :strips)
 (:predicates (part ?x) (tool ?x) (free ?x) (done ?x))
 (:action assemble :parameters (?a ?b ?c ?d ?e ?f)
   :precondition (and (part ?a) (tool ?b) (free ?c))
   :effect (and (done ?a) (not (free ?c)))))
"""
WIDE_TASK = """
(define (problem wide-1) (:domain wide)
 (:objects o1 o2 o3 o4 o5 o6 o7 o8 o9 o10 o11 o12 o13)
 (:init (part o1) (part o4) (tool o2) (free o3) (free o5) (free o6))
 (:goal (and (done o1) (done o4))))
"""

# A hop needs two different places; the task links some places to themselves.
HOPS = """
(define (domain hops) (:requirements :strips :equality)
 (:predicates (at ?x) (link ?x ?y) (visited ?x))
 (:action hop :parameters (?from ?to)
   :precondition (and (at ?from) (link ?from ?to) (not (= ?from ?to)))
   :effect (and (at ?to) (not (at ?from)) (visited ?to))))
"""
HOPS_TASK = """
(define (problem hops-1) (:domain hops)
 (:objects a b c)
 (:init (at a) (link a a) (link a b) (link b b) (link b c) (link c a))
 (:goal (visited c)))
"""

# Two levels and four level parameters, as in tpp: every success has ?l1 = ?l3 and ?l2 = ?l4,
# so only failures where they differ tell the preconditions on ``next`` apart.
LEVELS = """
(define (domain stock) (:requirements :strips :typing)
 (:types level item)
 (:predicates (has ?i - item ?l - level) (sold ?i - item ?l - level) (next ?a ?b - level))
 (:action trade :parameters (?i - item ?l1 ?l2 ?l3 ?l4 - level)
   :precondition (and (has ?i ?l2) (next ?l2 ?l1) (sold ?i ?l3) (next ?l4 ?l3))
   :effect (and (has ?i ?l1) (not (has ?i ?l2)) (sold ?i ?l4) (not (sold ?i ?l3)))))
"""
LEVELS_TASK = """
(define (problem stock-1) (:domain stock)
 (:objects v0 v1 - level i1 - item)
 (:init (next v1 v0) (has i1 v1) (sold i1 v0))
 (:goal (has i1 v0)))
"""


def learn(domain_text: str, task_text: str, tmp_path, **changes):
    domain = parse_domain(domain_text)
    task = parse_task(task_text, domain)
    config = named_config("explore").evolve(seed=0, **changes)
    learner = Learner.create(config, domain.skeleton(), task, true_domain=domain,
                             run_dir=tmp_path / "run")
    return learner, learner.run()


def preconditions(learner: Learner) -> dict[str, set[str]]:
    return {a.name: {str(x) for x in a.semantics.preconditions}
            for a in learner.learned_domain().actions}


def effects(learner: Learner) -> dict[str, set[str]]:
    return {a.name: {str(x) for x in a.semantics.effects}
            for a in learner.learned_domain().actions}


def test_a_goal_behind_a_chain_of_actions_is_reached_and_a_fixed_fact_is_named(tmp_path):
    learner, summary = learn(SURVEY, SURVEY_TASK, tmp_path)
    assert summary.stop_reason == "goal_reached" and summary.success
    assert preconditions(learner) == {
        "drive": {"(at ?r ?from)", "(road ?from ?to)"},
        "sample": {"(at ?r ?w)", "(soil ?w)", "(empty ?r)"},
        "send": {"(holding ?r ?w)", "(at ?r base)"}}
    # What is missed is the fact that never changes, with that proof.
    assert summary.missed_literals == {"sample": ["pre (equipped ?r)"]}
    assert summary.undecided["sample"] == {"pre (equipped ?r)": NEVER_FALSIFIABLE}
    assert unproven_missed(summary.missed_literals, summary.undecided) == {}
    assert summary.precision == 1.0 and summary.extra_literals == {}
    assert summary.executed_steps <= 30


def test_an_action_with_millions_of_groundings_is_learned_without_listing_them(
        tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("every grounding of the task was enumerated")

    monkeypatch.setattr(psalm_core.grounding, "enumerate_ground_actions", refuse)
    monkeypatch.setattr(GroundingIndex, "actions", property(refuse))
    domain = parse_domain(WIDE)
    assert len(GroundingIndex.build(domain.skeleton(), parse_task(WIDE_TASK, domain))) == 13**6
    learner, summary = learn(WIDE, WIDE_TASK, tmp_path)
    assert summary.stop_reason == "goal_reached"
    assert summary.recall == 1.0 and summary.precision == 1.0
    assert summary.undecided == {}
    assert preconditions(learner) == {"assemble": {"(part ?a)", "(tool ?b)", "(free ?c)"}}
    assert summary.executed_steps <= 10


def test_failures_that_must_report_the_same_fact_are_not_taken_for_probes(tmp_path):
    # A failure where every option of an ambiguous report grounds to one false fact reports
    # it whatever the precondition is: a run that counted on it repeated itself and stopped.
    learner, summary = learn(LEVELS, LEVELS_TASK, tmp_path)
    assert summary.stop_reason == "goal_reached"
    assert preconditions(learner) == {
        "trade": {"(has ?i ?l2)", "(next ?l2 ?l1)", "(sold ?i ?l3)", "(next ?l4 ?l3)"}}
    # The effects on ?l1 and ?l3 (and ?l2 and ?l4) cannot be told apart here, with the proof;
    # the learned domain takes the deletion of what the action requires, and the addition
    # that a precondition relates to it.
    reasons = set(summary.undecided["trade"].values())
    assert reasons == {INDISTINGUISHABLE}
    assert {"eff (has ?i ?l1)", "eff (has ?i ?l3)"} <= summary.undecided["trade"].keys()
    assert effects(learner) == {"trade": {"(has ?i ?l1)", "(not (has ?i ?l2))",
                                          "(sold ?i ?l4)", "(not (sold ?i ?l3))"}}
    assert summary.missed_literals == {} and summary.extra_literals == {}


def test_negated_equality_is_learned_from_the_failure_that_reports_it(tmp_path):
    learner, summary = learn(HOPS, HOPS_TASK, tmp_path)
    assert summary.stop_reason == "goal_reached"
    assert preconditions(learner) == {
        "hop": {"(at ?from)", "(link ?from ?to)", "(not (= ?from ?to))"}}
    # (link ?from ?from), one lifting of the reported (link c c), is settled as well.
    assert summary.undecided == {}
    assert summary.recall == 1.0 and summary.precision == 1.0


def test_with_the_goal_true_at_the_start_the_settled_rule_goes_on(tmp_path):
    early = HOPS_TASK.replace("(:goal (visited c))", "(:goal (at a))")
    learner, summary = learn(HOPS, early, tmp_path)
    assert summary.goal_seen_at == [1, 0]  # iteration 1, before its first step
    assert summary.stop_reason == "goal_reached"
    assert summary.executed_steps > 0 and summary.recall == 1.0
    assert preconditions(learner)["hop"] == {"(at ?from)", "(link ?from ?to)",
                                             "(not (= ?from ?to))"}


def counters(summary) -> dict:
    return {k: v for k, v in attrs.asdict(summary).items() if k != "wall_seconds"}


@pytest.mark.slow
def test_a_slow_planner_gives_the_same_counters(tmp_path, monkeypatch):
    _, quick = learn(SURVEY, SURVEY_TASK, tmp_path / "quick", planner_time_limit=4)
    run_fd = FastDownwardPlanner.run_fd
    calls = []

    def slow_run_fd(self, *args, **kwargs):
        calls.append(args)
        time.sleep(0.5)  # as on a loaded machine: every call late, none past its limit
        return run_fd(self, *args, **kwargs)

    monkeypatch.setattr(FastDownwardPlanner, "run_fd", slow_run_fd)
    _, slow = learn(SURVEY, SURVEY_TASK, tmp_path / "slow", planner_time_limit=4)
    assert calls
    assert counters(slow) == counters(quick) | {"time_limits_hit": {}}
    assert slow.time_limits_hit == {}
