"""The fast_downward planner plugin, against the real Fast Downward from up-fast-downward."""

from __future__ import annotations

import functools
import pickle
import re
import time
from importlib import metadata
from pathlib import Path

import attrs
import pytest

from psalm_core.components import BuildContext, Planner, ReportsTimeLimits
from psalm_core.errors import BackendError, BackendUnavailableError, ConfigError
from psalm_core.grounding import simulate
from psalm_core.pddl_io import (
    adopt_constant_types,
    load_domain,
    load_task,
    parse_domain,
    parse_task,
    render_domain,
    render_task,
)
from psalm_core.registry import Registry, get_plugin_manager
from psalm_core.types import Domain, GroundAction, Literal, Semantics, Task
from psalm_plugins.fast_downward import (
    PARAMETERS,
    FastDownwardPlanner,
    factory,
    find_driver,
    parse_plan,
)
from psalm_plugins.fast_downward.planner import OPTIMAL_SEARCH
from psalm_plugins.fast_downward.relaxed import RelaxedAnalyser, lifted_reachability

BENCHMARKS = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "llmp"

needs_benchmarks = pytest.mark.skipif(not BENCHMARKS.is_dir(),
                                      reason=f"benchmarks not found at {BENCHMARKS}")


@functools.cache
def load(domain_name: str, problem: str) -> tuple[Domain, Task]:
    folder = BENCHMARKS / domain_name
    task_file = folder / f"{problem}.pddl"
    domain = adopt_constant_types(load_domain(folder / "domain.pddl"),
                                  task_file.read_text(encoding="utf-8"), file=str(task_file))
    return domain, load_task(task_file, domain)


def without_effect(domain: Domain, action: str, predicate: str, positive: bool) -> Domain:
    """The domain with one action's add (or delete) effects on ``predicate`` removed."""
    sem = domain.action(action).semantics
    effects = frozenset(lit for lit in sem.effects
                        if not (lit.atom.predicate == predicate and lit.positive == positive))
    by_action = {**domain.semantics.by_action, action: attrs.evolve(sem, effects=effects)}
    return domain.with_semantics(Semantics(by_action))


def with_precondition(domain: Domain, action: str, literal: Literal) -> Domain:
    sem = domain.action(action).semantics
    by_action = {**domain.semantics.by_action,
                 action: attrs.evolve(sem, preconditions=sem.preconditions | {literal})}
    return domain.with_semantics(Semantics(by_action))


def goals_holding(task: Task, state) -> int:
    return sum(goal.holds_in(state) for goal in task.goal)


def fd_cost(message: str) -> int:
    match = re.search(r"plan cost (\d+)", message)
    assert match, message
    return int(match.group(1))


# One action with six untyped parameters over 13 objects: 13**6 = 4 826 809 ground actions,
# of which Fast Downward's own grounding keeps one (only o1 is selected). The goal's (sel o1)
# holds initially and no action changes it.
WIDE_DOMAIN = """(define (domain wide) (:requirements :strips)
  (:predicates (sel ?x) (done))
  (:action join :parameters (?a ?b ?c ?d ?e ?f)
    :precondition (and (sel ?a) (sel ?b) (sel ?c) (sel ?d) (sel ?e) (sel ?f))
    :effect (done)))"""
WIDE_TASK = """(define (problem wide-1) (:domain wide)
  (:objects o1 o2 o3 o4 o5 o6 o7 o8 o9 o10 o11 o12 o13)
  (:init (sel o1)) (:goal (and (sel o1) (done))))"""


def wide() -> tuple[Domain, Task]:
    domain = parse_domain(WIDE_DOMAIN)
    return domain, parse_task(WIDE_TASK, domain)


@pytest.fixture
def planner() -> FastDownwardPlanner:
    return FastDownwardPlanner(time_limit=20)


# --------------------------------------------------------------------------- solving


