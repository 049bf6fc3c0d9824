"""What the reader refuses and what it accepts. Each refusal is one PddlError at its place in the
text; each accepted variant reads to the same domain or task as the plain text."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import reference_root

from psalm_core.cli import main
from psalm_core.errors import PddlError
from psalm_core.pddl_io import (
    PRECONDITION_LANGUAGE_REQUIREMENTS,
    SUPPORTED_REQUIREMENTS,
    UNSUPPORTED_REQUIREMENTS,
    load_domain,
    load_task,
    parse_domain,
    parse_task,
    render_domain,
)
from psalm_core.problems import load_domain_folder
from psalm_core.types import Atom, Literal, TypedName

SHELF_DOMAIN = """(define (domain shelf)
  (:requirements :strips :typing :negative-preconditions :equality)
  (:types item - object box - item)
  (:constants lid - item)
  (:predicates (on ?x - item ?y - item) (clear ?x - item) (holding ?x - item) (open ?b - box))
  (:action pick :parameters (?x - item ?y - item)
    :precondition (and (on ?x ?y) (clear ?x) (not (holding lid)))
    :effect (and (holding ?x) (not (on ?x ?y)) (clear ?y)))
  (:action put :parameters (?x - item ?b - box)
    :precondition (and (holding ?x) (open ?b) (not (= ?x ?b)))
    :effect (and (on ?x ?b) (not (holding ?x)))))
"""
SHELF_TASK = """(define (problem shelf-1) (:domain shelf)
  (:objects cup - item crate - box)
  (:init (on cup crate) (clear cup) (open crate) (clear lid))
  (:goal (and (holding cup) (not (on cup crate)))))
