"""Probes planned on a compiled task: a target leaves out the parameters that only
equalities mention, so the planner never grounds them, and the real action gets objects
that keep those equalities."""

from __future__ import annotations

import attrs

from psalm_core.candidates import parse_literal
from psalm_core.pddl_io import parse_domain, parse_task
from psalm_core.types import Atom, GroundAction, Literal
from psalm_plugins.explore.planned import (
    ActionKnowledge,
    _hitting_sets,
    fails_for_nothing,
    probe_plan,
    probe_task,
)
from psalm_plugins.fast_downward import FastDownwardPlanner

# The shape of mprime's drink: seven parameters, and nothing learned yet but distinctness.
DOMAIN = """
(define (domain pour) (:requirements :strips :equality)
 (:predicates (full ?x) (near ?x ?y))
 (:action pour :parameters (?a ?b ?c ?d ?e ?f ?g)
   :precondition (and (full ?a) (near ?a ?b))
   :effect (and (not (full ?a)) (full ?b))))
"""
TASK = """
(define (problem pour-1) (:domain pour)
 (:objects o1 o2 o3 o4 o5 o6 o7 o8 o9 o10 o11 o12 o13 o14 o15 o16 o17 o18 o19 o20 o21)
 (:init (full o1) (near o1 o2))
 (:goal (full o2)))
"""


def differ(x: str, y: str) -> Literal:
    return Literal(Atom("=", (x, y)), positive=False)


def test_a_target_over_equalities_alone_has_no_parameters_and_its_action_keeps_them():
    domain = parse_domain(DOMAIN)
    task = parse_task(TASK, domain)
    skeleton = domain.skeleton()
    variables = [f"?{v}" for v in "abcdefg"]
    distinct = frozenset(differ(x, y) for i, x in enumerate(variables)
                         for y in variables[i + 1:] if (x, y) != ("?c", "?d"))
    knowledge = {"pour": ActionKnowledge(confirmed=distinct,
                                         open_preconditions=frozenset({differ("?c", "?d")}),
                                         effects=None, succeeded=True)}
    compiled, _, targets = probe_task(skeleton, task, knowledge, cautious=False)
    # The question "is ?c distinct from ?d needed" is asked where ?c and ?d are one object.
    (name, target), = [(n, t) for n, t in targets.items() if "(not (= ?c ?d))" in t.question]
    assert target.parameters == ()
    schema = compiled.action(name)
    assert schema.parameters == () and not schema.semantics.preconditions
    assert Literal(Atom("=", ("?c", "?d")), True) in target.equalities

    trajectory = probe_plan(skeleton, task, targets, [GroundAction(name, ())])
    (action,) = trajectory
    bind = dict(zip(variables, action.args))
    assert action.name == "pour" and bind["?c"] == bind["?d"]
    others = [bind[v] for v in variables if v != "?d"]
    assert len(set(others)) == 6  # every inequality kept


def test_a_target_filled_where_its_equalities_cannot_hold_is_no_trajectory():
    domain = parse_domain(DOMAIN)
    task = parse_task(TASK.replace("o3 o4 o5 o6 o7 o8 o9 o10 o11 o12 o13 o14 o15 o16 o17 o18 "
                                   "o19 o20 o21", "o3"), domain)
    skeleton = domain.skeleton()
    variables = [f"?{v}" for v in "abcdefg"]
    distinct = frozenset(differ(x, y) for i, x in enumerate(variables) for y in variables[i + 1:])
    knowledge = {"pour": ActionKnowledge(confirmed=distinct, open_preconditions=frozenset(),
                                         effects=None, succeeded=False)}
    _, _, targets = probe_task(skeleton, task, knowledge, cautious=False)
    name = next(iter(targets))
    # Seven parameters pairwise distinct over three objects: no grounding of it exists.
    assert probe_plan(skeleton, task, targets, [GroundAction(name, ())]) is None


