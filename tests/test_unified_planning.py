"""The unified-planning adapter (plugins/psalm-unified-planning): a problem built in UP code
learned exactly through UP's SequentialSimulator, with and without reasons, planned by UP's
planners, and the learned domain read back and solved by UP.

The tests skip where unified-planning or the adapter is not installed, unless
PSALM_REQUIRE_ADAPTERS=1 (as CI sets it), where they fail.
"""

from __future__ import annotations

import ast
import json
import os
import pickle
import random
from pathlib import Path

import attrs
import pytest

if os.environ.get("PSALM_REQUIRE_ADAPTERS") != "1":
    pytest.importorskip("unified_planning", reason="unified-planning is not installed")
    pytest.importorskip("psalm_unified_planning",
                        reason="pip install -e plugins/psalm-unified-planning")

import psalm_unified_planning as up_adapter
from unified_planning.engines import (
    LogLevel,
    LogMessage,
    PlanGenerationResult,
    PlanGenerationResultStatus,
    ValidationResultStatus,
)
from unified_planning.engines.pddl_planner import PDDLPlanner
from unified_planning.model import Problem
from unified_planning.shortcuts import (
    BoolType,
    Equals,
    Fluent,
    InstantaneousAction,
    Not,
    Object,
    OneshotPlanner,
    Or,
    PlanValidator,
    UserType,
)

from psalm_core.components import BuildContext, KeepsState, ReportsTimeLimits
from psalm_core.config import ComponentSpec, named_config
from psalm_core.errors import BackendError, ConfigError
from psalm_core.grounding import GroundingIndex, simulate
from psalm_core.loop import Learner
from psalm_core.pddl_io import parse_domain
from psalm_core.registry import default_registry
from psalm_core.types import ActionSemantics, Atom, GroundAction, Literal, Semantics
from psalm_plugins.simulator import SimulatorEnvironment

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "plugins" / "psalm-unified-planning"


def blocks_problem() -> Problem:
    """Three blocks in UP code, with names UP's PDDL writer must change ("Pick Up", "OnTable",
    "A"): A on C on B, B on the table; the goal B on C on A."""
    block = UserType("Block")
    on = Fluent("On", BoolType(), x=block, y=block)
    on_table = Fluent("OnTable", BoolType(), x=block)
    clear = Fluent("Clear", BoolType(), x=block)
    hand_empty = Fluent("HandEmpty", BoolType())
    holding = Fluent("Holding", BoolType(), x=block)

    def action(name, pre, add, delete, **params):
        made = InstantaneousAction(name, **params)
        args = {p.name: p for p in made.parameters}
        for condition in pre(**args):
            made.add_precondition(condition)
        for fact in add(**args):
            made.add_effect(fact, True)
        for fact in delete(**args):
            made.add_effect(fact, False)
        return made

    actions = [
        action("Pick Up", lambda x: (clear(x), on_table(x), hand_empty),
               lambda x: (holding(x),), lambda x: (clear(x), on_table(x), hand_empty),
               x=block),
        action("Put Down", lambda x: (holding(x),),
               lambda x: (clear(x), on_table(x), hand_empty), lambda x: (holding(x),),
               x=block),
        action("Stack", lambda x, y: (holding(x), clear(y)),
               lambda x, y: (on(x, y), clear(x), hand_empty),
               lambda x, y: (holding(x), clear(y)), x=block, y=block),
        action("Unstack", lambda x, y: (on(x, y), clear(x), hand_empty),
               lambda x, y: (holding(x), clear(y)),
               lambda x, y: (on(x, y), clear(x), hand_empty), x=block, y=block),
    ]
    problem = Problem("Three Blocks")
    for fluent in (on, on_table, clear, hand_empty, holding):
        problem.add_fluent(fluent, default_initial_value=False)
    for made in actions:
        problem.add_action(made)
    a, b, c = (Object(name, block) for name in ("A", "B", "C"))
    problem.add_objects([a, b, c])
    for fact in (on(a, c), on(c, b), on_table(b), clear(a), hand_empty):
        problem.set_initial_value(fact, True)
    problem.add_goal(on(b, c))
    problem.add_goal(on(c, a))
    return problem


