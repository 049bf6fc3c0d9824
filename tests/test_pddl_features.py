"""The PDDL that plain STRIPS IPC domains use: equality, constants anywhere, upper case, a byte
order mark; and every construct beyond it refused where it stands, in one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import structlog

from psalm_core.errors import PddlError
from psalm_core.pddl_io import (
    load_domain,
    load_task,
    parse_domain,
    parse_task,
    render_domain,
    render_task,
)
from psalm_core.problems import open_domain
from psalm_core.types import Atom, GroundAction, Literal, TypedName
from psalm_plugins.fast_downward import FastDownwardPlanner
from psalm_plugins.fast_downward.planner import OPTIMAL_SEARCH
from psalm_plugins.simulator import SimulatorEnvironment
from psalm_plugins.val import ValEnvironment

IPC_DEV = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "ipc-dev"
# Fast Downward's lama-first plan length for p01, as VERIFIED.md lists it for the original files.
IPC_DEV_P01_LENGTHS = {"blocks-3op": 0, "driverlog": 7, "freecell": 8, "hanoi": 1, "movie": 8,
                       "mprime": 5, "pipesworld-notankage": 5, "thoughtful-sat14-strips": 30,
                       "tpp": 5, "tsp": 1}


def ipc_dev(name: str):
    if not (IPC_DEV / name).is_dir():
        pytest.skip(f"the ipc-dev benchmark set is not at {IPC_DEV}")
    return open_domain(IPC_DEV / name)


def position(text: str, offset: int) -> tuple[int, int]:
    """The line and column, both from 1, of ``text[offset]``."""
    return text.count("\n", 0, offset) + 1, offset - text.rfind("\n", 0, offset)


def neq(x: str, y: str) -> Literal:
    return Literal(Atom("=", (x, y)), positive=False)


# A tour: leaving a place for itself is no move, resting needs ?here and ?there to agree, and
# the constant home is left only for another place.
TOUR_DOMAIN = """
(define (domain tour)
  (:requirements :strips :typing :equality)
  (:types place)
  (:constants home - place)
  (:predicates (at ?p - place) (visited ?p - place) (rested ?p - place))
  (:action go :parameters (?from - place ?to - place)
    :precondition (and (at ?from) (not (= ?from ?to)))
    :effect (and (at ?to) (visited ?to) (not (at ?from))))
  (:action rest :parameters (?here - place ?there - place)
    :precondition (and (at ?here) (= ?here ?there))
    :effect (rested ?there))
  (:action leave-home :parameters (?to - place)
    :precondition (and (at home) (not (= ?to home)))
    :effect (and (at ?to) (visited home) (not (at home)))))
"""
TOUR_TASK = """
(define (problem tour-1) (:domain tour)
  (:objects a b - place)
  (:init (at home))
  (:goal (and (visited home) (rested a) (rested b) (not (= a b)))))
