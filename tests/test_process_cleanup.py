"""No backend process and no scratch folder outlives psalm, however it ends.

psalm runs as a subprocess with real Fast Downward and VAL (or a ``Validate`` that hangs, through
``PSALM_VAL_BINARY``), is sent SIGTERM or SIGKILL while a backend runs, and then nothing it
started may be left: processes are found by a marker in their environment (every backend
inherits it, whoever its parent is by then), folders in the private temporary directory the run
was given. After SIGKILL, the owner folder stays until the next psalm start sweeps it.
"""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest

from psalm_core import processes
from psalm_core.errors import Interrupted

MARK = "PSALM_TEST_MARK"
TIMEOUT = 90.0


def _state(entry: Path) -> str:
    """The state letter of the process of ``/proc/PID`` (``Z``: a zombie); OSError once gone."""
    return (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]


def _ended(pid: int) -> bool:
    """The process has exited (gone, or a zombie nobody has reaped yet)."""
    try:
        return _state(Path(f"/proc/{pid}")) == "Z"
    except OSError:
        return True


def _marked(mark: str) -> list[str]:
    """Command lines of the live processes whose environment carries ``mark``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if f"{MARK}={mark}".encode() not in (entry / "environ").read_bytes().split(b"\0"):
                continue
            state = _state(entry)
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if state != "Z":
            found.append(command)
    return found


def _wait_for(condition, what: str):
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.02)
    pytest.fail(f"waited {TIMEOUT:g} s for {what}")


class Psalm:
    """``python -m psalm_core.cli`` with a private temporary directory, cache and marker."""

    def __init__(self, tmp_path: Path, **env: str) -> None:
        self.tmp = tmp_path / "tmp"
        self.tmp.mkdir(exist_ok=True)
        self.mark = uuid.uuid4().hex
        self.env = {**os.environ, "TMPDIR": str(self.tmp), MARK: self.mark,
                    "PSALM_CACHE_DIR": str(tmp_path / "cache"), **env}

    def start(self, *args: str) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-m", "psalm_core.cli", *args], env=self.env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def run(self, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "psalm_core.cli", *args], env=self.env,
                              capture_output=True, text=True, timeout=TIMEOUT)

    def children(self, word: str) -> list[str]:
        return [c for c in _marked(self.mark) if word in c and "psalm_core.cli" not in c]

    def left(self) -> list[str]:
        return sorted(p.name for p in self.tmp.iterdir())

    def assert_nothing_left(self) -> None:
        _wait_for(lambda: not _marked(self.mark), "the backends to end")
        assert self.left() == []


def _counters(run_dir: Path) -> dict:
    summary = json.loads((run_dir / "summary.json").read_text())
    return {k: v for k, v in summary.items() if k != "wall_seconds"}


def _script(path: Path, text: str) -> Path:
    path.write_text(text)
    path.chmod(0o755)
    return path


def _real_validate() -> str:
    from psalm_plugins.val import default_validate_path

    return str(default_validate_path())


# The driver as it starts, its translator, its search.
FD_POINTS = {"driver": "fast-downward.py", "translator": "-m fast_downward.translate",
             "search": "/bin/downward"}


# --------------------------------------------------------------------------- SIGTERM


@pytest.mark.long
def test_sigterm_during_a_fast_downward_search_leaves_nothing_and_resumes(llmp, tmp_path):
    # paper-random plans on floortile with Fast Downward in iteration 11.
    learn = ["learn", str(llmp / "floortile"), "--config", "paper-random", "--env", "val",
             "--seed", "1", "--max-iterations", "11", "--quiet"]
    psalm = Psalm(tmp_path)
    reference = psalm.run(*learn, "--out", str(tmp_path / "whole"))
    assert reference.returncode == 4, reference.stderr
    process = psalm.start(*learn, "--out", str(tmp_path / "run"))
    # Any part of a Fast Downward call (driver, translator, search): a short search alone can
    # start and end between two looks.
    _wait_for(lambda: any(psalm.children(word) for word in FD_POINTS.values())
              or process.poll() is not None, "a Fast Downward call")
    assert process.poll() is None, "the run ended before a Fast Downward call was seen"
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=TIMEOUT)
    assert process.returncode == 128 + signal.SIGTERM, stderr
    assert "stopped by SIGTERM after iteration" in stderr and "Traceback" not in stderr
    psalm.assert_nothing_left()
    resumed = psalm.run("learn", "--resume", str(tmp_path / "run"), "--quiet")
    assert resumed.returncode == 4, resumed.stderr
    assert _counters(tmp_path / "run") == _counters(tmp_path / "whole")
    assert psalm.left() == []


@pytest.mark.long
def test_sigterm_during_validate_leaves_nothing_and_resumes(llmp, tmp_path):
    slow = _script(tmp_path / "Validate", f'#!/bin/sh\nsleep 0.1\nexec {_real_validate()} "$@"\n')
    learn = ["learn", str(llmp / "grippers"), "--env", "val", "--seed", "2", "--quiet"]
    assert Psalm(tmp_path).run(*learn, "--out", str(tmp_path / "whole")).returncode == 0
    psalm = Psalm(tmp_path, PSALM_VAL_BINARY=str(slow))
    process = psalm.start(*learn, "--out", str(tmp_path / "run"))
    _wait_for(lambda: len((tmp_path / "run" / "log.jsonl").read_text().splitlines()) >= 2
              if (tmp_path / "run" / "log.jsonl").exists() else False, "two iterations")
    _wait_for(lambda: psalm.children("sleep 0.1"), "a VAL run")
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=TIMEOUT)
    assert process.returncode == 128 + signal.SIGTERM, stderr
    psalm.assert_nothing_left()
    resumed = psalm.run("learn", "--resume", str(tmp_path / "run"), "--quiet")
    assert resumed.returncode == 0, resumed.stderr
    assert _counters(tmp_path / "run") == _counters(tmp_path / "whole")


def test_sigterm_during_an_evaluation_stops_every_task(llmp, tmp_path):
    # floortile's own domain does not solve its first tasks within the limit: both workers'
    # searches are running when the signal comes.
    folder = llmp / "floortile"
    psalm = Psalm(tmp_path)
    process = psalm.start("evaluate", str(folder), "--learned", str(folder / "domain.pddl"),
                          "--out", str(tmp_path / "eval"), "--jobs", "2", "--time-limit", "40")
    _wait_for(lambda: len(psalm.children("/bin/downward")) >= 2, "two Fast Downward searches")
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=TIMEOUT)
    assert process.returncode == 128 + signal.SIGTERM, stderr
    assert "psalm: stopped by SIGTERM" in stderr and "Traceback" not in stderr
    psalm.assert_nothing_left()
    assert not (tmp_path / "eval" / "evaluation.json").exists()
    # What a killed search printed was never taken for an answer, so never cached.
    for entry in (tmp_path / "cache" / "plans").glob("*.json"):
        outcome = json.loads(entry.read_text())
        assert outcome["status"] != "timeout" or outcome["seconds"] >= 40


# --------------------------------------------------------------------------- SIGKILL


@pytest.mark.parametrize("word", FD_POINTS.values(), ids=FD_POINTS.keys())
def test_sigkill_during_fast_downward_leaves_no_process(llmp, tmp_path, word):
    folder = llmp / "floortile"
    psalm = Psalm(tmp_path)
    process = psalm.start("evaluate", str(folder), "--learned", str(folder / "domain.pddl"),
                          "--out", str(tmp_path / "eval"), "--jobs", "2", "--time-limit", "40")
    _wait_for(lambda: psalm.children(word), f"Fast Downward's {word}")
    process.kill()
    process.communicate(timeout=TIMEOUT)
    _wait_for(lambda: not _marked(psalm.mark), "the searches to die with psalm")
    # The killed process's owner folder waits for the next start.
    (owner,) = psalm.left()
    assert owner.startswith(f"psalm-{process.pid}-")
    assert psalm.run("components").returncode == 0
    assert psalm.left() == []


def test_sigkill_during_validate_leaves_no_process(llmp, tmp_path):
    hanging = _script(tmp_path / "Validate", "#!/bin/sh\nexec sleep 300\n")
    psalm = Psalm(tmp_path, PSALM_VAL_BINARY=str(hanging))
    process = psalm.start("learn", str(llmp / "grippers"), "--env", "val", "--quiet",
                          "--out", str(tmp_path / "run"))
    _wait_for(lambda: psalm.children("sleep 300"), "a VAL run")
    process.kill()
    process.communicate(timeout=TIMEOUT)
    _wait_for(lambda: not _marked(psalm.mark), "VAL to die with psalm")
    assert len(psalm.left()) == 1
    assert psalm.run("components").returncode == 0
    assert psalm.left() == []


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGKILL])
@pytest.mark.long
def test_stopping_psalm_bench_ends_its_workers_and_their_backends(llmp, tmp_path, stop):
    # The cell learns grippers, then hangs in the evaluation's first VAL run.
    hanging = _script(tmp_path / "Validate", "#!/bin/sh\nexec sleep 300\n")
    grid = tmp_path / "grid.toml"
    grid.write_text('name = "hang"\ndomains = ["grippers"]\nconfigs = ["explore"]\n'
                    'seeds = [0]\n')
    psalm = Psalm(tmp_path, PSALM_VAL_BINARY=str(hanging))
    process = psalm.start("bench", str(grid), "--out", str(tmp_path / "bench"), "--jobs", "1",
                          "--domains-root", str(llmp), "--quiet", "--no-plots")
    _wait_for(lambda: psalm.children("sleep 300"), "a VAL run in a bench worker")
    assert any("multiprocessing" in c for c in _marked(psalm.mark))  # the worker
    process.send_signal(stop)
    _, stderr = process.communicate(timeout=TIMEOUT)
    assert process.returncode == (128 + stop if stop == signal.SIGTERM else -stop), stderr
    _wait_for(lambda: not _marked(psalm.mark), "the worker and VAL to end")
    if stop == signal.SIGKILL:  # nothing ran psalm's exit code: the next start sweeps
        assert psalm.run("components").returncode == 0
    assert psalm.left() == []


# --------------------------------------------------------------------------- VAL's limit


@pytest.mark.long
def test_a_hung_validate_is_stopped_by_the_val_time_limit(llmp, tmp_path):
    hanging = _script(tmp_path / "Validate", "#!/bin/sh\nexec sleep 300\n")
    psalm = Psalm(tmp_path, PSALM_VAL_BINARY=str(hanging))
    run = tmp_path / "run"
    result = psalm.run("learn", str(llmp / "grippers"), "--env", "val", "--quiet",
                       "--val-time-limit", "0.1", "--out", str(run))
    assert result.returncode == 3, result.stderr  # a backend kept failing
    assert f"VAL timed out after 0.1 s (inputs kept in {psalm.tmp}" in result.stderr
    assert f"(command: {hanging} -v " in result.stderr
    summary = json.loads((run / "summary.json").read_text())
    assert summary["stop_reason"] == "backend_error"
    assert summary["time_limits_hit"] == {"environment.validate": 3}
    # The resumed run has the new limit, and counts on.
    psalm.run("learn", "--resume", str(run), "--quiet", "--val-time-limit", "0.05")
    later = (run / "log.jsonl").read_text().count("VAL timed out after 0.05 s")
    assert later >= 1
    hits = json.loads((run / "summary.json").read_text())["time_limits_hit"]
    assert hits == {"environment.validate": 3 + later}
    assert not _marked(psalm.mark)
    # Only the inputs of the failed runs are left, to rerun the command on.
    assert [name.startswith("psalm-failed-val-") for name in psalm.left()] == [True] * (3 + later)


def test_evaluate_names_the_validate_command_that_hung(llmp, tmp_path):
    folder = tmp_path / "grippers"
    folder.mkdir()
    for name in ("domain.pddl", "p01.pddl", "p02.pddl"):
        (folder / name).symlink_to(llmp / "grippers" / name)
    hanging = _script(tmp_path / "Validate", "#!/bin/sh\nexec sleep 300\n")
    psalm = Psalm(tmp_path, PSALM_VAL_BINARY=str(hanging))
    result = psalm.run("evaluate", str(folder), "--learned", str(folder / "domain.pddl"),
                       "--val-time-limit", "0.1", "--out", str(tmp_path / "eval"))
    assert result.returncode == 3, result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("psalm: error:")]
    assert len(errors) == 4
    assert all("VAL timed out after 0.1 s" in line and f"(command: {hanging} -v " in line
               for line in errors)
    report = json.loads((tmp_path / "eval" / "evaluation.json").read_text())
    assert report["time_limits_hit"] == {"environment.validate": 4}
    assert report["tasks_solved_learned"] == report["tasks_solved_true"] == 0
    assert not _marked(psalm.mark)


def test_the_val_time_limit_needs_the_val_environment(llmp, tmp_path):
    result = Psalm(tmp_path).run("learn", str(llmp / "grippers"), "--val-time-limit", "5",
                                 "--out", str(tmp_path / "run"))
    assert result.returncode == 1
    assert result.stderr.splitlines()[-1].startswith(
        "psalm: error: --val-time-limit sets the val environment's limit; this run's "
        "environment is simulator (add --env val)")
    bad = Psalm(tmp_path).run("evaluate", "grippers", "--learned", "x.pddl",
                              "--val-time-limit", "0")
    assert bad.returncode == 1 and "expected a positive number of seconds" in bad.stderr


# --------------------------------------------------------------------------- in-process


def test_a_child_is_killed_with_its_group_on_the_way_out(tmp_path):
    pid_file = tmp_path / "grandchild"
    parent = subprocess.Popen(["sh", "-c", f"sleep 300 & echo $! > {pid_file}; wait"],
                              **processes.child_options())
    with pytest.raises(RuntimeError), processes.running(parent):
        _wait_for(lambda: pid_file.exists() and pid_file.read_text().strip(), "the grandchild")
        raise RuntimeError("a failure while the child runs")
    assert parent.returncode == -signal.SIGKILL
    grandchild = int(pid_file.read_text())
    _wait_for(lambda: _ended(grandchild), "its end")


def test_stop_children_interrupts_the_thread_that_waits(tmp_path):
    raised = []

    def worker() -> None:
        child = subprocess.Popen(["sleep", "300"], **processes.child_options())
        try:
            with processes.running(child):
                child.wait()
        except Interrupted as exc:
            raised.append(exc)

    thread = threading.Thread(target=worker)
    thread.start()
    _wait_for(lambda: processes.stop_children(), "the child to be listed")
    thread.join(TIMEOUT)
    assert len(raised) == 1 and "psalm is stopping" in str(raised[0])


@pytest.mark.parametrize("stop", [Interrupted(signal.SIGTERM),
                                  Interrupted(message="a backend process was ended")])
def test_an_interruption_crosses_a_process_boundary_intact(stop):
    # A bench worker sends its Interrupted back; one psalm bench could not read broke the
    # pool, which then killed the worker before it removed its scratch folder.
    copy = pickle.loads(pickle.dumps(stop))
    assert (type(copy), copy.signum, str(copy)) == (Interrupted, stop.signum, str(stop))


def test_the_sweep_removes_the_folders_of_processes_that_are_gone(tmp_path):
    code = ("import sys, time; from psalm_core import processes; "
            "print(processes.scratch_folder('fd'), flush=True); time.sleep(300)")
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    owners = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                               text=True) for _ in range(2)]
    scratch = [Path(owner.stdout.readline().strip()) for owner in owners]
    assert all(folder.is_dir() for folder in scratch)
    owners[0].kill()
    owners[0].wait()
    # A folder whose owner is creating its lock (an empty lock file) is left alone.
    starting = tmp_path / "psalm-1-abcdefgh"
    starting.mkdir()
    (starting / processes.LOCK_FILE).touch()
    assert processes.sweep(tmp_path) == [scratch[0].parent]
    assert not scratch[0].parent.exists() and scratch[1].is_dir() and starting.is_dir()
    owners[1].terminate()  # the default SIGTERM: no atexit, so the next sweep removes it
    owners[1].wait()
    assert processes.sweep(tmp_path) == [scratch[1].parent]


@pytest.mark.parametrize("kind", ["a program", "a Python script"])
def test_a_started_child_dies_with_the_process_that_started_it(kind, tmp_path):
    # processes.start asks for the death signal without a preexec_fn: under setpriv, or in
    # the guard of python_command. The starter is SIGKILLed at once; its child must not
    # live on, however far it had come.
    script = tmp_path / "sleeper.py"
    script.write_text("import time\ntime.sleep(300)\n")
    command = (repr(["sleep", "300"]) if kind == "a program"
               else f"processes.python_command({str(script)!r}, [])")
    starter = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time\nfrom psalm_core import processes\n"
         f"child = processes.start({command})\n"
         "print(child.pid, flush=True)\ntime.sleep(300)\n"],
        stdout=subprocess.PIPE, text=True)
    child = int(starter.stdout.readline())
    assert Path(f"/proc/{child}").exists()
    starter.kill()
    starter.wait(TIMEOUT)
    starter.stdout.close()
    _wait_for(lambda: _ended(child), "the child's end")


def test_a_program_whose_starter_died_before_the_death_signal_was_set_does_not_run(tmp_path):
    # The window a kill at once may hit: setpriv runs on after its parent died; the check
    # behind it then finds another parent and runs nothing.
    marker = tmp_path / "ran"
    ours = subprocess.run([*processes.orphan_check(os.getpid()), "touch", str(marker)])
    assert ours.returncode == 0 and marker.exists()
    marker.unlink()
    other = subprocess.run([*processes.orphan_check(os.getpid() + 1), "touch", str(marker)])
    assert other.returncode == 137 and not marker.exists()


def test_a_command_that_cannot_start_fails_as_popen_fails(tmp_path):
    with pytest.raises(FileNotFoundError):
        processes.start([str(tmp_path / "no-such-program")])


def test_waiting_for_a_child_returns_when_it_ends_or_at_the_timeout():
    child = processes.start(["sleep", "0.2"])
    assert processes.wait_for(child, 0.01) is False
    assert processes.wait_for(child, TIMEOUT) is True and child.returncode == 0
