"""Child processes that never outlive psalm, and scratch folders that never outlive their owner.

Backends (Fast Downward, VAL) run as subprocesses; this module is what they share so that
none is left behind, however psalm ends:

- A child starts in a session of its own (:func:`child_options`), so that its process group,
  its own children included, can be killed at once (:func:`kill_group`). While it runs it is
  listed (:func:`running`), and it is killed on every way out of that block: a normal return,
  an exception, Ctrl-C, or SIGTERM (which the CLI turns into
  :class:`~psalm_core.errors.Interrupted`). :func:`stop_children` ends the children of other
  threads too (evaluation plans several tasks at once).
- When psalm dies without running any code (SIGKILL), Linux sends each child a signal
  (``PR_SET_PDEATHSIG``), set between fork and exec. A child that starts children of its own
  must pass it on: a Python script run through :func:`python_command` kills its whole process
  group when the signal comes.
- Scratch folders (:func:`scratch_folder`) live in one folder per psalm process,
  ``$TMPDIR/psalm-<pid>-<random>``, which holds a ``lock`` file locked (``flock``) for the
  process's life. The folder is removed when the process exits; one left by a process that
  was killed is removed by :func:`sweep`, which the next psalm run calls: a lock that can be
  taken means its owner is gone, whatever became of its pid since.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import fcntl
import functools
import math
import os
import re
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import structlog

from psalm_core.errors import Interrupted

log = structlog.get_logger(__name__)

LOCK_FILE = "lock"
_OWNER_FOLDER = re.compile(r"psalm-(\d+)-[a-z0-9_]{8}")
# An owner folder without a lock file older than this is left by a process killed between
# creating the folder and its lock, and removed.
_UNLOCKED_GRACE_SECONDS = 3600.0
_PR_SET_PDEATHSIG = 1

# Runs a Python script in this process after making SIGTERM kill the process group it leads:
# the signal Linux sends when psalm dies reaches the script's own children too. It asks for
# that signal itself (argv: psalm's pid, the signal), so that psalm needs no preexec_fn.
_GUARD = """\
import os, runpy, signal, sys
def stop(signum, frame):
    if os.getpgrp() == os.getpid():
        os.killpg(0, signal.SIGKILL)
    os._exit(128 + signum)
signal.signal(signal.SIGTERM, stop)
parent, death = int(sys.argv[1]), int(sys.argv[2])
if death and sys.platform.startswith("linux"):
    import ctypes
    ctypes.CDLL(None).prctl(1, death, 0, 0, 0)
    if os.getppid() != parent:
        stop(death, None)