STACKING = """
(define (domain stacking) (:requirements :strips)
 (:predicates (holding ?x) (clear ?x) (on-table ?x))
 (:action stack :parameters (?ob ?under)
   :precondition (and (holding ?ob) (clear ?under))
   :effect (and (not (holding ?ob)) (not (clear ?under)))))
"""


def _stack_targets(reasons: str, distinct: bool = False) -> dict[str, list[str]]:
    domain = parse_domain(STACKING)
    task = parse_task("(define (problem s1) (:domain stacking) (:objects a b)"
                      " (:init (holding a) (clear b)) (:goal (clear a)))", domain)
    literal = {text: Literal(Atom(text.split()[0], tuple(text.split()[1:])), True)
               for text in ("holding ?ob", "clear ?under", "on-table ?ob", "on-table ?under")}
    knowledge = {"stack": ActionKnowledge(
        confirmed=frozenset({literal["holding ?ob"]}),
        open_preconditions=frozenset({literal["clear ?under"], literal["on-table ?ob"],
                                      literal["on-table ?under"]}),
        effects=None, succeeded=True,
        either=(frozenset({literal["clear ?under"], literal["on-table ?under"]}),))}
    compiled, _, targets = probe_task(domain.skeleton(), task, knowledge, cautious=False,
                                      reasons=reasons, distinct=distinct)
    return {target.question: sorted(map(str, compiled.action(name).semantics.preconditions))
            for name, target in targets.items() if "pre (clear ?under)" in target.question}


def test_without_reasons_a_target_holds_the_confirmed_preconditions_and_the_other_candidates():
    # With every reason a failure reports whether (clear ?under) was false, whatever else is.
    assert _stack_targets("all") == {
        "stack: pre (clear ?under) 0": ["(not (clear ?under))", "(on-table ?under)"]}
    # Without, a failure on (holding ?ob) would say nothing; and only where every other open
    # candidate holds does a failure confirm (clear ?under).
    targets = _stack_targets("none")
    assert targets["stack: pre (clear ?under) 0"] == [
        "(holding ?ob)", "(not (clear ?under))", "(on-table ?ob)", "(on-table ?under)"]
    assert all("(holding ?ob)" in pre and "(not (clear ?under))" in pre
               for pre in targets.values())


def test_a_target_with_distinct_objects_binds_no_two_parameters_to_one():
    targets = _stack_targets("none", distinct=True)
    assert targets and all("(not (= ?ob ?under))" in pre for pre in targets.values())
    assert not any("(not (= ?ob ?under))" in pre for pre in _stack_targets("none").values())


MIXING = """
(define (domain mixing) (:requirements :strips :typing)
 (:types glass)
 (:predicates (empty ?g - glass) (full ?g - glass) (hot ?g - glass) (pair ?g ?h - glass))
 (:action fill :parameters (?g - glass)
   :precondition (empty ?g) :effect (and (not (empty ?g)) (full ?g)))
 (:action shake :parameters (?a ?b - glass)
   :precondition (and (full ?a) (pair ?a ?b)) :effect (hot ?a)))
"""


def _mixing():
    domain = parse_domain(MIXING)
    task = parse_task("(define (problem m1) (:domain mixing) (:objects g1 g2 g3 - glass)"
                      " (:init (empty g1) (pair g1 g3) (pair g2 g3)) (:goal (hot g1)))", domain)

    def lit(text: str) -> Literal:
        negated = text.startswith("not ")
        words = text.removeprefix("not ").split()
        return Literal(Atom(words[0], tuple(words[1:])), positive=not negated)

    # fill has succeeded; a failure without reasons said one of (empty ?g), (hot ?g) is needed.
    fill = ActionKnowledge(confirmed=frozenset(),
                           open_preconditions=frozenset({lit("empty ?g"), lit("hot ?g")}),
                           effects=frozenset({lit("not empty ?g"), lit("full ?g")}),
                           succeeded=True, either=(frozenset({lit("empty ?g"), lit("hot ?g")}),))
    shake = ActionKnowledge(confirmed=frozenset({lit("full ?a"), lit("pair ?a ?b")}),
                            open_preconditions=frozenset(), effects=None)
    return domain, task, {"fill": fill, "shake": shake}


