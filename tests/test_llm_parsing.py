"""The llm plugin without a model: start-up cost, registration, configurations, prompts and
answer parsing."""

from __future__ import annotations

import random
import subprocess
import sys

import pytest

import psalm_plugins.llm as llm
from psalm_core.components import FailedTrajectory, LearnerView
from psalm_core.config import NAMED_CONFIGS, ComponentSpec, named_config
from psalm_core.errors import ConfigError
from psalm_core.grounding import GroundingIndex
from psalm_core.problems import open_domain
from psalm_core.registry import Registry, get_plugin_manager
from psalm_core.testing import actions
from psalm_core.types import (
    ActionFailure,
    Feedback,
    GroundAction,
    Literal,
    Semantics,
    Trajectory,
    Transition,
)
from psalm_plugins.llm.parsing import (
    ParseReport,
    parse_candidate_choice,
    parse_literals,
    parse_plan,
)
from psalm_plugins.llm.prompting import (
    TEMPLATE_NAMES,
    PromptTemplates,
    belief_sentence,
    feedback_text,
)


@pytest.fixture(scope="module")
def blocks():
    return open_domain("blocksworld")


def test_importing_the_plugin_and_building_the_manager_do_not_import_litellm():
    code = ("import sys, psalm_plugins.llm, psalm_plugins.llm.testing, "
            "psalm_plugins.llm.baselines\n"
            "from psalm_core.registry import get_plugin_manager, Registry\n"
            "pm = get_plugin_manager()\n"
            "if pm.get_plugin('llm') is None: pm.register(psalm_plugins.llm, name='llm')\n"
            "registry = Registry.from_plugin_manager(pm)\n"
            "assert 'llm' in registry.names('trajectory_sampler')\n"
            "assert 'litellm' not in sys.modules, 'litellm imported'\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr


def test_the_plugin_registers_two_samplers_and_a_generator():
    pm = get_plugin_manager(load_entry_points=False, plugins={"llm": llm})
    registry = Registry.from_plugin_manager(pm)
    assert registry.names("trajectory_sampler") == ["llm", "llm-explore"]
    assert registry.names("semantics_generator") == ["llm"]


def test_named_llm_configurations_and_with_model():
    for name in ("paper-llm", "llm-no-rules", "llm-no-llm-asg", "llm-random-sampler",
                 "llm-no-prospection"):
        assert name in NAMED_CONFIGS
        assert NAMED_CONFIGS[name].max_iterations == 100
    paper = named_config("paper-llm")
    assert paper.sampler == ComponentSpec("llm")
    assert [g.name for g in paper.generators] == ["rules", "llm"]
    assert paper.memory == ComponentSpec("forgetting", {"gamma": 0.8})
    config = llm.with_model(paper, "ollama/llama3.1", api_base="http://localhost:11434",
                            max_calls=None)
    assert config.sampler.params == {"model": "ollama/llama3.1",
                                     "api_base": "http://localhost:11434"}
    assert config.generators[0] == ComponentSpec("rules")
    assert config.generators[1].params["model"] == "ollama/llama3.1"
    assert paper.sampler.params == {}  # the shared named config is untouched
    assert named_config("llm-no-prospection").prospection_steps == 0
    assert named_config("llm-random-sampler").sampler == ComponentSpec("random")
    assert [g.name for g in named_config("llm-no-llm-asg").generators] == ["rules"]
    with pytest.raises(ConfigError, match="uses no LLM component"):
        llm.with_model(named_config("paper-random"), "openai/gpt-4o-mini")


def test_factories_check_their_parameters(blocks, tmp_path):
    from psalm_core.components import BuildContext

    context = BuildContext(skeleton=blocks.domain.skeleton(), task=blocks.task(1))
    with pytest.raises(ConfigError, match="needs a model"):
        llm.build_llm_sampler(context)
    with pytest.raises(ConfigError, match="unknown parameter"):
        llm.build_llm_generator(context, model="x/y", temprature=0.3)
    with pytest.raises(ConfigError, match="environment variable"):
        llm.build_llm_generator(context, model="x/y", params={"api_key": "sk-secret"})
    sampler = llm.build_llm_sampler(context, model="x/y", cache=str(tmp_path), temperature=0.8,
                                    params={"top_p": 0})
    assert sampler.client.temperature == 0.8 and sampler.client.params == {"top_p": 0}
    assert sampler.client.cache_dir == tmp_path


# --------------------------------------------------------------------------- prompts


def _view(domain_folder, candidates=(), failed=(), beliefs=None):
    skeleton = domain_folder.domain.skeleton()
    task = domain_folder.task(1)
    return LearnerView(skeleton=skeleton, task=task, index=GroundingIndex.build(skeleton, task),
                       hypothesis=Semantics(), beliefs=beliefs or {}, candidates=candidates,
                       failed=failed)


def test_sampler_prompt_holds_beliefs_task_candidates_and_failures(blocks, tmp_path):
    from psalm_core.components import BuildContext

    task = blocks.task(1)
    objects = [o.name for o in task.objects]
    first = GroundAction("pickup", (objects[0],))
    candidate = Trajectory((first,), source="planner")
    failing = Feedback(plan=(first, first), transitions=(Transition(first),),
                       failure=ActionFailure(1, first, (Literal.of("clear", objects[0]),)))
    failed = FailedTrajectory(Trajectory((first, first)), failing)
    beliefs = {"pickup": {"pre": {"(clear ?ob)": 1.0, "(arm-empty)": 0.8, "(on ?ob ?ob)": 0.2},
                          "eff": {"(holding ?ob)": 1.0}}}
    view = _view(blocks, candidates=(candidate,), failed=(failed,), beliefs=beliefs)
    sampler = llm.build_llm_sampler(BuildContext(skeleton=view.skeleton, task=task),
                                    model="x/y", cache=str(tmp_path))
    prompt = sampler.prompt(view)
    schema = blocks.domain.action("pickup")
    assert f"{schema.signature()}" in prompt
    eff = "(holding ?ob)"
    assert "The preconditions are (arm-empty), (clear ?ob)." in prompt
    assert "(on ?ob ?ob)" not in prompt  # below the threshold
    assert f"The effects are {eff}." in prompt
    assert f"Candidate 1 (1 steps): {first}" in prompt
    assert f"could not be executed: these of its preconditions did not hold: (clear {objects[0]})" \
        in prompt
    assert str(sorted(task.init)[0]) in prompt and str(task.goal[0]) in prompt
    assert blocks.domain.description.splitlines()[0] in prompt
    assert "$" not in prompt


def test_generator_prompt_holds_the_feedback_and_names_the_asked_part(blocks, tmp_path):
    from psalm_core.components import BuildContext

    view = _view(blocks, beliefs={"stack": {"pre": {"(holding ?ob)": 1.0}, "eff": {}}})
    generator = llm.build_llm_generator(BuildContext(skeleton=view.skeleton, task=view.task),
                                        model="x/y", cache=str(tmp_path))
    a, b = sorted(o.name for o in view.task.objects)[:2]
    step = GroundAction("pickup", (a,))
    feedback = Feedback(plan=(step, GroundAction("stack", (a, b))), transitions=(
        Transition(step, added={Literal.of("holding", a).atom},
                   deleted={Literal.of("clear", a).atom}),),
        failure=ActionFailure(1, GroundAction("stack", (a, b)), (Literal.of("clear", b),)))
    prompt = generator.prompt("preconditions", view.skeleton.action("stack"), feedback, view)
    assert "Predict the preconditions of the action `stack`" in prompt
    assert "The preconditions are (holding ?ob). No effects are known yet." in prompt
    assert f"1. (pickup {a}): became true: (holding {a}); became false: (clear {a})" in prompt
    assert f"The action (stack {a} {b}) at step 2 could not be executed" in prompt
    assert f"(clear {b})" in prompt
    effects = generator.prompt("effects", view.skeleton.action("stack"), feedback, view)
    assert "Predict the effects of the action `stack`" in effects


def test_every_bundled_template_renders_and_overrides_are_read(tmp_path):
    templates = PromptTemplates.load()
    assert set(templates.texts) == set(TEMPLATE_NAMES)
    (tmp_path / "trajectory.txt").write_text("Plan for $domain_name, goal $goal.")
    custom = PromptTemplates.load(prompt_dir=tmp_path)
    assert custom.render("trajectory", domain_name="bw", goal="(on a b)") == \
        "Plan for bw, goal (on a b).\n"
    assert custom.texts["effects"] == templates.texts["effects"]
    one = tmp_path / "one.txt"
    one.write_text("Uses $nothing_we_give")
    bad = PromptTemplates.load(prompts={"effects": one})
    with pytest.raises(ConfigError, match="nothing_we_give"):
        bad.render("effects", action="x")
    with pytest.raises(ConfigError, match="unknown prompt template"):
        PromptTemplates.load(prompts={"sampler": one})


def test_belief_sentence_and_feedback_words():
    beliefs = {"put-down": {"pre": {"(holding ?ob)": 1.0},
                            "eff": {"(on-table ?ob)": 1.0, "(arm-empty)": 0.9}}}
    assert belief_sentence(beliefs, "put-down") == (
        "The preconditions are (holding ?ob). The effects are (arm-empty), (on-table ?ob).")
    assert belief_sentence({}, "x") == "No preconditions are known yet. No effects are known yet."
    done = Feedback(plan=(), goal_reached=False, unsatisfied_goals=(Literal.of("on", "a", "b"),))
    assert "No action was executed" in feedback_text(done)
    assert "the goal was not reached: (on a b) did not hold" in feedback_text(done)


# --------------------------------------------------------------------------- parsing


def test_plan_parsing_is_forgiving_and_strict(blocks):
    skeleton, task = blocks.domain.skeleton(), blocks.task(1)
    a, b = sorted(o.name for o in task.objects)[:2]
    answer = (f"Sure! I pick candidate 2.\nCandidate: 2\n```pddl\n1. (PICKUP {a})\n"
              f"2. (stack {a} {b}\n(fly {a})\n(stack {a})\n(pickup nobody)\n(stack b {a} {a})\n"
              f"putdown {a}\n(stack {a}, {b})\n```\nThat should work.")
    report = ParseReport()
    plan = parse_plan(answer, skeleton, task, report)
    assert plan == list(actions(f"(pickup {a})", f"(stack {a} {b})", f"(putdown {a})",
                                f"(stack {a} {b})"))
    assert report.dropped == {"unknown_action": 1, "wrong_arity": 2, "unknown_object": 1}
    assert report.repaired["unbalanced_parentheses"] == 1
    assert report.repaired["missing_parentheses"] == 1
    assert parse_candidate_choice(answer) == 2
    assert parse_candidate_choice("no choice here") is None
    empty = ParseReport()
    assert parse_plan("", skeleton, task, empty) == [] and empty.dropped["empty_answer"] == 1
    prose = ParseReport()
    assert parse_plan("I cannot solve this.", skeleton, task, prose) == []
    assert prose.dropped["no_action_found"] == 1


def test_plan_parsing_checks_types():
    grippers = open_domain("grippers")
    task = grippers.task(1)
    robot = next(o.name for o in task.objects if o.type == "robot")
    room = next(o.name for o in task.objects if o.type == "room")
    report = ParseReport()
    assert parse_plan(f"(move {room} {robot} {room})", grippers.domain, task, report) == []
    assert report.dropped["wrong_type"] == 1


def test_literal_parsing_validates_against_the_skeleton(blocks):
    skeleton = blocks.domain.skeleton()
    schema = skeleton.action("stack")
    variables = schema.variables
    x, y = variables[0], variables[1]
    answer = (f"The preconditions are:\n```\n(:precondition (and (holding {x}) (clear {y[1:]})\n"
              f"(not (on {x} {y})) (on {x} {y}) (holding {x}) (flying {x}) (clear {x} {y})\n"
              f"(clear ?nobody) (arm-empty)))\n```")
    report = ParseReport()
    literals = parse_literals(answer, skeleton, schema, report)
    assert literals == {Literal.of("holding", x), Literal.of("clear", y),
                        Literal.of("arm-empty")}
    assert report.repaired["missing_question_mark"] == 1
    assert report.dropped == {"duplicate": 1, "unknown_predicate": 1, "wrong_arity": 1,
                              "unknown_argument": 1, "contradictory": 2}
    assert parse_literals(None, skeleton, schema) == frozenset()
    assert parse_literals("(((", skeleton, schema) == frozenset()


def test_literal_parsing_checks_argument_types():
    grippers = open_domain("grippers")
    schema = grippers.domain.action("move")
    r, frm, to = schema.variables
    report = ParseReport()
    literals = parse_literals(f"(at-robby {r} {frm})\n(at-robby {frm} {r})\n(not (at-robby {r} "
                              f"{to}))", grippers.domain, schema, report)
    assert literals == {Literal.of("at-robby", r, frm), Literal.of("at-robby", r, to,
                                                                    positive=False)}
    assert report.dropped["wrong_type"] == 1


def test_sampler_answer_picks_a_candidate_and_continues_it(blocks, tmp_path):
    from psalm_core.components import BuildContext

    task = blocks.task(1)
    a = sorted(o.name for o in task.objects)[0]
    first = Trajectory(actions(f"(pickup {a})"), source="planner")
    view = _view(blocks, candidates=(first,))
    sampler = llm.build_llm_sampler(BuildContext(skeleton=view.skeleton, task=task),
                                    model="x/y", cache=str(tmp_path))
    rng = random.Random(0)
    chosen = sampler.read_answer(f"Candidate: 1\n(putdown {a})", view, rng)
    assert chosen.actions == actions(f"(pickup {a})", f"(putdown {a})")
    assert chosen.prefix_length == 1 and chosen.source == "llm"
    repeated = sampler.read_answer(f"Candidate 1\n(pickup {a})\n(putdown {a})", view, rng)
    assert repeated.actions == chosen.actions and repeated.prefix_length == 1
    fresh = sampler.read_answer(f"Candidate: 0\n(putdown {a})", view, rng)
    assert fresh.actions == actions(f"(putdown {a})") and fresh.prefix_length == 0
    unknown = sampler.read_answer(f"Candidate: 7\n(putdown {a})", view, rng)
    assert unknown.prefix_length == 0 and sampler.report.dropped["unknown_candidate"] == 1
    garbage = sampler.read_answer("no idea", view, rng)
    assert garbage.source == "llm-fallback" and garbage.prefix_length == 1
    assert len(garbage) == 1 + view.trajectory_length


def test_cli_flags_inject_the_model_and_parameters():
    import argparse

    from psalm_plugins.llm.cli import add_baseline_parser, add_llm_arguments, apply_llm_arguments

    parser = argparse.ArgumentParser()
    add_llm_arguments(parser)
    args = parser.parse_args(["--llm", "ollama/llama3.1", "--api-base", "http://localhost:11434",
                              "--llm-param", "top_p=0.9", "--llm-param", "stop=END",
                              "--max-llm-calls", "50", "--llm-cache", "run"])
    config = apply_llm_arguments(named_config("paper-llm"), args)
    assert config.sampler.params == {"model": "ollama/llama3.1",
                                     "api_base": "http://localhost:11434", "max_calls": 50,
                                     "cache": "run", "params": {"top_p": 0.9, "stop": "END"}}
    assert config.generators[1].params == config.sampler.params
    plain = parser.parse_args([])
    assert apply_llm_arguments(named_config("paper-random"), plain) == named_config(
        "paper-random")
    with pytest.raises(ConfigError, match="need --llm"):
        apply_llm_arguments(named_config("paper-llm"), parser.parse_args(["--max-usd", "1"]))
    top = argparse.ArgumentParser()
    add_baseline_parser(top.add_subparsers(dest="command"))
    parsed = top.parse_args(["baseline", "direct-plan", "grippers", "--llm", "x/y",
                             "--tasks", "1,2"])
    assert parsed.baseline == "direct-plan" and parsed.tasks == "1,2"