def moves_problem() -> Problem:
    """One robot between two rooms, with an inequality precondition."""
    room = UserType("Room")
    at = Fluent("At", BoolType(), r=room)
    move = InstantaneousAction("Move", src=room, dst=room)
    src, dst = move.parameters
    move.add_precondition(at(src))
    move.add_precondition(Not(Equals(src, dst)))
    move.add_effect(at(src), False)
    move.add_effect(at(dst), True)
    problem = Problem("moves")
    problem.add_fluent(at, default_initial_value=False)
    problem.add_action(move)
    left, right = Object("left", room), Object("right", room)
    problem.add_objects([left, right])
    problem.set_initial_value(at(left), True)
    problem.add_goal(at(right))
    return problem


@pytest.fixture(scope="module")
def translation():
    return up_adapter.translate(blocks_problem())


def _run(translation, tmp_path, **changes):
    config = named_config("explore").evolve(**changes)
    learner = Learner.create(config, translation.skeleton, translation.task,
                             true_domain=translation.domain, run_dir=tmp_path)
    return learner, learner.run()


@pytest.fixture(scope="module")
def with_reasons(translation, tmp_path_factory):
    """explore with the simulator's reasons, resets, and the UP planner (Fast Downward)."""
    environment = up_adapter.UnifiedPlanningEnvironment(translation)
    return _run(translation, tmp_path_factory.mktemp("up-reasons") / "run",
                environment=environment,
                planner=ComponentSpec("unified_planning", {"engine": "fast-downward"}))


# --------------------------------------------------------------------------- the plugin


def test_the_plugin_registers_an_environment_and_a_planner():
    _, registry = default_registry()
    assert registry.owners[("environment", "unified_planning")] == "unified_planning"
    assert registry.owners[("planner", "unified_planning")] == "unified_planning"
    assert {"fast-downward", "pyperplan"} <= set(up_adapter.installed_planners())


def test_the_package_imports_no_other_plugin():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module] if isinstance(node, ast.ImportFrom) and node.module
                     else [])
            found += [f"{path.name} imports {n}" for n in names
                      if n.split(".")[0] == "psalm_plugins"]
    assert len(list(PACKAGE.rglob("*.py"))) >= 4 and found == []


# --------------------------------------------------------------------------- translation


def test_both_sides_name_actions_predicates_and_objects_alike(translation):
    skeleton, task = translation.skeleton, translation.task
    assert [a.signature() for a in skeleton.actions] == [
        "(pick_up ?x - block)", "(put_down ?x - block)", "(stack ?x - block ?y - block)",
        "(unstack ?x - block ?y - block)"]
    assert [p.name for p in skeleton.predicates] == ["on", "ontable", "clear", "handempty",
                                                     "holding"]
    assert all(not a.semantics.preconditions and not a.semantics.effects
               for a in skeleton.actions)
    assert [o.name for o in task.objects] == ["a", "b", "c"]
    assert Atom("on", ("a", "c")) in task.init
    assert set(task.goal) == {Literal.of("on", "b", "c"), Literal.of("on", "c", "a")}
    instance = translation.action_instance(GroundAction("pick_up", ("a",)))
    assert (instance.action.name, str(instance.actual_parameters[0])) == ("Pick Up", "A")
    assert translation.ground_action(instance) == GroundAction("pick_up", ("a",))
    unstack = translation.domain.action("unstack").semantics
    assert Literal.of("on", "?x", "?y") in unstack.preconditions
    assert Literal.of("handempty", positive=False) in unstack.effects


def test_a_problem_beyond_strips_is_refused_in_one_line():
    problem = moves_problem()
    move = problem.action("Move")
    at = problem.fluent("At")
    move.add_precondition(Or(*(at(o) for o in problem.all_objects)))
    with pytest.raises(ConfigError, match=r"psalm learns typed STRIPS domains; the UP problem "
                                          r"'moves' has DISJUNCTIVE_CONDITIONS$"):
        up_adapter.translate(problem)
    with pytest.raises(ConfigError, match="expected a unified_planning Problem, got str"):
        up_adapter.translate("moves")