@needs_benchmarks
@pytest.mark.parametrize(("domain_name", "problem", "length"), [
    ("blocksworld", "p02", 6),
    ("grippers", "p02", 11),
    ("tyreworld", "p01", None),
    ("storage", "p03", 3),
])
def test_solves_true_domain(planner, domain_name, problem, length):
    domain, task = load(domain_name, problem)
    result = planner.plan(domain, task, 20)
    assert result.status == "solved"
    assert result.solved
    # The plan has as many steps as Fast Downward's "; cost = N (unit cost)" line says.
    assert len(result.plan) == fd_cost(result.message)
    if length is not None:  # the lengths in benchmarks/llmp/VERIFIED.md
        assert len(result.plan) == length
    states, failed_at = simulate(domain, domain.semantics, task, result.plan)
    assert failed_at is None
    assert task.goal_reached(states[-1])
    assert planner.fd_calls == 1
    assert 0 < result.seconds < 10


@needs_benchmarks
def test_search_string_instead_of_alias():
    planner = FastDownwardPlanner(search="lazy_greedy([ff()])")
    domain, task = load("blocksworld", "p02")
    result = planner.plan(domain, task, 20)
    assert result.status == "solved"
    assert "--search" in planner.command("plan", "d", "p", 20)
    assert "--alias" not in planner.command("plan", "d", "p", 20)
    states, failed_at = simulate(domain, domain.semantics, task, result.plan)
    assert failed_at is None and task.goal_reached(states[-1])


@needs_benchmarks
def test_optimal_search_first_gives_a_shortest_plan():
    # lama-first needs 11 steps on grippers task 2; A* with LM-cut finds the shortest, 9.
    domain, task = load("grippers", "p02")
    planner = FastDownwardPlanner(optimal_seconds=20)
    result = planner.plan(domain, task, 30)
    assert result.status == "solved" and len(result.plan) == 9
    assert planner.fd_calls == 1  # A* answered; lama-first never ran
    command = planner.command("plan", "d", "p", 20, search=OPTIMAL_SEARCH)
    assert command[-2:] == ["--search", OPTIMAL_SEARCH] and "--alias" not in command
    states, failed_at = simulate(domain, domain.semantics, task, result.plan)
    assert failed_at is None and task.goal_reached(states[-1])


@needs_benchmarks
def test_optimal_search_that_runs_out_of_time_falls_back_to_the_configured_one():
    domain, task = load("barman", "p01")  # A* with LM-cut needs far more than 2 s here
    planner = FastDownwardPlanner(optimal_seconds=2)
    result = planner.plan(domain, task, 30)
    assert result.status == "solved"
    assert planner.fd_calls == 2
    states, failed_at = simulate(domain, domain.semantics, task, result.plan)
    assert failed_at is None and task.goal_reached(states[-1])
    # Which search answered depended on timing: the answer is not memoised, and counted.
    assert len(planner._memo) == 0
    assert planner.time_limits_hit() == {"optimal_search": 1}


@needs_benchmarks
@pytest.mark.parametrize(("expansions", "length", "calls"), [(40, 9, 1), (39, 11, 2)])
def test_optimal_search_is_taken_only_within_its_expansions(expansions, length, calls):
    # A* with LM-cut expands exactly 40 states on grippers task 2 (9 steps); lama-first finds
    # 11. The limit alone decides, the same on every run, and both answers are memoised.
    domain, task = load("grippers", "p02")
    for _ in range(2):
        planner = FastDownwardPlanner(optimal_expansions=expansions)
        result = planner.plan(domain, task, 30)
        assert result.status == "solved" and len(result.plan) == length
        assert planner.fd_calls == calls
        assert len(planner._memo) == 1 and planner.time_limits_hit() == {}
    outcome = planner.run_fd(render_domain(domain), render_task(task, domain), 20,
                             search=OPTIMAL_SEARCH, max_expansions=expansions)
    assert outcome.expanded == 40
    assert outcome.status == ("solved" if expansions == 40 else "expansion_limit")


