"""Proofs without listing the states, by literals that never hold together: pairs that no
step reaches (h^2), and projections onto one object's atoms, which count."""

from __future__ import annotations

import attrs
import pytest

from psalm_core import reach
from psalm_core.candidates import parse_literal, precondition_candidates
from psalm_core.pddl_io import parse_domain, parse_task
from psalm_core.statuses import LiteralBook

# A glass takes two ingredients (three levels), and two make a drink. ``polish`` needs a
# clean glass, which is always empty; ``serve`` needs its drink, which is always mixed.
DOMAIN = """
(define (domain bar)
  (:requirements :strips :typing :negative-preconditions :equality)
  (:types glass ingredient drink level)
  (:predicates (clean ?g - glass) (empty ?g - glass) (holds ?g - glass ?i - ingredient)
               (has ?g - glass ?d - drink) (mixed ?g - glass) (level ?g - glass ?l - level)
               (next ?l ?m - level) (part ?d - drink ?i - ingredient) (base ?l - level)
               (shiny ?g - glass) (served ?d - drink))
  (:action pour :parameters (?i - ingredient ?g - glass ?l ?m - level)
    :precondition (and (level ?g ?l) (next ?l ?m) (not (mixed ?g)) (not (holds ?g ?i)))
    :effect (and (holds ?g ?i) (level ?g ?m) (not (level ?g ?l)) (not (empty ?g))
                 (not (clean ?g))))
  (:action mix :parameters (?d - drink ?i ?j - ingredient ?g - glass)
    :precondition (and (holds ?g ?i) (holds ?g ?j) (part ?d ?i) (part ?d ?j)
                       (not (= ?i ?j)))
    :effect (and (has ?g ?d) (mixed ?g) (not (holds ?g ?i)) (not (holds ?g ?j))))
  (:action dump :parameters (?d - drink ?g - glass ?l ?b - level)
    :precondition (and (has ?g ?d) (mixed ?g) (level ?g ?l) (base ?b))
    :effect (and (not (has ?g ?d)) (not (mixed ?g)) (empty ?g) (not (level ?g ?l))
                 (level ?g ?b)))
  (:action wash :parameters (?g - glass)
    :precondition (empty ?g)
    :effect (clean ?g))
  (:action polish :parameters (?g - glass)
    :precondition (and (clean ?g) (empty ?g))
    :effect (shiny ?g))
  (:action serve :parameters (?d - drink ?g - glass)
    :precondition (and (has ?g ?d) (mixed ?g))
    :effect (served ?d)))
"""

TASK = """
(define (problem four) (:domain bar)
  (:objects g1 - glass a b c e - ingredient d1 d2 - drink l0 l1 l2 - level)
  (:init (clean g1) (empty g1) (level g1 l0) (base l0) (next l0 l1) (next l1 l2)
         (part d1 a) (part d1 b) (part d2 c) (part d2 e))
  (:goal (and (served d1) (shiny g1))))
"""

OPEN = {"polish": "(empty ?g)", "serve": "(mixed ?g)"}


def setup():
    domain = parse_domain(DOMAIN)
    task = parse_task(TASK, domain)
    skeleton = domain.skeleton()
    books = {}
    for schema in domain.actions:
        semantics = schema.semantics
        confirmed = set(semantics.preconditions)
        if schema.name in OPEN:
            confirmed.discard(parse_literal(OPEN[schema.name]))
        books[schema.name] = LiteralBook(
            skeleton.action(schema.name),
            pre_universe=set(precondition_candidates(skeleton, skeleton.action(schema.name))),
            pre_confirmed=confirmed, eff_universe=set(semantics.effects),
            eff_confirmed=set(semantics.effects), executed=True)
    return skeleton, task, books


def texts(found, name):
    return {str(lit) for lit in found.get(name, ())}


def test_a_clean_glass_is_empty_and_a_drink_is_mixed_without_listing_the_states():
    skeleton, task, books = setup()
    found = reach.implied_by_invariants(skeleton, task, books)
    assert OPEN["polish"] in texts(found, "polish")
    assert OPEN["serve"] in texts(found, "serve")


def test_pairs_alone_miss_the_count_that_the_projection_makes(monkeypatch):
    # Pairs see (holds g1 c) beside d1 and (holds g1 e) beside d1, so d2 is mixed beside d1
    # and dumped: d1 unmixed. Only a count of the levels rules out the four ingredients.
    monkeypatch.setattr(reach, "MAX_PROJECTED_STATES", 0)
    skeleton, task, books = setup()
    found = reach.implied_by_invariants(skeleton, task, books)
    assert OPEN["polish"] in texts(found, "polish")
    assert OPEN["serve"] not in texts(found, "serve")
    # Neither comes from the groups of one atom or the atoms that never change.
    monkeypatch.setattr(reach, "_pairs_reached", lambda *args: None)
    assert OPEN["polish"] not in texts(reach.implied_by_invariants(skeleton, task, books),
                                       "polish")


def test_what_is_proven_without_the_states_holds_over_every_listed_state():
    skeleton, task, books = setup()
    states = reach.reachable(skeleton, task, books)
    assert states.states is not None and len(states.states) == 112
    listed = reach.implied_by_confirmed(skeleton, task, books, states)
    found = reach.implied_by_invariants(skeleton, task, books)
    # Here they find all that the listing finds but the equalities, which they leave alone.
    for name in books:
        unequal = {text for text in texts(listed, name) if " (= " not in text}
        assert texts(found, name) == unequal, name
    assert sum(map(len, found.values())) == 19
    assert sum(map(len, listed.values())) == 21


