"""The psalm command: learn, evaluate, listings, and one clear line for bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from psalm_core.cli import main
from psalm_core.metrics import EXIT_OUT_OF_BUDGET


def _psalm(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "psalm_core.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_learn_then_evaluate_blocksworld(reference, tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["learn", str(reference("blocksworld").path), "--seed", "1", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr()
    assert "reached the goal" in printed.out
    assert "iteration" in printed.err and "resets" in printed.err  # progress lines
    summary = json.loads((out / "summary.json").read_text())
    assert summary["task"] == "bw-rand-3" and summary["success"] is True
    iteration, steps = summary["goal_seen_at"]
    assert (f"goal first reached in iteration {iteration}, after {steps} steps"
            in printed.out)
    code = main(["evaluate", str(reference("blocksworld").path), "--learned",
                 str(out / "learned-domain.pddl"), "--time-limit", "20"])
    assert code == 0
    report = json.loads((out / "evaluation.json").read_text())
    assert report["tasks_total"] == 20
    assert report["tasks_solved_true"] == 20
    assert 0 <= report["tasks_solved_learned"] <= 20
    assert len(report["tasks"]) == 20
    printed = capsys.readouterr().out
    assert f"{report['tasks_solved_learned']}/20" in printed


def test_evaluate_the_true_domain_solves_everything(reference, tmp_path, capsys):
    from psalm_core.pddl_io import render_domain

    folder = reference("grippers")
    learned = tmp_path / "true.pddl"
    learned.write_text(render_domain(folder.domain))
    assert main(["evaluate", str(folder.path), "--learned", str(learned), "--out",
                 str(tmp_path)]) == 0
    report = json.loads((tmp_path / "evaluation.json").read_text())
    assert report["tasks_solved_learned"] == report["tasks_solved_true"] == 20


def test_malformed_pddl_gives_one_line_and_exit_code_1(tmp_path):
    folder = tmp_path / "broken"
    folder.mkdir()
    (folder / "domain.pddl").write_text("(define (domain d)\n  (:predicates (p ?x)\n"
                                        "  (:action a :parameters (?x) :precondition (p ?x)\n")
    (folder / "p01.pddl").write_text("(define (problem q) (:domain d) (:objects o) "
                                     "(:init) (:goal (p o)))")
    result = _psalm("learn", str(folder))
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"psalm: error: {folder / 'domain.pddl'}:3:3:")
    assert "never closed" in lines[0]
    assert "Traceback" not in result.stderr


def test_debug_shows_the_traceback(tmp_path):
    result = _psalm("--debug", "learn", "no-such-domain")
    assert result.returncode != 0 and "Traceback" in result.stderr


def test_unknown_domain_lists_the_known_ones():
    result = _psalm("learn", "no-such-domain")
    assert result.returncode == 1
    assert "unknown domain 'no-such-domain'; known:" in result.stderr
    assert "blocksworld" in result.stderr


@pytest.mark.parametrize("argv, expected", [
    (["learn", "blocksworld", "--seed", "x"],
     "psalm: error: psalm learn: argument --seed: invalid int value: 'x' "
     "(see psalm learn --help)"),
    (["bench", "generality", "--jobs", "0"],
     "psalm: error: psalm bench: argument --jobs: expected an integer >= 1, got '0' "
     "(see psalm bench --help)"),
    (["evaluate", "blocksworld"],
     "psalm: error: psalm evaluate: the following arguments are required: --learned "
     "(see psalm evaluate --help)"),
    (["learn", "/no/such/folder"], "psalm: error: /no/such/folder: no such folder"),
    (["learn", "blocksworld", "--planner-time-limit", "0"],
     "psalm: error: psalm learn: argument --planner-time-limit: expected a positive number of "
     "seconds, got '0' (see psalm learn --help)"),
    (["learn", "blocksworld", "--max-iterations", "0"],
     "psalm: error: psalm learn: argument --max-iterations: expected an integer >= 1, got '0' "
     "(see psalm learn --help)"),
    (["report", "runs/x", "--evaluate", "--jobs", "0"],
     "psalm: error: psalm report: argument --jobs: expected an integer >= 1, got '0' "
     "(see psalm report --help)"),
    (["evaluate", "blocksworld", "--learned", "x.pddl", "--time-limit", "-1"],
     "psalm: error: psalm evaluate: argument --time-limit: expected a positive number of "
     "seconds, got '-1' (see psalm evaluate --help)"),
    (["learn", "blocksworld", "--llm", "openai/x", "--max-usd", "-1"],
     "psalm: error: psalm learn: argument --max-usd: expected a number >= 0, got '-1' "
     "(see psalm learn --help)"),
])
def test_usage_errors_and_missing_folders_give_one_line_and_exit_code_1(argv, expected,
                                                                        capsys):
    assert main(argv) == 1
    assert capsys.readouterr().err.splitlines() == [expected]


def test_a_file_given_as_the_domain_folder_is_named_as_such(tmp_path, capsys):
    file = tmp_path / "domain.pddl"
    file.write_text("(define (domain d))")
    assert main(["learn", str(file)]) == 1
    assert capsys.readouterr().err.splitlines() == [
        f"psalm: error: {file}: expected a folder with domain.pddl and pNN.pddl, or the name "
        f"of a bundled domain; this is a file"]


def test_unknown_configuration_lists_the_known_ones(reference):
    result = _psalm("learn", str(reference("blocksworld").path), "--config", "nope")
    assert result.returncode == 1
    assert "unknown configuration 'nope'; known:" in result.stderr
    assert "paper-random" in result.stderr


def test_an_unknown_observer_lists_the_known_ones(reference, tmp_path, capsys):
    code = main(["learn", str(reference("blocksworld").path), "--observe", "nosuch",
                 "--out", str(tmp_path / "run")])
    assert code == 1
    assert "unknown observer 'nosuch'; known: progress" in capsys.readouterr().err
    assert not (tmp_path / "run" / "state.pkl").exists()


def test_task_number_out_of_range(reference):
    result = _psalm("learn", str(reference("blocksworld").path), "--task", "99")
    assert result.returncode == 1 and "has tasks 1 to 20" in result.stderr


def test_plugins_and_components_listings(capsys):
    assert main(["plugins", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    names = {row["name"] for row in rows}
    assert {"fast_downward", "val", "simulator", "rules", "random", "memory", "progress",
            "domains"} <= names
    fd = next(row for row in rows if row["name"] == "fast_downward")
    assert fd["distribution"] == "psalm-planning" and fd["version"]
    assert "psalm_register_planners" in fd["hooks"]
    assert main(["components", "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    assert "fast_downward" in listing["planner"]
    assert set(listing["environment"]) >= {"val", "simulator"}
    assert "random" in listing["trajectory_sampler"]
    assert "rules" in listing["semantics_generator"]
    assert "forgetting" in listing["memory_policy"]
    assert "progress" in listing["observer"]


@pytest.mark.parametrize("command", ["plugins", "components"])
def test_listings_print_text(command):
    result = _psalm(command)
    assert result.returncode == 0 and result.stdout.strip()


def test_a_closed_pipe_does_not_cut_the_run_short(tmp_path):
    """``psalm learn ... 2>&1 | head -1``: the reader leaves after one line; the run goes on
    to the end and writes its summary."""
    out = tmp_path / "run"
    psalm = f"'{sys.executable}' -m psalm_core.cli"
    shown = subprocess.run(f"{psalm} learn grippers --out '{out}' 2>&1 | head -1",
                           shell=True, capture_output=True, text=True, timeout=300)
    assert shown.stdout.startswith("learning grippers")
    assert json.loads((out / "summary.json").read_text())["success"] is True


def test_the_summary_counts_undecided_literals_of_either_generator(reference, tmp_path, capsys):
    """The settling generator gives a reason per literal, the rules generator a list of still
    ambiguous observations; the printed summary counts both."""
    code = main(["learn", str(reference("storage").path), "--task", "1", "--seed", "0",
                 "--out", str(tmp_path / "explore")])
    assert code == 0
    printed = capsys.readouterr().out
    summary = json.loads((tmp_path / "explore" / "summary.json").read_text())
    count = sum(len(items) for items in summary["undecided"].values())
    assert count > 0 and f"undecided: {count} literals (" in printed
    code = main(["learn", str(reference("storage").path), "--task", "1", "--seed", "0",
                 "--config", "paper-random", "--max-iterations", "3",
                 "--out", str(tmp_path / "random")])
    # Three iterations do not reach the goal: the run stopped short, and says how to go on.
    assert code == EXIT_OUT_OF_BUDGET
    printed, errors = capsys.readouterr()
    assert f"psalm learn --resume {tmp_path / 'random'} --max-iterations N" in errors
    summary = json.loads((tmp_path / "random" / "summary.json").read_text())
    assert summary["stop_reason"] == "max_iterations" and not summary["success"]
    ambiguous = sum(len(items) for items in summary["undecided"].values())
    assert ambiguous == 3  # lift's first failure: (connected ...), (in ...), (on ...)
    assert f"undecided: {ambiguous} literals ({ambiguous} ambiguous lifting)" in printed


def test_evaluate_refuses_a_learned_domain_of_another_domain(reference, tmp_path, capsys):
    grippers = reference("grippers")
    learned = tmp_path / "learned-domain.pddl"
    learned.write_text((grippers.path / "domain.pddl").read_text())
    assert main(["evaluate", str(reference("storage").path), "--learned", str(learned)]) == 1
    (line,) = [x for x in capsys.readouterr().err.splitlines() if "error" in x]
    assert line.startswith(f"psalm: error: {learned}: the learned domain has no action ")
    assert not (tmp_path / "evaluation.json").exists()


def test_evaluate_keeps_another_domains_evaluation_unless_forced(reference, tmp_path, capsys):
    storage = reference("storage")
    learned = tmp_path / "learned-domain.pddl"
    learned.write_text((storage.path / "domain.pddl").read_text())
    earlier = {"domain": "grippers", "tasks": []}
    (tmp_path / "evaluation.json").write_text(json.dumps(earlier))
    assert main(["evaluate", str(storage.path), "--learned", str(learned)]) == 1
    assert "holds an evaluation of grippers, not of storage" in capsys.readouterr().err
    assert json.loads((tmp_path / "evaluation.json").read_text()) == earlier


def test_evaluate_keeps_the_evaluation_of_another_learned_file_unless_forced(reference,
                                                                             tmp_path, capsys):
    storage = reference("storage")
    learned = tmp_path / "learned-domain.pddl"
    learned.write_text((storage.path / "domain.pddl").read_text())
    earlier = {"domain": "storage", "learned_file": str(tmp_path / "other" / "learned.pddl"),
               "tasks": []}
    (tmp_path / "evaluation.json").write_text(json.dumps(earlier))
    assert main(["evaluate", str(storage.path), "--learned", str(learned)]) == 1
    assert [x for x in capsys.readouterr().err.splitlines() if "error" in x] == [
        f"psalm: error: {tmp_path / 'evaluation.json'} holds the evaluation of another learned "
        f"domain, {earlier['learned_file']}; give --out elsewhere, or --force to replace it"]
    assert json.loads((tmp_path / "evaluation.json").read_text()) == earlier
