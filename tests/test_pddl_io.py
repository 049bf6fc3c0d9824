"""PDDL reading and writing: the reference quirks, the round trip, and bad input."""

from __future__ import annotations

import pytest
import structlog
from conftest import DOMAINS, reference_root

from psalm_core.errors import PddlError
from psalm_core.pddl_io import (
    load_domain,
    load_task,
    parse_domain,
    parse_task,
    render_domain,
    render_task,
)
from psalm_core.problems import load_domain_folder
from psalm_core.types import Literal

# Literal counts (preconditions, effects) as read from the reference files.
LITERAL_COUNTS = {"barman": (52, 45), "blocksworld": (9, 18), "floortile": (22, 22),
                  "grippers": (6, 8), "storage": (18, 20), "termes": (33, 14),
                  "tyreworld": (34, 34)}


def _counts(domain):
    return (sum(len(a.semantics.preconditions) for a in domain.actions),
            sum(len(a.semantics.effects) for a in domain.actions))


@pytest.mark.parametrize("name", DOMAINS)
def test_reference_domain_round_trip(name, reference, tmp_path):
    folder = reference(name)
    assert _counts(folder.domain) == LITERAL_COUNTS[name]
    text = render_domain(folder.domain)
    (tmp_path / "domain.pddl").write_text(text)
    again = load_domain(tmp_path / "domain.pddl", description="")
    assert again.semantics == folder.domain.semantics
    assert dict(again.types) == dict(folder.domain.types)
    assert again.constants == folder.domain.constants
    assert [a.parameters for a in again.actions] == [a.parameters for a in folder.domain.actions]
    task = folder.task(1)
    (tmp_path / "p01.pddl").write_text(render_task(task, folder.domain))
    task_again = load_task(tmp_path / "p01.pddl", again)
    assert task_again.init == task.init
    assert set(task_again.goal) == set(task.goal)
    assert set(task_again.objects) == set(task.objects)


def test_quirks_are_normalised_with_named_warnings(reference, monkeypatch):
    from psalm_core import pddl_io
    from psalm_core.problems import load_domain_folder

    monkeypatch.setattr(pddl_io, "_REPORTED_QUIRKS", set())  # as in a fresh process

    def warned() -> set[str]:
        with structlog.testing.capture_logs() as logs:
            for name in ("grippers", "storage", "tyreworld", "floortile"):
                load_domain_folder(reference(name).path)
        return {entry.get("quirk") for entry in logs
                if entry["event"] == "pddl_quirk_normalised" and entry["log_level"] == "warning"}

    assert {"type_named_object", "type_with_two_parents", "either_type", "typing_not_declared",
            "undeclared_constants", "action_costs"} <= warned()
    # A benchmark reads the same files once per cell: the warnings are not repeated.
    assert warned() == set()


def test_tyreworld_constants_take_the_task_type(reference):
    domain = reference("tyreworld").domain
    assert {(c.name, c.type) for c in domain.constants} == {
        ("wrench", "tool"), ("jack", "tool"), ("pump", "tool")}
    task = reference("tyreworld").task(1)
    assert "wrench" not in {o.name for o in task.objects}
    loosen = domain.action("loosen")
    assert Literal.of("have", "wrench") in loosen.semantics.preconditions


def test_termes_negative_literals(reference):
    folder = reference("termes")
    pre = folder.domain.action("place-block").semantics.preconditions
    assert any(not lit.positive for lit in pre)
    assert Literal.of("has-block", positive=False) in folder.task(1).goal


def test_grippers_object_type_is_renamed(reference):
    folder = reference("grippers")
    assert "thing" in folder.domain.types
    pick = folder.domain.action("pick")
    assert [p.type for p in pick.parameters] == ["robot", "thing", "room", "gripper"]
    assert {o.type for o in folder.task(2).objects} == {"robot", "gripper", "room", "thing"}


@pytest.mark.parametrize("text, line, column, expected", [
    ("(define (domain d)\n  (:predicates (p ?x)\n", 2, 3, "never closed"),
    ("(define (domain d))\n)", 2, 1, "unexpected ')'"),
    (("(define (domain d)\n  (:predicates (p ?x))\n  (:action a :parameters (?x)\n"
      "    :precondition (p ?x) :effekt (p ?x)))"), 4, 26, "expected one of"),
])
def test_malformed_domain_reports_line_and_column(text, line, column, expected):
    with pytest.raises(PddlError) as info:
        parse_domain(text, file="bad.pddl")
    error = info.value
    assert error.file == "bad.pddl"
    assert error.line == line
    if column:
        assert error.column == column
    assert expected in error.message
    assert str(error).startswith(f"bad.pddl:{line}")


def test_task_with_unknown_predicate_is_rejected(reference):
    domain = reference("blocksworld").domain
    text = ("(define (problem p) (:domain blocksworld-4ops) (:objects a)\n (:init (onn a))\n"
            " (:goal (and (clear a))))")
    with pytest.raises(PddlError, match="unknown predicate 'onn'"):
        parse_task(text, domain, file="p.pddl")


def test_unsupported_formula_is_named():
    text = ("(define (domain d) (:requirements :strips)"
            " (:predicates (p) (q))\n (:action a :parameters () :precondition (or (p) (q))"
            " :effect (p)))")
    with pytest.raises(PddlError) as caught:
        parse_domain(text, file="d.pddl")
    assert (caught.value.line, caught.value.column) == (2, 43)
    assert "'or' (:disjunctive-preconditions) in the precondition of a is not supported; " \
           "expected a conjunction of literals" in caught.value.message


def _benchmark_folders() -> list[str]:
    root = reference_root()
    if root is None:
        return []
    return [f"{kind}/{path.name}" for kind in ("llmp", "ipc-dev") if (root.parent / kind).is_dir()
            for path in sorted((root.parent / kind).iterdir()) if path.is_dir()]


@pytest.mark.parametrize("name", _benchmark_folders() or ["absent"])
def test_every_benchmark_domain_and_task_loads_renders_and_reads_back(name, tmp_path):
    if name == "absent":
        pytest.skip("the benchmark sets in ../shared/benchmarks are not present")
    folder = load_domain_folder(reference_root().parent / name)
    (tmp_path / "domain.pddl").write_text(render_domain(folder.domain))
    again = load_domain(tmp_path / "domain.pddl", description="")
    assert again.semantics == folder.domain.semantics
    assert again.predicates == folder.domain.predicates
    assert dict(again.types) == dict(folder.domain.types)
    assert again.constants == folder.domain.constants
    assert [a.parameters for a in again.actions] == [a.parameters for a in folder.domain.actions]
    assert len(folder.task_files) >= 10
    for number in range(1, len(folder.task_files) + 1):
        task = folder.task(number)
        task_again = parse_task(render_task(task, folder.domain), again)
        assert (task_again.objects, task_again.init) == (task.objects, task.init)
        assert sorted(task_again.goal) == sorted(task.goal)  # written sorted
