"""The llm plugin through litellm itself, with models that answer from a script (no network):
whole learning runs, failure paths, the cache, budgets and resume, retries, baselines."""

from __future__ import annotations

import importlib.util
import json

import pytest

# NOTE: litellm is looked for here, not imported: imported, it holds 250 MB in the test
# process, and every later fork of a backend is slower (see conftest.py).
if importlib.util.find_spec("litellm") is None:
    pytest.skip("the llm extra is not installed (pip install -e '.[llm]')",
                allow_module_level=True)
pytestmark = pytest.mark.litellm

import psalm_plugins.llm as llm
from psalm_core.config import named_config
from psalm_core.errors import BackendError, BudgetExhaustedError
from psalm_core.loop import Learner
from psalm_core.pddl_io import load_domain
from psalm_core.problems import open_domain
from psalm_core.registry import Registry
from psalm_core.testing import ScriptedPlanner
from psalm_core.types import PlanResult, Trajectory
from psalm_plugins.llm import client as client_module
from psalm_plugins.llm.baselines import direct_plan, one_shot_domain
from psalm_plugins.llm.client import LLMClient
from psalm_plugins.llm.parsing import parse_literals
from psalm_plugins.llm.testing import (
    AUTH_ERROR,
    RATE_LIMIT,
    SERVER_ERROR,
    TIMEOUT,
    OracleModel,
    OracleNoise,
    ScriptedModel,
    registry_with_llm,
    script_provider,
)

MODEL = "psalm-script/oracle"


class ShortPlanOracle(OracleModel):
    """The oracle, but its plans stop after two steps: a run goes on past the first iteration
    (an execution that reaches the goal ends a paper-llm run)."""

    def _plan_answer(self, rng):
        body = "\n".join(str(a) for a in self.true_plan()[:2])
        return f"Candidate: 0\n```pddl\n{body}\n```\n"


@pytest.fixture(scope="module")
def registry() -> Registry:
    return registry_with_llm()


def _learn(registry, name, run_dir, cache_dir, config="paper-llm", noise=None,
           seed=0, oracle=None, max_iterations=None, **params):
    folder = open_domain(name)
    task = folder.task(folder.training_task)
    oracle = oracle or OracleModel(folder.domain, task, noise or OracleNoise(), seed=seed)
    learn = llm.with_model(named_config(config), MODEL, cache=str(cache_dir), backoff=0,
                           **params).evolve(seed=seed)
    if max_iterations is not None:
        learn = learn.evolve(max_iterations=max_iterations)
    with script_provider({"oracle": oracle}):
        learner = Learner.create(learn, folder.domain.skeleton(), task,
                                 true_domain=folder.domain, run_dir=run_dir, registry=registry,
                                 domain_label=name)
        summary = learner.run()
    return learner, summary, oracle


@pytest.mark.parametrize("name", ["grippers", "blocksworld", "tyreworld"])
def test_noise_free_answers_learn_the_domain(registry, tmp_path, name):
    _learner, summary, oracle = _learn(registry, name, tmp_path / "run", tmp_path / "cache")
    assert summary.success and summary.stop_reason == "goal_reached"
    assert summary.recall == 1.0 and summary.precision == 1.0
    assert summary.iterations <= 3
    actions_seen = oracle.answered["preconditions"]
    assert actions_seen == oracle.answered["effects"] > 0
    assert oracle.answered["plan"] == summary.iterations
    assert summary.llm_calls == actions_seen * 2 + oracle.answered["plan"]
    assert summary.cached_calls == 0 and summary.prompt_tokens > 0
    written = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert written["llm_calls"] == summary.llm_calls
    first = json.loads((tmp_path / "run" / "log.jsonl").read_text().splitlines()[0])
    assert first["executions"][0]["source"].startswith("llm")
    learned = load_domain(tmp_path / "run" / "learned-domain.pddl", description="")
    assert learned.semantics == open_domain(name).domain.semantics


