"""The LLM trajectory sampler and the LLM semantics generator (paper sections 4.2, 4.3, 5.4).

Both render a template, ask their :class:`~psalm_plugins.llm.client.LLMClient`, and parse the
answer against the skeleton. A provider failure that survives the client's retries costs one
proposal or one action's prediction, not the iteration: the sampler falls back to the random
sampler's proposal and the generator predicts nothing for that action; from the
``max_consecutive_errors``-th failure in a row on, failures are passed on to the loop as a
BackendError.
A :class:`BackendUnusableError` (no key, a rejected one, a provider that has never answered)
and a used-up budget always go to the loop, which stops the run.
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import attrs
import structlog

from psalm_core.components import BuildContext, LearnerView
from psalm_core.config import check_parameters
from psalm_core.errors import BackendError, BackendUnusableError, ConfigError
from psalm_core.types import ActionSchema, Feedback, Literal, SemanticsPrediction, Trajectory
from psalm_plugins.llm.client import CLIENT_PARAMETERS, LLMClient, client_from_params
from psalm_plugins.llm.parsing import (
    ParseReport,
    parse_candidate_choice,
    parse_literals,
    parse_plan,
)
from psalm_plugins.llm.prompting import (
    PromptTemplates,
    action_lines,
    action_values,
    belief_sentence,
    candidates_text,
    domain_values,
    failed_text,
    feedback_text,
    task_values,
)

log = structlog.get_logger(__name__)


@attrs.define
class _ErrorGuard:
    """Counts provider failures in a row; from the ``limit``-th on, each is passed on to the
    loop as its BackendError (until a call succeeds), so a provider that stays down fails
    every iteration and the loop's count of failing iterations in a row can stop the run."""

    limit: int = 3
    in_a_row: int = 0
    total: int = 0

    def failed(self, exc: BackendError, what: str) -> None:
        if isinstance(exc, BackendUnusableError):
            raise exc
        self.in_a_row += 1
        self.total += 1
        log.warning("llm_call_failed", purpose=what, in_a_row=self.in_a_row, error=str(exc))
        if self.in_a_row >= self.limit:
            raise exc

    def succeeded(self) -> None:
        self.in_a_row = 0


# --------------------------------------------------------------------------- sampler


@attrs.define
class LLMTrajectorySampler:
    """Asks the model to pick a planner candidate and continue it (paper 4.2).

    The prompt holds the domain description, types, predicates, the beliefs in words, the task,
    up to ``candidates`` (k) candidate partial trajectories and up to ``failed`` (g) failed
    trajectories of at least 3 steps with their errors. The trajectory it returns starts with
    the chosen candidate (``prefix_length``), so prospection checks the model's continuation.
    """

    client: LLMClient
    templates: PromptTemplates
    candidates: int = 3
    failed: int = 5
    threshold: float = 0.5
    guard: _ErrorGuard = attrs.field(factory=_ErrorGuard)
    report: ParseReport = attrs.field(factory=ParseReport)
    fallbacks: int = 0

    def prompt(self, view: LearnerView) -> str:
        return self.templates.render(
            "trajectory", **domain_values(view.skeleton), **task_values(view.task),
            actions=action_lines(view.skeleton, view.beliefs, self.threshold),
            candidates=candidates_text(view.candidates[:self.candidates]),
            failed=failed_text(view.failed[-self.failed:] if self.failed else ()))

    def propose(self, view: LearnerView, rng: random.Random, count: int) -> list[Trajectory]:
        prompt = self.prompt(view)
        proposals = []
        for number in range(max(1, count)):
            asked = prompt if number == 0 else f"{prompt}\n(Proposal {number + 1} of {count}.)"
            try:
                answer = self.client.complete(asked, purpose="trajectory")
            except BackendError as exc:
                self.guard.failed(exc, "trajectory")
                proposals.append(self._fallback(view, rng))
                continue
            self.guard.succeeded()
            proposals.append(self.read_answer(answer, view, rng))
        return proposals

    def read_answer(self, answer: str, view: LearnerView, rng: random.Random) -> Trajectory:
        report = ParseReport()
        actions = parse_plan(answer, view.skeleton, view.task, report)
        offered = view.candidates[:self.candidates]
        choice = parse_candidate_choice(answer)
        prefix: tuple = ()
        if choice is not None and 1 <= choice <= len(offered):
            prefix = offered[choice - 1].actions
        elif choice is not None and choice != 0:
            report.drop("unknown_candidate", f"candidate {choice}")
        if choice is None or not prefix:
            # No usable choice: a plan that repeats a candidate chose it.
            for candidate in sorted(offered, key=len, reverse=True):
                if tuple(actions[:len(candidate)]) == candidate.actions:
                    prefix = candidate.actions
                    break
        if prefix and tuple(actions[:len(prefix)]) == prefix:
            report.repair("repeated_prefix")
            actions = actions[len(prefix):]
        self.report.merge(report)
        if report.dropped:
            log.info("llm_plan_parsed", kept=report.kept, dropped=dict(report.dropped))
        if not actions and not prefix:
            return self._fallback(view, rng)
        return Trajectory(tuple(prefix) + tuple(actions), source="llm", prefix_length=len(prefix))

    def _fallback(self, view: LearnerView, rng: random.Random) -> Trajectory:
        """The random sampler's proposal: the longest candidate, then random actions."""
        self.fallbacks += 1
        prefix = max(view.candidates, key=len).actions if view.candidates else ()
        tail = tuple(view.index.random_action(rng) for _ in range(view.trajectory_length)) \
            if len(view.index) else ()
        return Trajectory(prefix + tail, source="llm-fallback", prefix_length=len(prefix))

    def usage(self) -> dict[str, float]:
        return {**self.client.usage(), "llm_dropped_items": sum(self.report.dropped.values())}