@needs_benchmarks
def test_optimal_search_is_stopped_at_the_first_progress_line_past_its_expansions():
    # On barman task 1, A* would run for minutes; its progress line "f = ..., 1710 expanded"
    # is the first past 1000, and Fast Downward is killed there.
    domain, task = load("barman", "p01")
    planner = FastDownwardPlanner(optimal_expansions=1000)
    outcome = planner.run_fd(render_domain(domain), render_task(task, domain), 60,
                             search=OPTIMAL_SEARCH, max_expansions=1000)
    assert (outcome.status, outcome.expanded, outcome.time_limit_hit) == (
        "expansion_limit", 1710, False)
    result = planner.plan(domain, task, 30)
    assert result.status == "solved" and planner.fd_calls == 3
    states, failed_at = simulate(domain, domain.semantics, task, result.plan)
    assert failed_at is None and task.goal_reached(states[-1])
    assert len(planner._memo) == 1 and planner.time_limits_hit() == {}


@needs_benchmarks
def test_optimal_search_safety_net_is_counted():
    # Under 100 000 expansions but not within 0.5 s: the safety net fires, the configured
    # search answers, and the answer, which depended on timing, is not memoised.
    domain, task = load("barman", "p01")
    planner = FastDownwardPlanner(optimal_expansions=100_000, optimal_seconds=0.5)
    result = planner.plan(domain, task, 30)
    assert result.status == "solved" and planner.fd_calls == 2
    assert planner.time_limits_hit() == {"optimal_search": 1}
    assert len(planner._memo) == 0
    restored = pickle.loads(pickle.dumps(planner))
    assert isinstance(restored, ReportsTimeLimits)
    assert restored.time_limits_hit() == {"optimal_search": 1}
    assert restored._relaxed.ground_limit == planner.relaxed_ground_limit == 200_000


@needs_benchmarks
def test_anytime_alias_keeps_its_best_plan_at_the_time_limit():
    # lama improves its plan until the limit stops it (exit code 23): the last complete plan
    # it wrote is the answer, and, depending on timing, it is not memoised.
    planner = FastDownwardPlanner(alias="lama")
    domain, task = load("barman", "p05")
    result = planner.plan(domain, task, 3)
    assert result.status == "solved"
    states, failed_at = simulate(domain, domain.semantics, task, result.plan)
    assert failed_at is None and task.goal_reached(states[-1])
    assert len(result.plan) == fd_cost(result.message)
    assert planner.memo_hits == 0 and len(planner._memo) == 0


@needs_benchmarks
def test_goal_true_initially_needs_no_planner(planner):
    domain, task = load("blocksworld", "p01")  # its goal holds in the initial state
    result = planner.plan(domain, task, 20)
    assert result.status == "solved"
    assert result.plan == ()
    assert planner.fd_calls == 0


# --------------------------------------------------------------------------- no plan


@needs_benchmarks
@pytest.mark.parametrize(("domain_name", "problem"), [
    ("blocksworld", "p02"), ("grippers", "p02"), ("tyreworld", "p01"), ("storage", "p03"),
    ("barman", "p01"), ("floortile", "p01"), ("termes", "p01"),
])
def test_skeleton_is_unsolvable_at_once(planner, domain_name, problem):
    domain, task = load(domain_name, problem)
    started = time.perf_counter()
    result = planner.plan(domain.skeleton(), task, 20)
    elapsed = time.perf_counter() - started
    assert result.status == "unsolvable"
    assert result.plan is None
    assert result.candidates == ()
    assert planner.fd_calls == 0
    assert elapsed < 0.05


@needs_benchmarks
@pytest.mark.parametrize(("domain_name", "problem"), [
    ("barman", "p01"), ("blocksworld", "p02"), ("floortile", "p04"), ("grippers", "p02"),
    ("storage", "p03"), ("termes", "p01"), ("tyreworld", "p01"),
])
def test_relaxed_check_never_rejects_the_true_domain(domain_name, problem):
    domain, task = load(domain_name, problem)
    for reach in (RelaxedAnalyser().analyse(domain, task), lifted_reachability(domain, task)):
        assert all(reach.achievable(goal) for goal in task.goal)