script = sys.argv[3]
sys.argv = sys.argv[3:]
sys.path[0] = os.path.dirname(os.path.abspath(script))
runpy.run_path(script, run_name="__main__")
"""


def _load_prctl() -> Callable[..., int] | None:
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


_prctl = _load_prctl()


def _die_with(parent: int, death_signal: int) -> Callable[[], None]:
    def setup() -> None:
        # NOTE: runs in the child between fork and exec: no locks, no imports. The signal
        # comes when the thread that started the child ends, which is after the child's end
        # here: every caller waits for its child in the thread that started it.
        _prctl(_PR_SET_PDEATHSIG, death_signal, 0, 0, 0)
        if os.getppid() != parent:  # psalm died before the line above
            os.kill(os.getpid(), signal.SIGKILL)

    return setup


def die_with_parent(parent: int, death_signal: int = signal.SIGTERM) -> None:
    """Called first thing in a worker process of psalm's (a ``psalm bench`` cell): on Linux
    ``death_signal`` comes when ``parent`` dies, and SIGTERM stops the worker as Ctrl-C would
    (:class:`~psalm_core.errors.Interrupted`), so its own backends are ended on its way out."""

    def stop(signum: int, frame: Any) -> None:
        signal.signal(signum, signal.SIG_DFL)
        raise Interrupted(signum)

    signal.signal(signal.SIGTERM, stop)
    if _prctl is not None:
        _prctl(_PR_SET_PDEATHSIG, death_signal, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the line above
        os.kill(os.getpid(), death_signal)


def child_options(death_signal: int = signal.SIGKILL) -> dict[str, Any]:
    """Keyword arguments of :class:`subprocess.Popen` for a child that psalm can always end:
    a session (and so a process group) of its own and, on Linux, ``death_signal`` when psalm
    dies. A child that starts children of its own is run through :func:`python_command` with
    ``signal.SIGTERM``."""
    options: dict[str, Any] = {"start_new_session": True}
    if _prctl is not None:
        options["preexec_fn"] = _die_with(os.getpid(), death_signal)
    return options


def python_command(script: str | os.PathLike, args: list[str],
                   death_signal: int = signal.SIGTERM) -> list[str]:
    """The command that runs the Python ``script`` with ``args`` as ``python script args``
    does, except that SIGTERM kills the script's whole process group; on Linux the script
    gets ``death_signal`` when this process dies (see :func:`start`)."""
    return [sys.executable, "-c", _GUARD, str(os.getpid()), str(int(death_signal)),
            str(script), *args]


def start(command: list[str], death_signal: int = signal.SIGKILL, **popen: Any
          ) -> subprocess.Popen:
    """:class:`subprocess.Popen` of ``command`` as a child that psalm can always end: a
    session (and so a process group) of its own and, on Linux, ``death_signal`` when psalm
    dies. A command of :func:`python_command` asks for the signal it was given itself;
    another command runs under util-linux's ``setpriv --pdeathsig`` where that is installed.

    Either way no preexec_fn is needed, and Python starts the child with vfork: a fork
    copies the page tables of all of psalm's memory, 30 ms a child for 500 MB. Without
    ``setpriv``, :func:`child_options` sets the signal between fork and exec. Under
    ``setpriv`` a shell between it and the command checks that psalm is still its parent,
    so that psalm killed before setpriv had set the signal leaves nothing running.
    ``OSError`` is raised as Popen raises it.
    """
    guarded = command[:3] == [sys.executable, "-c", _GUARD]
    if guarded or _prctl is None:
        return subprocess.Popen(command, start_new_session=True, **popen)
    setpriv = _setpriv()
    if setpriv is None or shutil.which(command[0]) is None:
        # (a command that cannot run fails here as Popen fails, not as setpriv's exit 127)
        return subprocess.Popen(command, **child_options(death_signal), **popen)
    name = signal.Signals(death_signal).name.removeprefix("SIG")
    return subprocess.Popen([setpriv, "--pdeathsig", name, "--",
                             *orphan_check(os.getpid()), *command],
                            start_new_session=True, **popen)


def orphan_check(parent: int) -> list[str]:
    """The command prefix that runs the rest of its command line only while ``parent`` is
    the process's parent (POSIX sh reads ``$PPID`` as it starts); otherwise it exits 137,
    as SIGKILL would have ended it."""
    return ["/bin/sh", "-c", 'if [ "$PPID" != "$0" ]; then exit 137; fi; exec "$@"',
            str(parent)]


@functools.cache
def _setpriv() -> str | None:
    found = shutil.which("setpriv")
    if found is None:
        return None
    try:  # an old util-linux has setpriv without --pdeathsig
        ok = subprocess.run([found, "--pdeathsig", "KILL", "--", "true"],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, timeout=10).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        ok = False
    return found if ok else None


def kill_group(process: Any) -> None:
    """SIGKILL to the process group that ``process`` leads, if it has not been reaped."""
    if process.returncode is None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(process.pid, signal.SIGKILL)


def wait_for(process: Any, timeout: float) -> bool:
    """Wait up to ``timeout`` seconds for ``process`` to end; True if it has (and is reaped).

    Where Linux gives a pidfd, the wait returns the moment the child exits: ``Popen.wait``
    with a timeout polls with sleeps of up to 50 ms, a third of a short planner call.
    """
    if process.returncode is not None:
        return True
    try:
        pidfd = os.pidfd_open(process.pid)
    except (AttributeError, OSError):  # not Linux, or an old kernel
        pidfd = None
    if pidfd is None:
        try:
            process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return False
        return True
    try:
        poller = select.poll()
        poller.register(pidfd, select.POLLIN)
        if not poller.poll(max(0, math.ceil(timeout * 1000))):
            return process.poll() is not None
    finally:
        os.close(pidfd)
    process.wait()
    return True


_live: dict[int, Any] = {}
_stopped: set[int] = set()
_live_lock = threading.Lock()


@contextlib.contextmanager
def running(process: Any) -> Iterator[None]:
    """List ``process`` (a :class:`subprocess.Popen` started with :func:`child_options`)
    while the block runs; on leaving it, kill its group and reap it unless it has ended.

    Raises :class:`~psalm_core.errors.Interrupted` on leaving when :func:`stop_children`
    killed it: what a killed backend printed is never taken for an answer.
    """
    with _live_lock:
        _live[process.pid] = process
    try:
        yield
    finally:
        with _live_lock:
            _live.pop(process.pid, None)
            stopped = process.pid in _stopped
            _stopped.discard(process.pid)
        if process.poll() is None:
            kill_group(process)
            process.wait()
    if stopped:
        raise Interrupted(message="a backend process was ended because psalm is stopping")


def stop_children() -> int:
    """Kill the group of every child listed by :func:`running`, in any thread; the thread
    that waits for it then raises :class:`~psalm_core.errors.Interrupted`. Returns how many
    were running."""
    with _live_lock:
        processes = list(_live.values())
        _stopped.update(_live)
    for process in processes:
        kill_group(process)
    return len(processes)


# ---------------------------------------------------------------------------- scratch folders


class _Owner:
    """This process's owner folders, one per temporary directory used (tests switch it)."""

    def __init__(self) -> None:
        self.pid = os.getpid()
        self.folders: dict[str, tuple[Path, int]] = {}
        self.lock = threading.Lock()