"""


def position(text: str, offset: int) -> tuple[int, int]:
    """The line and column, both from 1, of ``text[offset]``."""
    return text.count("\n", 0, offset) + 1, offset - text.rfind("\n", 0, offset)


def refused(parse, text: str, *args) -> PddlError:
    """The error ``parse(text, *args, file=...)`` raises, checked to be one line."""
    with pytest.raises(PddlError) as caught:
        parse(text, *args, file="x.pddl")
    error = caught.value
    assert error.file == "x.pddl" and "\n" not in str(error), str(error)
    return error


def at(error: PddlError, text: str, marker: str, nth: int = 1) -> None:
    """Assert that ``error`` points at the ``nth`` occurrence of ``marker`` in ``text``."""
    offset = -1
    for _ in range(nth):
        offset = text.index(marker, offset + 1)
    assert (error.line, error.column) == position(text, offset), str(error)


def same_domain(a, b) -> None:
    assert (a.name, a.semantics, dict(a.types), a.constants, a.predicates) == \
        (b.name, b.semantics, dict(b.types), b.constants, b.predicates)
    assert [x.parameters for x in a.actions] == [x.parameters for x in b.actions]


@pytest.fixture(scope="module")
def shelf():
    return parse_domain(SHELF_DOMAIN)


# --------------------------------------------------------------------------- requirements


@pytest.mark.parametrize("requirement", UNSUPPORTED_REQUIREMENTS)
def test_a_requirement_psalm_does_not_implement_is_refused_where_it_is_declared(requirement):
    text = SHELF_DOMAIN.replace(":equality)", f":equality {requirement.upper()})")
    error = refused(parse_domain, text)
    assert error.message.startswith(f"psalm does not support the requirement {requirement}; "
                                    "expected only :strips, :typing"), error.message
    at(error, text, requirement.upper())


@pytest.mark.parametrize("requirement", PRECONDITION_LANGUAGE_REQUIREMENTS)
def test_a_precondition_language_declared_but_unused_is_accepted(shelf, requirement):
    # Many STRIPS domains declare :adl; what it allows is refused where it is used.
    text = SHELF_DOMAIN.replace(":equality)", f":equality {requirement})")
    same_domain(parse_domain(text), shelf)
    used = text.replace("(clear ?x) (not", "(or (clear ?x) (clear ?y)) (not", 1)
    assert "is not supported" in refused(parse_domain, used).message


def test_the_requirements_psalm_implements_are_accepted(shelf):
    text = SHELF_DOMAIN.replace(":equality)", ":equality :action-costs)")
    domain = parse_domain(text)
    assert set(SUPPORTED_REQUIREMENTS) - set(domain.requirements) == {":action-costs"}
    same_domain(domain, shelf)


def test_a_refused_file_leaves_the_reader_able_to_read_the_next(shelf):
    """The pddl package's parser keeps state between files; a failure used to leave it
    refusing every later domain with types."""
    broken = SHELF_DOMAIN.replace(":effect (and (on ?x ?b)", ":effekt (and (on ?x ?b)")
    error = refused(parse_domain, broken)
    assert error.message.startswith("unexpected input; expected one of"), error.message
    same_domain(parse_domain(SHELF_DOMAIN), shelf)


# --------------------------------------------------------------------------- domain


def test_an_action_declared_twice_is_refused_at_its_second_name():
    text = SHELF_DOMAIN.replace("(:action put", "(:action pick")
    error = refused(parse_domain, text)
    assert error.message == "action 'pick' is declared twice (first at line 6); expected each " \
                            "action once"
    at(error, text, "pick", nth=2)


def test_a_predicate_declared_twice_is_refused_at_its_second_name():
    text = SHELF_DOMAIN.replace("(open ?b - box))", "(open ?b - box) (CLEAR ?b))")
    error = refused(parse_domain, text)
    assert error.message == "predicate 'clear' is declared twice (first at line 5); expected " \
                            "each predicate once"
    at(error, text, "CLEAR")


def test_a_domain_without_actions_is_refused():
    text = SHELF_DOMAIN[:SHELF_DOMAIN.index("  (:action pick")] + ")\n"
    error = refused(parse_domain, text)
    assert error.message == "expected at least one (:action ...) in the domain; psalm learns " \
                            "the semantics of actions"
    assert (error.line, error.column) == (1, 1)


# (the old text, the new text, the marked text the error points at, the message)
BAD_ATOMS = {
    "unknown-in-precondition": ("(clear ?x) (not", "(clean ?x) (not", "clean ?x",
                                "unknown predicate 'clean' in the precondition of pick; "
                                "expected one of the declared predicates: clear, holding, on, "
                                "open"),
    "unknown-in-effect": ("(not (holding ?x)))))", "(not (held ?x)))))", "held",
                          "unknown predicate 'held' in the effect of put; expected one of the "
                          "declared predicates: clear, holding, on, open"),
    "too-many-arguments": ("(holding ?x) (not (on", "(holding ?x ?y) (not (on",
                           "(holding ?x ?y)", "(holding ?x ?y) in the effect of pick has 2 "
                           "arguments; expected 1, as (:predicates ...) declares holding"),
    "too-few-arguments": ("(not (on ?x ?y))", "(not (on ?x))", "(on ?x))",
                          "(on ?x) in the effect of pick has 1 arguments; expected 2, as "
                          "(:predicates ...) declares on"),
    "variable-in-precondition": ("(open ?b) (not", "(open ?c) (not", "?c",
                                 "variable '?c' in the precondition of put is not a parameter "
                                 "of put; expected one of its parameters: ?x ?b"),
    "variable-in-effect": ("(on ?x ?b) (not", "(on ?x ?y) (not", "?y) (not (holding",
                           "variable '?y' in the effect of put is not a parameter of put; "
                           "expected one of its parameters: ?x ?b"),
    "variable-in-equality": ("(not (= ?x ?b))", "(not (= ?x ?y))", "?y)))\n    :effect (and (on",
                             "variable '?y' in the precondition of put is not a parameter of "
                             "put; expected one of its parameters: ?x ?b"),
    "equality-arity": ("(not (= ?x ?b))", "(not (= ?x ?b ?x))", "= ?x ?b ?x",
                       "expected (= ?x ?y) with two arguments in the precondition of put"),
}


@pytest.mark.parametrize("case", sorted(BAD_ATOMS))
def test_a_bad_atom_in_an_action_is_refused_where_it_stands(case):
    old, new, marker, message = BAD_ATOMS[case]
    assert SHELF_DOMAIN.count(old) == 1
    text = SHELF_DOMAIN.replace(old, new)
    error = refused(parse_domain, text)
    assert error.message == message
    at(error, text, marker)


def test_constants_and_equality_in_actions_are_accepted(shelf):
    pick = shelf.action("pick")
    assert Literal.of("holding", "lid", positive=False) in pick.semantics.preconditions
    assert Literal(Atom("=", ("?x", "?b")), positive=False) in \
        shelf.action("put").semantics.preconditions
    assert not shelf.inferred_constants


# --------------------------------------------------------------------------- task


def test_a_task_for_another_domain_is_refused_at_the_name(shelf):
    text = SHELF_TASK.replace("(:domain shelf)", "(:domain shelves)")
    error = refused(parse_task, text, shelf)
    assert error.message == "the task is for domain 'shelves', not 'shelf'; expected " \
                            "(:domain shelf)"
    at(error, text, "shelves")


def test_the_domain_name_of_a_task_is_compared_without_case(shelf):
    task = parse_task(SHELF_TASK.replace("(:domain shelf)", "(:domain SheLF)"), shelf)
    assert task == parse_task(SHELF_TASK, shelf)


def test_an_object_of_a_type_the_domain_does_not_declare_is_refused(shelf):
    text = SHELF_TASK.replace("crate - box", "crate - bin")
    error = refused(parse_task, text, shelf)
    assert error.message == "unknown type 'bin' of object 'crate'; expected a type the domain " \
                            "declares: box, item, object"
    at(error, text, "bin")


# (the old text, the new text, the marked text the error points at, the message)
BAD_FACTS = {
    "init-type": ("(open crate)", "(open cup)", "cup) (clear lid)", "object 'cup' of type item in "
                  "(open cup) of the initial state; expected type box or one below it, as "
                  "(:predicates ...) declares open"),
    "goal-type": ("(holding cup)", "(and (open lid))", "lid)) (not", "object 'lid' of type item in "
                  "(open lid) of the goal; expected type box or one below it, as "
                  "(:predicates ...) declares open"),
    "untyped-object": ("cup - item crate - box", "crate - box cup", "cup crate)",
                       "object 'cup' of type "
                       "object in (on cup crate) of the initial state; expected type item or "
                       "one below it, as (:predicates ...) declares on"),
    "init-predicate": ("(clear cup)", "(clean cup)", "clean", "unknown predicate 'clean' in "
                       "the initial state; expected one of: clear, holding, on, open"),
    "goal-arity": ("(holding cup)", "(holding cup crate)", "(holding cup crate)",
                   "(holding cup crate) in the goal has 2 arguments; expected 1"),
    "init-object": ("(clear cup)", "(clear mug)", "mug", "unknown object 'mug' in (clear mug) "
                    "of the initial state; expected an object of :objects or a constant of the "
                    "domain"),
}


@pytest.mark.parametrize("case", sorted(BAD_FACTS))
def test_a_bad_fact_of_the_initial_state_or_the_goal_is_refused_where_it_stands(case, shelf):
    old, new, marker, message = BAD_FACTS[case]
    assert SHELF_TASK.count(old) == 1
    text = SHELF_TASK.replace(old, new)
    error = refused(parse_task, text, shelf)
    assert error.message == message
    at(error, text, marker)


def test_objects_of_a_subtype_and_constants_are_accepted_where_a_supertype_is_declared(shelf):
    task = parse_task(SHELF_TASK, shelf)
    assert Atom("on", ("cup", "crate")) in task.init  # crate is a box, a box an item
    assert Atom("clear", ("lid",)) in task.init  # lid is a constant of the domain


EITHER_DOMAIN = """(define (domain store) (:requirements :strips :typing)
  (:types crate sack - goods shelf)
  (:predicates (stored ?g - (either crate sack)) (free ?s - shelf))
  (:action keep :parameters (?g - (either crate sack) ?s - shelf)
    :precondition (free ?s) :effect (stored ?g)))
