"""The psalm-pddlgym plugin: psalm's skeleton, task and true domain read from PDDLGym's own
parse, plans executed by PDDLGym's ``env.step``, and learning a PDDLGym domain online without
reasons."""

from __future__ import annotations

import importlib.util
import os
import pickle
import random

import pytest

# CI sets PSALM_REQUIRE_ADAPTERS where it installs the adapters, so that these never skip there.
# pddlgym is only looked for here, not imported: once imported (130 MB, with gym and
# scikit-image) it would slow every backend the test process forks; these tests run last.
if importlib.util.find_spec("pddlgym") is None:
    if os.environ.get("PSALM_REQUIRE_ADAPTERS") == "1":
        raise ImportError("pddlgym is not installed, and PSALM_REQUIRE_ADAPTERS=1")
    pytest.skip("pddlgym is not installed (pip install -e plugins/psalm-pddlgym)",
                allow_module_level=True)

import psalm_pddlgym

from psalm_core.cli import main
from psalm_core.components import BuildContext
from psalm_core.config import ComponentSpec, named_config
from psalm_core.errors import ConfigError
from psalm_core.grounding import GroundingIndex, binding, ground_literals
from psalm_core.loop import Learner
from psalm_core.registry import default_registry
from psalm_core.types import Atom, GroundAction, Literal, TypedName

pytestmark = pytest.mark.heavy_import

BLOCKS = "PDDLEnvBlocks-v0"
HANOI = "PDDLEnvHanoi-v0"


def _context(env_id: str, resets: str = "never", problem_index: int = 0) -> BuildContext:
    skeleton, task = psalm_pddlgym.skeleton_and_task(env_id, problem_index)
    _, registry = default_registry()
    return BuildContext(skeleton=skeleton, task=task,
                        true_domain=psalm_pddlgym.true_domain(env_id), registry=registry,
                        resets=resets)


def _environment(env_id: str, resets: str = "never", problem_index: int = 0):
    spec = ComponentSpec("pddlgym", {"env_id": env_id, "problem_index": problem_index})
    return _context(env_id, resets, problem_index).build("environment", spec)


def test_the_skeleton_and_task_come_from_pddlgyms_parse():
    skeleton, task = psalm_pddlgym.skeleton_and_task(BLOCKS, 0)
    assert skeleton.name == "blocks" and skeleton.types == {"block": "object",
                                                             "robot": "object"}
    # The action predicates are actions, not predicates of the state.
    assert [p.name for p in skeleton.predicates] == ["clear", "handempty", "handfull",
                                                     "holding", "on", "ontable"]
    # Each action has its action predicate's parameters, then its operator's own.
    assert [a.signature() for a in skeleton.actions] == [
        "(pickup ?x - block ?robot - robot)", "(putdown ?x - block ?robot - robot)",
        "(stack ?x - block ?y - block ?robot - robot)",
        "(unstack ?x - block ?y - block ?robot - robot)"]
    assert all(len(a.semantics) == 0 for a in skeleton.actions)
    assert skeleton.action("unstack").description.startswith(
        "The environment's action (unstack ?x), carried out by its operator unstack")
    assert not skeleton.allows_negative_preconditions  # the file declares :strips :typing
    assert task.name == "problem1" and task.domain_name == "blocks"
    assert {o.name for o in task.objects} == {"a", "b", "c", "d", "robot"}
    assert TypedName("robot", "robot") in task.objects
    assert Atom("handempty", ("robot",)) in task.init and len(task.init) == 9
    assert set(task.goal) == {Literal.of("on", "d", "c"), Literal.of("on", "c", "b"),
                              Literal.of("on", "b", "a")}


def test_the_true_domain_is_each_operator_less_its_action_predicate():
    unstack = psalm_pddlgym.true_domain(BLOCKS).action("unstack").semantics
    assert {str(lit) for lit in unstack.preconditions} == {
        "(on ?x ?y)", "(clear ?x)", "(handempty ?robot)"}
    assert {str(lit) for lit in unstack.effects} == {
        "(holding ?x)", "(clear ?y)", "(not (clear ?x))", "(not (handempty ?robot))",
        "(handfull ?robot)", "(not (on ?x ?y))"}