# --------------------------------------------------------------------------- environment


@pytest.mark.parametrize("resets", ["always", "never"])
def test_feedback_is_that_of_psalms_simulator(translation, resets):
    """UP's simulator, read through the adapter, tells what psalm's own simulator tells for
    the same plans: transitions, failures with every reason, goals, start states."""
    environment = up_adapter.UnifiedPlanningEnvironment(translation, resets=resets)
    reference = SimulatorEnvironment(translation.domain, translation.task, resets=resets)
    index = GroundingIndex.build(translation.skeleton, translation.task)
    rng = random.Random(3)
    failures = 0
    for number in range(120):
        plan = [index.random_action(rng) for _ in range(rng.randint(1, 6))]
        feedback = environment.execute(plan)
        assert feedback == reference.execute(plan)
        failures += feedback.failure is not None
        if number == 60:  # a run state is saved and resumed mid-run
            environment = pickle.loads(pickle.dumps(environment))
    assert environment.state() == reference.state()
    assert 40 < failures < 120


def test_a_failure_lists_every_unsatisfied_precondition(translation):
    environment = up_adapter.UnifiedPlanningEnvironment(translation)
    feedback = environment.execute([GroundAction("unstack", ("a", "c")),
                                    GroundAction("stack", ("a", "b"))])
    assert feedback.reasons == "all" and feedback.effects_complete
    assert feedback.transitions[0].added == {Atom("holding", ("a",)), Atom("clear", ("c",))}
    assert feedback.failure.step == 1
    assert feedback.failure.unsatisfied == (Literal.of("clear", "b"),)


def test_a_simulator_that_cannot_list_conditions_gives_no_reasons(translation, monkeypatch):
    monkeypatch.setattr(up_adapter.UnifiedPlanningEnvironment, "_lists_conditions",
                        lambda self: False)
    environment = up_adapter.UnifiedPlanningEnvironment(translation)
    feedback = environment.execute([GroundAction("unstack", ("a", "c")),
                                    GroundAction("stack", ("a", "b"))])
    assert environment.reasons == feedback.reasons == "none"
    assert len(feedback.transitions) == 1 and feedback.failure.step == 1
    assert feedback.failure.unsatisfied == ()


def test_an_inequality_that_fails_is_reported_as_psalm_reports_it():
    environment = up_adapter.UnifiedPlanningEnvironment(up_adapter.translate(moves_problem()))
    feedback = environment.execute([GroundAction("move", ("right", "right"))])
    assert feedback.failure.unsatisfied == (Literal(Atom("=", ("right", "right")), False),
                                            Literal.of("at", "right"))
    assert environment.execute([GroundAction("move", ("left", "right"))]).goal_reached


def test_the_registered_environment_reads_pddl_files_and_checks_the_task(translation,
                                                                          tmp_path):
    (tmp_path / "domain.pddl").write_text(translation.domain_text)
    (tmp_path / "problem.pddl").write_text(translation.problem_text)
    _, registry = default_registry()
    context = BuildContext(skeleton=translation.skeleton, task=translation.task,
                           registry=registry, resets="never")
    files = {"domain_file": str(tmp_path / "domain.pddl"),
             "problem_file": str(tmp_path / "problem.pddl")}
    environment = context.build("environment", ComponentSpec("unified_planning", files))
    assert isinstance(environment, KeepsState) and environment.resets == "never"
    assert environment.state() == translation.task.init
    other = BuildContext(skeleton=translation.skeleton, task=up_adapter.translate(
        moves_problem()).task, registry=registry)
    with pytest.raises(ConfigError, match=r"differ in their objects \(only in the problem: "
                                          r"a, b, c; only in the task: left, right"):
        other.build("environment", ComponentSpec("unified_planning", files))
    with pytest.raises(ConfigError, match="takes domain_file and problem_file together"):
        context.build("environment", ComponentSpec("unified_planning",
                                                   {"domain_file": files["domain_file"]}))
    with pytest.raises(ConfigError, match=r"missing\.pddl does not exist"):
        context.build("environment", ComponentSpec("unified_planning", {
            **files, "problem_file": str(tmp_path / "missing.pddl")}))
    with pytest.raises(ConfigError, match="needs the true domain"):
        context.build("environment", "unified_planning")
    with pytest.raises(ConfigError, match="no installed UP simulator 'tamer'; installed: "
                                          "sequential_simulator"):
        context.build("environment", ComponentSpec("unified_planning",
                                                   {**files, "simulator": "tamer"}))
    with pytest.raises(ConfigError, match="resets must be one of always, never; got 'daily'"):
        up_adapter.UnifiedPlanningEnvironment(translation, resets="daily")


