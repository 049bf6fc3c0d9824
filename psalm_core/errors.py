"""One error hierarchy for psalm; the CLI turns each into a single line and exit code 1.

:class:`Interrupted` stands apart: it is a request to stop, not an error.
"""

from __future__ import annotations

import signal
from collections.abc import Iterable


class PsalmError(Exception):
    """Base of every error psalm raises on purpose."""


class ConfigError(PsalmError):
    """A configuration names something impossible or inconsistent."""


class PddlError(PsalmError):
    """Malformed or unsupported PDDL, located by file, line and column."""

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 column: int | None = None) -> None:
        self.message = message
        self.file = file
        self.line = line
        self.column = column
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = self.file or "<pddl>"
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        return f"{where}: {self.message}"


class UnknownComponentError(PsalmError):
    """A component or domain name that nothing registered."""

    def __init__(self, kind: str, name: str, known: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.known = sorted(known)
        listing = ", ".join(self.known) or "none"
        super().__init__(f"unknown {kind} {name!r}; known: {listing}")


class InvalidPlanError(PsalmError):
    """A plan step that is not a well-typed ground action of the domain and task."""

    def __init__(self, step: int, action: object, reason: str) -> None:
        self.step = step
        self.action = action
        self.reason = reason
        super().__init__(f"plan step {step} {action}: {reason}")


class BudgetExhaustedError(PsalmError):
    """A per-run budget (LLM calls, dollars) is used up; the run stops with its state saved."""


class BackendError(PsalmError):
    """An external backend (planner, validator, LLM) failed.

    Carries the command, its exit code and the tail of its output so the user can rerun it.
    """

    def __init__(self, message: str, *, command: Iterable[str] | None = None,
                 returncode: int | None = None, output: str = "") -> None:
        self.message = message
        self.command = tuple(command or ())
        self.returncode = returncode
        self.output = output
        super().__init__(self.__str__())

    def __str__(self) -> str:
        text = self.message
        if self.command:
            text += f" (command: {' '.join(self.command)}"
            if self.returncode is not None:
                text += f", exit code {self.returncode}"
            text += ")"
        tail = self.output.strip().splitlines()[-5:]
        if tail:
            text += "; output tail: " + " | ".join(line.strip() for line in tail)
        return text


class BackendUnavailableError(BackendError):
    """A backend is not installed or cannot start at all."""


class BackendUnusableError(BackendUnavailableError):
    """A backend that cannot serve this run as configured: retrying cannot help, so the loop
    stops the run at once (an LLM provider that rejects the key or has none, forbids or does
    not know the model, or has not answered a single request of the run)."""


class Interrupted(KeyboardInterrupt):
    """psalm is asked to stop: SIGTERM or SIGHUP (the CLI raises this for them), or a backend
    process ended because psalm is stopping. It is handled as Ctrl-C is, and is no
    :class:`PsalmError`: nothing catches it as a failure of the run."""

    def __init__(self, signum: int = signal.SIGINT, message: str = "") -> None:
        self.signum = signum
        self.message = message
        super().__init__(message or f"received {signal.Signals(signum).name}")

    def __reduce__(self) -> tuple:
        # A bench worker sends it back to psalm bench, which must read it.
        return type(self), (self.signum, self.message)