def test_a_failed_step_says_only_that_it_failed_and_changes_nothing():
    environment = _environment(BLOCKS, "never")
    gym_state = environment._env.unwrapped.get_state
    pick = GroundAction("pickup", ("a", "robot"))
    first = environment.execute([pick, GroundAction("stack", ("a", "b", "robot"))])
    assert first.failure is None and first.reasons == "none"
    stacked = environment.state()
    assert Atom("on", ("a", "b")) in stacked and Atom("on", ("a", "b")) in first.transitions[
        1].added
    before = gym_state()
    # PDDLGym's own signal: no operator can put a block down that nothing holds.
    refused = environment.execute([GroundAction("putdown", ("c", "robot"))])
    # And one that binds ?y itself: a is on b, so unstack names b, never c.
    wrong_binding = environment.execute([GroundAction("unstack", ("a", "c", "robot"))])
    for feedback in (refused, wrong_binding):
        assert feedback.failure is not None and feedback.failure.step == 0
        assert feedback.failure.unsatisfied == () and feedback.reasons == "none"
        assert feedback.transitions == () and feedback.start == stacked
    assert environment.state() == stacked and gym_state() == before
    right = environment.execute([GroundAction("unstack", ("a", "b", "robot"))])
    assert right.failure is None and right.transitions[0].deleted == {
        Atom("on", ("a", "b")), Atom("clear", ("a",)), Atom("handempty", ("robot",))}


def test_resets_always_starts_every_plan_from_the_same_problem():
    environment = _environment(BLOCKS, "always", problem_index=1)
    task = environment.task
    pick = GroundAction("pickup", ("a", "robot"))
    assert environment.execute([pick]).start is None
    again = environment.execute([pick])
    assert again.failure is None and environment.state() == task.init
    assert task.name == "problem3"


def _applicable(domain, actions, state):
    return [a for a in actions if all(
        lit.holds_in(state) for lit in ground_literals(
            domain.action(a.name).semantics.preconditions,
            binding(domain.action(a.name), a)))]


@pytest.mark.parametrize("env_id", [BLOCKS, HANOI])
def test_the_true_domain_does_what_the_environment_does(env_id):
    """Random walks, executed by PDDLGym and by psalm's simulator on the true domain, fail at
    the same step and leave the same state; half the steps are chosen among those the true
    domain allows, the others among all."""
    gym_env = _environment(env_id, "never")
    context = _context(env_id, "never")
    simulator = context.build("environment", "simulator")
    actions = GroundingIndex.build(context.skeleton, context.task).actions
    rng = random.Random(3)
    executed = failed = 0
    for _ in range(60):
        allowed = _applicable(context.true_domain, actions, simulator.state())
        step = rng.choice(allowed if allowed and rng.random() < 0.5 else actions)
        ours, theirs = gym_env.execute([step]), simulator.execute([step])
        assert (ours.failure is None) == (theirs.failure is None), step
        assert gym_env.state() == simulator.state()
        executed += ours.failure is None
        failed += ours.failure is not None
    assert executed >= 20 and failed >= 20


def test_a_saved_environment_goes_on_where_it_was():
    environment = _environment(HANOI, "never")
    move = GroundAction("move", ("d1", "peg3", "d2"))
    assert environment.execute([move]).failure is None
    restored = pickle.loads(pickle.dumps(environment))
    assert restored.state() == environment.state() != environment.task.init
    back = GroundAction("move", ("d1", "d2", "peg3"))
    assert restored.execute([back]).failure is None
    assert restored.state() == environment.task.init