def test_without_reasons_a_step_holds_one_option_of_each_of_its_clauses():
    domain, task, knowledge = _mixing()
    skeleton = domain.skeleton()
    compiled, goal_task, targets = probe_task(skeleton, task, knowledge, cautious=False,
                                              reasons="none")
    steps = {a.name: sorted(map(str, a.semantics.preconditions)) for a in compiled.actions
             if a.name.startswith("fill")}
    # Filling g2, which is neither empty nor hot, would fail and report nothing.
    assert sorted(steps.values()) == [["(empty ?g)"], ["(hot ?g)"]]
    # Planned to shake's first success alone (fill's own questions left out).
    asked = [a for a in compiled.actions
             if a.name not in targets or targets[a.name].action == "shake"]
    result = FastDownwardPlanner().satisficing().plan(attrs.evolve(compiled, actions=asked),
                                                      goal_task, 30)
    trajectory = probe_plan(skeleton, task, targets, result.plan)
    assert [str(a) for a in trajectory] == ["(fill g1)", "(shake g1 g3)"]
    assert not fails_for_nothing(skeleton, task, knowledge, trajectory, "none")
    # With every reason that failure would say what was missing: one step, unchanged.
    compiled, _, _ = probe_task(skeleton, task, knowledge, cautious=False, reasons="all")
    assert [a.name for a in compiled.actions if a.name.startswith("fill")] == ["fill"]


def test_a_plan_with_a_step_whose_clause_has_every_option_false_fails_for_nothing():
    domain, task, knowledge = _mixing()
    skeleton = domain.skeleton()
    unfilled = (GroundAction("fill", ("g2",)), GroundAction("shake", ("g2", "g3")))
    filled = (GroundAction("fill", ("g1",)), GroundAction("shake", ("g1", "g3")))
    assert fails_for_nothing(skeleton, task, knowledge, unfilled, "none")
    assert not fails_for_nothing(skeleton, task, knowledge, filled, "none")
    # With the first reason given, that failure names one of the two: it says something.
    assert not fails_for_nothing(skeleton, task, knowledge, unfilled, "first")
    # A confirmed precondition false says nothing whenever reasons are fewer than all:
    # (full g2) before shake.
    shaken = (GroundAction("shake", ("g2", "g3")),)
    assert fails_for_nothing(skeleton, task, knowledge, shaken, "first")
    assert not fails_for_nothing(skeleton, task, knowledge, shaken, "all")


def test_hitting_sets_come_smallest_first_and_past_their_work_the_greedy_one_ends_them():
    def options(*texts):
        return frozenset(parse_literal(t) for t in texts)

    shared = [options("(p ?x)", "(q ?x)"), options("(p ?x)", "(r ?x)"), options("(s ?x)")]
    assert list(_hitting_sets(shared))[:2] == [
        (parse_literal("(p ?x)"), parse_literal("(s ?x)")),
        (parse_literal("(p ?x)"), parse_literal("(q ?x)"), parse_literal("(s ?x)"))]
    # Twelve clauses of thirty options each, none shared: the smallest choice takes twelve,
    # and the enumeration by size would look at more than 10^17 smaller ones first.
    disjoint = [options(*(f"(c{i}o{j} ?x)" for j in range(30))) for i in range(12)]
    found = list(_hitting_sets(disjoint))
    assert len(found) == 1 and len(found[0]) == 12
    assert all(clause & set(found[0]) for clause in disjoint)