"""


# --------------------------------------------------------------------------- equality


def test_mprime_inequality_is_read_as_a_negated_equality_atom():
    domain = ipc_dev("mprime").domain
    drink = domain.action("drink").semantics.preconditions
    assert neq("?n1", "?n2") in drink and len(drink) == 6
    assert all(lit.positive for lit in drink if not lit.atom.is_equality)
    # :equality alone is declared, and an inequality is no negative precondition.
    assert domain.requirements == (":equality",)
    assert not domain.allows_negative_preconditions
    for name in ("overcome", "feast", "succumb"):
        assert not any(lit.atom.is_equality for lit in domain.action(name).semantics.preconditions)


def test_equality_with_variables_and_constants_in_preconditions_and_goals():
    domain = parse_domain(TOUR_DOMAIN)
    assert domain.action("go").semantics.preconditions == {
        Literal.of("at", "?from"), neq("?from", "?to")}
    assert Literal(Atom("=", ("?here", "?there"))) in domain.action("rest").semantics.preconditions
    assert neq("?to", "home") in domain.action("leave-home").semantics.preconditions
    task = parse_task(TOUR_TASK, domain)
    assert task.goal == (Literal.of("visited", "home"), Literal.of("rested", "a"),
                         Literal.of("rested", "b"), neq("a", "b"))
    assert Literal(Atom("=", ("a", "a"))).holds_in(frozenset())
    assert not neq("a", "a").holds_in(task.init) and neq("a", "b").holds_in(task.init)


def test_equality_undeclared_is_added_with_a_warning():
    text = TOUR_DOMAIN.replace(" :equality", "")
    with structlog.testing.capture_logs() as logs:
        domain = parse_domain(text)
    assert ":equality" in domain.requirements
    assert "equality_not_declared" in {entry.get("quirk") for entry in logs}
    assert domain.semantics == parse_domain(TOUR_DOMAIN).semantics


@pytest.mark.parametrize("effect", ["(= ?from ?to)", "(and (at ?to) (not (= ?from ?to)))"])
def test_equality_as_an_effect_is_refused_where_it_stands(effect):
    text = TOUR_DOMAIN.replace("(and (at ?to) (visited ?to) (not (at ?from)))", effect)
    with pytest.raises(PddlError) as caught:
        parse_domain(text, file="tour.pddl")
    error = caught.value
    assert (error.file, error.line, error.column) == (
        "tour.pddl", *position(text, text.index(":effect " + effect) + 8 + effect.index("=")))
    assert "an equality (= ...) cannot be an effect, in the effect of go" in error.message


def test_rendered_equality_domain_reads_back_equal():
    domain = parse_domain(TOUR_DOMAIN)
    text = render_domain(domain)
    assert "(:requirements :strips :typing :negative-preconditions :equality)" in text
    assert "(not (= ?from ?to))" in text and "(= ?here ?there)" in text
    again = parse_domain(text)
    assert again.semantics == domain.semantics and again.constants == domain.constants
    without = render_domain(parse_domain(CONSTANTS_DOMAIN))
    assert "(:requirements :strips :typing :negative-preconditions)\n" in without


def test_fast_downward_and_val_honour_rendered_equality():
    domain = parse_domain(TOUR_DOMAIN)
    task = parse_task(TOUR_TASK, domain)
    outcome = FastDownwardPlanner(time_limit=20).run_fd(
        render_domain(domain), render_task(task, domain), 20, search=OPTIMAL_SEARCH)
    assert outcome.status == "solved"
    # Without equality, (rest home a) (rest home b) (leave-home home) would do in 3 steps.
    assert len(outcome.plan) == 4
    assert {step for step in outcome.plan if step.name == "rest"} == {
        GroundAction("rest", ("a", "a")), GroundAction("rest", ("b", "b"))}
    for env in (ValEnvironment(domain, task), SimulatorEnvironment(domain, task)):
        assert env.execute(outcome.plan).goal_reached


def test_mprime_rendered_is_planned_by_fast_downward_and_accepted_by_val(tmp_path):
    folder = ipc_dev("mprime")
    (tmp_path / "domain.pddl").write_text(render_domain(folder.domain))
    again = load_domain(tmp_path / "domain.pddl")
    assert again.semantics == folder.domain.semantics
    task = folder.task(1)
    outcome = FastDownwardPlanner(time_limit=20).run_fd(render_domain(again),
                                                        render_task(task, again), 20)
    assert outcome.status == "solved" and len(outcome.plan) == 5
    assert ValEnvironment(again, task).execute(outcome.plan).goal_reached


@pytest.mark.parametrize("name", sorted(IPC_DEV_P01_LENGTHS))
def test_rendered_ipc_dev_domains_are_planned_and_validated(name):
    folder = ipc_dev(name)
    task = folder.task(1)
    outcome = FastDownwardPlanner(time_limit=20).run_fd(
        render_domain(folder.domain), render_task(task, folder.domain), 20)
    assert outcome.status == "solved"
    assert len(outcome.plan) == IPC_DEV_P01_LENGTHS[name]
    val = ValEnvironment(folder.domain, task).execute(outcome.plan)
    assert val.goal_reached
    assert SimulatorEnvironment(folder.domain, task).execute(outcome.plan) == val


# --------------------------------------------------------------------------- constants


def test_pipesworld_constants_are_products_of_every_task():
    folder = ipc_dev("pipesworld-notankage")
    domain = folder.domain
    products = {"lco", "gasoleo", "rat-a", "oca1", "oc1b"}
    assert {(c.name, c.type) for c in domain.constants} == {(p, "product") for p in products}
    for number in range(1, len(folder.task_files) + 1):
        task = folder.task(number)
        assert not products & {o.name for o in task.objects}
        named = {arg for atom in task.init for arg in atom.args}
        assert products <= named
    text = render_domain(domain)
    assert "(:constants gasoleo - product lco - product oc1b - product oca1 - product " \
           "rat-a - product)" in text
    again = parse_domain(text)
    assert again.constants == domain.constants and again.semantics == domain.semantics


CONSTANTS_DOMAIN = """
(define (domain keys)
  (:requirements :strips :typing)
  (:types key room)
  (:constants master - key hall - room)
  (:predicates (in ?k - key ?r - room) (open ?r - room) (fits ?k - key ?r - room))
  (:action unlock :parameters (?k - key ?r - room)
    :precondition (and (in ?k hall) (fits ?k ?r) (in master hall))
    :effect (and (open ?r) (open hall) (not (in ?k hall)) (in ?k ?r)))
  (:action fetch :parameters (?r - room)
    :precondition (and (in master ?r) (open hall))
    :effect (and (in master hall) (not (in master ?r)))))
