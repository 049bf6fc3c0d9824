"""A damaged or unusable cache is a miss, or no cache with one warning; never a traceback and
never a wrong answer. The plan cache of evaluation with the real Fast Downward and VAL, and the
LLM client's answer cache through litellm with a scripted model."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest
import structlog

from psalm_core.evaluation import evaluate, outcome_from_json
from psalm_core.testing import write_domain_folder

DOMAIN = """(define (domain lamps) (:requirements :strips :typing)
  (:types lamp)
  (:predicates (on ?l - lamp) (plugged ?l - lamp))
  (:action plug :parameters (?l - lamp) :precondition (and) :effect (plugged ?l))
  (:action switch :parameters (?l - lamp) :precondition (plugged ?l) :effect (on ?l)))"""
TASK = """(define (problem lamps-1) (:domain lamps) (:objects a b - lamp)
  (:init) (:goal (and (on a) (on b))))"""


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setenv("PSALM_CACHE_DIR", str(tmp_path / "cache"))
    return write_domain_folder(tmp_path / "lamps", DOMAIN, TASK)


@pytest.fixture
def warnings():
    """The warnings and errors logged while the test runs (whatever level an earlier test
    configured structlog with)."""
    before = structlog.get_config()
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.WARNING))
    try:
        with structlog.testing.capture_logs() as logs:
            yield logs
    finally:
        structlog.configure(**before)


def _answers(report) -> list:
    return [(row["task"], side, row[side]["status"], row[side]["solved"],
             row[side]["plan_length"]) for row in report.rows for side in ("learned", "true")]


ANSWER = [("lamps-1", "learned", "valid", True, 4), ("lamps-1", "true", "valid", True, 4)]


@pytest.fixture(scope="module")
def written_entry(tmp_path_factory) -> tuple[str, bytes]:
    """The name and bytes of the one plan cache entry (the learned domain is the true one: one
    key) that an evaluation with an empty cache writes; made once for the module."""
    base = tmp_path_factory.mktemp("first-evaluation")
    with pytest.MonkeyPatch.context() as patch, structlog.testing.capture_logs() as logs:
        patch.setenv("PSALM_CACHE_DIR", str(base / "cache"))
        folder = write_domain_folder(base / "lamps", DOMAIN, TASK)
        assert _answers(evaluate(folder, folder.domain, time_limit=10, jobs=1)) == ANSWER
    assert [log for log in logs if log["log_level"] in ("warning", "error")] == []
    (entry,) = (base / "cache" / "plans").glob("*.json")
    return entry.name, entry.read_bytes()


def _entry(tmp_path: Path, written_entry: tuple[str, bytes]) -> Path:
    """The plan cache entry in this test's cache, as the first evaluation wrote it."""
    name, data = written_entry
    entry = tmp_path / "cache" / "plans" / name
    entry.parent.mkdir(parents=True)
    entry.write_bytes(data)
    return entry


def _rewrite(**changes):
    def damage(path: Path) -> None:
        path.write_text(json.dumps({**json.loads(path.read_text()), **changes}))
    return damage


def _loop(path: Path) -> None:
    path.unlink()
    path.symlink_to(path.name)


def _empty_directory(path: Path) -> None:
    path.unlink()
    path.mkdir()


DAMAGES = {
    "solved as text": _rewrite(solved="yes"),
    "plan length as text": _rewrite(plan_length="4"),
    "seconds as a boolean": _rewrite(seconds=True),
    "another task's": _rewrite(task="lamps-2"),
    "a failure's status": _rewrite(status="backend_error"),
    "solved but invalid": _rewrite(status="invalid"),
    "a field too many": _rewrite(extra=1),
    "not an object": lambda path: path.write_text("[1, 2]"),
    "not JSON": lambda path: path.write_text('{"task": "lamps-1", "sol'),
    "not UTF-8": lambda path: path.write_bytes(b"\xff\xfe{}"),
    "a symlink loop": _loop,
    "a dangling symlink": lambda path: (path.unlink(), path.symlink_to("nowhere.json")),
    "an empty directory": _empty_directory,
}


@pytest.mark.parametrize("damage", DAMAGES.values(), ids=DAMAGES.keys())
def test_a_damaged_plan_cache_entry_is_a_miss_and_is_replaced(folder, tmp_path, damage,
                                                              written_entry, warnings):
    entry = _entry(tmp_path, written_entry)
    damage(entry)
    assert _answers(evaluate(folder, folder.domain, time_limit=10, jobs=1)) == ANSWER
    assert warnings == []
    assert entry.is_file() and not entry.is_symlink()
    assert outcome_from_json(json.loads(entry.read_text()), "lamps-1") is not None
    assert [p.name for p in entry.parent.iterdir()] == [entry.name]  # no temporary file left


