"""When a run ends: at the goal (the paper's rule), once nothing is left to settle and the goal
is reached, or once nothing is left to settle, the goal not sought (learning only).

``LearnConfig.stop_when`` names the rule. The loop asks it at three points of an iteration:
whether an execution that reaches the goal ends the run, whether to call the planner at all,
and what a plan (or its absence) means for the run.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

from psalm_core.metrics import PROVEN_UNDECIDABLE

# Iterations in a row in which the sampler proposes nothing and the planner finds no plan,
# after which a run under the settled rule gives up.
MAX_IDLE_ITERATIONS = 5


class RunProgress(Protocol):
    """What a stop rule reads and sets of a run (the loop's :class:`~psalm_core.loop.RunState`)."""

    success: bool
    stop_reason: str
    candidates: tuple
    idle_iterations: int
    goal_seen_at: tuple[int, int] | None


# What the components left open, and why (computed only when a rule asks: it runs proofs).
Undecided = Callable[[], Mapping[str, Mapping[str, str]]]


class StopRule(Protocol):
    ends_at_goal: bool
    """An execution that reaches the goal ends the run there."""

    def skip_planning(self, run: RunProgress, proposals: Sequence[Any],
                      undecided: Undecided) -> dict | None:
        """The planner's log entry when it is not called this iteration, else None."""

    def plan_reached_goal(self, run: RunProgress) -> None:
        """The planner's plan was executed and reached the goal."""

    def no_plan(self, run: RunProgress, proposals: Sequence[Any],
                undecided: Undecided) -> None:
        """The planner found no plan."""


def _unproven(undecided: Undecided) -> bool:
    return any(reason not in PROVEN_UNDECIDABLE
               for items in undecided().values() for reason in items.values())


class GoalRule:
    """The paper's: the run ends at the first execution that reaches the goal."""

    ends_at_goal = True

    def skip_planning(self, run: RunProgress, proposals: Sequence[Any],
                      undecided: Undecided) -> dict | None:
        return None

    def plan_reached_goal(self, run: RunProgress) -> None:
        run.success = True
        run.stop_reason = "goal_reached"
        run.candidates = ()

    def no_plan(self, run: RunProgress, proposals: Sequence[Any], undecided: Undecided) -> None:
        pass


class SettledRule:
    """psalm's: the planner may end the run only once the sampler has nothing left to try.

    The run then ends with ``goal_reached`` (without the goal, ``nothing_to_settle``) where
    every literal left open is proven undecidable in this task, else ``undecided_left``
    (``stuck``)."""

    ends_at_goal = False

    def skip_planning(self, run: RunProgress, proposals: Sequence[Any],
                      undecided: Undecided) -> dict | None:
        if proposals:
            return {"status": "skipped", "reason": "exploring"}
        if run.goal_seen_at is not None:
            # An execution has already passed through the goal: a plan to it again would
            # teach nothing.
            run.success = True
            run.stop_reason = "undecided_left" if _unproven(undecided) else "goal_reached"
            return {"status": "skipped", "reason": "goal already reached"}
        return None

    def plan_reached_goal(self, run: RunProgress) -> None:
        # The run ends once nothing is left to try, which the next iteration's sampler tells
        # (the plan may have taught it more).
        run.candidates = ()

    def no_plan(self, run: RunProgress, proposals: Sequence[Any], undecided: Undecided) -> None:
        if proposals:
            return
        run.idle_iterations += 1
        if run.idle_iterations >= MAX_IDLE_ITERATIONS:
            run.stop_reason = "stuck" if _unproven(undecided) else "nothing_to_settle"


class LearnedRule:
    """Learning only, as the online action-model learners measure it: the run ends as soon as
    the sampler has nothing left to try, and the planner is never asked for the goal.

    It ends ``model_learned`` where every literal left open is proven undecidable in this
    task, else ``undecided_left``; ``success`` still says whether an execution passed
    through the goal."""

    ends_at_goal = False

    def skip_planning(self, run: RunProgress, proposals: Sequence[Any],
                      undecided: Undecided) -> dict | None:
        if proposals:
            return {"status": "skipped", "reason": "exploring"}
        run.success = run.goal_seen_at is not None
        run.stop_reason = "undecided_left" if _unproven(undecided) else "model_learned"
        return {"status": "skipped", "reason": "nothing left to try; the goal is not sought"}

    # The planner is never called under this rule, so neither is ever asked.
    def plan_reached_goal(self, run: RunProgress) -> None:
        pass

    def no_plan(self, run: RunProgress, proposals: Sequence[Any], undecided: Undecided) -> None:
        pass


STOP_RULES: dict[str, StopRule] = {"goal": GoalRule(), "settled": SettledRule(),
                                   "learned": LearnedRule()}