@needs_benchmarks
def test_relaxed_check_finds_unreachable_goals():
    domain, task = load("tyreworld", "p01")
    hypothesis = without_effect(domain, "inflate", "inflated", positive=True)
    reach = RelaxedAnalyser().analyse(hypothesis, task)
    unreachable = [str(goal) for goal in task.goal if not reach.achievable(goal)]
    assert unreachable == ["(inflated r1)"]


def test_relaxed_check_skips_a_task_too_large_to_ground():
    domain, task = wide()
    planner = FastDownwardPlanner()
    assert planner._relaxed.ground_actions(domain, task) == 13 ** 6
    result = planner.plan(domain, task, 10)
    assert result.status == "solved" and [str(a) for a in result.plan] == [
        "(join o1 o1 o1 o1 o1 o1)"]
    assert planner.relaxed_skipped == 1 and planner._relaxed.enumerated == 0
    assert planner.fd_calls == 1 and planner.time_limits_hit() == {}


def test_lifted_check_needs_reachable_preconditions():
    # join needs (sel ?x); with no sel in the initial state and no action adding it, (done)
    # is out of reach, found without grounding.
    domain, task = wide()
    task = attrs.evolve(task, init=frozenset())
    assert not lifted_reachability(domain, task).achievable(Literal.of("done"))
    planner = FastDownwardPlanner()
    result = planner.plan(domain, task, 10)
    assert result.status == "unsolvable" and "(done)" in result.message
    assert planner.fd_calls == 0 and planner._relaxed.enumerated == 0


@needs_benchmarks
def test_lifted_check_stands_in_for_the_grounded_one():
    # Above relaxed_ground_limit only the lifted check runs; here it finds the same
    # unreachable literal, and so the same candidates.
    domain, task = load("tyreworld", "p01")
    hypothesis = without_effect(domain, "inflate", "inflated", positive=True)
    grounded, lifted = FastDownwardPlanner(), FastDownwardPlanner(relaxed_ground_limit=0)
    expected, result = grounded.plan(hypothesis, task, 20), lifted.plan(hypothesis, task, 20)
    assert (lifted.relaxed_skipped, grounded.relaxed_skipped) == (1, 0)
    assert lifted._relaxed.enumerated == 0
    # 26 ground actions, 13 enumerated: actions with the same parameters share them.
    assert grounded._relaxed.ground_actions(hypothesis, task) == 26
    assert grounded._relaxed.enumerated == 13
    assert result.status == expected.status == "unsolvable"
    assert "(inflated r1)" in result.message
    assert result.candidates == expected.candidates and len(result.candidates) >= 1


MOVE_DOMAIN = """(define (domain hop) (:requirements :strips :equality :negative-preconditions)
  (:predicates (at ?x) (stayed ?x))
  (:action hop :parameters (?x ?y) :precondition (and (at ?x) (not (= ?x ?y)))
    :effect (and (at ?y) (not (at ?x))))
  (:action stay :parameters (?x ?y) :precondition (and (at ?x) (= ?x ?y))
    :effect (stayed ?y)))"""
MOVE_TASK = """(define (problem hop-1) (:domain hop) (:objects a b c)
  (:init (at a)) (:goal (and (at c) (stayed c) (not (= a c)))))"""


def test_relaxed_checks_read_equality_from_the_arguments():
    domain = parse_domain(MOVE_DOMAIN)
    task = parse_task(MOVE_TASK, domain)
    for reach in (RelaxedAnalyser().analyse(domain, task), lifted_reachability(domain, task)):
        assert all(reach.achievable(goal) for goal in task.goal)
    assert not RelaxedAnalyser().analyse(domain, task).achievable(Literal.of("=", "a", "c"))
    result = FastDownwardPlanner().plan(domain, task, 10)
    assert [str(a) for a in result.plan] == ["(hop a c)", "(stay c c)"]
    # With (= ?x ?y) instead, hop goes nowhere: c is out of reach once the arguments are read.
    hop = domain.action("hop").semantics
    stuck = domain.with_semantics(Semantics({**domain.semantics.by_action, "hop": attrs.evolve(
        hop, preconditions={Literal.of("at", "?x"), Literal.of("=", "?x", "?y")})}))
    reach = RelaxedAnalyser().analyse(stuck, task)
    assert [str(g) for g in task.goal if not reach.achievable(g)] == ["(at c)", "(stayed c)"]


