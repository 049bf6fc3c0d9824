"""Domains on disk: a folder with ``domain.pddl`` and task files ``pNN.pddl``.

A name that is not a folder is looked up among the registered (bundled) domains.
"""

from __future__ import annotations

import functools
import re
from pathlib import Path

from attrs import field, frozen

from psalm_core.errors import ConfigError, UnknownComponentError
from psalm_core.pddl_io import adopt_constant_types, load_domain, parse_task, read_text
from psalm_core.registry import Registry, default_registry
from psalm_core.types import Domain, Task

# The task each domain is learned from in the paper (appendix A.1); 1 for any other domain.
PAPER_TRAINING_TASK = {"barman": 1, "blocksworld": 2, "floortile": 1, "grippers": 2,
                       "storage": 3, "termes": 1, "tyreworld": 1}

def find_reference_set(start: str | Path) -> Path | None:
    """The LLM+P benchmark set in ``shared/benchmarks/llmp`` beside ``start`` or one of its
    parents (where the project's checkout and CI keep it), or None."""
    for parent in Path(start).resolve().parents:
        candidate = parent / "shared" / "benchmarks" / "llmp"
        if candidate.is_dir():
            return candidate
    return None


_TASK_FILE = re.compile(r"^p(\d+)\.pddl$")


@frozen
class DomainFolder:
    """A domain with its tasks, loaded lazily and normalised once.

    Constants that the domain's actions use but never declare (tyreworld's) take their types
    from the first task read: the one asked for, or the first task file when the domain is
    asked for first. No other task file is read before it is asked for.
    """

    name: str
    path: Path
    parsed: Domain  # as the domain file reads, constants it never declares typed object
    task_files: tuple[Path, ...]
    bundled: bool = False
    _typed: list[Domain] = field(factory=list, init=False, eq=False, repr=False)

    @property
    def domain(self) -> Domain:
        if not self._typed:
            if self.parsed.inferred_constants and self.task_files:
                self._adopt(read_text(self.task_files[0]), self.task_files[0])
            else:
                self._typed.append(self.parsed)
        return self._typed[0]

    def _adopt(self, text: str, path: Path) -> None:
        self._typed.append(adopt_constant_types(self.parsed, text, file=str(path)))

    @property
    def training_task(self) -> int:
        return 1 if self.bundled else PAPER_TRAINING_TASK.get(self.name, 1)

    def task_path(self, ref: str | int | Path) -> Path:
        if isinstance(ref, int) or (isinstance(ref, str) and ref.isdigit()):
            number = int(ref)
            if not 1 <= number <= len(self.task_files):
                raise ConfigError(f"task {number} does not exist in {self.path}; it has tasks "
                                  f"1 to {len(self.task_files)}")
            return self.task_files[number - 1]
        path = Path(ref)
        if not path.exists():
            raise ConfigError(f"task file {path} does not exist")
        return path

    def task(self, ref: str | int | Path) -> Task:
        return self._load(self.task_path(ref))

    def tasks(self) -> list[Task]:
        return [self._load(path) for path in self.task_files]

    def _load(self, path: Path) -> Task:
        text = read_text(path)
        if not self._typed and self.parsed.inferred_constants:
            self._adopt(text, path)
        return parse_task(text, self.domain, file=str(path))


def _task_files(folder: Path) -> tuple[Path, ...]:
    found = []
    for path in folder.iterdir():
        match = _TASK_FILE.match(path.name)
        if match:
            found.append((int(match.group(1)), path))
    return tuple(path for _, path in sorted(found))


def load_domain_folder(path: str | Path, name: str | None = None,
                       bundled: bool = False) -> DomainFolder:
    folder = Path(path)
    domain_file = folder / "domain.pddl"
    if not domain_file.exists():
        raise ConfigError(f"{folder} has no domain.pddl")
    return DomainFolder(name=name or folder.name, path=folder,
                        parsed=load_domain(domain_file), task_files=_task_files(folder),
                        bundled=bundled)


def bundled_domains(registry: Registry | None = None) -> dict[str, Path]:
    registry = registry or default_registry()[1]
    found = {}
    for name in registry.names("domain"):
        location = registry.factories["domain"][name]
        found[name] = Path(location() if callable(location) else location)
    return found


@functools.lru_cache(maxsize=32)
def _cached_folder(path: str, name: str, bundled: bool) -> DomainFolder:
    return load_domain_folder(path, name, bundled)


def open_domain(ref: str | Path, registry: Registry | None = None) -> DomainFolder:
    """A folder path, or the name of a bundled domain."""
    path = Path(ref)
    if path.is_dir():
        return _cached_folder(str(path.resolve()), path.resolve().name, False)
    known = bundled_domains(registry)
    if str(ref) in known:
        return _cached_folder(str(known[str(ref)]), str(ref), True)
    if path.exists():
        raise ConfigError(f"{ref}: expected a folder with domain.pddl and pNN.pddl, or the "
                          f"name of a bundled domain; this is a file")
    if len(path.parts) > 1 or str(ref).startswith("."):
        raise ConfigError(f"{ref}: no such folder")
    raise UnknownComponentError("domain", str(ref), known)