"""


def test_an_either_type_takes_its_members_and_refuses_other_types():
    """An ``(either crate sack)`` parameter is read as their nearest common supertype, goods
    here: crates and sacks are accepted, a shelf is refused."""
    domain = parse_domain(EITHER_DOMAIN)
    task = "(define (problem s) (:domain store) (:objects c - crate b - sack s - shelf)\n" \
           " (:init (free s) (stored c))\n (:goal (and (stored b))))"
    assert parse_task(task, domain).goal == (Literal.of("stored", "b"),)
    text = task.replace("(stored b)", "(stored s)")
    error = refused(parse_task, text, domain)
    assert error.message == "object 's' of type shelf in (stored s) of the goal; expected type " \
                            "goods or one below it, as (:predicates ...) declares stored"
    at(error, text, "s)))")


# --------------------------------------------------------------------------- text


def test_a_byte_order_mark_is_accepted_in_text_and_in_files(shelf, tmp_path):
    task = parse_task(SHELF_TASK, shelf)
    same_domain(parse_domain("\ufeff" + SHELF_DOMAIN), shelf)
    assert parse_task("\ufeff" + SHELF_TASK, shelf) == task
    (tmp_path / "domain.pddl").write_bytes(b"\xef\xbb\xbf" + SHELF_DOMAIN.encode())
    (tmp_path / "p01.pddl").write_bytes(b"\xef\xbb\xbf" + SHELF_TASK.encode())
    domain = load_domain(tmp_path / "domain.pddl")
    same_domain(domain, shelf)
    assert load_task(tmp_path / "p01.pddl", domain) == task


MIXED_CASE_DOMAIN = """(DEFINE (Domain SHELF)
  (:Requirements :STRIPS :Typing :NEGATIVE-preconditions :EQUALITY)
  (:TYPES Item - OBJECT BOX - item)
  (:Constants LID - ITEM)
  (:PREDICATES (On ?X - item ?y - Item) (CLEAR ?x - ITEM) (Holding ?x - item)
               (open ?B - Box))
  (:ACTION Pick :Parameters (?x - item ?Y - item)
    :Precondition (AND (on ?x ?y) (clear ?X) (NOT (holding LID)))
    :EFFECT (and (HOLDING ?x) (Not (ON ?x ?y)) (clear ?y)))
  (:action PUT :PARAMETERS (?x - ITEM ?b - BOX)
    :PRECONDITION (And (holding ?x) (open ?b) (NOT (= ?X ?B)))
    :Effect (AND (on ?x ?b) (not (holding ?x)))))
