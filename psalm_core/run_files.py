"""What keeps a run directory safe: a signed state file, atomic writes and a lock.

The run state holds every component, a third-party plugin's too, so it is saved with pickle;
loading a pickle can run code. A state file is therefore signed with a key that only this
user can read (HMAC-SHA256), and its signature is checked before a byte of it is unpickled:
a file crafted by someone else, or altered, is refused. The key is ``$PSALM_STATE_KEY`` when
set, else 32 random bytes in ``$XDG_CONFIG_HOME/psalm/state-key`` (``~/.config/psalm``),
created on first use with mode 0600. A run copied from another machine is refused until its
owner re-signs it with ``psalm trust DIR``.

A run directory is locked (``flock`` on ``DIR/.lock``) while a learner works in it, so a
second ``psalm learn --out DIR`` or ``--resume DIR`` is refused instead of interleaving its
writes. The lock goes with the process, however it ends.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import hmac
import os
import pickle
import secrets
import tempfile
from pathlib import Path
from typing import Any

from psalm_core.errors import ConfigError

STATE_MAGIC = b"PSALM-STATE"
STATE_FORMAT = 1
KEY_ENV = "PSALM_STATE_KEY"
LOCK_FILE = ".lock"


class UntrustedStateError(ConfigError):
    """A state file whose signature is missing or does not match this user's key."""


def key_path() -> Path:
    base = os.environ.get("XDG_CONFIG_HOME") or os.path.expanduser("~/.config")
    return Path(base) / "psalm" / "state-key"


def state_key() -> bytes:
    """This user's signing key (created on first use)."""
    given = os.environ.get(KEY_ENV)
    if given:
        return given.encode()
    path = key_path()
    try:
        return _read_key(path)
    except FileNotFoundError:
        pass
    path.parent.mkdir(parents=True, exist_ok=True)
    # Written whole under a private name, then linked into place: a process racing this one
    # sees either no key or all of it, never a half-written file.
    draft = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}")
    try:
        fd = os.open(draft, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as handle:
            handle.write(secrets.token_hex(32) + "\n")
        with contextlib.suppress(FileExistsError):  # another psalm process made it first
            os.link(draft, path)
    except OSError as exc:
        raise ConfigError(f"cannot create the state key {path}: {exc.strerror}; set "
                          f"{KEY_ENV} instead") from exc
    finally:
        draft.unlink(missing_ok=True)
    return _read_key(path)


def _read_key(path: Path) -> bytes:
    try:
        key = path.read_text().strip()
    except FileNotFoundError:
        raise
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read the state key {path}: {exc}; set {KEY_ENV} "
                          "instead") from exc
    if len(key) < 32:
        raise ConfigError(f"the state key {path} is too short (truncated?); delete it to "
                          f"make a new one (runs signed with it are then refused)")
    return key.encode()


def _signature(payload: bytes) -> str:
    return hmac.new(state_key(), payload, hashlib.sha256).hexdigest()


def _signed(payload: bytes) -> bytes:
    """``payload`` behind a header with the format and its signature."""
    return b"%s %d %s\n" % (STATE_MAGIC, STATE_FORMAT, _signature(payload).encode()) + payload


def dump_state(state: Any) -> bytes:
    """``state`` pickled and signed."""
    return _signed(pickle.dumps(state))


def load_state_bytes(data: bytes, path: Path) -> Any:
    """The object in a state file's ``data``, unpickled only once its signature checks out."""
    payload = _verified_payload(data, path)
    return pickle.loads(payload)


def _verified_payload(data: bytes, path: Path) -> bytes:
    header, _, payload = data.partition(b"\n")
    fields = header.split(b" ")
    if fields[0] != STATE_MAGIC:
        if data[:1] == b"\x80":
            raise UntrustedStateError(
                f"{path} was written by an older psalm, without a signature; it is not "
                "loaded, since loading a run state can run code. If you trust where it came "
                f"from: psalm trust {path.parent}")
        raise ConfigError(f"{path} is not a psalm run state")
    if len(fields) != 3 or not fields[1].isdigit():
        raise ConfigError(f"{path}: damaged state header")
    if int(fields[1]) != STATE_FORMAT:
        raise ConfigError(f"{path} has state format {int(fields[1])}; this psalm reads format "
                          f"{STATE_FORMAT} (use the psalm version that wrote it)")
    if not hmac.compare_digest(fields[2].decode("ascii", "replace"), _signature(payload)):
        raise UntrustedStateError(
            f"{path} is not signed with your state key (written on another machine or by "
            "another user, or altered); it is not loaded, since loading a run state can run "
            f"code. If you trust where it came from: psalm trust {path.parent}")
    return payload


def trust_state(path: Path) -> bool:
    """Sign the state file at ``path`` with this user's key, without loading it; False when
    it was signed already."""
    data = path.read_bytes()
    try:
        _verified_payload(data, path)
        return False
    except UntrustedStateError:
        pass
    payload = data.partition(b"\n")[2] if data.startswith(STATE_MAGIC) else data
    write_atomic(path, _signed(payload))
    return True


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a uniquely named temporary file in its folder."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# Locks this process holds, by folder: a learner that resumes a run its own process started
# (a test, a notebook) takes the lock over instead of being refused.
_held: dict[str, Any] = {}


def lock_run_dir(run_dir: Path) -> None:
    """Hold ``run_dir``'s lock, or raise ConfigError naming the process that holds it."""
    key = os.path.realpath(run_dir)
    if key in _held:
        return
    try:
        handle = open(run_dir / LOCK_FILE, "a+")  # noqa: SIM115 - held until released
    except OSError as exc:
        raise ConfigError(f"cannot write in the run directory {run_dir}: "
                          f"{exc.strerror}") from exc
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        owner = handle.read().strip() or "another process"
        handle.close()
        raise ConfigError(f"{run_dir} is in use by another psalm run (pid {owner}); wait for "
                          "it to end, or choose another --out") from None
    handle.seek(0)
    handle.truncate()
    handle.write(f"{os.getpid()}\n")
    handle.flush()
    _held[key] = handle


def unlock_run_dir(run_dir: Path) -> None:
    handle = _held.pop(os.path.realpath(run_dir), None)
    if handle is not None:
        handle.close()