@needs_benchmarks
def test_relaxed_check_tracks_negative_preconditions():
    # pickup now needs the arm not to be empty, and no action deletes (arm-empty) any more:
    # pickup can never apply, so b2, on the table, can never be lifted onto b3. A relaxation
    # that ignored negative preconditions would miss this.
    domain, task = load("blocksworld", "p02")
    hypothesis = with_precondition(domain, "pickup", Literal.of("arm-empty", positive=False))
    for action in ("pickup", "unstack"):
        hypothesis = without_effect(hypothesis, action, "arm-empty", positive=False)
    reach = RelaxedAnalyser().analyse(hypothesis, task)
    assert [str(g) for g in task.goal if not reach.achievable(g)] == ["(on b2 b3)"]
    assert reach.achievable(Literal.of("holding", "b3"))
    assert not reach.achievable(Literal.of("arm-empty", positive=False))


def check_candidates(result, domain: Domain, task: Task, planner: FastDownwardPlanner) -> None:
    assert result.status == "unsolvable"
    assert result.plan is None
    assert 1 <= len(result.candidates) <= 3
    lengths = [len(c) for c in result.candidates]
    assert lengths == sorted(lengths, reverse=True)
    assert len({c.actions for c in result.candidates}) == len(result.candidates)
    baseline = goals_holding(task, task.init)
    for candidate in result.candidates:
        assert candidate.source == "fast_downward"
        assert len(candidate) > 0
        # Replayed under the true semantics, each candidate is executable and gets closer.
        states, failed_at = simulate(domain, domain.semantics, task, candidate.actions)
        assert failed_at is None
        assert goals_holding(task, states[-1]) > baseline
    assert planner.fd_calls <= planner.max_fd_calls


@needs_benchmarks
def test_candidates_when_some_goals_are_unreachable(planner):
    domain, task = load("tyreworld", "p01")
    hypothesis = without_effect(domain, "inflate", "inflated", positive=True)
    started = time.perf_counter()
    result = planner.plan(hypothesis, task, 20)
    elapsed = time.perf_counter() - started
    check_candidates(result, domain, task, planner)
    assert "(inflated r1)" in result.message
    # Everything but the tyre's inflation can be done: the best candidate reaches 7 of 8.
    states, _ = simulate(domain, domain.semantics, task, result.candidates[0].actions)
    assert goals_holding(task, states[-1]) == len(task.goal) - 1
    assert elapsed < 10


@needs_benchmarks
def test_candidates_when_fast_downward_proves_unsolvable(planner):
    # pickup needs the arm empty and not empty: relaxed-reachable (negative preconditions are
    # ignored) but unsolvable, so Fast Downward runs on the full goal and then on subsets.
    domain, task = load("blocksworld", "p02")
    hypothesis = with_precondition(domain, "pickup", Literal.of("arm-empty", positive=False))
    result = planner.plan(hypothesis, task, 20)
    check_candidates(result, domain, task, planner)
    assert "exit code" in result.message
    assert [str(a) for a in result.candidates[0].actions] == [
        "(unstack b1 b3)", "(putdown b1)", "(unstack b3 b2)", "(stack b3 b1)"]