def test_bad_input_is_one_clear_error():
    with pytest.raises(ConfigError, match=r"unknown PDDLGym environment 'PDDLEnvBlockz-v0'; "
                                          r"did you mean PDDLEnvBlocks-v0"):
        psalm_pddlgym.skeleton_and_task("PDDLEnvBlockz-v0")
    with pytest.raises(ConfigError, match=r"problem index 5 is out of range: PDDLEnvBlocks-v0 "
                                          r"has 5 problems, indexed 0 to 4"):
        psalm_pddlgym.skeleton_and_task(BLOCKS, 5)
    with pytest.raises(ConfigError, match="the action move is carried out by 3 operators"):
        psalm_pddlgym.true_domain("PDDLEnvSokoban-v0")
    context = _context(BLOCKS)
    with pytest.raises(ConfigError, match="needs env_id"):
        context.build("environment", ComponentSpec("pddlgym"))
    with pytest.raises(ConfigError, match="allowed: env_id, problem_index"):
        context.build("environment", ComponentSpec("pddlgym", {"env_id": BLOCKS, "seed": 1}))
    with pytest.raises(ConfigError, match="the run's task problem1 is not problem 1"):
        context.build("environment", ComponentSpec("pddlgym", {"env_id": BLOCKS,
                                                               "problem_index": 1}))


@pytest.mark.long
def test_online_without_reasons_learns_visit_all_exactly(tmp_path, lower_bound):
    env_id = "PDDLEnvVisit_all-v0"
    skeleton, task = psalm_pddlgym.skeleton_and_task(env_id, 0)
    config = named_config("explore").evolve(
        environment=ComponentSpec("pddlgym", {"env_id": env_id, "problem_index": 0}),
        errors="none", resets="never")
    learner = Learner.create(config, skeleton, task, true_domain=psalm_pddlgym.true_domain(
        env_id), run_dir=tmp_path / "run")
    summary = learner.run()
    # Exact over every literal an execution can decide (benchmarks/lower_bound.py); the
    # learned domain keeps the two preconditions no reasonless failure can show: the mirror
    # of (connected ...), which holds with it everywhere, and (visited ?curpos), which holds
    # wherever the robot is.
    true_domain = psalm_pddlgym.true_domain(env_id)
    found = lower_bound.reasonless_bound(true_domain, task, 10_000)
    assert found is not None and found["online"] == 7
    learned = learner.state.components.memory.final()
    assert lower_bound.decidable_mismatches(found, learned, true_domain.semantics) == []
    assert sorted(map(str, learned["move"].preconditions)) == [
        "(at-robot ?curpos)", "(connected ?curpos ?nextpos)", "(connected ?nextpos ?curpos)",
        "(visited ?curpos)"]
    assert summary.success and (summary.recall, summary.precision) == (1.0, 0.7143)
    assert (summary.resets, summary.llm_calls, summary.executed_steps) == (0, 0, 23)
    assert summary.errors == "none" and summary.reset_mode == "never"
    # Left open without a proof: no-op effects, which a difference of observed states cannot
    # show; so the run ends with undecided_left.
    assert summary.stop_reason == "undecided_left"


def test_the_command_line_says_bad_input_in_one_line(capsys):
    assert main(["pddlgym", "learn", "PDDLEnvBlockz-v0"]) == 1
    assert capsys.readouterr().err.splitlines()[-1] == (
        "psalm: error: unknown PDDLGym environment 'PDDLEnvBlockz-v0'; did you mean "
        "PDDLEnvBlocks-v0, PDDLEnvBlocksTest-v0, PDDLEnvGlibblocks-v0?")


@pytest.mark.long
def test_online_without_reasons_learns_blocks_exactly(tmp_path):
    env_id = "PDDLEnvBlocks-v0"
    skeleton, task = psalm_pddlgym.skeleton_and_task(env_id, 0)
    config = named_config("explore").evolve(
        environment=ComponentSpec("pddlgym", {"env_id": env_id, "problem_index": 0}),
        errors="none", resets="never")
    summary = Learner.create(config, skeleton, task, true_domain=psalm_pddlgym.true_domain(
        env_id), run_dir=tmp_path / "run").run()
    # The learned domain is the environment's: the preconditions never isolated, such as
    # (handempty ?robot) for unstack, are among those that held before every success.
    assert summary.success and (summary.recall, summary.precision) == (1.0, 1.0)
    assert (summary.resets, summary.llm_calls, summary.executed_steps) == (0, 0, 118)