def test_prompts_carry_beliefs_candidates_and_error_messages(registry, tmp_path):
    # The random sampler runs into failures, so the LLM generator sees VAL-style errors.
    folder = open_domain("blocksworld")
    task = folder.task(folder.training_task)
    oracle = OracleModel(folder.domain, task, OracleNoise(drop=0.5), seed=1)
    _, _summary, _ = _learn(registry, "blocksworld", tmp_path / "run", tmp_path / "cache",
                           config="llm-random-sampler", oracle=oracle, max_iterations=8)
    errors = [p for p in oracle.prompts if "could not be executed: these of its preconditions "
              "did not hold: (" in p]
    assert errors, "no generator prompt carried an error message"
    beliefs = [p for p in oracle.prompts if "The preconditions are (" in p]
    assert beliefs, "no prompt carried beliefs in words"
    # A planner that finds no plan offers candidates; the next sampler prompt lists them.
    folder = open_domain("grippers")
    task = folder.task(folder.training_task)
    sampler_oracle = ShortPlanOracle(folder.domain, task, seed=2)
    prefix = sampler_oracle.true_plan()[:2]
    planner = ScriptedPlanner([PlanResult("timeout", candidates=(
        Trajectory(prefix, source="planner"),))])
    learn = llm.with_model(named_config("paper-llm"), MODEL, cache=str(tmp_path / "cache"))
    with script_provider({"oracle": sampler_oracle}):
        Learner.create(learn.evolve(planner=planner, max_iterations=2),
                       folder.domain.skeleton(), task, true_domain=folder.domain,
                       registry=registry).run()
    plans = [p for p in sampler_oracle.prompts if "Propose a plan" in p]
    assert len(plans) == 2
    assert "Candidate 1 (" not in plans[0]
    assert f"Candidate 1 (2 steps): {prefix[0]} {prefix[1]}" in plans[1]
    assert "The preconditions are (" in plans[1]


def test_a_rerun_is_answered_from_the_cache_with_the_same_result(registry, tmp_path):
    noise = OracleNoise(drop=0.3, add=0.1)
    _, first, _oracle = _learn(registry, "grippers", tmp_path / "a", tmp_path / "cache",
                              noise=noise, max_iterations=15)
    assert first.llm_calls > 0 and first.cached_calls < first.llm_calls
    _learner, second, again = _learn(registry, "grippers", tmp_path / "b", tmp_path / "cache",
                                    noise=noise, max_iterations=15)
    assert again.prompts == []
    assert second.cached_calls == second.llm_calls == first.llm_calls
    assert second.prompt_tokens == 0 and second.llm_cost_usd == 0
    for key in ("success", "iterations", "resets", "executed_steps", "recall", "precision"):
        assert getattr(second, key) == getattr(first, key)
    assert (tmp_path / "a" / "learned-domain.pddl").read_text() == \
        (tmp_path / "b" / "learned-domain.pddl").read_text()


def test_a_call_budget_stops_the_run_and_resume_continues_with_a_larger_one(registry,
                                                                            tmp_path):
    noise = OracleNoise(drop=0.3)
    run = tmp_path / "run"
    folder = open_domain("grippers")
    oracle = ShortPlanOracle(folder.domain, folder.task(folder.training_task), noise)
    _, stopped, _ = _learn(registry, "grippers", run, tmp_path / "cache", oracle=oracle,
                           max_calls=9)
    assert stopped.stop_reason == "budget" and not stopped.success
    assert stopped.llm_calls - stopped.cached_calls <= 9
    assert json.loads((run / "summary.json").read_text())["stop_reason"] == "budget"
    lines = (run / "log.jsonl").read_text().splitlines()
    assert len(lines) == stopped.iterations
    oracle = ShortPlanOracle(folder.domain, folder.task(folder.training_task), noise)
    with script_provider({"oracle": oracle}):
        again = Learner.resume(run, registry=registry)
        assert again.run().stop_reason == "budget"  # the same budget: no progress
        resumed = Learner.resume(run, registry=registry)
        assert llm.set_budget(resumed, max_calls=10_000) == 2
        summary = resumed.run()
    assert summary.stop_reason in ("goal_reached", "max_iterations")
    assert summary.iterations > stopped.iterations
    assert summary.cached_calls > stopped.cached_calls  # the cut iteration was replayed free
    assert len((run / "log.jsonl").read_text().splitlines()) == summary.iterations


