"""Interrupted runs keep everything up to the last finished iteration and resume exactly."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from psalm_core.config import LearnConfig
from psalm_core.errors import ConfigError
from psalm_core.loop import Learner


class InterruptAt:
    """Observer that presses Ctrl-C after a given iteration."""

    def __init__(self, iteration: int) -> None:
        self.iteration = iteration

    def psalm_on_iteration(self, record) -> None:
        if record.iteration == self.iteration:
            raise KeyboardInterrupt


CRASHED = {"done": False}


class CrashOnce:
    """Environment wrapper that dies (not a BackendError) on its n-th execution, once."""

    def __init__(self, inner, after: int) -> None:
        self.inner, self.after, self.calls = inner, after, 0

    def execute(self, plan):
        self.calls += 1
        if self.calls == self.after and not CRASHED["done"]:
            CRASHED["done"] = True
            raise RuntimeError("simulated crash")
        return self.inner.execute(plan)


def _counters(summary):
    return (summary.success, summary.iterations, summary.resets, summary.executed_steps,
            summary.recall, summary.precision)


def _create(folder, run_dir, observers=(), environment="simulator"):
    config = LearnConfig(seed=5, max_iterations=60, observers=observers, environment=environment)
    return Learner.create(config, folder.domain.skeleton(), folder.task(3),
                          true_domain=folder.domain, run_dir=run_dir, domain_label=folder.name)


def test_interrupted_run_resumes_to_the_same_counters(reference, tmp_path):
    folder = reference("storage")
    reference_run = _create(folder, tmp_path / "whole").run()
    assert reference_run.iterations > 4
    interrupted = _create(folder, tmp_path / "cut", observers=(InterruptAt(3),))
    with pytest.raises(KeyboardInterrupt):
        interrupted.run()
    log_lines = (tmp_path / "cut" / "log.jsonl").read_text().splitlines()
    assert [json.loads(line)["iteration"] for line in log_lines] == [1, 2, 3]
    assert (tmp_path / "cut" / "learned-domain.pddl").exists()
    resumed = Learner.resume(tmp_path / "cut")
    assert resumed.state.iteration == 3
    summary = resumed.run()
    assert _counters(summary) == _counters(reference_run)
    lines = (tmp_path / "cut" / "log.jsonl").read_text().splitlines()
    assert len(lines) == summary.iterations


def test_crash_mid_iteration_resumes_from_the_last_finished_one(reference, tmp_path):
    from psalm_plugins.simulator import SimulatorEnvironment

    folder = reference("storage")
    reference_run = _create(folder, tmp_path / "whole").run()
    env = SimulatorEnvironment(folder.domain, folder.task(3))
    crashing = _create(folder, tmp_path / "crash", environment=CrashOnce(env, after=5))
    with pytest.raises(RuntimeError, match="simulated crash"):
        crashing.run()
    resumed = Learner.resume(tmp_path / "crash")
    finished_before = resumed.state.iteration
    assert finished_before >= 1
    assert len((tmp_path / "crash" / "log.jsonl").read_text().splitlines()) == finished_before
    assert _counters(resumed.run()) == _counters(reference_run)


def test_resume_of_an_empty_folder_is_a_clear_error(tmp_path):
    with pytest.raises(ConfigError, match="no run to resume"):
        Learner.resume(tmp_path)


def test_a_new_run_refuses_an_existing_run_directory(reference, tmp_path):
    folder = reference("blocksworld")
    learner = Learner.create(LearnConfig(max_iterations=1), folder.domain.skeleton(),
                             folder.task(2), true_domain=folder.domain, run_dir=tmp_path / "r")
    learner.run()
    with pytest.raises(ConfigError, match="--resume"):
        Learner.create(LearnConfig(), folder.domain.skeleton(), folder.task(2),
                       true_domain=folder.domain, run_dir=tmp_path / "r")


def test_ctrl_c_on_the_cli_then_resume(reference, tmp_path):
    out = tmp_path / "run"
    # paper-random: exploration learns tyreworld in about a second, before the signal comes.
    command = [sys.executable, "-m", "psalm_core.cli", "learn", str(reference("tyreworld").path),
               "--task", "1", "--seed", "1", "--config", "paper-random",
               "--max-iterations", "400", "--out", str(out)]
    # A shell that starts the suite in the background (nohup ... &) leaves SIGINT ignored, and
    # a Python started so never raises KeyboardInterrupt: restore the default for the child.
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 60
    while time.time() < deadline:
        log = out / "log.jsonl"
        if log.exists() and len(log.read_text().splitlines()) >= 5:
            break
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "psalm learn --resume" in stderr
    assert "Traceback" not in stderr
    done = len((out / "log.jsonl").read_text().splitlines())
    assert done >= 5
    result = subprocess.run([sys.executable, "-m", "psalm_core.cli", "learn", "--resume",
                             str(out), "--max-iterations", str(done + 3), "--quiet"],
                            capture_output=True, text=True, timeout=120,
                            env={**os.environ})
    # Three more iterations end the run at its limit, short of the goal: exit code 4.
    assert result.returncode == 4, result.stderr
    assert len((out / "log.jsonl").read_text().splitlines()) == done + 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["iterations"] == done + 3
