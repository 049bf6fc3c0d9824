"""One lifting of each set the task never told apart, in the learned domain."""

from __future__ import annotations

from psalm_core.candidates import parse_literal
from psalm_core.pddl_io import parse_domain
from psalm_plugins.settled.choice import one_of_each

UNLOAD = """
(define (domain depot) (:requirements :strips)
 (:predicates (loaded ?g ?l) (stored ?g ?l) (next ?a ?b) (road ?a ?b) (at ?x))
 (:action unload :parameters (?g ?l1 ?l2 ?l3 ?l4)
   :precondition (and (loaded ?g ?l2) (next ?l2 ?l1) (stored ?g ?l3) (next ?l4 ?l3))
   :effect (and (loaded ?g ?l1) (not (loaded ?g ?l2)) (stored ?g ?l4) (not (stored ?g ?l3))))
 (:action go :parameters (?from ?to)
   :precondition (and (at ?from) (road ?from ?to))
   :effect (and (at ?to) (not (at ?from)))))
"""


def literals(*texts: str) -> set:
    return {parse_literal(t) for t in texts}


def test_a_deletion_is_of_a_required_fact_and_an_addition_is_related_to_it():
    schema = parse_domain(UNLOAD).action("unload")
    required = literals("(loaded ?g ?l2)", "(next ?l2 ?l1)", "(stored ?g ?l3)",
                        "(next ?l4 ?l3)")
    told_apart_never = [frozenset(literals(*s)) for s in (
        ("(loaded ?g ?l1)", "(loaded ?g ?l3)"),
        ("(not (loaded ?g ?l2))", "(not (loaded ?g ?l4))"),
        ("(stored ?g ?l2)", "(stored ?g ?l4)"),
        ("(not (stored ?g ?l1))", "(not (stored ?g ?l3))"))]
    pre, eff = one_of_each(schema, required, [], set(), told_apart_never)
    assert pre == required
    assert eff == literals("(loaded ?g ?l1)", "(not (loaded ?g ?l2))", "(stored ?g ?l4)",
                           "(not (stored ?g ?l3))")


def test_otherwise_parameter_order_and_no_repeated_argument_decide():
    schema = parse_domain(UNLOAD).action("go")
    pre, eff = one_of_each(
        schema, literals("(at ?from)"),
        [frozenset(literals("(road ?to ?from)", "(road ?from ?to)", "(road ?from ?from)"))],
        literals("(not (at ?from))"),
        [frozenset(literals("(at ?from)", "(at ?to)"))])
    assert pre == literals("(at ?from)", "(road ?from ?to)")
    # (at ?from) is required already: adding it would change nothing.
    assert eff == literals("(not (at ?from))", "(at ?to)")


def test_a_set_with_a_settled_literal_adds_nothing():
    schema = parse_domain(UNLOAD).action("go")
    pre, eff = one_of_each(schema, literals("(road ?to ?from)"),
                           [frozenset(literals("(road ?to ?from)", "(road ?from ?to)"))],
                           set(), [])
    assert pre == literals("(road ?to ?from)") and eff == set()