@pytest.mark.parametrize("init, lost", [
    # A glass that starts clean and full breaks the invariant polish relies on.
    ("(clean g1) (holds g1 a) (level g1 l1)", "polish"),
    # A glass with room for three ingredients mixes d2 beside d1 and dumps it.
    ("(clean g1) (empty g1) (level g1 l0) (next l2 l3) (next l3 l4)", "serve"),
])
def test_a_task_that_breaks_the_invariant_loses_the_proof(init, lost):
    skeleton, _, books = setup()
    text = TASK.replace("(clean g1) (empty g1) (level g1 l0)", init).replace(
        "l0 l1 l2 - level", "l0 l1 l2 l3 l4 - level")
    task = parse_task(text, parse_domain(DOMAIN))
    assert OPEN[lost] not in texts(reach.implied_by_invariants(skeleton, task, books), lost)
    listed = reach.implied_by_confirmed(skeleton, task, books,
                                        reach.reachable(skeleton, task, books))
    assert OPEN[lost] not in texts(listed, lost)


def test_without_reasons_explore_seeks_no_probe_for_what_these_proofs_show(tmp_path):
    from psalm_core.config import named_config
    from psalm_core.loop import Learner
    from psalm_core.metrics import IMPLIED_WITHOUT_REASONS
    from psalm_core.statuses import view_statuses
    from psalm_plugins.explore.planned import questions
    from psalm_plugins.explore.sampler import _knowledge

    domain = parse_domain(DOMAIN)
    task = parse_task(TASK, domain)
    config = named_config("explore").evolve(errors="none", resets="never")
    learner = Learner.create(config, domain.skeleton(), task, true_domain=domain,
                             run_dir=tmp_path / "run")
    summary = learner.run()
    assert (summary.stop_reason, summary.recall, summary.executed_steps) == (
        "goal_reached", 0.9714, 52)
    assert summary.undecided["polish"]["pre (empty ?g)"] == IMPLIED_WITHOUT_REASONS
    sampler = learner.state.components.sampler
    empty = parse_literal("(empty ?g)")
    # The proof as the sampler makes it where its search finds nothing, from the start (the
    # run ended in a dead end: a glass with a and c, which make no drink, takes no more).
    view = attrs.evolve(learner._view(learner.state.components.memory.final()), task=task)
    statuses = view_statuses(view)
    sampler._undecidable, sampler._undecidable_under = {}, None
    assert sampler._prove_undecidable(view, statuses)
    assert empty in sampler._undecidable["polish"]
    assert not sampler._prove_undecidable(view, statuses)  # once under the same statuses
    # What a planned probe would be asked: polish's question is gone; without the proof, it
    # would ask for a clean glass that is not empty, which no state has.
    schema = domain.skeleton().action("polish")
    asked = questions(schema, _knowledge(statuses, sampler._left_out(), sampler._model)["polish"])
    unproven = questions(schema, _knowledge(statuses, None, sampler._model)["polish"])
    assert [pre for _, pre, _ in unproven if empty.negate() in pre]
    assert not [pre for _, pre, _ in asked if empty.negate() in pre]


def test_a_clause_whose_other_options_never_hold_counts_as_a_precondition():
    # pour's level is left open, in a clause with a fact that never holds where pour can
    # apply: the level is then what the clause requires, and the glass still takes two.
    skeleton, task, books = setup()
    level = parse_literal("(level ?g ?l)")
    books["pour"].pre_confirmed.discard(level)
    assert OPEN["serve"] not in texts(reach.implied_by_invariants(skeleton, task, books),
                                      "serve")
    books["pour"].pre_pending = [frozenset({level, parse_literal("(next ?m ?l)")})]
    assert OPEN["serve"] in texts(reach.implied_by_invariants(skeleton, task, books), "serve")


def test_clause_options_that_always_agree_are_found_without_the_states():
    skeleton, task, books = setup()
    agree = frozenset(map(parse_literal, ("(empty ?g)", "(not (mixed ?g))")))
    differ = frozenset(map(parse_literal, ("(empty ?g)", "(mixed ?g)")))
    books["polish"].pre_pending = [agree, differ]
    found = reach.agreeing_by_invariants(skeleton, task, books)
    listed = reach.clauses_never_told_apart(skeleton, task, books,
                                            reach.reachable(skeleton, task, books))
    # A clean glass is empty and unmixed: both options hold wherever polish applies.
    assert found == listed == {"polish": {agree}}


def test_the_groundings_that_may_apply_are_joined_not_listed():
    # Forty spare levels: 11 130 groundings, of which the joins over what can hold visit few.
    skeleton, _, books = setup()
    spare = " ".join(f"s{k}" for k in range(40))
    task = parse_task(TASK.replace("l0 l1 l2 - level", f"l0 l1 l2 {spare} - level"),
                      parse_domain(DOMAIN))
    assert len(reach.GroundingIndex.build(skeleton, task)) == 11130
    found = reach.implied_by_invariants(skeleton, task, books, max_groundings=1_000)
    assert OPEN["serve"] in texts(found, "serve") and OPEN["polish"] in texts(found, "polish")
    assert reach.implied_by_invariants(skeleton, task, books, max_groundings=100) == {}