def test_a_full_directory_in_place_of_an_entry_is_left_and_planning_goes_on(folder, tmp_path,
                                                                           written_entry,
                                                                           warnings):
    entry = _entry(tmp_path, written_entry)
    entry.unlink()
    entry.mkdir()
    (entry / "something").write_text("not psalm's")
    for _ in range(2):
        assert _answers(evaluate(folder, folder.domain, time_limit=10, jobs=1)) == ANSWER
    assert [log["event"] for log in warnings] == ["cache_entry_not_written"]
    assert (entry / "something").read_text() == "not psalm's"


def _unusable(tmp_path: Path, kind: str) -> Path:
    if kind == "a file as PSALM_CACHE_DIR":
        root = tmp_path / "cache-file"
        root.write_text("")
    elif kind == "a file as its plans folder":
        root = tmp_path / "cache"
        root.mkdir()
        (root / "plans").write_text("")
    else:  # no one may write in /proc, root neither
        root = Path("/proc/self")
    return root


UNUSABLE = ("a file as PSALM_CACHE_DIR", "a file as its plans folder", "an unwritable folder")


@pytest.mark.parametrize("kind", UNUSABLE)
def test_an_unusable_plan_cache_turns_caching_off_with_one_warning(tmp_path, kind):
    root = _unusable(tmp_path, kind)
    folder = write_domain_folder(tmp_path / "lamps", DOMAIN,
                                 *(TASK.replace("lamps-1", f"p{n:02d}") for n in (1, 2))).path
    env = {**os.environ, "PSALM_CACHE_DIR": str(root)}
    # Two tasks in parallel, each planned and validated twice: four writes refused.
    result = subprocess.run([sys.executable, "-m", "psalm_core.cli", "evaluate", str(folder),
                             "--learned", str(folder / "domain.pddl"), "--jobs", "2"],
                            capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "solved with the learned domain: 2/2; with the true domain: 2/2" in result.stdout
    warnings = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(warnings) == 1 and "cache_off" in warnings[0], result.stderr
    assert "plan cache" in warnings[0] and f"folder={root}/plans" in warnings[0]


# --------------------------------------------------------------------------- the LLM cache


@pytest.fixture
def scripted():
    pytest.importorskip("litellm", reason="the llm extra is not installed")
    from psalm_plugins.llm.testing import ScriptedModel, script_provider

    model = ScriptedModel(default="(on a)")
    with script_provider({"script": model}):
        yield model


LLM_DAMAGES = {
    "content as a number": lambda path: path.write_text('{"content": 7}'),
    "not an object": lambda path: path.write_text('"(on a)"'),
    "not JSON": lambda path: path.write_text("{"),
    "a symlink loop": _loop,
    "an empty directory": _empty_directory,
}


@pytest.mark.litellm
@pytest.mark.parametrize("damage", LLM_DAMAGES.values(), ids=LLM_DAMAGES.keys())
def test_a_damaged_llm_cache_entry_is_a_miss_and_is_replaced(scripted, tmp_path, damage):
    from psalm_plugins.llm.client import LLMClient

    client = LLMClient("psalm-script/script", cache_dir=tmp_path / "llm")
    assert client.complete("which lamp?") == "(on a)"
    (entry,) = (tmp_path / "llm").rglob("*.json")
    damage(entry)
    assert client.complete("which lamp?") == "(on a)"
    assert len(scripted.prompts) == 2  # asked again
    assert json.loads(entry.read_text())["content"] == "(on a)"
    assert client.complete("which lamp?") == "(on a)" and len(scripted.prompts) == 2


@pytest.mark.litellm
@pytest.mark.parametrize("kind", ("a file", "an unwritable folder"))
def test_an_unusable_llm_cache_turns_caching_off_with_one_warning(scripted, tmp_path, kind,
                                                                   warnings):
    from psalm_plugins.llm.client import LLMClient

    folder = tmp_path / "llm-file"
    if kind == "a file":
        folder.write_text("")
    else:
        folder = Path("/proc/self")
    client = LLMClient("psalm-script/script", cache_dir=folder)
    for prompt in ("one", "two", "one"):
        assert client.complete(prompt) == "(on a)"
    assert len(scripted.prompts) == 3  # nothing cached
    assert [(log["event"], log["cache"]) for log in warnings] == [("cache_off", "LLM cache")]
