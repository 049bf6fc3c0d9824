"""Prompts: template files rendered with the domain, the task, the beliefs and the feedback.

Templates are ``string.Template`` files (``$name`` placeholders) in ``prompts/``. A user
overrides them with ``prompt_dir`` (a folder holding any of the files under the same names) or
``prompts={"trajectory": "my.txt"}``; a placeholder the template does not know is a
ConfigError when it is rendered. The pieces (beliefs in words, feedback, candidates) are
functions of their own so that a template can place them anywhere.
"""

from __future__ import annotations

import string
from collections.abc import Iterable, Mapping, Sequence
from importlib import resources
from pathlib import Path

import attrs

from psalm_core.components import FailedTrajectory
from psalm_core.errors import ConfigError
from psalm_core.types import ActionSchema, Domain, Feedback, Task, Trajectory

TEMPLATE_NAMES = ("trajectory", "preconditions", "effects", "prior", "direct_plan",
                  "one_shot_domain")


def bundled_template(name: str) -> str:
    return resources.files("psalm_plugins.llm").joinpath("prompts", f"{name}.txt").read_text(
        encoding="utf-8")


@attrs.frozen
class PromptTemplates:
    """The templates one component renders, read once when it is built."""

    texts: Mapping[str, str] = attrs.field(converter=dict)

    @classmethod
    def load(cls, prompt_dir: str | Path | None = None,
             prompts: Mapping[str, str | Path] | None = None) -> PromptTemplates:
        overrides = dict(prompts or {})
        unknown = sorted(set(overrides) - set(TEMPLATE_NAMES))
        if unknown:
            raise ConfigError(f"unknown prompt template(s) {', '.join(unknown)}; known: "
                              f"{', '.join(TEMPLATE_NAMES)}")
        texts = {}
        for name in TEMPLATE_NAMES:
            path = None
            if name in overrides:
                path = Path(overrides[name])
            elif prompt_dir is not None and (Path(prompt_dir) / f"{name}.txt").exists():
                path = Path(prompt_dir) / f"{name}.txt"
            if path is not None:
                try:
                    texts[name] = path.read_text(encoding="utf-8")
                except OSError as exc:
                    raise ConfigError(f"cannot read prompt template {path}: {exc}") from exc
            else:
                texts[name] = bundled_template(name)
        return cls(texts)

    def render(self, name: str, **values: str) -> str:
        try:
            text = string.Template(self.texts[name]).substitute(values)
        except KeyError as exc:
            raise ConfigError(f"prompt template {name!r} uses ${exc.args[0]}, which psalm does "
                              f"not provide; it provides: {', '.join(sorted(values))}") from None
        except ValueError as exc:
            raise ConfigError(f"prompt template {name!r} is malformed: {exc}") from None
        # Sections left empty (no candidates, no failures) leave no blank runs behind.
        while "\n\n\n" in text:
            text = text.replace("\n\n\n", "\n\n")
        return text.strip() + "\n"


# --------------------------------------------------------------------------- pieces


def literal_list(literals: Iterable[str]) -> str:
    return ", ".join(literals)


def believed(beliefs: Mapping[str, Mapping[str, Mapping[str, float]]], action: str, kind: str,
             threshold: float) -> list[str]:
    table = beliefs.get(action, {}).get(kind, {})
    return sorted(lit for lit, p in table.items() if p >= threshold)


def belief_sentence(beliefs: Mapping, action: str, threshold: float = 0.5) -> str:
    """The paper's words: "The preconditions are (clear ?ob), (arm-empty). The effects are ..."
    """
    pre = believed(beliefs, action, "pre", threshold)
    eff = believed(beliefs, action, "eff", threshold)
    pre_text = (f"The preconditions are {literal_list(pre)}." if pre
                else "No preconditions are known yet.")
    eff_text = (f"The effects are {literal_list(eff)}." if eff
                else "No effects are known yet.")
    return f"{pre_text} {eff_text}"


def action_lines(domain: Domain, beliefs: Mapping | None, threshold: float = 0.5) -> str:
    lines = []
    for schema in domain.actions:
        line = f"- {schema.signature()}"
        if schema.description:
            line += f": {schema.description}"
        if beliefs is not None:
            line += f"\n  {belief_sentence(beliefs, schema.name, threshold)}"
        lines.append(line)
    return "\n".join(lines)


