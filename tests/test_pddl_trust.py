"""What the reader refuses and what it accepts. Each refusal is one PddlError at its place in the
text; each accepted variant reads to the same domain or task as the plain text."""

from __future__ import annotations

import pytest

from psalm_core.errors import PddlError
from psalm_core.pddl_io import (
    SUPPORTED_REQUIREMENTS,
    UNSUPPORTED_REQUIREMENTS,
    parse_domain,
    parse_task,
)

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