_owner = _Owner()


def _owner_folder() -> Path:
    global _owner
    if _owner.pid != os.getpid():
        # A forked child has folders of its own. NOTE: the parent's lock files it inherited
        # stay open until it exits or execs (they are close-on-exec): that only delays a sweep.
        _owner = _Owner()
    base = tempfile.gettempdir()
    owner = _owner
    with owner.lock:
        known = owner.folders.get(base)
        if known is not None and known[0].is_dir():
            return known[0]
        if known is None:
            sweep(base)
        folder = Path(tempfile.mkdtemp(prefix=f"psalm-{owner.pid}-", dir=base))
        fd = os.open(folder / LOCK_FILE, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            # NOTE: written only once locked: a sweeper that takes the lock of an empty file
            # has come between the two steps, and leaves the folder alone.
            os.write(fd, f"{owner.pid}\n".encode())
        except OSError:
            os.close(fd)
            shutil.rmtree(folder, ignore_errors=True)
            raise
        if known is not None:
            os.close(known[1])
        owner.folders[base] = (folder, fd)
        return folder


def scratch_folder(kind: str) -> Path:
    """A new, empty folder ``psalm-<kind>-<random>`` inside this process's owner folder;
    the caller removes it, and the owner folder goes at exit in any case."""
    return Path(tempfile.mkdtemp(prefix=f"psalm-{kind}-", dir=_owner_folder()))


def keep(folder: Path, kind: str) -> Path:
    """Move a scratch folder out of the owner folder, to ``$TMPDIR/psalm-failed-<kind>-*``,
    where it outlives psalm (the inputs of a failed backend call, to rerun it)."""
    target = Path(tempfile.mkdtemp(prefix=f"psalm-failed-{kind}-"))
    try:
        os.replace(folder, target)  # NOTE: replaces the empty directory mkdtemp made
    except OSError:
        target.rmdir()
        return folder
    return target


def sweep(base: str | os.PathLike | None = None) -> list[Path]:
    """Remove the owner folders in ``base`` (the temporary directory by default) whose
    process is gone; returns them."""
    base = Path(base or tempfile.gettempdir())
    own = {folder for folder, _ in _owner.folders.values()}
    removed = []
    try:
        entries = list(os.scandir(base))
    except OSError:
        return []
    for entry in entries:
        if not _OWNER_FOLDER.fullmatch(entry.name):
            continue
        path = Path(entry.path)
        try:
            if not entry.is_dir(follow_symlinks=False) or path in own:
                continue
        except OSError:
            continue
        if _abandoned(path):
            removed.append(path)
    if removed:
        log.info("scratch_swept", folders=[str(p) for p in removed])
    return removed


def _abandoned(folder: Path) -> bool:
    """Remove ``folder`` if its owner is gone; whether it did."""
    try:
        fd = os.open(folder / LOCK_FILE, os.O_RDWR | os.O_CLOEXEC)
    except FileNotFoundError:
        try:
            old = time.time() - folder.stat().st_mtime > _UNLOCKED_GRACE_SECONDS
        except OSError:
            return False
        if old:
            shutil.rmtree(folder, ignore_errors=True)
        return old
    except OSError:
        return False
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # its owner holds it (or locks do not work here: leave it)
            return False
        if not os.pread(fd, 64, 0):  # its owner is between creating and locking it
            return False
        shutil.rmtree(folder, ignore_errors=True)
        return True
    finally:
        os.close(fd)


@atexit.register
def _remove_owner_folders() -> None:
    owner = _owner
    if owner.pid != os.getpid():
        return
    for folder, fd in list(owner.folders.values()):
        shutil.rmtree(folder, ignore_errors=True)
        with contextlib.suppress(OSError):
            os.close(fd)
    owner.folders.clear()
