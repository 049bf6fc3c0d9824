"""The rule-based semantics generator on hand-made feedback."""

from __future__ import annotations

from psalm_core.components import BuildContext
from psalm_core.metrics import AMBIGUOUS_LIFTING
from psalm_core.pddl_io import parse_domain, parse_task
from psalm_core.types import ActionFailure, Atom, Feedback, GroundAction, Literal, Transition
from psalm_plugins.rules import RuleBasedGenerator, build_rules

DOMAIN = parse_domain("""
(define (domain hands)
  (:requirements :strips :typing :negative-preconditions)
  (:types ball place)
  (:constants hook - place)
  (:predicates (at ?b - ball ?p - place) (holding ?b - ball) (free) (linked ?p ?q - place))
  (:action move :parameters (?b - ball ?from - place ?to - place)
    :precondition (and (at ?b ?from) (linked ?from ?to) (not (holding ?b)))
    :effect (and (at ?b ?to) (not (at ?b ?from))))
  (:action grab :parameters (?b - ball ?p - place)
    :precondition (and (at ?b ?p) (free))
    :effect (and (holding ?b) (not (free)) (at ?b hook)))
)""", file="hands.pddl")

TASK = parse_task("""
(define (problem two) (:domain hands)
  (:objects b1 b2 - ball p1 p2 - place)
  (:init (at b1 p1) (at b2 p2) (free) (linked p1 p2) (linked p2 p1) (linked p1 p1))
  (:goal (and (holding b1))))""", DOMAIN, file="two.pddl")


def _generator() -> RuleBasedGenerator:
    return build_rules(BuildContext(skeleton=DOMAIN.skeleton(), task=TASK))


class _View:
    task = TASK


def _by_action(predictions):
    return {p.action: p for p in predictions}


def test_error_literals_become_lifted_preconditions():
    generator = _generator()
    failing = GroundAction("move", ("b2", "p1", "p2"))
    feedback = Feedback(plan=(failing,), failure=ActionFailure(0, failing, (
        Literal.of("at", "b2", "p1"),)))
    predictions = _by_action(generator.generate(feedback, _View()))
    assert predictions["move"].preconditions == {Literal.of("at", "?b", "?from")}
    assert predictions["move"].effects == frozenset()


def test_transition_atoms_become_lifted_effects_with_constants():
    generator = _generator()
    grab = GroundAction("grab", ("b1", "p1"))
    feedback = Feedback(plan=(grab,), transitions=(Transition(
        grab, added={Atom("holding", ("b1",)), Atom("at", ("b1", "hook"))},
        deleted={Atom("free")}),), goal_reached=True)
    predictions = _by_action(generator.generate(feedback, _View()))
    assert predictions["grab"].effects == {
        Literal.of("holding", "?b"), Literal.of("at", "?b", "hook"),
        Literal.of("free", positive=False)}


def test_negative_precondition_from_error():
    generator = _generator()
    move = GroundAction("move", ("b1", "p1", "p2"))
    feedback = Feedback(plan=(move,), failure=ActionFailure(0, move, (
        Literal.of("holding", "b1", positive=False),)))
    predictions = _by_action(generator.generate(feedback, _View()))
    assert predictions["move"].preconditions == {Literal.of("holding", "?b", positive=False)}


def test_ambiguous_lifting_waits_then_resolves_on_second_observation():
    generator = _generator()
    # move b1 from p1 to p1: (at b1 p1) could be (at ?b ?from) or (at ?b ?to).
    loop = GroundAction("move", ("b1", "p1", "p1"))
    first = Feedback(plan=(loop,), transitions=(Transition(
        loop, added={Atom("at", ("b1", "p1"))}, deleted={Atom("at", ("b1", "p1"))}),))
    predictions = generator.generate(first, _View())
    assert predictions == [] or all(not p.effects for p in predictions)
    assert generator.undecided()["move"]
    # A move from p1 to p2 adds (at b1 p2) and leaves (at b1 p1)... deleted: rules out
    # (at ?b ?from) as an add effect and (at ?b ?to) as a delete effect.
    move = GroundAction("move", ("b1", "p1", "p2"))
    second = Feedback(plan=(move,), transitions=(Transition(
        move, added={Atom("at", ("b1", "p2"))}, deleted={Atom("at", ("b1", "p1"))}),))
    predictions = _by_action(generator.generate(second, _View()))
    assert predictions["move"].effects == {Literal.of("at", "?b", "?to"),
                                           Literal.of("at", "?b", "?from", positive=False)}
    # The add effect is settled: (at ?b ?from) is false after the second move. Whether
    # (at ?b ?to) is also deleted stays open, since an add wins over a delete of the same atom.
    assert generator.undecided()["move"] == {
        "eff one of (not (at ?b ?from)) | (not (at ?b ?to))": AMBIGUOUS_LIFTING}


def test_complete_effect_reports_settle_what_state_changes_cannot():
    generator = _generator()
    loop = GroundAction("move", ("b1", "p1", "p1"))
    generator.generate(Feedback(plan=(loop,), effects_complete=True, transitions=(Transition(
        loop, added={Atom("at", ("b1", "p1"))}, deleted={Atom("at", ("b1", "p1"))}),)), _View())
    move = GroundAction("move", ("b1", "p1", "p2"))
    generator.generate(Feedback(plan=(move,), effects_complete=True, transitions=(Transition(
        move, added={Atom("at", ("b1", "p2"))}, deleted={Atom("at", ("b1", "p1"))}),)), _View())
    assert not generator.undecided()


def test_ambiguous_precondition_resolved_by_a_success_where_one_option_is_false():
    generator = _generator()
    loop = GroundAction("move", ("b2", "p1", "p1"))
    failed = Feedback(plan=(loop,), failure=ActionFailure(0, loop, (
        Literal.of("at", "b2", "p1"),)))
    assert generator.generate(failed, _View()) == []
    # b1 moves p1 -> p2 successfully while (at b1 p2) is false: (at ?b ?to) is no precondition.
    move = GroundAction("move", ("b1", "p1", "p2"))
    success = Feedback(plan=(move,), transitions=(Transition(
        move, added={Atom("at", ("b1", "p2"))}, deleted={Atom("at", ("b1", "p1"))}),))
    predictions = _by_action(generator.generate(success, _View()))
    assert Literal.of("at", "?b", "?from") in predictions["move"].preconditions