# --------------------------------------------------------------------------- learning


def test_learns_exactly_with_the_simulators_reasons_and_the_up_planner(with_reasons):
    learner, summary = with_reasons
    assert (summary.stop_reason, summary.recall, summary.precision) == ("goal_reached", 1.0,
                                                                        1.0)
    assert summary.undecided == {}
    assert (summary.executed_steps, summary.resets) == (20, 8)
    planner = learner.state.components.planner
    assert isinstance(planner, up_adapter.UnifiedPlanningPlanner) and planner.calls >= 1


def test_learns_exactly_online_without_reasons(translation, tmp_path):
    environment = up_adapter.UnifiedPlanningEnvironment(translation, resets="never")
    _, summary = _run(translation, tmp_path / "run", environment=environment,
                      errors="none", resets="never")
    assert (summary.stop_reason, summary.recall, summary.precision) == ("goal_reached", 1.0,
                                                                        1.0)
    assert summary.undecided == {} and summary.resets == 0
    assert summary.executed_steps == 25


def test_the_learned_domain_loads_into_up_and_its_plan_is_valid(with_reasons, translation):
    learner, _ = with_reasons
    learned_file = learner.run_dir / "learned-domain.pddl"
    problem = up_adapter.learned_problem(learned_file, translation)
    with OneshotPlanner(name="pyperplan") as planner:
        answer = planner.solve(problem)
    assert answer.status in (PlanGenerationResultStatus.SOLVED_SATISFICING,
                             PlanGenerationResultStatus.SOLVED_OPTIMALLY)
    steps = [GroundAction(a.action.name, tuple(p.object().name for p in a.actual_parameters))
             for a in answer.plan.actions]
    with PlanValidator(name="sequential_plan_validator") as validator:
        verdict = validator.validate(translation.problem, translation.plan(steps))
    assert verdict.status == ValidationResultStatus.VALID and len(steps) >= 4


# --------------------------------------------------------------------------- planner


def _planner(**params):
    _, registry = default_registry()
    return registry.factory("planner", "unified_planning")(None, **params)


@pytest.mark.parametrize("engine,chosen", [("fast-downward", "Fast Downward"),
                                           ("pyperplan", "Pyperplan"), (None, "Fast Downward")])
def test_the_planner_solves_with_the_engine_named_within_the_time_limit(
        translation, monkeypatch, engine, chosen):
    limits = []
    solve = PDDLPlanner._solve

    def watched(self, problem, heuristic=None, timeout=None, output_stream=None):
        limits.append(timeout)
        return solve(self, problem, heuristic, timeout, output_stream)

    monkeypatch.setattr(PDDLPlanner, "_solve", watched)
    planner = _planner(engine=engine)
    result = planner.plan(translation.domain, translation.task, 7.5)
    assert result.status == "solved" and result.message.startswith(f"UP planner {chosen}:")
    states, failed_at = simulate(translation.domain, translation.domain.semantics,
                                 translation.task, result.plan)
    assert failed_at is None and translation.task.goal_reached(states[-1])
    # Fast Downward runs through UP's PDDLPlanner, pyperplan in process.
    assert limits == ([] if engine == "pyperplan" else [7.5])
    assert isinstance(planner, ReportsTimeLimits) and planner.time_limits_hit() == {}
    restored = pickle.loads(pickle.dumps(planner))
    assert (restored.engine, restored.calls, planner.calls) == (engine, 1, 1)


