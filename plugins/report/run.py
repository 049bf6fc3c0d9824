"""A run directory read back for the report: the log, the state, the summary, the evaluation.

Everything that can be wrong with a directory (missing, a truncated log line, a state pickled
by plugins that are not installed) becomes one :class:`ConfigError` naming the file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import attrs

from psalm_core.components import KeepsByThreshold
from psalm_core.errors import ConfigError
from psalm_core.loop import LOG_FILE, STATE_FILE, SUMMARY_FILE, Learner, RunState, load_state
from psalm_core.types import Domain

EVALUATION_FILE = "evaluation.json"
REPORT_FILE = "report.html"
# The threshold of a memory that has none (the settled one): only certain literals count.
CERTAIN = 1.0


@attrs.frozen
class RunData:
    """What the report shows, read once from a run directory."""

    path: Path
    records: tuple[dict, ...]
    state: RunState
    summary: dict
    finished: bool  # summary.json exists: the run stopped, and not by an interruption
    evaluation: dict | None

    @property
    def learned_domain(self) -> Domain:
        return self.state.skeleton.with_semantics(self.state.components.memory.final())

    @property
    def true_domain(self) -> Domain | None:
        return self.state.true_domain

    @property
    def threshold(self) -> float:
        """The belief at or above which a literal is in the learned domain."""
        memory = self.state.components.memory
        return memory.belief_threshold() if isinstance(memory, KeepsByThreshold) else CERTAIN

    def final_literals(self) -> set[tuple[str, str, str]]:
        """``(action, kind, literal)`` of every literal in the learned domain."""
        semantics = self.state.components.memory.final()
        return {(action, kind, str(literal)) for action in semantics
                for kind, literals in (("pre", semantics[action].preconditions),
                                       ("eff", semantics[action].effects))
                for literal in literals}


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read {path}: {exc}") from exc


def _read_log(path: Path) -> tuple[dict, ...]:
    records = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
            record["iteration"], record["executions"], record["beliefs"]
        except (ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"{path}:{number}: not an iteration record ({exc})") from exc
        records.append(record)
    return tuple(records)


def load_run(run_dir: str | Path) -> RunData:
    """Read ``run_dir``; raise ConfigError when it is not a readable run directory."""
    path = Path(run_dir)
    if not path.is_dir():
        raise ConfigError(f"{path} is not a run directory (it does not exist)")
    for name in (LOG_FILE, STATE_FILE):
        if not (path / name).is_file():
            raise ConfigError(f"{path} is not a run directory (no {name}); make one with "
                              "psalm learn DOMAIN --out DIR")
    records = _read_log(path / LOG_FILE)
    state = load_state(path, "to report")
    finished = (path / SUMMARY_FILE).is_file()
    # An unfinished run has no summary.json yet; the state gives the same measures so far.
    summary = (_read_json(path / SUMMARY_FILE) if finished
               else Learner(state=state).summary().to_json())
    evaluation = (_read_json(path / EVALUATION_FILE) if (path / EVALUATION_FILE).is_file()
                  else None)
    return RunData(path=path, records=records, state=state, summary=summary, finished=finished,
                   evaluation=evaluation)