@needs_benchmarks
@pytest.mark.long
def test_subgoal_calls_go_on_past_a_safety_net():
    # fill-shot no longer fills the shot: every cocktail is relaxed-reachable, and Fast Downward
    # proves the full goal unsolvable quickly, but a single cocktail leaves a state space too
    # large to exhaust. Each subgoal call hits its safety net, is counted, and the next still
    # runs: which calls run does not depend on time.
    domain, task = load("barman", "p20")
    hypothesis = without_effect(domain, "fill-shot", "contains", positive=True)
    planner = FastDownwardPlanner(max_fd_calls=3, candidate_time_limit=0.5)
    result = planner.plan(hypothesis, task, 8)
    assert result.status == "unsolvable"
    assert result.candidates == ()
    assert planner.fd_calls == 3
    assert planner.time_limits_hit() == {"candidate_search": 2}
    # Proven unsolvable, so memoised although the subgoal calls timed out.
    assert planner.plan(hypothesis, task, 8).status == "unsolvable"
    assert planner.fd_calls == 3


@needs_benchmarks
def test_no_candidates_when_disabled():
    planner = FastDownwardPlanner(candidates=0)
    domain, task = load("tyreworld", "p01")
    result = planner.plan(without_effect(domain, "inflate", "inflated", True), task, 20)
    assert result.status == "unsolvable"
    assert result.candidates == ()
    assert planner.fd_calls == 0


# --------------------------------------------------------------------------- memo, limits


@needs_benchmarks
def test_memo_answers_repeated_hypotheses(planner):
    domain, task = load("tyreworld", "p01")
    hypothesis = without_effect(domain, "inflate", "inflated", positive=True)
    first = planner.plan(hypothesis, task, 20)
    calls = planner.fd_calls
    assert calls > 0
    again = planner.plan(hypothesis, task, 20)
    assert planner.fd_calls == calls
    assert planner.memo_hits == 1
    assert (again.status, again.plan, again.candidates) == (first.status, first.plan,
                                                            first.candidates)
    assert again.seconds < 0.05
    solved = planner.plan(domain, task, 20)
    assert planner.plan(domain, task, 20).plan == solved.plan
    assert planner.fd_calls == calls + 1
    # Another time limit is another key.
    planner.plan(domain, task, 15)
    assert planner.fd_calls == calls + 2


@needs_benchmarks
def test_memo_is_bounded():
    planner = FastDownwardPlanner(memo_size=2)
    tasks = [load("blocksworld", p) for p in ("p02", "p03", "p04")]
    for domain, task in tasks:
        planner.plan(domain.skeleton(), task, 5)
    assert len(planner._memo) == 2
    domain, task = tasks[-1]
    planner.plan(domain.skeleton(), task, 5)
    assert planner.memo_hits == 1
    domain, task = tasks[0]  # the oldest entry was evicted
    planner.plan(domain.skeleton(), task, 5)
    assert planner.memo_hits == 1


@needs_benchmarks
def test_timeout_on_a_hard_task():
    planner = FastDownwardPlanner()
    domain, task = load("floortile", "p04")
    started = time.perf_counter()
    result = planner.plan(domain, task, 1.0)
    elapsed = time.perf_counter() - started
    assert result.status == "timeout"
    assert result.plan is None
    assert elapsed < 1.0 + 3.0
    # Timeouts are not memoised: the same call runs Fast Downward again.
    planner.plan(domain, task, 1.0)
    assert planner.fd_calls == 2
    assert planner.memo_hits == 0
    assert planner.time_limits_hit() == {"search": 2}


# --------------------------------------------------------------------------- failures


@needs_benchmarks
def test_missing_driver_is_unavailable(tmp_path):
    missing = tmp_path / "fast-downward.py"
    planner = FastDownwardPlanner(driver=str(missing))
    domain, task = load("blocksworld", "p02")
    with pytest.raises(BackendUnavailableError) as info:
        planner.plan(domain, task, 5)
    assert str(missing) in str(info.value)
    assert "command:" in str(info.value)


@needs_benchmarks
def test_bogus_alias_is_a_backend_error():
    planner = FastDownwardPlanner(alias="no-such-alias")
    domain, task = load("blocksworld", "p02")
    with pytest.raises(BackendError) as info:
        planner.plan(domain, task, 5)
    error = info.value
    assert error.returncode == 36  # DRIVER_INPUT_ERROR
    assert "exit code 36" in str(error)
    assert "--alias no-such-alias" in str(error)
    assert "fast-downward.py" in str(error)


