"""Run directories nobody can hijack: signed states, a lock on --out, unique temporary names."""

from __future__ import annotations

import json
import os
import pickle
import shutil
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from psalm_core.cli import main
from psalm_core.config import LearnConfig
from psalm_core.errors import ConfigError
from psalm_core.loop import LOG_FILE, STATE_FILE, Learner, load_state
from psalm_core.problems import open_domain
from psalm_core.run_files import (
    KEY_ENV,
    STATE_MAGIC,
    UntrustedStateError,
    dump_state,
    key_path,
    load_state_bytes,
)


class _RunsAShellCommand:
    """Unpickling this runs ``touch MARKER``: what a crafted state file would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    run_dir = tmp_path_factory.mktemp("signed") / "grippers"
    folder = open_domain("grippers")
    Learner.create(LearnConfig(seed=0, max_iterations=3), folder.domain.skeleton(),
                   folder.task(1), true_domain=folder.domain, run_dir=run_dir,
                   domain_label="grippers").run()
    return run_dir


def _copy(run_dir: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy)
    (copy / ".lock").unlink(missing_ok=True)
    return copy


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("psalm: error: "), err
    return err[0]


CRAFTED = {
    "unsigned pickle": lambda payload: payload,
    "signed with another key": lambda payload: b"%s 1 %s\n" % (STATE_MAGIC, b"0" * 64) + payload,
}


@pytest.mark.parametrize("form", sorted(CRAFTED))
@pytest.mark.parametrize("command", ["resume", "continue-from", "report"])
def test_a_crafted_state_file_runs_nothing(finished_run, tmp_path, capsys, form, command):
    run_dir = _copy(finished_run, tmp_path)
    marker = tmp_path / "hijacked"
    (run_dir / STATE_FILE).write_bytes(CRAFTED[form](pickle.dumps(_RunsAShellCommand(marker))))
    argv = {"resume": ["learn", "--resume", str(run_dir)],
            "continue-from": ["learn", "grippers", "--task", "2", "--continue-from",
                              str(run_dir), "--out", str(tmp_path / "next")],
            "report": ["report", str(run_dir)]}[command]
    assert main(argv) == 1
    line = _one_error_line(capsys)
    assert "it is not loaded, since loading a run state can run code" in line
    assert f"psalm trust {run_dir}" in line
    assert not marker.exists()


def test_an_altered_state_is_refused_and_the_original_loads(finished_run, tmp_path):
    run_dir = _copy(finished_run, tmp_path)
    data = (run_dir / STATE_FILE).read_bytes()
    header, _, payload = data.partition(b"\n")
    flipped = bytes([payload[-2] ^ 1])
    (run_dir / STATE_FILE).write_bytes(header + b"\n" + payload[:-2] + flipped + payload[-1:])
    with pytest.raises(UntrustedStateError, match="altered"):
        load_state(run_dir, "to resume")
    (run_dir / STATE_FILE).write_bytes(data)
    assert load_state(run_dir, "to resume").iteration == 3


def test_another_users_key_refuses_the_state_until_trusted(finished_run, tmp_path, capsys,
                                                           monkeypatch):
    run_dir = _copy(finished_run, tmp_path)
    monkeypatch.setenv(KEY_ENV, "a-key-of-another-machine-" + "x" * 40)
    assert main(["learn", "--resume", str(run_dir), "--max-iterations", "4"]) == 1
    assert "not signed with your state key" in _one_error_line(capsys)
    assert main(["trust", str(run_dir)]) == 0
    assert "is now signed with your key" in capsys.readouterr().out
    assert main(["trust", str(run_dir)]) == 0
    assert "was signed with your key" in capsys.readouterr().out
    code = main(["learn", "--resume", str(run_dir), "--max-iterations", "4", "--quiet"])
    assert code in (0, 2, 4)
    assert json.loads((run_dir / "summary.json").read_text())["iterations"] == 4


def test_a_state_of_an_older_psalm_is_refused_with_the_way_out(finished_run, tmp_path, capsys):
    run_dir = _copy(finished_run, tmp_path)
    payload = (run_dir / STATE_FILE).read_bytes().partition(b"\n")[2]
    (run_dir / STATE_FILE).write_bytes(payload)  # the unsigned pickle older versions wrote
    assert main(["report", str(run_dir)]) == 1
    assert "written by an older psalm, without a signature" in _one_error_line(capsys)
    assert main(["trust", str(run_dir)]) == 0
    assert load_state(run_dir, "to read").iteration == 3


def test_other_state_formats_and_damaged_headers_are_named(tmp_path):
    path = tmp_path / STATE_FILE
    for data, expected in ((b"PSALM-STATE 7 abc\n", "has state format 7; this psalm reads "
                                                    "format 1"),
                           (b"PSALM-STATE x\n", "damaged state header"),
                           (b"hello", "is not a psalm run state")):
        with pytest.raises(ConfigError, match=expected):
            load_state_bytes(data, path)


def test_the_key_is_made_once_and_only_its_owner_can_read_it(monkeypatch, tmp_path):
    monkeypatch.delenv(KEY_ENV, raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    first = dump_state({"a": 1})
    path = key_path()
    assert path == tmp_path / "config" / "psalm" / "state-key"
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert load_state_bytes(dump_state({"a": 1}), path) == {"a": 1}
    assert first == dump_state({"a": 1})  # the same key, not a new one
    path.write_text("short\n")
    with pytest.raises(ConfigError, match="too short"):
        dump_state({"a": 1})


MAKE_KEY = textwrap.dedent("""
    import sys, time
    from psalm_core.run_files import state_key
    start = float(sys.argv[1])
    while time.time() < start:
        pass
    print(state_key().decode(), flush=True)
