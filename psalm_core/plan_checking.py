"""Which plan steps an environment accepts: well-typed ground actions of the domain.

Both environments check every step before they execute anything, so a malformed plan fails the
same way in process and under VAL. VAL itself is no judge here: it segfaults on a wrong arity,
exits 255 on an unknown object, exits 0 with "Bad plan description!" on an unknown action or a
wrong type, and silently drops a plan line without parentheses.
"""

from __future__ import annotations

from collections.abc import Iterable

import attrs

from psalm_core.errors import InvalidPlanError
from psalm_core.types import ActionSchema, Domain, GroundAction, Task


@attrs.define
class PlanChecker:
    """Checks plan steps against the domain's action signatures and the task's objects."""

    domain: Domain
    task: Task
    _schemas: dict[str, ActionSchema] = attrs.field(init=False)
    _types: dict[str, str] = attrs.field(init=False)

    def __attrs_post_init__(self) -> None:
        self._schemas = {schema.name: schema for schema in self.domain.actions}
        self._types = {item.name: item.type
                       for item in (*self.domain.constants, *self.task.objects)}

    def problem(self, action: object) -> str | None:
        """Why ``action`` cannot be executed in this task, or None when it is well typed."""
        if not isinstance(action, GroundAction):
            return f"expected a GroundAction, got {type(action).__name__}"
        schema = self._schemas.get(action.name)
        if schema is None:
            known = ", ".join(sorted(self._schemas)) or "none"
            return f"unknown action {action.name!r}; the domain's actions are: {known}"
        if len(action.args) != len(schema.parameters):
            return (f"{action.name} takes {len(schema.parameters)} argument(s) "
                    f"{schema.signature()}, got {len(action.args)}")
        for position, (param, arg) in enumerate(zip(schema.parameters, action.args, strict=True),
                                                 start=1):
            arg_type = self._types.get(arg)
            if arg_type is None:
                return f"unknown object {arg!r} (argument {position})"
            if not self.domain.is_subtype(arg_type, param.type):
                return (f"argument {position} {arg!r} is of type {arg_type}, but {param.name} "
                        f"of {action.name} needs type {param.type}")
        return None

    def check(self, plan: Iterable[object]) -> tuple[GroundAction, ...]:
        """The plan as a tuple; raises :class:`InvalidPlanError` at the first bad step."""
        steps = tuple(plan)
        for step, action in enumerate(steps):
            reason = self.problem(action)
            if reason is not None:
                raise InvalidPlanError(step, action, reason)
        return steps