SWITCHES = """
(define (domain switches) (:requirements :strips :typing)
 (:types lamp)
 (:predicates (lit ?x - lamp) (dark ?x - lamp) (warm ?x - lamp) (cold ?x - lamp)
              (ready ?x - lamp))
 (:action light :parameters (?x - lamp)
   :precondition (dark ?x) :effect (and (lit ?x) (not (dark ?x))))
 (:action darken :parameters (?x - lamp)
   :precondition (lit ?x) :effect (and (dark ?x) (not (lit ?x))))
 (:action heat :parameters (?x - lamp)
   :precondition (cold ?x) :effect (and (warm ?x) (not (cold ?x))))
 (:action cool :parameters (?x - lamp)
   :precondition (warm ?x) :effect (and (cold ?x) (not (warm ?x))))
 (:action serve :parameters (?x - lamp)
   :precondition (and (lit ?x) (warm ?x)) :effect (ready ?x)))
"""


def test_without_reasons_the_planner_chooses_an_option_of_each_clause_where_the_probe_runs():
    domain = parse_domain(SWITCHES)
    task = parse_task("(define (problem s1) (:domain switches) (:objects l1 - lamp)"
                      " (:init (dark l1) (cold l1)) (:goal (ready l1)))", domain)
    skeleton = domain.skeleton()

    def lits(*texts):
        return frozenset(parse_literal(t) for t in texts)

    knowledge = {name: ActionKnowledge(
        confirmed=schema.semantics.preconditions, open_preconditions=frozenset(),
        effects=schema.semantics.effects, succeeded=True)
        for name, schema in ((a.name, a) for a in domain.actions) if name != "serve"}
    # Three failures of serve without reasons, in the three other corners of the switches;
    # (ready ?x) holds nowhere and no action that has succeeded makes it.
    clauses = (lits("(lit ?x)", "(cold ?x)", "(ready ?x)"), lits("(dark ?x)", "(warm ?x)"),
               lits("(lit ?x)", "(warm ?x)"))
    knowledge["serve"] = ActionKnowledge(
        confirmed=frozenset(), open_preconditions=frozenset().union(*clauses), effects=None,
        either=clauses)
    compiled, goal_task, targets = probe_task(skeleton, task, knowledge, cautious=False,
                                              reasons="none", chained=True)
    # Only the target where serve may succeed: its candidates' own questions come before.
    (name, target), = targets.items()
    assert target.question == "serve: effects 0"
    # One step begins the check; two per option that can hold check its clause, binding ?x
    # or finding it bound (none for (ready ?x)); one binds ?x if no option did.
    assert len(target.checks) == 1 + 2 * (2 + 2 + 2) + 1
    checked = {str(lit) for step in target.checks
               for lit in compiled.action(step).semantics.preconditions}
    assert "(ready ?x)" not in checked and {"(lit ?x)", "(cold ?x)", "(warm ?x)"} <= checked
    asked = [a for a in compiled.actions if a.name not in targets or a.name == name]
    result = FastDownwardPlanner().satisficing().plan(attrs.evolve(compiled, actions=asked),
                                                      goal_task, 30)
    trajectory = probe_plan(skeleton, task, targets, result.plan)
    # Only lit and warm together hold an option of each: the checks are left out of the
    # trajectory, and serve runs where its true preconditions hold.
    assert sorted(map(str, trajectory[:-1])) == ["(heat l1)", "(light l1)"]
    assert str(trajectory[-1]) == "(serve l1)"
    # With more clauses than allowed, no such target (a count, the same on any machine).
    assert not probe_task(skeleton, task, knowledge, cautious=False, reasons="none",
                          chained=True, most_clauses=2)[2]
    # Before that, and with one reason a failure, a target takes options itself: the
    # smallest choices, (ready ?x) in none.
    for reasons, chained in (("none", False), ("first", True)):
        compiled, _, plain = probe_task(skeleton, task, knowledge, cautious=False,
                                        reasons=reasons, chained=chained)
        assert not any(t.checks for t in plain.values())
        chosen = [sorted(map(str, compiled.action(n).semantics.preconditions))
                  for n, t in plain.items() if t.question.startswith("serve: effects")]
        assert ["(lit ?x)", "(warm ?x)"] in chosen
        assert any("(ready ?x)" in pre for pre in chosen) == (reasons == "first")
