"""The measures of a learning run (paper section 3), with precision and F1 beside recall."""

from __future__ import annotations

from collections.abc import Mapping

import attrs
from attrs import asdict, frozen

from psalm_core.components import ReportsUsage
from psalm_core.types import Semantics


@frozen
class SemanticsScores:
    """Literal overlap of learned and true semantics, over preconditions and effects."""

    true_literals: int
    learned_literals: int
    correct_literals: int

    @property
    def recall(self) -> float:
        return self.correct_literals / self.true_literals if self.true_literals else 1.0

    @property
    def precision(self) -> float:
        return self.correct_literals / self.learned_literals if self.learned_literals else (
            1.0 if not self.true_literals else 0.0)

    @property
    def f1(self) -> float:
        total = self.recall + self.precision
        return 2 * self.recall * self.precision / total if total else 0.0


def score_semantics(learned: Semantics, true: Semantics) -> SemanticsScores:
    true_count = learned_count = correct = 0
    for action in set(true) | set(learned):
        t, found = true[action], learned[action]
        true_count += len(t)
        learned_count += len(found)
        correct += (len(t.preconditions & found.preconditions)
                    + len(t.effects & found.effects))
    return SemanticsScores(true_count, learned_count, correct)


def missed_literals(learned: Semantics, true: Semantics) -> dict[str, list[str]]:
    """Per action, true literals the learned semantics lacks (``pre``/``eff`` prefixed)."""
    missed: dict[str, list[str]] = {}
    for action in sorted(true):
        t, found = true[action], learned[action]
        items = [f"pre {lit}" for lit in sorted(t.preconditions - found.preconditions)]
        items += [f"eff {lit}" for lit in sorted(t.effects - found.effects)]
        if items:
            missed[action] = items
    return missed


def extra_literals(learned: Semantics, true: Semantics) -> dict[str, list[str]]:
    return missed_literals(true, learned)


# Why a literal was left undecided, as the summary's ``undecided`` says it. Those of
# PROVEN_UNDECIDABLE come with a proof over the task's states and groundings: no execution in
# this task can decide such a literal (or, where a failure names one unsatisfied
# precondition, none is sure to), so a run that misses one has not stopped short.
NEVER_FALSIFIABLE = "never falsifiable from reachable states"
# Decided only by an execution that fails on a confirmed precondition anyway, which the lean
# exploration does not spend (a proof, but not of undecidability).
IMPLIED = "implied by the confirmed preconditions in every reachable state"
# The same where failures give no reasons: then no execution can decide it.
IMPLIED_WITHOUT_REASONS = ("implied by the confirmed preconditions in every reachable state, "
                           "and failures give no reasons")
# The same where a failure names one unsatisfied precondition: wherever it is false, a
# confirmed one is false too and may be the one named, so no execution is sure to decide it.
IMPLIED_ONE_REASON = ("implied by the confirmed preconditions in every reachable state, "
                      "and a failure names one unsatisfied precondition, which may be another")
INDISTINGUISHABLE = ("never told apart: no execution in this task can show it differ from "
                     "another candidate")
NEVER_EXECUTABLE = ("never executable: its confirmed preconditions hold in no state the task "
                    "can reach")
PROVEN_UNDECIDABLE = frozenset({NEVER_FALSIFIABLE, INDISTINGUISHABLE, NEVER_EXECUTABLE,
                                IMPLIED_WITHOUT_REASONS, IMPLIED_ONE_REASON})
# Open for lack of trying, or of luck: a run that stops with one of these stopped short.
NOT_TRIED = "not yet tried"
REPORTED_TOGETHER = "one of the liftings of a reported fact, which no execution told apart"
FAILED_TOGETHER = "false with others before a failure without reasons, not yet told apart"
NEVER_SUCCEEDED = "never executed successfully"
AMBIGUOUS_LIFTING = "ambiguous lifting"


def undecided_items(items: Mapping[str, str] | list) -> dict[str, str]:
    """One action's ``undecided`` entry as ``{item: reason}``; summaries written before it had
    one shape list the rules generator's ambiguous liftings as lists of options."""
    if isinstance(items, Mapping):
        return dict(items)
    return {"one of " + " | ".join(map(str, options)): AMBIGUOUS_LIFTING for options in items}


