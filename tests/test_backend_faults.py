"""Backend failures inside the loop: recorded, and the run stops cleanly instead of hanging."""

from __future__ import annotations

import json
import tempfile

from psalm_core.config import ComponentSpec, LearnConfig
from psalm_core.loop import Learner


def test_missing_planner_binary_stops_the_run_cleanly(reference, tmp_path):
    folder = reference("blocksworld")
    config = LearnConfig(max_iterations=50, planner=ComponentSpec(
        "fast_downward", {"driver": str(tmp_path / "no-such-fast-downward.py")}))
    learner = Learner.create(config, folder.domain.skeleton(), folder.task(2),
                             true_domain=folder.domain, run_dir=tmp_path / "run")
    summary = learner.run()
    assert summary.stop_reason == "backend_error"
    assert summary.backend_errors == 3
    assert not summary.success
    records = [json.loads(line) for line in
               (tmp_path / "run" / "log.jsonl").read_text().splitlines()]
    # The planner answers hypotheses it can refute by itself without starting Fast Downward;
    # the first three calls that need the binary fail, and the run stops.
    assert [r["planner"]["status"] for r in records[-3:]] == ["backend_error"] * 3
    assert all(r["planner"]["status"] != "backend_error" for r in records[:-3])
    assert "no-such-fast-downward.py" in records[-1]["planner"]["error"]
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["stop_reason"] == \
        "backend_error"


def test_missing_validator_stops_the_run_cleanly(reference, tmp_path, monkeypatch):
    # The inputs of each failed VAL call are kept, here rather than in /tmp.
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    folder = reference("grippers")
    config = LearnConfig(max_iterations=50, environment=ComponentSpec(
        "val", {"binary": "/bin/false"}))
    learner = Learner.create(config, folder.domain.skeleton(), folder.task(2),
                             true_domain=folder.domain, run_dir=tmp_path / "run")
    summary = learner.run()
    assert summary.stop_reason == "backend_error"
    assert summary.executed_steps == 0
    error = json.loads((tmp_path / "run" / "log.jsonl").read_text().splitlines()[-1])
    assert "/bin/false" in error["planner"]["error"]
    assert len(list(tmp_path.glob("psalm-failed-val-*"))) == 3