def test_a_dollar_budget_uses_litellm_costs(registry, tmp_path):
    folder = open_domain("grippers")
    task = folder.task(folder.training_task)
    oracle = OracleModel(folder.domain, task, OracleNoise(drop=0.3))
    learn = llm.with_model(named_config("paper-llm"), MODEL, cache="off", max_usd=0.01)
    with script_provider({"oracle": oracle}, price_per_token=1e-5):
        learner = Learner.create(learn, folder.domain.skeleton(), task,
                                 true_domain=folder.domain, run_dir=tmp_path / "run",
                                 registry=registry)
        summary = learner.run()
    assert summary.stop_reason == "budget"
    # The summary is that of the last finished iteration; the ledger keeps what was paid.
    spent = json.loads((tmp_path / "run" / "llm-spend.json").read_text())
    assert spent["usd"] >= 0.01 > summary.llm_cost_usd
    assert spent["calls"] >= summary.llm_calls


def test_noisy_malformed_and_failing_answers_never_break_the_run(registry, tmp_path):
    noise = OracleNoise(drop=0.2, add=0.3, malformed=0.3, error=0.15, timeout=0.15)
    learner, summary, oracle = _learn(registry, "blocksworld", tmp_path / "run",
                                      tmp_path / "cache", noise=noise, max_iterations=8,
                                      retries=2)
    assert summary.stop_reason in ("goal_reached", "max_iterations", "backend_error")
    assert oracle.answered["malformed"] > 0 and oracle.answered["timeout"] > 0
    generator = learner.state.components.generators[1]
    sampler = learner.state.components.sampler
    assert sum(generator.report.dropped.values()) > 0
    assert sampler.client.retried + generator.client.retried > 0
    skeleton = open_domain("blocksworld").domain.skeleton()
    for action, kinds in learner.state.components.memory.beliefs().items():
        schema = skeleton.action(action)
        for literals in kinds.values():
            for text in literals:
                assert len(parse_literals(text, skeleton, schema)) == 1, (action, text)


def test_llm_prior_seeds_the_memory_before_the_first_iteration(registry, tmp_path):
    _learner, summary, oracle = _learn(registry, "grippers", tmp_path / "run",
                                      tmp_path / "cache", config="paper-random-llm-prior")
    actions = len(open_domain("grippers").domain.actions)
    assert summary.success
    assert oracle.answered["preconditions"] == oracle.answered["effects"] == actions
    assert summary.llm_calls == 2 * actions
    assert all("from its name and parameters alone" in p for p in oracle.prompts)


# --------------------------------------------------------------------------- the client


def test_retries_back_off_on_rate_limits_timeouts_and_server_errors(tmp_path, monkeypatch):
    delays = []
    monkeypatch.setattr(client_module.time, "sleep", delays.append)
    model = ScriptedModel([RATE_LIMIT, TIMEOUT, SERVER_ERROR, "(arm-empty)"])
    with script_provider({"script": model}):
        client = LLMClient("psalm-script/script", cache_dir=tmp_path, backoff=0.5)
        assert client.complete("hello") == "(arm-empty)"
        assert client.retried == 3 and client.calls == 1 and delays == [0.5, 1.0, 2.0]
        assert len(model.prompts) == 4
        assert client.complete("hello") == "(arm-empty)"  # from the cache, no new prompt
        assert client.cached_calls == 1 and len(model.prompts) == 4
        stubborn = LLMClient("psalm-script/script", cache_dir=None, retries=1, backoff=0)
        model.answers[:] = [RATE_LIMIT, RATE_LIMIT, "late"]
        with pytest.raises(BackendError, match="after 2 attempts"):
            stubborn.complete("again")
        model.answers[:] = [AUTH_ERROR, "never"]
        with pytest.raises(BackendError, match="AuthenticationError"):
            stubborn.complete("key?")
        assert stubborn.retried == 1 and stubborn.failures == 2
        unknown = LLMClient("psalm-script/nobody", cache_dir=None, retries=0)
        with pytest.raises(BackendError):
            unknown.complete("anyone?")