"""


def test_keywords_and_names_in_any_case_are_accepted(shelf):
    task = parse_task(SHELF_TASK, shelf)
    same_domain(parse_domain(MIXED_CASE_DOMAIN), shelf)
    same_domain(parse_domain(SHELF_DOMAIN.upper()), shelf)
    assert parse_task(SHELF_TASK.upper(), shelf) == task
    mixed = "(Define (PROBLEM Shelf-1) (:DOMAIN Shelf)\n  (:OBJECTS Cup - ITEM crate - Box)\n" \
            "  (:Init (ON cup CRATE) (clear Cup) (OPEN crate) (Clear LID))\n" \
            "  (:GOAL (AND (holding CUP) (NOT (on cup crate)))))"
    assert parse_task(mixed, parse_domain(MIXED_CASE_DOMAIN)) == task


def test_upper_case_either_and_root_type_outside_types_are_accepted():
    domain = parse_domain(EITHER_DOMAIN.upper().replace("?S - SHELF)\n",
                                                        "?S - SHELF ?O - OBJECT)\n"))
    keep = domain.action("keep")
    assert [p.type for p in keep.parameters] == ["goods", "shelf", "object"]


def test_crlf_and_lone_cr_line_ends_are_accepted_and_positions_stay_an_editors(shelf):
    task = parse_task(SHELF_TASK, shelf)
    for end in ("\r\n", "\r"):
        same_domain(parse_domain(SHELF_DOMAIN.replace("\n", end)), shelf)
        assert parse_task(SHELF_TASK.replace("\n", end), shelf) == task
        text = SHELF_DOMAIN.replace("(clear ?y)))", "(clean ?y)))")
        error = refused(parse_domain, text.replace("\n", end))
        at(error, text, "clean ?y")


def test_comments_anywhere_are_accepted(shelf, tmp_path):
    """A comment after every line, with parentheses and section names in it, one inside an
    atom and one that ends a type name."""
    noisy = SHELF_DOMAIN.replace("\n", " ; (:types ( (:action x) - object\n")
    noisy = noisy.replace("(on ?x ?y) (clear ?x)", "(on ?x ; ?z)\n ?y) (clear ?x)")
    noisy = noisy.replace("?y - item)\n", "?y - item;a comment\n)\n", 1)
    noisy = "; shelf (:types (\n;; ((\n" + noisy + "; the end ((\n"
    same_domain(parse_domain(noisy), shelf)
    task = ";(:objects\n" + SHELF_TASK.replace("\n", " ;) (:goal\n").replace(
        "crate - box", "crate - box;) -\n")
    assert parse_task(task, shelf) == parse_task(SHELF_TASK, shelf)
    (tmp_path / "domain.pddl").write_text(noisy.replace("\n", "\r\n"), newline="")
    same_domain(load_domain(tmp_path / "domain.pddl"), shelf)


def test_a_root_type_before_a_comment_is_accepted():
    text = SHELF_DOMAIN.replace("(:action put :parameters (?x - item ?b - box)",
                                "(:action put :parameters (?x - object;any\n ?b - box)")
    put = parse_domain(text).action("put")
    assert [p.type for p in put.parameters] == ["object", "box"]


OBJECT_FIRST_DOMAIN = """(define (domain hold) (:requirements :strips :typing)
  (:types box)
  (:constants any - object lid - box)
  (:predicates (near ?x - object ?b - box))
  (:action reach :parameters (?x - object ?b - box)
    :precondition (near ?x lid) :effect (near ?x ?b)))
