"""Disk caches that can never break a run.

An entry that cannot be read (missing, not JSON, a directory, a symlink loop, unreadable) is a
miss, and the next write replaces it where it can. A cache folder that cannot be written (a
file in its place, no permission, a read-only disk) turns writing to it off for the rest of
the process, with one warning; an entry that cannot be replaced (a full directory in its
place) warns once and stays a miss. Entries are written to a unique temporary file and renamed
into place, so a reader never sees half of one.
"""

from __future__ import annotations

import json
import os
import tempfile
import threading
from contextlib import suppress
from pathlib import Path
from typing import Any

import attrs
import structlog

log = structlog.get_logger(__name__)

# Folders and entries that could not be written: a folder is not tried again, and neither
# warns twice.
_unusable: set[str] = set()
_lock = threading.Lock()


@attrs.frozen
class DiskCache:
    """JSON entries in ``folder``, named by relative paths (``"ab/abcdef.json"``).

    :param label: what the cache is, for the warning (``"plan cache"``).
    """

    folder: Path = attrs.field(converter=Path)
    label: str = "cache"

    def read(self, name: str) -> Any | None:
        """The entry's JSON value, or None when there is none that can be read."""
        try:
            with open(self.folder / name, encoding="utf-8") as handle:
                return json.load(handle)
        except (OSError, ValueError):
            return None

    def write(self, name: str, value: Any) -> bool:
        """Store ``value`` (JSON) as the entry ``name``; whether it was stored."""
        if str(self.folder) in _unusable:
            return False
        path = self.folder / name
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        except OSError as exc:
            self._turn_off(exc)
            return False
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as handle:
                json.dump(value, handle)
            if path.is_dir() and not path.is_symlink():
                path.rmdir()  # an empty directory in the entry's place; a full one stays
            os.replace(tmp, path)
        except OSError as exc:
            with suppress(OSError):
                os.unlink(tmp)
            if self._first(str(path)):
                log.warning("cache_entry_not_written", cache=self.label, path=str(path),
                            error=str(exc))
            return False
        return True

    def _turn_off(self, exc: OSError) -> None:
        if self._first(str(self.folder)):
            log.warning("cache_off", cache=self.label, folder=str(self.folder), error=str(exc))

    @staticmethod
    def _first(path: str) -> bool:
        """Whether ``path`` fails for the first time in this process (one warning each)."""
        with _lock:
            if path in _unusable:
                return False
            _unusable.add(path)
            return True
