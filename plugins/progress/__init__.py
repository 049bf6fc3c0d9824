"""The ``progress`` observer: one status line per iteration on stderr."""

from __future__ import annotations

import sys
from typing import Any, TextIO

import attrs

from psalm_core.components import BuildContext
from psalm_core.config import check_parameters
from psalm_core.hookspecs import hookimpl


@attrs.define
class ProgressPrinter:
    """Prints iteration, resets, executed steps and literals learned; rewrites one line on a
    terminal, one line per iteration elsewhere."""

    stream: TextIO | None = attrs.field(factory=lambda: sys.stderr)
    every: int = 1
    _last_width: int = 0

    def _write(self, text: str) -> None:
        # A closed pipe (``psalm learn ... 2>&1 | head``) silences the progress lines, not
        # the run.
        if self.stream is None:
            return
        try:
            self.stream.write(text)
            self.stream.flush()
        except (BrokenPipeError, ValueError):
            self.stream = None

    def _tty(self) -> bool:
        return self.stream is not None and self.stream.isatty()

    def psalm_on_run_start(self, run: Any) -> None:
        resumed = f", resuming after iteration {run.resumed_from}" if run.resumed_from else ""
        self._write(f"learning {run.domain} from {run.task} (seed {run.seed}, "
                    f"{run.config['name']}){resumed}\n")

    def psalm_on_iteration(self, record: Any) -> None:
        if record.iteration % self.every and not record.success:
            return
        status = record.planner.get("status", "-")
        line = (f"iteration {record.iteration:4d}  resets {record.resets:4d}  "
                f"steps {record.executed_steps:5d}  literals {record.learned_literals:4d}  "
                f"planner {status}")
        if self._tty():
            self._write("\r" + line.ljust(self._last_width))
            self._last_width = len(line)
        else:
            self._write(line + "\n")

    def psalm_on_run_end(self, summary: Any) -> None:
        if self._tty():
            self._write("\n")


def build_progress(context: BuildContext, **params: Any) -> ProgressPrinter:
    check_parameters("the progress observer", params, ("every",))
    return ProgressPrinter(**params)


@hookimpl
def psalm_register_observers(register) -> None:
    register("progress", build_progress)