"""


def test_a_name_of_the_root_type_before_a_typed_one_keeps_its_type(tmp_path):
    """``?x - object ?b - box`` is two types: the pddl package, which must not see ``- object``
    outside :types, would read ?x as a box; psalm reads typed lists itself."""
    domain = parse_domain(OBJECT_FIRST_DOMAIN)
    expected = (TypedName("?x", "object"), TypedName("?b", "box"))
    assert domain.action("reach").parameters == expected
    assert domain.predicate("near").parameters == expected
    assert domain.constants == (TypedName("any", "object"), TypedName("lid", "box"))
    task = parse_task("(define (problem h) (:domain hold) (:objects a - object b - box)\n"
                      " (:init (near a lid)) (:goal (near any b)))", domain)
    assert task.objects == (TypedName("a", "object"), TypedName("b", "box"))
    (tmp_path / "domain.pddl").write_text(render_domain(domain))
    same_domain(load_domain(tmp_path / "domain.pddl"), domain)


def test_a_task_file_that_is_not_utf8_is_refused_where_the_byte_is(shelf, tmp_path):
    path = tmp_path / "p01.pddl"
    text = SHELF_TASK.replace("(clear cup)", "(clear cup) ; caf\xe9")
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(PddlError) as caught:
        load_task(path, shelf)
    error = caught.value
    assert error.message == "expected UTF-8 text"
    assert (error.file, error.line, error.column) == (str(path), 3, 42)
    assert position(text, text.index("\xe9")) == (3, 42)
    assert str(error) == f"{path}:3:42: expected UTF-8 text"


TOOLS_DOMAIN = """(define (domain tools) (:requirements :strips :typing)
  (:types tool place)
  (:predicates (at ?t - tool ?p - place) (have ?t - tool))
  (:action take :parameters (?p - place)
    :precondition (at wrench ?p) :effect (and (have wrench) (not (at wrench ?p)))))
