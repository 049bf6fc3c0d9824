"""Exploration with a language model on top, through litellm with models that answer from a
script: the model proposes plans (``explore-llm``) or predicts semantics (``explore-llm-prior``);
only feedback settles literals, so a wrong model costs steps and never a wrong literal."""

from __future__ import annotations

import importlib.util

import pytest

# NOTE: litellm is looked for here, not imported: imported, it holds 250 MB in the test
# process, and every later fork of a backend is slower (see conftest.py).
if importlib.util.find_spec("litellm") is None:
    pytest.skip("the llm extra is not installed (pip install -e '.[llm]')",
                allow_module_level=True)
pytestmark = pytest.mark.litellm

from psalm_core.candidates import parse_literal
from psalm_core.config import ComponentSpec, named_config
from psalm_core.loop import Learner
from psalm_core.metrics import IMPLIED, NEVER_FALSIFIABLE
from psalm_core.problems import PAPER_TRAINING_TASK
from psalm_core.types import LiteralStatus, SemanticsPrediction
from psalm_plugins.llm import with_model
from psalm_plugins.llm.explore import LLMThenExplore
from psalm_plugins.llm.testing import OracleModel, OracleNoise, script_provider
from psalm_plugins.settled import SettledMemory

MODEL = "psalm-script/oracle"


def learn(folder, name, config, tmp_path, noise=None, seed=0):
    task = folder.task(PAPER_TRAINING_TASK[name])
    oracle = OracleModel(folder.domain, task, noise or OracleNoise(), seed=seed)
    config = with_model(config, MODEL, cache=str(tmp_path / "cache"), backoff=0)
    with script_provider({"oracle": oracle}):
        learner = Learner.create(config.evolve(seed=seed), folder.domain.skeleton(), task,
                                 true_domain=folder.domain, run_dir=tmp_path / "run")
        summary = learner.run()
    return learner, summary, oracle


def exact(summary) -> bool:
    reasons = {r for items in summary.undecided.values() for r in items.values()}
    return (summary.recall == summary.precision == 1.0
            and reasons <= {NEVER_FALSIFIABLE, IMPLIED})


def test_the_model_proposes_and_exploration_fills_the_rest(reference, tmp_path):
    folder = reference("blocksworld")
    learner, summary, oracle = learn(folder, "blocksworld", named_config("explore-llm"),
                                     tmp_path)
    sampler = learner.state.components.sampler
    assert isinstance(sampler, LLMThenExplore) and sampler.handed_over
    # The model's plan is executed once; asked again it repeats itself, and exploration
    # takes over without executing the repeat.
    assert oracle.answered["plan"] == 2 and summary.llm_calls == 2
    lines = (tmp_path / "run" / "log.jsonl").read_text().splitlines()
    assert '"source": "llm"' in lines[0] and '"goal_reached": true' in lines[0]
    assert all('"source": "llm"' not in line for line in lines[1:])
    assert summary.success and exact(summary)
    # With the noise-free model's plan first, blocksworld takes 14 steps (explore alone: 20).
    assert summary.executed_steps <= 15


@pytest.mark.long
def test_predicted_semantics_guide_exploration_but_settle_nothing(reference, explore_run,
                                                                 tmp_path):
    folder = reference("storage")
    alone, _ = explore_run("storage")
    _, guided, oracle = learn(folder, "storage", named_config("explore-llm-prior"), tmp_path)
    assert oracle.answered["preconditions"] == oracle.answered["effects"] == 5
    assert guided.llm_calls == 10
    assert exact(alone) and exact(guided)
    # Noise-free predictions: 18 steps against 20. They tell exploration which open
    # candidates a probe would most likely fail on, and what an action not yet run does.
    assert guided.executed_steps <= alone.executed_steps - 2


@pytest.mark.parametrize("seed", [1, 2])
def test_wrong_predictions_cost_steps_not_literals(reference, tmp_path, seed):
    # On blocksworld, whose exploration takes half the time of storage's.
    folder = reference("blocksworld")
    noisy = ComponentSpec("llm", {"prior": True, "after_feedback": False})
    config = named_config("explore-llm-prior").evolve(generators=("settling", noisy))
    _, summary, oracle = learn(folder, "blocksworld", config, tmp_path,
                               noise=OracleNoise(drop=0.3, add=0.3), seed=seed)
    assert oracle.answered["preconditions"] == 4
    assert summary.success and exact(summary)


def test_the_settled_memory_passes_predictions_on_until_the_action_succeeds(reference):
    folder = reference("grippers")
    memory = SettledMemory(folder.domain.skeleton())
    guess = SemanticsPrediction("move", frozenset({parse_literal("(at-robby ?r ?from)")}),
                                frozenset({parse_literal("(at-robby ?r ?to)")}),
                                source="llm-prior")
    memory.update([guess])
    status = memory.statuses()["move"]
    assert status.predicted_preconditions == {parse_literal("(at-robby ?r ?from)")}
    assert status.predicted_effects == {parse_literal("(at-robby ?r ?to)")}
    # A guess settles nothing.
    assert status.preconditions[parse_literal("(at-robby ?r ?from)")] is LiteralStatus.OPEN
    assert status.effects is None
    settled = SemanticsPrediction("move", frozenset(), frozenset({
        parse_literal("(at-robby ?r ?to)"), parse_literal("(not (at-robby ?r ?from))")}),
        source="settling")
    memory.update([settled])
    status = memory.statuses()["move"]
    assert status.effects is not None and not status.predicted_effects


@pytest.mark.long
def test_an_interrupted_run_with_predictions_resumes_to_the_same_result(reference, tmp_path):
    folder = reference("grippers")
    _, whole, _ = learn(folder, "grippers", named_config("explore-llm-prior"), tmp_path / "a")
    config = named_config("explore-llm-prior").evolve(max_iterations=3)
    _learner, first, _ = learn(folder, "grippers", config, tmp_path / "b")
    assert not first.success
    with script_provider({"oracle": OracleModel(folder.domain, folder.task(2))}):
        resumed = Learner.resume(tmp_path / "b" / "run", max_iterations=300).run()
    assert resumed.success
    assert (resumed.executed_steps, resumed.resets, resumed.recall) == (
        whole.executed_steps, whole.resets, whole.recall)


def test_the_paper_ablation_without_error_messages_runs_on_the_model_alone(reference):
    from psalm_core.types import ActionFailure, Feedback, GroundAction
    from psalm_plugins.llm.prompting import error_message

    folder = reference("grippers")
    config = with_model(named_config("llm-no-errors"), MODEL)
    learner = Learner.create(config, folder.domain.skeleton(), folder.task(2),
                             true_domain=folder.domain)
    assert learner.state.config.errors == "none"
    assert [type(g).__name__ for g in learner.state.components.generators] == [
        "LLMSemanticsGenerator"]
    # What the model is told of a failure, in each mode.
    pick = GroundAction("pick", ("ball1", "rooma", "left"))
    failure = ActionFailure(0, pick, (parse_literal("(free left)"),
                                      parse_literal("(at ball1 rooma)")))
    told = {mode: error_message(Feedback(plan=(pick,), failure=failure).with_reasons(mode))
            for mode in ("all", "first", "none")}
    where = "The action (pick ball1 rooma left) at step 1 could not be executed"
    assert told == {
        "all": f"{where}: these of its preconditions did not hold: (free left), "
               "(at ball1 rooma).",
        "first": f"{where}: this precondition did not hold: (free left) (others may not have "
                 "held either).",
        "none": f"{where}; the environment did not say which precondition did not hold."}
