"""The cheapest-schedule program of ``explore`` on hand-made state graphs."""

from __future__ import annotations

import random

from psalm_plugins.explore.schedule import Step, cheapest_schedule, prune_endings

# 0 -a-> 1 -b-> 2 and 0 -c-> 3 -d-> 2; b settles x, c settles y, an ending at 2 settles y.
SUCCESSES = [Step(0, "a", frozenset(), 1), Step(1, "b", frozenset({"x"}), 2),
             Step(0, "c", frozenset({"y"}), 3), Step(3, "d", frozenset(), 2)]


def test_one_execution_settles_both_and_passes_the_goal():
    schedule = cheapest_schedule(SUCCESSES, [Step(2, "e", frozenset({"y"}))], {2}, longest=5)
    assert schedule.steps == 3
    (execution,) = schedule.executions
    assert execution.labels == ("a", "b", "e") and execution.ended
    assert execution.settles == {"x", "y"}


def test_without_the_ending_two_executions_are_needed():
    # a-b (x, the goal) and c (y) take 3 steps; c-d (y, the goal) and a-b (x) take 4.
    schedule = cheapest_schedule(SUCCESSES, [], {2}, longest=5)
    assert schedule.steps == 3
    assert sorted(e.labels for e in schedule.executions) == [("a", "b"), ("c",)]


def test_a_program_with_more_variables_than_allowed_is_not_solved():
    limits: list[str] = []
    ending = [Step(2, "e", frozenset({"y"}))]
    assert cheapest_schedule(SUCCESSES, ending, {2}, longest=5, column_limit=10,
                             on_limit=limits.append) is None
    assert limits == ["columns"]
    assert cheapest_schedule(SUCCESSES, ending, {2}, longest=5, column_limit=1_000).steps == 3


def test_executions_longer_than_the_limit_are_not_found():
    assert cheapest_schedule(SUCCESSES, [], {2}, longest=1) is None
    assert cheapest_schedule(SUCCESSES, [], {2}, longest=2).steps == 3


def test_steps_after_an_uncertain_step_cost_more():
    # b may fail; the ending e after it then costs 1 + doubt. The other way to settle y takes
    # two steps of an execution of its own (c, then f).
    successes = [Step(0, "a", frozenset(), 1), Step(1, "b", frozenset({"x"}), 2, uncertain=True),
                 Step(0, "c", frozenset(), 3), Step(3, "f", frozenset({"y"}), 4)]
    endings = [Step(2, "e", frozenset({"y"}))]
    low = cheapest_schedule(successes, endings, {2}, longest=5, doubt=0.5)
    assert [e.labels for e in low.executions] == [("a", "b", "e")] and low.steps == 3
    high = cheapest_schedule(successes, endings, {2}, longest=5, doubt=2.0)
    assert sorted(e.labels for e in high.executions) == [("a", "b"), ("c", "f")]
    assert high.steps == 4


def test_endings_settling_less_than_another_are_pruned():
    endings = [Step(0, "f", frozenset({"x", "y"})), Step(0, "g", frozenset({"x"})),
               Step(4, "h", frozenset({"y"})), Step(4, "i", frozenset({"z"})),
               Step(5, "j", frozenset({"z", "w"})), Step(5, "k", frozenset())]
    kept = {step.label for step in prune_endings(endings)}
    # g is matched in the same state, h by a failure in the initial state (a reset is free);
    # i is matched only in another state, which costs the way there; k settles nothing.
    assert kept == {"f", "i", "j"}


def test_more_executions_than_steps_per_execution():
    # Ten failures in the initial state, each settling a literal of its own: ten executions
    # of one step, although an execution may take at most three.
    endings = [Step(0, f"fail {i}", frozenset({i})) for i in range(10)]
    schedule = cheapest_schedule([], endings, None, longest=3)
    assert schedule.steps == 10 and len(schedule.executions) == 10
    assert all(e.ended and len(e.labels) == 1 for e in schedule.executions)


def test_a_node_limit_gives_no_schedule_and_says_so():
    rng = random.Random(3)
    endings = [Step(0, f"e{i}", frozenset(rng.sample(range(40), 6))) for i in range(60)]
    limits: list[str] = []
    assert cheapest_schedule([], endings, None, longest=3, node_limit=0,
                             on_limit=limits.append) is None
    assert limits == ["nodes"]
    limits.clear()
    schedule = cheapest_schedule([], endings, None, longest=3, node_limit=10_000,
                                 on_limit=limits.append)
    assert schedule.steps == 8 and limits == []
    covered = set().union(*(e.settles for e in schedule.executions))
    assert covered == set().union(*(e.settles for e in endings))


def _walk(steps, endings, goal_states, longest, **options):
    return cheapest_schedule(steps, endings, goal_states, longest, walk=True, **options)


# Online: 0 -a-> 1 -b-> 2; at 1 a step that fails (the world stays at 1) settles x, b settles y.
WALK = [Step(0, "a", frozenset(), 1), Step(1, "f", frozenset({"x"}), 1, fails=True),
        Step(1, "b", frozenset({"y"}), 2)]


def test_a_walk_goes_on_from_where_a_failure_left_the_world():
    walk = _walk(WALK, [], None, longest=5)
    assert walk.steps == 3
    assert [(e.labels, e.ended) for e in walk.executions] == [(("a", "f"), True),
                                                              (("b",), False)]
    # Where each execution starts again in state 0, a has to be taken twice.
    resets = cheapest_schedule([WALK[0], WALK[2]], [Step(1, "f", frozenset({"x"}))], None,
                               longest=5)
    assert resets.steps == 4


def test_an_ending_ends_the_walk_and_a_walk_too_short_is_none():
    ending = [Step(2, "e", frozenset({"z"}))]
    walk = _walk(WALK, ending, None, longest=5)
    assert walk.steps == 4 and walk.executions[-1].labels == ("b", "e")
    assert walk.executions[-1].ended
    assert _walk(WALK, ending, None, longest=3) is None
    # The goal (state 2) is passed on the way.
    assert _walk(WALK, [], {2}, longest=5).steps == 3


def test_a_walk_pays_for_steps_after_an_uncertain_one():
    # c may fail; settling x after it costs 1 + doubt, against the two certain steps of a-f.
    steps = [*WALK, Step(0, "c", frozenset(), 3, uncertain=True),
             Step(3, "g", frozenset({"x", "y"}), 3, fails=True)]
    assert [e.labels for e in _walk(steps, [], None, 5, doubt=0.5).executions] == [
        ("c", "g")]
    high = _walk(steps, [], None, 5, doubt=2.0)
    assert [e.labels for e in high.executions] == [("a", "f"), ("b",)] and high.steps == 3