def test_translator_input_error_is_a_backend_error():
    planner = FastDownwardPlanner()
    domain = "(define (domain d) (:predicates (p)) (:action a :parameters () :effect (q)))"
    problem = "(define (problem t) (:domain d) (:init) (:goal (p)))"
    with pytest.raises(BackendError) as info:
        planner.run_fd(domain, problem, 5)
    assert 30 <= info.value.returncode <= 37
    assert f"exit code {info.value.returncode}" in str(info.value)


def test_parse_plan_ignores_the_cost_line():
    plan, cost = parse_plan("(unstack b1 b3)\n(putdown b1)\n; cost = 2 (unit cost)\n")
    assert plan == (GroundAction("unstack", ("b1", "b3")), GroundAction("putdown", ("b1",)))
    assert cost == 2


def test_find_driver_points_into_the_wheel():
    driver = find_driver()
    assert driver.name == "fast-downward.py"
    assert driver.parent.name == "downward"
    assert driver.is_file()


# --------------------------------------------------------------------------- plugin


def test_factory_rejects_unknown_parameters():
    with pytest.raises(ConfigError) as info:
        factory(None, time_limit=5, heuristic="ff")
    message = str(info.value)
    assert "heuristic" in message
    for name in ("alias", "search", "time_limit", "memory_limit", "candidates"):
        assert name in message


def test_factory_rejects_bad_values():
    with pytest.raises(ConfigError):
        factory(None, alias="lama-first", search="astar(blind())")
    with pytest.raises(ConfigError):
        factory(None, time_limit=0)
    with pytest.raises(ConfigError):
        factory(None, max_fd_calls=0)
    with pytest.raises(ConfigError):
        factory(None, optimal_seconds=-1)
    for name in ("optimal_expansions", "relaxed_ground_limit"):
        for value in (-1, 2.5, True):
            with pytest.raises(ConfigError):
                factory(None, **{name: value})


def test_factory_builds_the_planner():
    planner = factory(None, alias="lama", time_limit=5, memory_limit="2G", candidates=1)
    assert isinstance(planner, FastDownwardPlanner)
    assert isinstance(planner, Planner)
    assert (planner.alias, planner.time_limit, planner.candidates) == ("lama", 5, 1)
    command = planner.command("plan", "domain.pddl", "problem.pddl", 5)
    assert command[command.index("--overall-memory-limit") + 1] == "2G"
    assert command[command.index("--overall-time-limit") + 1] == "5s"
    assert set(PARAMETERS) == {"alias", "search", "time_limit", "memory_limit", "candidates",
                               "max_fd_calls", "candidate_time_limit", "memo_size",
                               "optimal_expansions", "optimal_seconds", "relaxed_ground_limit",
                               "driver"}


@needs_benchmarks
def test_plugin_is_found_through_entry_points():
    names = {ep.name: ep.value for ep in metadata.entry_points(group="psalm")}
    assert names.get("fast_downward") == "psalm_plugins.fast_downward"
    registry = Registry.from_plugin_manager(get_plugin_manager())
    assert "fast_downward" in registry.names("planner")
    domain, task = load("blocksworld", "p02")
    context = BuildContext(skeleton=domain.skeleton(), task=task)
    planner = registry.factory("planner", "fast_downward")(context, time_limit=10)
    assert isinstance(planner, FastDownwardPlanner)
    assert planner.plan(domain, task, 10).plan is not None


def test_the_satisficing_variant_drops_the_optimal_search_and_counts_with_the_planner():
    from psalm_core.components import OffersSatisficing

    planner = FastDownwardPlanner(optimal_expansions=100_000, optimal_seconds=5.0)
    assert isinstance(planner, OffersSatisficing)
    quick = planner.satisficing()
    assert (quick.optimal_expansions, quick.optimal_seconds) == (0, 0.0)
    assert planner.optimal_expansions == 100_000
    quick._limit_hit("search")
    assert planner.time_limits_hit() == {"search": 1}