def test_the_call_budget_is_checked_before_the_call(tmp_path):
    model = ScriptedModel(default="ok")
    with script_provider({"script": model}):
        client = LLMClient("psalm-script/script", cache_dir=tmp_path, max_calls=2)
        client.complete("one")
        client.complete("two")
        client.complete("one")  # cached answers are free
        with pytest.raises(BudgetExhaustedError, match="max_calls=2"):
            client.complete("three")
        assert len(model.prompts) == 2
        client.set_budget(max_calls=3)
        assert client.complete("three") == "ok"


def test_the_sampler_falls_back_and_gives_up_after_repeated_failures(registry, tmp_path):
    import random

    from psalm_core.components import BuildContext, LearnerView
    from psalm_core.grounding import GroundingIndex
    from psalm_core.types import Semantics

    folder = open_domain("grippers")
    skeleton, task = folder.domain.skeleton(), folder.task(1)
    view = LearnerView(skeleton=skeleton, task=task, index=GroundingIndex.build(skeleton, task),
                       hypothesis=Semantics(), beliefs={})
    # The provider answers once (a provider that never did stops the run at once), then fails.
    model = ScriptedModel(["Candidate: 0\n(pick robot1 ball1 room1 left1)"], default=SERVER_ERROR)
    with script_provider({"script": model}):
        sampler = llm.build_llm_sampler(BuildContext(skeleton=skeleton, task=task),
                                        model="psalm-script/script", cache="off", retries=0,
                                        max_consecutive_errors=2)
        assert sampler.propose(view, random.Random(0), 1)[0].source == "llm"
        first = sampler.propose(view, random.Random(0), 1)
        assert first[0].source == "llm-fallback" and len(first[0]) == view.trajectory_length
        with pytest.raises(BackendError):
            sampler.propose(view, random.Random(0), 1)


# --------------------------------------------------------------------------- baselines


def test_direct_plan_baseline_validates_plans_with_val(registry, tmp_path):
    folder = open_domain("grippers")
    oracle = OracleModel(folder.domain, folder.task(1))
    with script_provider({"oracle": oracle, "junk": ScriptedModel(default="I give up.")}):
        report = direct_plan(folder, MODEL, tasks=[1], cache=str(tmp_path), registry=registry)
        assert report.tasks_solved == 1 and report.rows[0]["status"] == "valid"
        junk = direct_plan(folder, "psalm-script/junk", tasks=[1, 2], cache=str(tmp_path),
                           environment="simulator", registry=registry)
    assert junk.tasks_solved == 0 and junk.to_json()["tasks_total"] == 2
    assert report.to_json()["usage"]["llm_calls"] == 1


def test_one_shot_domain_baseline_is_scored_and_evaluated(registry, tmp_path, monkeypatch):
    monkeypatch.setenv("PSALM_CACHE_DIR", str(tmp_path / "psalm-cache"))
    folder = open_domain("grippers")
    exact = OracleModel(folder.domain)
    noisy = OracleModel(folder.domain, noise=OracleNoise(drop=0.4), seed=3)
    with script_provider({"exact": exact, "noisy": noisy}):
        good = one_shot_domain(folder, "psalm-script/exact", environment="simulator",
                               time_limit=10, registry=registry)
        bad = one_shot_domain(folder, "psalm-script/noisy", evaluate_tasks=False,
                              registry=registry)
    assert good.recall == good.precision == 1.0
    assert good.evaluation.tasks_solved_learned == good.evaluation.tasks_total
    assert bad.recall < 1.0 and bad.evaluation is None
    assert "Write the PDDL domain file" in exact.prompts[0]


def test_the_baseline_command_prints_and_writes_its_report(registry, tmp_path, capsys):
    import argparse

    from psalm_plugins.llm.cli import add_baseline_parser

    parser = argparse.ArgumentParser()
    add_baseline_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["baseline", "direct-plan", "grippers", "--llm", MODEL,
                              "--tasks", "1", "--env", "simulator", "--llm-cache",
                              str(tmp_path / "cache"), "--out", str(tmp_path / "r.json")])
    folder = open_domain("grippers")
    with script_provider({"oracle": OracleModel(folder.domain, folder.task(1))}):
        assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "direct plans valid: 1/1" in out and "LLM calls 1 (0 cached)" in out
    assert json.loads((tmp_path / "r.json").read_text())["tasks_solved"] == 1