"""
CONSTANTS_TASK = """
(define (problem keys-1) (:domain keys)
  (:objects red - key vault - room master - key)
  (:init (in red hall) (in master hall) (fits red vault) (fits master hall))
  (:goal (and (open vault) (in master hall) (in red vault) (open hall))))
"""


def test_constants_in_every_position_and_a_task_that_repeats_one():
    domain = parse_domain(CONSTANTS_DOMAIN)
    assert domain.action("unlock").semantics.preconditions == {
        Literal.of("in", "?k", "hall"), Literal.of("fits", "?k", "?r"),
        Literal.of("in", "master", "hall")}
    assert Literal.of("open", "hall") in domain.action("unlock").semantics.effects
    with structlog.testing.capture_logs() as logs:
        task = parse_task(CONSTANTS_TASK, domain)
    assert "objects_declared_as_domain_constants" in {entry.get("quirk") for entry in logs}
    assert task.objects == (TypedName("red", "key"), TypedName("vault", "room"))
    assert Atom("fits", ("master", "hall")) in task.init
    again = parse_domain(render_domain(domain))
    assert again.semantics == domain.semantics and again.constants == domain.constants
    plan = [GroundAction("unlock", ("red", "vault"))]
    val, sim = ValEnvironment(domain, task), SimulatorEnvironment(domain, task)
    assert sim.execute(plan) == val.execute(plan)
    assert val.execute(plan).goal_reached
    assert set(sim.execute([GroundAction("fetch", ("vault",))]).failure.unsatisfied) == {
        Literal.of("in", "master", "vault"), Literal.of("open", "hall")}


# --------------------------------------------------------------------------- case and BOM


def test_upper_case_keywords_and_a_byte_order_mark_load(tmp_path):
    (tmp_path / "domain.pddl").write_text("\ufeff" + TOUR_DOMAIN.upper(), encoding="utf-8")
    (tmp_path / "p01.pddl").write_text("\ufeff" + TOUR_TASK.upper(), encoding="utf-8")
    domain = load_domain(tmp_path / "domain.pddl")
    expected = parse_domain(TOUR_DOMAIN)
    assert domain.name == "tour" and domain.requirements == (":strips", ":typing", ":equality")
    assert domain.semantics == expected.semantics and domain.types == expected.types
    assert domain.constants == expected.constants
    assert load_task(tmp_path / "p01.pddl", domain) == parse_task(TOUR_TASK, expected)


def test_positions_after_a_byte_order_mark_are_those_an_editor_shows():
    text = "\ufeff(DEFINE (DOMAIN d)\n  (:PREDICATES (P))\n  (:ACTION a :PARAMETERS ()\n" \
           "    :PRECONDITION (OR (P) (P)) :EFFECT (P)))"
    with pytest.raises(PddlError) as caught:
        parse_domain(text, file="d.pddl")
    assert (caught.value.line, caught.value.column) == (4, 20)
    assert caught.value.message.startswith("a disjunction 'or'")


# --------------------------------------------------------------------------- refused


FUEL = "  (:functions (fuel ?x))\n"


def domain_text(precondition: str = "(p ?x)", effect: str = "(q ?x)", extra: str = "",
                requirements: str = ":strips") -> str:
    return (f"(define (domain d) (:requirements {requirements})\n"
            f"  (:predicates (p ?x) (q ?x))\n{extra}"
            f"  (:action a :parameters (?x ?y)\n"
            f"    :precondition {precondition}\n"
            f"    :effect {effect}))\n")


# (the text at the reported position, the domain's text, the start of the message)
REFUSED = {
    "or": ("or (p", domain_text("(or (p ?x) (q ?x))"), "a disjunction 'or'"),
    "imply": ("imply", domain_text("(and (p ?x) (imply (p ?x) (q ?x)))"), "an implication"),
    "forall": ("forall", domain_text("(forall (?z) (p ?z))"), "a universal 'forall'"),
    "exists": ("exists", domain_text("(exists (?z) (p ?z))"), "an existential 'exists'"),
    "not-and": ("(and (p", domain_text("(not (and (p ?x) (q ?x)))"), "a negated formula"),
    "when": ("when", domain_text(effect="(when (p ?x) (q ?x))"), "a conditional effect"),
    "forall-effect": ("forall", domain_text(effect="(forall (?z) (q ?z))"),
                      "a universal effect 'forall'"),
    "or-effect": ("or (p", domain_text(effect="(or (p ?x) (q ?x))"), "a disjunction"),
    "comparison": ("> (fuel", domain_text("(> (fuel ?x) 1)", extra=FUEL),
                   "numeric fluents (>"),
    "fluent-equality": ("= (fuel", domain_text("(= (fuel ?x) 1)", extra=FUEL),
                        "numeric fluents (="),
    "decrease": ("decrease", domain_text(effect="(and (q ?x) (decrease (fuel ?x) 1))",
                                         extra=FUEL), "numeric fluents (decrease"),
    "assign": ("assign", domain_text(effect="(and (q ?x) (assign (fuel ?x) 1))", extra=FUEL),
               "numeric fluents (assign"),
    "derived": (":derived", domain_text(extra="  (:derived (q ?x) (p ?x))\n"),
                "derived predicates"),
    "durative": (":durative-action", domain_text(
        extra="  (:durative-action b :parameters () :duration (= ?duration 1)\n"
              "    :condition (and) :effect (and))\n"), "durative actions"),
    "requirement": (":fluentz", domain_text(requirements=":strips :fluentz"),
                    "unknown requirement ':fluentz'"),
    "numeric-requirement": (":numeric-fluents", domain_text(
        "(> (fuel ?x) 1)", extra=FUEL, requirements=":strips :numeric-fluents"),
        "psalm does not support the requirement :numeric-fluents"),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_unsupported_construct_is_refused_with_its_position(case):
    marker, text, message = REFUSED[case]
    with pytest.raises(PddlError) as caught:
        parse_domain(text, file="d.pddl")
    error = caught.value
    assert (error.file, error.line, error.column) == (
        "d.pddl", *position(text, text.index(marker))), str(error)
    assert error.message.startswith(message), error.message
    assert "expected" in error.message and "\n" not in str(error)


def test_unsupported_goal_is_refused_with_its_position():
    domain = parse_domain(domain_text())
    text = "(define (problem t) (:domain d) (:objects o)\n (:init (p o))\n" \
           " (:goal (and (q o) (exists (?z) (p ?z)))))"
    with pytest.raises(PddlError) as caught:
        parse_task(text, domain, file="t.pddl")
    assert (caught.value.line, caught.value.column) == (3, 21)
    assert caught.value.message.startswith("an existential 'exists' (:existential-precondit")
    assert "in the goal is not supported; expected a conjunction" in caught.value.message


def test_unused_functions_are_accepted_with_warnings():
    text = domain_text("(and (p ?x) (not (= ?x ?y)) (not (q ?y)))",
                       "(and (q ?x) (increase (total-cost) (distance ?x ?y)))",
                       extra="  (:functions (total-cost) - number (distance ?a ?b) - number)\n",
                       requirements=":negative-preconditions :equality :action-costs")
    with structlog.testing.capture_logs() as logs:
        domain = parse_domain(text)
    warned = {entry.get("quirk"): entry for entry in logs if entry["log_level"] == "warning"}
    assert warned["functions_dropped"]["functions"] == ["distance"]
    assert "action_costs" in warned and "equality_not_declared" not in warned
    assert domain.action("a").semantics.preconditions == {
        Literal.of("p", "?x"), neq("?x", "?y"), Literal.of("q", "?y", positive=False)}
    assert domain.action("a").semantics.effects == {Literal.of("q", "?x")}
    assert domain.allows_negative_preconditions


def test_cli_refuses_an_unsupported_domain_in_one_line(tmp_path):
    folder = tmp_path / "broken"
    folder.mkdir()
    (folder / "domain.pddl").write_text(domain_text(effect="(forall (?z) (q ?z))"))
    (folder / "p01.pddl").write_text("(define (problem t) (:domain d) (:objects o) (:init) "
                                     "(:goal (q o)))")
    result = subprocess.run([sys.executable, "-m", "psalm_core.cli", "learn", str(folder)],
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"psalm: error: {folder / 'domain.pddl'}:5:14: a universal "
                               "effect 'forall' (:conditional-effects) in the effect of a is "
                               "not supported; expected")
