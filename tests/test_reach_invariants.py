"""Proofs that an open precondition candidate holds wherever the confirmed ones do, without
listing the reachable states: atoms that never change, and groups of which one atom holds."""

from __future__ import annotations

import pytest

from psalm_core import reach
from psalm_core.candidates import parse_literal, precondition_candidates
from psalm_core.pddl_io import parse_domain, parse_task
from psalm_core.statuses import LiteralBook

DOMAIN = """
(define (domain line)
  (:requirements :strips :negative-preconditions)
  (:predicates (at ?p) (adj ?p ?q) (level ?p ?h) (next ?h ?g) (depot ?p))
  (:action move :parameters (?from ?to)
    :precondition (and (at ?from) (adj ?from ?to))
    :effect (and (at ?to) (not (at ?from))))
  (:action raise :parameters (?p ?h ?g)
    :precondition (and (at ?p) (level ?p ?h) (next ?h ?g) (not (depot ?p)))
    :effect (and (level ?p ?g) (not (level ?p ?h)))))
"""


def task_text(extra: str = "") -> str:
    return f"""
(define (problem three) (:domain line) (:objects p1 p2 p3 h0 h1 h2)
  (:init (at p1) (adj p1 p2) (adj p2 p1) (adj p2 p3) (adj p3 p2) (depot p1)
         (level p1 h0) (level p2 h0) (level p3 h0) (next h0 h1) (next h1 h2) {extra})
  (:goal (and (level p3 h2))))
"""


def books_with_the_true_semantics(domain, skeleton, executed=("move", "raise")):
    """Every true precondition confirmed, every other candidate open, effects known."""
    books = {}
    for schema in domain.actions:
        semantics = schema.semantics
        known = schema.name in executed
        books[schema.name] = LiteralBook(
            skeleton.action(schema.name),
            pre_universe=set(precondition_candidates(skeleton, skeleton.action(schema.name))),
            pre_confirmed=set(semantics.preconditions),
            eff_universe=set(semantics.effects),
            eff_confirmed=set(semantics.effects) if known else set(),
            executed=known)
    return books


def setup(extra: str = "", executed=("move", "raise")):
    domain = parse_domain(DOMAIN)
    task = parse_task(task_text(extra), domain)
    skeleton = domain.skeleton()
    return skeleton, task, books_with_the_true_semantics(domain, skeleton, executed)


def texts(found, name):
    return {str(lit) for lit in found.get(name, ())}


def test_one_robot_and_one_level_per_place_imply_the_negative_candidates():
    skeleton, task, books = setup()
    found = reach.implied_by_invariants(skeleton, task, books)
    # At most one (at ?p): where the robot is at ?from, it is not at ?to (no place is its own
    # neighbour). At most one level per place: (level ?p ?h) excludes (level ?p ?g).
    assert "(not (at ?to))" in texts(found, "move")
    assert {"(not (level ?p ?g))", "(not (next ?g ?h))"} <= texts(found, "raise")
    # A candidate that contradicts a confirmed one, or that can be false, is not implied.
    assert "(not (level ?p ?h))" not in texts(found, "raise")
    assert "(depot ?p)" not in texts(found, "raise")
    assert "(not (adj ?to ?from))" not in texts(found, "move")


def test_the_proof_agrees_with_the_one_over_every_reachable_state():
    skeleton, task, books = setup()
    states = reach.reachable(skeleton, task, books)
    assert states.states is not None and len(states.states) == 27  # p1, the depot, stays at h0
    listed = reach.implied_by_confirmed(skeleton, task, books, states)
    found = reach.implied_by_invariants(skeleton, task, books)
    # (Untyped: a place may stand for a level, and a level for a place.)
    assert texts(found, "move") == texts(listed, "move") == {
        "(adj ?to ?from)", "(not (at ?to))", "(not (level ?from ?to))",
        "(not (level ?to ?from))", "(not (next ?from ?to))", "(not (next ?to ?from))"}
    assert texts(found, "raise") == texts(listed, "raise")
    assert len(texts(found, "raise")) == 20


@pytest.mark.parametrize("extra, lost", [
    ("(adj p3 p3)", "(not (at ?to))"),  # a move from p3 to p3 is at ?to
    ("(at p3)", "(not (at ?to))"),  # two robots: no group of one
])
def test_a_task_that_breaks_the_invariant_loses_the_proof(extra, lost):
    skeleton, task, books = setup(extra)
    assert lost not in texts(reach.implied_by_invariants(skeleton, task, books), "move")


def test_an_unbalanced_add_breaks_the_group():
    # A teleport that adds (at ?to) without deleting (at ?from): two robots can be.
    skeleton, task, books = setup()
    move = books["move"]
    move.eff_confirmed = {parse_literal("(at ?to)")}
    move.eff_universe = set(move.eff_confirmed)
    assert "(not (at ?to))" not in texts(reach.implied_by_invariants(skeleton, task, books),
                                         "move")


def test_nothing_is_proven_while_an_action_that_may_apply_has_unknown_effects():
    skeleton, task, books = setup(executed=("move",))
    assert reach.implied_by_invariants(skeleton, task, books) == {}
    # Where the unknown action can never apply, its effects do not matter.
    books["raise"].pre_confirmed.add(parse_literal("(depot ?h)"))
    assert "(not (at ?to))" in texts(reach.implied_by_invariants(skeleton, task, books), "move")


def test_a_compiled_literal_test_agrees_with_grounding_the_literal():
    variables = ("?x", "?y")
    state = {parse_literal(text).atom for text in ("(adj p1 p2)", "(at p1)", "(level p1 h0)")}
    keys = reach._state_keys(state)
    for text in ("(adj ?x ?y)", "(not (adj ?y ?x))", "(at ?x)", "(level ?x h0)",
                 "(not (level ?y h0))", "(= ?x ?y)", "(not (= ?x p1))"):
        literal = parse_literal(text)
        test = reach._holds(literal, variables)
        for args in (("p1", "p2"), ("p2", "p1"), ("p1", "p1")):
            bind = dict(zip(variables, args))
            assert test(args, keys) == literal.substitute(bind).holds_in(state), (text, args)


def test_a_proof_past_its_budget_of_literal_tests_lists_no_states(monkeypatch):
    skeleton, task, books = setup()
    assert reach.reachable(skeleton, task, books).states is not None
    # Each state's joins test every confirmed precondition under every grounding listed:
    # with room for a few, the listing stops where it would have gone on.
    monkeypatch.setattr(reach, "MAX_TESTS", 10)
    assert reach.reachable(skeleton, task, books).states is None
