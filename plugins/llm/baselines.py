"""The paper's LLM baselines (Tables 2 and 3), without environment feedback.

- :func:`direct_plan`: the model writes a plan for each task; the plan is executed by an
  environment over the true domain (``val`` by default) and counts when it reaches the goal.
- :func:`one_shot_domain`: the model writes the whole domain once from the skeleton and the
  description; its literals are validated against the skeleton like any LLM answer, scored
  against the true domain, and the domain is evaluated on every task like a learned one.

Both take a :class:`~psalm_core.problems.DomainFolder` and a litellm model string, and return
a report with ``to_json()``; ``psalm baseline direct-plan|one-shot-domain DOMAIN --llm MODEL``
prints and writes it.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import attrs
import structlog

from psalm_core.components import BuildContext
from psalm_core.config import as_component
from psalm_core.errors import BackendError, BackendUnusableError
from psalm_core.evaluation import EvaluationReport, evaluate, outcome_message
from psalm_core.metrics import score_semantics
from psalm_core.problems import DomainFolder
from psalm_core.registry import Registry, default_registry
from psalm_core.types import ActionSemantics, Domain, Semantics
from psalm_plugins.llm.client import LLMClient, resolve_cache_dir
from psalm_plugins.llm.parsing import ParseReport, answer_body, parse_literals, parse_plan
from psalm_plugins.llm.prompting import (
    PromptTemplates,
    action_lines,
    domain_values,
    task_values,
)

log = structlog.get_logger(__name__)


def make_client(model: str, cache: Any = None, **params: Any) -> LLMClient:
    """A client for a baseline: ``params`` as for the LLM components (``api_base``, ...)."""
    extra = params.pop("params", None) or {}
    return LLMClient(model=model, params=extra, cache_dir=resolve_cache_dir(cache, None),
                     **params)


@attrs.frozen
class DirectPlanReport:
    domain: str
    model: str
    rows: tuple[dict, ...]
    usage: dict

    @property
    def tasks_solved(self) -> int:
        return sum(row["valid"] for row in self.rows)

    def to_json(self) -> dict:
        return {"baseline": "direct-plan", "domain": self.domain, "model": self.model,
                "tasks_total": len(self.rows), "tasks_solved": self.tasks_solved,
                "tasks": list(self.rows), "usage": self.usage}


def direct_plan(folder: DomainFolder, model: str | LLMClient, *, tasks: Any = None,
                environment: Any = "val", prompt_dir: str | Path | None = None,
                registry: Registry | None = None, **client_params: Any) -> DirectPlanReport:
    """Ask the model for a plan of every task (or of ``tasks``, numbers from 1), and execute
    each in ``environment`` over the true domain."""
    registry = registry or default_registry()[1]
    client = model if isinstance(model, LLMClient) else make_client(model, **client_params)
    templates = PromptTemplates.load(prompt_dir)
    skeleton = folder.domain.skeleton()
    numbers = list(tasks) if tasks is not None else range(1, len(folder.task_files) + 1)
    rows = []
    for number in numbers:
        task = folder.task(number)
        prompt = templates.render("direct_plan", **domain_values(skeleton), **task_values(task),
                                  actions=action_lines(skeleton, None))
        report = ParseReport()
        row: dict[str, Any] = {"task": task.name, "valid": False, "plan_length": None,
                               "status": "", "message": ""}
        try:
            answer = client.complete(prompt, purpose=f"direct plan {task.name}")
        except BackendUnusableError:
            raise  # no key, or a provider that never answers: every other task would fail too
        except BackendError as exc:
            row.update(status="llm_error", message=str(exc))
            rows.append(row)
            continue
        plan = parse_plan(answer, skeleton, task, report)
        context = BuildContext(skeleton=skeleton, task=task, true_domain=folder.domain)
        env = registry.build("environment", as_component(environment), context)
        try:
            feedback = env.execute(plan)
        except BackendError as exc:
            row.update(status="backend_error", plan_length=len(plan), message=str(exc))
            rows.append(row)
            continue
        message = outcome_message(feedback)
        row.update(valid=bool(feedback.goal_reached and plan), plan_length=len(plan),
                   status="valid" if feedback.goal_reached and plan else "invalid",
                   message=message, parse=report.to_json())
        log.info("direct_plan_checked", task=task.name, status=row["status"])
        rows.append(row)
    return DirectPlanReport(domain=folder.name, model=client.model, rows=tuple(rows),
                            usage=client.usage())


@attrs.frozen
class OneShotReport:
    domain: str
    model: str
    learned: Domain
    recall: float
    precision: float
    f1: float
    parse: dict
    evaluation: EvaluationReport | None
    usage: dict

    def to_json(self) -> dict:
        evaluation = self.evaluation.to_json() if self.evaluation is not None else None
        return {"baseline": "one-shot-domain", "domain": self.domain, "model": self.model,
                "recall": self.recall, "precision": self.precision, "f1": self.f1,
                "parse": self.parse, "evaluation": evaluation, "usage": self.usage}


_ACTION_START = re.compile(r"\(\s*:action\s+([^\s()]+)", re.IGNORECASE)
_EFFECT = re.compile(r":effect", re.IGNORECASE)
_PRECONDITION = re.compile(r":precondition", re.IGNORECASE)


def semantics_from_domain_text(text: str, skeleton: Domain,
                               report: ParseReport | None = None) -> Semantics:
    """Per ``(:action NAME`` section of an answer, its precondition and effect literals,
    validated against ``skeleton``; sections of unknown actions are dropped and counted."""
    report = report if report is not None else ParseReport()
    body = answer_body(text)
    starts = list(_ACTION_START.finditer(body))
    known = {a.name for a in skeleton.actions}
    found: dict[str, ActionSemantics] = {}
    for number, match in enumerate(starts):
        name = match.group(1).lower()
        end = starts[number + 1].start() if number + 1 < len(starts) else len(body)
        section = body[match.end():end]
        if name not in known:
            report.drop("unknown_action", name)
            continue
        schema = skeleton.action(name)
        effect = _EFFECT.search(section)
        pre_text = section[:effect.start()] if effect else section
        eff_text = section[effect.end():] if effect else ""
        pre_match = _PRECONDITION.search(pre_text)
        pre_text = pre_text[pre_match.end():] if pre_match else ""
        found[name] = ActionSemantics(
            parse_literals(pre_text, skeleton, schema, report),
            parse_literals(eff_text, skeleton, schema, report))
    return Semantics(found)


def one_shot_domain(folder: DomainFolder, model: str | LLMClient, *, evaluate_tasks: bool = True,
                    time_limit: float = 30.0, planner: Any = "fast_downward",
                    environment: Any = "val", jobs: int = 2,
                    prompt_dir: str | Path | None = None, registry: Registry | None = None,
                    **client_params: Any) -> OneShotReport:
    """One prompt for the whole domain, no feedback; then scored and evaluated."""
    client = model if isinstance(model, LLMClient) else make_client(model, **client_params)
    templates = PromptTemplates.load(prompt_dir)
    skeleton = folder.domain.skeleton()
    prompt = templates.render("one_shot_domain", **domain_values(skeleton),
                              actions=action_lines(skeleton, None))
    report = ParseReport()
    answer = client.complete(prompt, purpose="one-shot domain")
    semantics = semantics_from_domain_text(answer, skeleton, report)
    learned = skeleton.with_semantics(semantics)
    scores = score_semantics(semantics, folder.domain.semantics)
    evaluation = None
    if evaluate_tasks:
        evaluation = evaluate(folder, learned, time_limit=time_limit, planner=planner,
                              environment=environment, jobs=jobs,
                              learned_file="one-shot-domain.pddl", registry=registry)
    return OneShotReport(domain=folder.name, model=client.model, learned=learned,
                         recall=round(scores.recall, 4), precision=round(scores.precision, 4),
                         f1=round(scores.f1, 4), parse=report.to_json(), evaluation=evaluation,
                         usage=client.usage())