def unproven_missed(missed: dict, undecided: dict) -> dict[str, list[str]]:
    """Per action, the true literals a run missed without a proof that no execution of its task
    could decide them (``missed`` and ``undecided`` as in :class:`RunSummary`)."""
    found: dict[str, list[str]] = {}
    for action, items in sorted(missed.items()):
        reasons = undecided_items(undecided.get(action, {}))
        kept = [item for item in items
                if reasons.get(item, reasons.get("eff *") if item.startswith("eff ") else None)
                not in PROVEN_UNDECIDABLE]
        if kept:
            found[action] = kept
    return found


# llm_calls: calls answered (cached ones too); llm_requests: attempts to reach the provider,
# llm_retries: attempts repeated, llm_failed_calls: calls given up; llm_dropped_items: parts of
# answers that could not be read.
USAGE_KEYS = ("llm_calls", "prompt_tokens", "completion_tokens", "cached_calls", "llm_cost_usd",
              "llm_requests", "llm_retries", "llm_failed_calls", "llm_dropped_items")


def total_usage(components) -> dict[str, float]:
    """Sum of ``usage()`` over the components that report one (the LLM-backed ones)."""
    totals: dict[str, float] = dict.fromkeys(USAGE_KEYS, 0)
    for component in components:
        if isinstance(component, ReportsUsage):
            for key, value in component.usage().items():
                if key in totals:
                    totals[key] += value
    totals["llm_cost_usd"] = round(float(totals["llm_cost_usd"]), 6)
    return totals


# Exit codes of ``psalm learn``, kept by ``psalm bench`` rows: 0 for a run that stopped as
# configured, 1 for bad input (and a crashed cell), and one code per way of stopping short.
EXIT_STOPPED_SHORT = 2  # what is open cannot be settled: undecided_left, nothing_to_settle...
EXIT_BACKEND_FAILED = 3  # the planner, VAL or the model kept failing
EXIT_OUT_OF_BUDGET = 4  # max_iterations or the budget ran out
EXIT_CODES = {"goal_reached": 0, "model_learned": 0, "backend_error": EXIT_BACKEND_FAILED,
              "max_iterations": EXIT_OUT_OF_BUDGET, "budget": EXIT_OUT_OF_BUDGET}


def exit_code_for(stop_reason: str) -> int:
    return EXIT_CODES.get(stop_reason, EXIT_STOPPED_SHORT)


@frozen
class RunSummary:
    """What ``summary.json`` holds."""

    domain: str
    task: str
    seed: int
    config: str
    stop_when: str
    success: bool
    stop_reason: str
    iterations: int
    resets: int
    executed_steps: int
    recall: float | None
    precision: float | None
    f1: float | None
    learned_literals: int
    true_literals: int | None
    llm_calls: int
    llm_cost_usd: float
    prompt_tokens: int
    completion_tokens: int
    cached_calls: int
    wall_seconds: float
    planner_calls: int
    backend_errors: int
    missed_literals: dict
    extra_literals: dict
    undecided: dict
    continued_from: str = ""
    # [iteration, steps into its execution] where an executed state first met the goal.
    goal_seen_at: list[int] | None = None
    # How often each component's wall-clock safety nets fired ("planner.search": 2): non-zero
    # means the counters may differ on a less loaded machine.
    time_limits_hit: dict = attrs.field(factory=dict)
    # The error that stopped the run, when a backend did (stop_reason backend_error).
    stop_detail: str = ""
    # The model's requests (every attempt), retries, calls given up and answer items dropped.
    llm_requests: int = 0
    llm_retries: int = 0
    llm_failed_calls: int = 0
    llm_dropped_items: int = 0
    # What a failure said in this run (LearnConfig.errors), and whether the environment
    # reset (LearnConfig.resets; ``resets`` above counts the resets, NR).
    errors: str = "all"
    reset_mode: str = "always"

    def to_json(self) -> dict:
        return {**asdict(self), "exit_code": self.exit_code}

    @property
    def exit_code(self) -> int:
        """``psalm learn``'s exit code for this run (docs/runs.md, "Stop reasons and exit
        codes")."""
        return exit_code_for(self.stop_reason)