def test_no_plan_is_unsolvable_with_candidates_for_part_of_the_goal(translation):
    # A hypothesis where stack puts nothing on anything: (on b c) is out of reach.
    domain = translation.domain
    stack = domain.action("stack")
    hypothesis = domain.with_semantics(Semantics({
        **domain.semantics.by_action,
        "stack": ActionSemantics(stack.semantics.preconditions, {
            lit for lit in stack.semantics.effects if lit.atom.predicate != "on"})}))
    task = attrs.evolve(translation.task,
                        goal=(Literal.of("holding", "a"), Literal.of("on", "b", "c")))
    result = _planner(engine="fast-downward").plan(hypothesis, task, 20)
    assert result.status == "unsolvable" and result.plan is None
    assert "found no plan" in result.message
    assert [c.actions for c in result.candidates] == [(GroundAction("unstack", ("a", "c")),)]


def test_engine_failures_name_the_engine_and_its_output(translation, monkeypatch):
    negative = parse_domain(translation.domain_text.replace(
        "(:action put_down\n  :parameters ( ?x - block)\n  :precondition (and (holding ?x))",
        "(:action put_down\n  :parameters ( ?x - block)\n  :precondition (and (holding ?x) "
        "(not (on ?x ?x)))").replace(":typing", ":typing :negative-preconditions"))
    assert Literal.of("on", "?x", "?x", positive=False) in \
        negative.action("put_down").semantics.preconditions
    with pytest.raises(BackendError, match=r"UP planner pyperplan cannot take the problem .*"
                                           r"does not support NEGATIVE_CONDITIONS"):
        _planner(engine="pyperplan").plan(negative, translation.task, 20)

    def crash(self, problem, heuristic=None, timeout=None, output_stream=None):
        return PlanGenerationResult(PlanGenerationResultStatus.INTERNAL_ERROR, None,
                                    engine_name=self.name, log_messages=[
                                        LogMessage(LogLevel.ERROR, "translator: bad input")])

    monkeypatch.setattr(PDDLPlanner, "_solve", crash)
    with pytest.raises(BackendError, match=r"UP planner Fast Downward failed: INTERNAL_ERROR "
                                           r".*output tail: translator: bad input"):
        _planner(engine="fast-downward").plan(translation.domain, translation.task, 20)


def test_bad_planner_parameters_are_one_line():
    with pytest.raises(ConfigError, match="no installed UP one-shot planner 'lama'; "
                                          "installed: fast-downward, fast-downward-opt"):
        _planner(engine="lama")
    with pytest.raises(ConfigError, match=r"unknown parameter.*alias"):
        _planner(alias="lama-first")
    with pytest.raises(ConfigError, match="time_limit must be positive"):
        _planner(time_limit=0)
    with pytest.raises(ConfigError, match="engine_params must be a mapping"):
        _planner(engine_params="fast")


def test_psalm_learn_takes_the_environment_by_its_registered_name(llmp, tmp_path, capsys):
    from psalm_core.cli import main

    runs = {}
    for env in ("unified_planning", "simulator"):
        out = tmp_path / env
        assert main(["learn", str(llmp / "grippers"), "--task", "1", "--env", env,
                     "--errors", "none", "--resets", "never", "--out", str(out)]) == 0
        runs[env] = json.loads((out / "summary.json").read_text())
    # UP's simulator gives the feedback psalm's does: the same run, step for step.
    up, simulator = runs["unified_planning"], runs["simulator"]
    assert (up["executed_steps"], up["recall"], up["precision"], up["stop_reason"]) == (
        simulator["executed_steps"], 1.0, 1.0, "goal_reached")
    assert main(["learn", "grippers", "--env", "no_such_env", "--out",
                 str(tmp_path / "bad")]) == 1
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        "psalm: error: unknown environment 'no_such_env'; known: pddlgym, simulator, "
        "unified_planning, val")