# --------------------------------------------------------------------------- generator


@attrs.define
class LLMSemanticsGenerator:
    """Per action in the feedback, one prompt for its preconditions and one for its effects.

    Each prompt holds the domain, the task, the action's current beliefs and the feedback of
    the execution: the valid actions with their state differences, and the error message.
    With ``prior=True`` it also predicts initial beliefs from action names and parameters alone
    before the first iteration (paper 5.4); ``after_feedback=False`` makes it a prior only.
    ``actions="all"`` (the default) asks about every action of the domain after each
    execution; ``actions="feedback"`` only about those executed or failed in it, which costs
    fewer calls but leaves actions the trajectory never reached unpredicted, and lets a wrong
    precondition that prospection then never tests stay believed (benchmarks/llm_noise.py
    measures both).
    """

    client: LLMClient
    templates: PromptTemplates
    threshold: float = 0.5
    use_prior: bool = False
    after_feedback: bool = True
    actions: str = attrs.field(default="all", validator=attrs.validators.in_(
        ("feedback", "all")))
    guard: _ErrorGuard = attrs.field(factory=_ErrorGuard)
    report: ParseReport = attrs.field(factory=ParseReport)

    def prompt(self, part: str, schema: ActionSchema, feedback: Feedback,
               view: LearnerView) -> str:
        return self.templates.render(
            part, **domain_values(view.skeleton), **task_values(view.task),
            **action_values(schema),
            belief=belief_sentence(view.beliefs, schema.name, self.threshold),
            feedback=feedback_text(feedback))

    def _ask(self, prompt: str, schema: ActionSchema, view: LearnerView,
             purpose: str) -> frozenset[Literal] | None:
        try:
            answer = self.client.complete(prompt, purpose=purpose)
        except BackendError as exc:
            self.guard.failed(exc, purpose)
            return None
        self.guard.succeeded()
        report = ParseReport()
        literals = parse_literals(answer, view.skeleton, schema, report)
        self.report.merge(report)
        if report.dropped:
            log.info("llm_literals_parsed", action=schema.name, purpose=purpose,
                     kept=report.kept, dropped=dict(report.dropped))
        return literals

    def generate(self, feedback: Feedback, view: LearnerView) -> list[SemanticsPrediction]:
        if not self.after_feedback:
            return []
        names: list[str] = []
        for transition in feedback.transitions:
            if transition.action.name not in names:
                names.append(transition.action.name)
        if feedback.failure is not None and feedback.failure.action.name not in names:
            names.append(feedback.failure.action.name)
        if self.actions == "all":
            names += [a.name for a in view.skeleton.actions if a.name not in names]
        predictions = []
        for name in names:
            schema = view.skeleton.action(name)
            pre = self._ask(self.prompt("preconditions", schema, feedback, view), schema, view,
                            f"preconditions {name}")
            eff = self._ask(self.prompt("effects", schema, feedback, view), schema, view,
                            f"effects {name}")
            # NOTE: a prediction stands for the whole of an action's semantics (what it leaves
            # out decays in memory), so an action whose prompt failed gets none this time.
            if pre is None or eff is None:
                continue
            predictions.append(SemanticsPrediction(action=name, preconditions=pre, effects=eff,
                                                   source="llm"))
        return predictions

    def prior(self, view: LearnerView) -> list[SemanticsPrediction]:
        """Initial beliefs from action names and parameters alone (none unless ``prior``)."""
        if not self.use_prior:
            return []
        predictions = []
        for schema in view.skeleton.actions:
            parts = {}
            for part in ("preconditions", "effects"):
                prompt = self.templates.render(
                    "prior", **domain_values(view.skeleton), **action_values(schema), part=part)
                parts[part] = self._ask(prompt, schema, view, f"prior {part} {schema.name}")
            if parts["preconditions"] is None or parts["effects"] is None:
                continue
            predictions.append(SemanticsPrediction(
                action=schema.name, preconditions=parts["preconditions"],
                effects=parts["effects"], source="llm-prior"))
        return predictions

    def usage(self) -> dict[str, float]:
        return {**self.client.usage(), "llm_dropped_items": sum(self.report.dropped.values())}

    def take_run_parts(self, fresh: object) -> None:
        """Continued on another task, the run's own client (counters, budget, ledger, cache
        folder) replaces the earlier run's; what was learned stays."""
        if isinstance(fresh, LLMSemanticsGenerator):
            self.client = fresh.client