"""
TOOLS_TASK = """(define (problem tools-{n}) (:domain tools)
  (:objects wrench - tool shed - place)
  (:init (at wrench shed))
  (:goal (have wrench)))
"""


def test_only_the_asked_task_of_a_folder_is_read(tmp_path, capsys):
    """The wrench is a constant the actions use undeclared: its type comes from a task. Task 1
    is not UTF-8; task 2 is read, and types it, without task 1 being read."""
    (tmp_path / "domain.pddl").write_text(TOOLS_DOMAIN)
    (tmp_path / "p01.pddl").write_bytes(TOOLS_TASK.format(n=1).encode() + b"; \xff\n")
    (tmp_path / "p02.pddl").write_text(TOOLS_TASK.format(n=2))
    folder = load_domain_folder(tmp_path)
    assert folder.task(2).name == "tools-2"
    assert folder.domain.constants == (TypedName("wrench", "tool"),)
    with pytest.raises(PddlError, match="expected UTF-8 text"):
        folder.task(1)
    # Asked first, the domain types its constants from task 1, and says which file it read.
    with pytest.raises(PddlError) as caught:
        _ = load_domain_folder(tmp_path).domain
    assert (caught.value.file, caught.value.line, caught.value.column) == (
        str(tmp_path / "p01.pddl"), 5, 3)
    assert main(["learn", str(tmp_path), "--task", "1"]) == 1
    # One line of error (warnings logged before it depend on how the suite set up logging).
    errors = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert errors == [f"psalm: error: {tmp_path / 'p01.pddl'}:5:3: expected UTF-8 text"]


# --------------------------------------------------------------------------- nesting

DEPTH = 10_000


def nested(literals: str, depth: int = DEPTH) -> str:
    """``literals`` inside ``depth`` conjunctions, each directly inside the one before."""
    return "(and " * depth + literals + ")" * depth


def test_deeply_nested_conjunctions_are_accepted_in_actions_and_goals(shelf):
    text = SHELF_DOMAIN.replace(
        "(and (on ?x ?y) (clear ?x) (not (holding lid)))",
        "(and (on ?x ?y) " + nested("(clear ?x) " + nested("(not (holding lid))")) + ")")
    text = text.replace("(and (on ?x ?b) (not (holding ?x)))",
                        nested("(on ?x ?b) (and) " + nested("(not (holding ?x))")))
    same_domain(parse_domain(text), shelf)
    task = SHELF_TASK.replace("(and (holding cup) (not (on cup crate)))",
                              nested("(holding cup) " + nested("(not (on cup crate))")))
    assert parse_task(task, shelf) == parse_task(SHELF_TASK, shelf)
    goal = SHELF_TASK.replace("(not (on cup crate))", nested("(not (= cup crate))"))
    assert parse_task(goal, shelf).goal == (Literal.of("holding", "cup"),
                                            Literal(Atom("=", ("cup", "crate")), False))


def test_deeply_nested_conjunctions_with_costs_are_accepted(shelf):
    """Costs are dropped (a quirk: the domain is rendered for the pddl package) at any
    depth."""
    text = SHELF_DOMAIN.replace(":equality)", ":equality :action-costs)\n"
                                "  (:functions (total-cost) - number)")
    text = text.replace("(and (on ?x ?b) (not (holding ?x)))", nested(
        "(on ?x ?b) (increase (total-cost) 1) " + nested("(not (holding ?x)) "
                                                         "(increase (total-cost) 2)")))
    same_domain(parse_domain(text), shelf)


@pytest.mark.parametrize("kind", ["not", "or", "list"])
def test_other_deep_nesting_is_refused_in_one_line(kind):
    inner = {"not": "(not " * DEPTH + "(clear ?x)" + ")" * DEPTH,
             "or": "(or " * DEPTH + "(clear ?x)" + ")" * DEPTH,
             "list": "(on " + "(" * DEPTH + "?x" + ")" * DEPTH + " ?y)"}[kind]
    text = SHELF_DOMAIN.replace("(clear ?x) (not (holding lid))", inner)
    error = refused(parse_domain, text)
    assert error.message == "this list is nested more than 100 levels deep; expected " \
                            "shallower formulas (an (and ...) directly inside another does not " \
                            "count)"
    # The first list too deep, at depth 101: the 98th of ``inner``, which is at depth 4.
    offset = text.index(inner)
    for _ in range(97):
        offset = text.index("(", offset + 1)
    assert (error.line, error.column) == position(text, offset)


def test_a_deeply_nested_initial_state_is_refused_as_no_fact(shelf):
    text = SHELF_TASK.replace("(:init (on cup crate)", "(:init " + nested("(on cup crate)"))
    error = refused(parse_task, text, shelf)
    assert error.message == "expected a fact like (p a b) in the initial state, found (and ...)"
    at(error, text, "(and (and")


DEEP = nested("x")
# (where, the old text, the new text, the start of the marked text, the message) of deep
# lists where no formula may be; the error points at the marked text, first found in the new
DEEP_ELSEWHERE = {
    "section": ("domain", "(:constants", f"({DEEP}) (:constants", "((and",
                "expected a section such as (:predicates ...)"),
    "requirement": ("domain", ":equality)", f":equality {DEEP})", "(and",
                    "unknown requirement '(and (and (and (and (and (and (and (and (and (and "
                    "(and (a...'; expected PDDL requirements such as :strips"),
    "either-type": ("domain", "box - item)", f"box - (either {DEEP}))", "(and",
                    "expected type names in (either ...), found a parenthesised list"),
    "predicate": ("domain", "(open ?b - box)", f"({DEEP})", "((and",
                  "expected a predicate declaration like (name ?x - type)"),
    "function": ("domain", "(:constants", f"(:functions {DEEP}) (:constants", "(and",
                 "expected a function declaration like (name ?x - type)"),
    "object-type": ("task", "crate - box", f"crate - {DEEP}", "(and",
                    "expected a type name for object 'crate', found a parenthesised list"),
    "fact-argument": ("task", "(clear cup)", f"(clear {DEEP})", "(and", "expected an object as "
                      "an argument of (clear ...) in the initial state, found a parenthesised "
                      "term"),
}


@pytest.mark.parametrize("case", sorted(DEEP_ELSEWHERE))
def test_a_deep_list_where_no_formula_may_be_is_refused_in_one_line(case, shelf):
    kind, old, new, marker, message = DEEP_ELSEWHERE[case]
    plain = SHELF_DOMAIN if kind == "domain" else SHELF_TASK
    assert plain.count(old) == 1
    text = plain.replace(old, new)
    error = refused(parse_domain, text) if kind == "domain" else \
        refused(parse_task, text, shelf)
    assert error.message.startswith(message), error.message
    assert (error.line, error.column) == position(text, text.index(marker, plain.index(old)))


# --------------------------------------------------------------------------- benchmarks


def _benchmark_folders() -> list[Path]:
    root = reference_root()
    sets = [root.parent / kind for kind in ("llmp", "ipc-dev")] if root is not None else []
    bundled = Path(__file__).resolve().parents[1] / "domains"
    return sorted(folder for where in (*sets, bundled) if where.is_dir()
                  for folder in where.iterdir() if (folder / "domain.pddl").is_file())


@pytest.mark.parametrize("folder", _benchmark_folders(), ids=lambda f: f"{f.parent.name}/{f.name}")
def test_every_benchmark_domain_and_task_file_reads(folder):
    """Every domain.pddl and pNN.pddl of the benchmark sets and the bundled domains, each read
    with load_domain and load_task as they are (tyreworld's undeclared constants typed by each
    task that declares them)."""
    domain = load_domain(folder / "domain.pddl")
    assert domain.actions
    tasks = sorted(folder.glob("p*.pddl"))
    assert tasks
    for path in tasks:
        task = load_task(path, domain)
        assert task.domain_name == domain.name