def type_text(domain: Domain) -> str:
    if not domain.types:
        return "none (every object is of type object)"
    return ", ".join(f"{name} (a kind of {parent})" if parent != "object" else name
                     for name, parent in domain.types.items())


def predicate_lines(domain: Domain) -> str:
    lines = []
    for pred in domain.predicates:
        params = " ".join(str(p) for p in pred.parameters)
        lines.append(f"- ({pred.name}{' ' + params if params else ''})")
    return "\n".join(lines) or "- none"


def constant_text(domain: Domain) -> str:
    return ", ".join(str(c) for c in domain.constants) or "none"


def object_text(task: Task) -> str:
    return ", ".join(str(o) for o in task.objects) or "none"


def init_text(task: Task) -> str:
    return " ".join(str(a) for a in sorted(task.init)) or "nothing holds"


def goal_text(task: Task) -> str:
    return " ".join(str(g) for g in task.goal) or "nothing"


def plan_text(actions: Sequence) -> str:
    return " ".join(str(a) for a in actions)


def error_message(feedback: Feedback) -> str:
    """What went wrong, in the environment's terms (VAL's repair advice, in words)."""
    if feedback.failure is not None:
        failure = feedback.failure
        where = f"The action {failure.action} at step {failure.step + 1} could not be executed"
        missing = literal_list(str(lit) for lit in failure.unsatisfied)
        if not missing:
            return f"{where}; the environment did not say which precondition did not hold."
        if feedback.reasons == "first":
            return (f"{where}: this precondition did not hold: {missing} (others may not "
                    "have held either).")
        return f"{where}: these of its preconditions did not hold: {missing}."
    if feedback.goal_reached:
        return "Every action was executed and the goal was reached."
    missing = literal_list(str(g) for g in feedback.unsatisfied_goals) or "unknown"
    return f"Every action was executed, but the goal was not reached: {missing} did not hold."


def feedback_text(feedback: Feedback) -> str:
    """The valid actions with their state differences, then the error message."""
    lines = []
    if feedback.transitions:
        lines.append("These actions were executed successfully, in order:")
        for number, transition in enumerate(feedback.transitions, 1):
            added = literal_list(str(a) for a in sorted(transition.added)) or "nothing"
            deleted = literal_list(str(a) for a in sorted(transition.deleted)) or "nothing"
            lines.append(f"{number}. {transition.action}: became true: {added}; "
                         f"became false: {deleted}")
    else:
        lines.append("No action was executed successfully.")
    lines.append(error_message(feedback))
    return "\n".join(lines)


def candidates_text(candidates: Sequence[Trajectory]) -> str:
    if not candidates:
        return ("There are no candidate partial trajectories from the planner yet: start from "
                "the initial state (Candidate: 0).")
    lines = ["Candidate partial trajectories from the planner (each runs from the initial "
             "state):"]
    for number, candidate in enumerate(candidates, 1):
        lines.append(f"Candidate {number} ({len(candidate)} steps): {plan_text(candidate.actions)}")
    lines.append("Candidate 0: start from the initial state.")
    return "\n".join(lines)


def failed_text(failed: Sequence[FailedTrajectory]) -> str:
    if not failed:
        return ""
    lines = ["Trajectories that failed earlier (do not repeat them):"]
    for number, item in enumerate(failed, 1):
        lines.append(f"{number}. {plan_text(item.trajectory.actions)}\n   "
                     f"{error_message(item.feedback)}")
    return "\n".join(lines)


def domain_values(domain: Domain) -> dict[str, str]:
    return {"domain_name": domain.name, "domain_description": domain.description,
            "types": type_text(domain), "predicates": predicate_lines(domain),
            "constants": constant_text(domain)}


def task_values(task: Task) -> dict[str, str]:
    return {"task_name": task.name, "objects": object_text(task), "init": init_text(task),
            "goal": goal_text(task)}


def action_values(schema: ActionSchema) -> dict[str, str]:
    return {"action": schema.name, "signature": schema.signature(),
            "action_description": schema.description or "no description given",
            "parameters": " ".join(schema.variables) or "none"}


