"""Continual learning: a run starts from an earlier run's memory and learns from another task."""

from __future__ import annotations

import json

import pytest

from psalm_core.cli import main
from psalm_core.config import named_config
from psalm_core.errors import ConfigError
from psalm_core.loop import Learner
from psalm_core.problems import open_domain


def _summary(run_dir) -> dict:
    return json.loads((run_dir / "summary.json").read_text())


@pytest.mark.long
def test_storage_one_two_three_through_the_cli(tmp_path, capsys):
    stages = []
    for task in (1, 2, 3):
        out = tmp_path / f"t{task}"
        args = ["learn", "storage", "--task", str(task), "--quiet", "--out", str(out)]
        if stages:
            args += ["--continue-from", str(stages[-1])]
        assert main(args) == 0
        stages.append(out)
    first, second, third = (_summary(path) for path in stages)
    assert first["continued_from"] == "" and second["continued_from"] == str(stages[0])
    assert first["recall"] <= second["recall"] <= third["recall"]
    assert third["learned_literals"] >= first["learned_literals"]
    # the second stage starts knowing what the first one learned
    log = (stages[1] / "log.jsonl").read_text().splitlines()
    assert json.loads(log[0])["learned_literals"] >= first["learned_literals"]
    # the continuing run keeps the earlier run's configuration
    assert second["config"] == first["config"] == "explore"  # the default
    capsys.readouterr()


def test_continuing_from_a_run_leaves_that_run_unchanged(tmp_path):
    folder = open_domain("grippers")
    config = named_config("paper-random")
    first = Learner.create(config, folder.domain.skeleton(), folder.task(1),
                           true_domain=folder.domain, run_dir=tmp_path / "a")
    first.run()
    saved = (tmp_path / "a" / "state.pkl").read_bytes()
    second = Learner.create(config, folder.domain.skeleton(), folder.task(2),
                            true_domain=folder.domain, run_dir=tmp_path / "b",
                            continue_from=tmp_path / "a")
    second.run()
    assert (tmp_path / "a" / "state.pkl").read_bytes() == saved
    assert second.state.continued_from == str(tmp_path / "a")


def test_a_different_memory_or_domain_is_refused(tmp_path, capsys):
    folder = open_domain("grippers")
    Learner.create(named_config("paper-random").evolve(max_iterations=2),
                   folder.domain.skeleton(), folder.task(1), true_domain=folder.domain,
                   run_dir=tmp_path / "a").run()
    with pytest.raises(ConfigError, match="same memory"):
        Learner.create(named_config("explore"), folder.domain.skeleton(), folder.task(2),
                       true_domain=folder.domain, run_dir=tmp_path / "b",
                       continue_from=tmp_path / "a")
    assert main(["learn", "blocksworld", "--quiet", "--out", str(tmp_path / "c"),
                 "--continue-from", str(tmp_path / "a")]) == 1
    assert "cannot be continued on" in capsys.readouterr().err
    assert main(["learn", "grippers", "--quiet", "--out", str(tmp_path / "d"),
                 "--continue-from", str(tmp_path / "nothing")]) == 1
    assert "holds no run to continue from" in capsys.readouterr().err


@pytest.mark.litellm
def test_a_continuing_llm_run_keeps_its_configuration_and_counts_its_own_calls(tmp_path,
                                                                                capsys):
    from psalm_plugins.llm.testing import OracleModel, script_provider

    folder = open_domain("grippers")
    flags = ["--llm", "psalm-script/oracle", "--llm-cache", "off", "--quiet"]
    first_oracle = OracleModel(folder.domain, folder.task(1))
    with script_provider({"oracle": first_oracle}):
        assert main(["learn", "grippers", "--task", "1", "--config", "llm-no-llm-asg",
                     "--seed", "3", "--out", str(tmp_path / "a"), *flags]) == 0
    spent = {p.name: p.read_bytes() for p in (tmp_path / "a").iterdir() if p.is_file()}
    second_oracle = OracleModel(folder.domain, folder.task(2))
    with script_provider({"oracle": second_oracle}):
        assert main(["learn", "grippers", "--task", "2", "--continue-from",
                     str(tmp_path / "a"), "--out", str(tmp_path / "b"), *flags]) == 0
    second = _summary(tmp_path / "b")
    assert second["config"] == "llm-no-llm-asg" and second["seed"] == 3
    assert second["llm_calls"] == sum(second_oracle.answered.values()) > 0
    assert {p.name: p.read_bytes() for p in (tmp_path / "a").iterdir() if p.is_file()} \
        == spent
    capsys.readouterr()