""")


def test_processes_that_make_the_key_at_once_all_read_the_same_whole_key(monkeypatch,
                                                                          tmp_path):
    monkeypatch.delenv(KEY_ENV, raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    start = time.time() + 2.0
    racers = [subprocess.Popen([sys.executable, "-c", MAKE_KEY, str(start)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
              for _ in range(6)]
    outputs = [racer.communicate(timeout=60) for racer in racers]
    assert [err.strip().splitlines()[-1:] for _, err in outputs] == [[]] * 6
    keys = {out.strip() for out, _ in outputs}
    assert len(keys) == 1 and len(keys.pop()) == 64
    assert [p.name for p in key_path().parent.iterdir()] == ["state-key"]


HOLD_LOCK = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from psalm_core.run_files import lock_run_dir
    lock_run_dir(Path(sys.argv[1]))
    print("locked", flush=True)
    time.sleep(60)
""")


@pytest.fixture
def locked_elsewhere(tmp_path):
    """A folder whose lock another process holds; yields (folder, pid)."""
    run_dir = tmp_path / "busy"
    run_dir.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(run_dir)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        yield run_dir, holder.pid
    finally:
        holder.kill()
        holder.wait()


def test_a_folder_another_run_uses_is_refused_for_a_new_run(locked_elsewhere, capsys):
    run_dir, pid = locked_elsewhere
    assert main(["learn", "grippers", "--out", str(run_dir), "--quiet"]) == 1
    assert f"is in use by another psalm run (pid {pid})" in _one_error_line(capsys)
    assert sorted(p.name for p in run_dir.iterdir()) == [".lock"]


def test_a_concurrent_resume_is_refused_and_touches_nothing(finished_run, tmp_path, capsys):
    run_dir = _copy(finished_run, tmp_path)
    before = {p.name: p.read_bytes() for p in run_dir.iterdir() if p.is_file()}
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(run_dir)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert main(["learn", "--resume", str(run_dir), "--max-iterations", "9"]) == 1
        assert f"(pid {holder.pid})" in _one_error_line(capsys)
    finally:
        holder.kill()
        holder.wait()
    after = {p.name: p.read_bytes() for p in run_dir.iterdir() if p.is_file()}
    assert {k: v for k, v in after.items() if k != ".lock"} == {
        k: v for k, v in before.items() if k != ".lock"}
    # The holder is gone, and its lock with it.
    assert main(["learn", "--resume", str(run_dir), "--max-iterations", "4", "--quiet"]) in (
        0, 2, 4)


def test_two_runs_started_on_one_folder_one_learns_the_other_is_refused(tmp_path):
    run_dir = tmp_path / "shared"
    command = [sys.executable, "-m", "psalm_core.cli", "learn", "grippers", "--out",
               str(run_dir), "--quiet", "--max-iterations", "5"]
    runs = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True) for _ in range(2)]
    results = [(run.wait(timeout=300), run.stderr.read()) for run in runs]
    for run in runs:
        run.stdout.close()
        run.stderr.close()
    refused = [err for code, err in results if code == 1]
    assert len(refused) == 1, results
    assert ("is in use by another psalm run" in refused[0]
            or "already holds a run" in refused[0])
    iterations = [json.loads(line)["iteration"]
                  for line in (run_dir / LOG_FILE).read_text().splitlines()]
    assert iterations == list(range(1, len(iterations) + 1))
    assert json.loads((run_dir / "summary.json").read_text())["iterations"] == len(iterations)


def test_a_run_leaves_no_temporary_files(finished_run):
    assert not [p.name for p in finished_run.iterdir() if p.name.endswith(".tmp")]


def test_a_run_directory_that_cannot_be_written_is_one_line(tmp_path, capsys):
    blocked = tmp_path / "blocked"
    blocked.mkdir()
    (blocked / ".lock").mkdir()  # where the lock file goes (root may write anywhere else)
    assert main(["learn", "grippers", "--out", str(blocked), "--quiet"]) == 1
    assert "cannot write in the run directory" in _one_error_line(capsys)