# --------------------------------------------------------------------------- factories

_PROMPT_PARAMETERS = ("prompt_dir", "prompts", "threshold", "max_consecutive_errors")


def _templates(params: dict[str, Any]) -> PromptTemplates:
    prompt_dir = params.pop("prompt_dir", None)
    return PromptTemplates.load(Path(prompt_dir) if prompt_dir else None,
                                params.pop("prompts", None))


def build_llm_sampler(context: BuildContext, **params: Any) -> LLMTrajectorySampler:
    """Factory of the ``llm`` trajectory sampler; ``model`` is required."""
    check_parameters("the llm trajectory sampler", params,
                     (*CLIENT_PARAMETERS, *_PROMPT_PARAMETERS, "candidates", "failed"))
    params = dict(params)
    templates = _templates(params)
    guard = _ErrorGuard(limit=int(params.pop("max_consecutive_errors", 3)))
    client = client_from_params(context.run_dir, params)
    return LLMTrajectorySampler(client=client, templates=templates, guard=guard, **params)


def build_llm_generator(context: BuildContext, **params: Any) -> LLMSemanticsGenerator:
    """Factory of the ``llm`` semantics generator; ``model`` is required."""
    check_parameters("the llm semantics generator", params,
                     (*CLIENT_PARAMETERS, *_PROMPT_PARAMETERS, "prior", "after_feedback",
                      "actions"))
    if params.get("actions", "all") not in ("feedback", "all"):
        raise ConfigError(f"actions must be 'feedback' or 'all'; got {params['actions']!r}")
    params = dict(params)
    templates = _templates(params)
    guard = _ErrorGuard(limit=int(params.pop("max_consecutive_errors", 3)))
    use_prior = bool(params.pop("prior", False))
    after_feedback = bool(params.pop("after_feedback", True))
    client = client_from_params(context.run_dir, params)
    return LLMSemanticsGenerator(client=client, templates=templates, guard=guard,
                                 use_prior=use_prior, after_feedback=after_feedback, **params)
