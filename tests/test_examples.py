"""The examples work as documented: the Python composition runs, and the third-party plugin
package installs with pip and is then found through its entry point like any plugin."""

from __future__ import annotations

import importlib.util
import json
import os
import random
import re
import shutil
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import attrs
import pytest

from psalm_core.components import LearnerView
from psalm_core.errors import ConfigError
from psalm_core.grounding import GroundingIndex
from psalm_core.problems import open_domain
from psalm_core.types import Semantics, Trajectory

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
NOVELTY = EXAMPLES / "psalm-novelty-sampler"


def _run(args: list[str], cwd: Path, env: dict[str, str] | None = None,
         timeout: float = 120) -> subprocess.CompletedProcess:
    result = subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True,
                            text=True, timeout=timeout)
    assert result.returncode == 0, f"{args} failed:\n{result.stdout}\n{result.stderr}"
    return result


def _number(pattern: str, text: str) -> tuple[str, ...]:
    match = re.search(pattern, text, re.MULTILINE)
    assert match, f"{pattern!r} not in output:\n{text}"
    return match.groups()


# ---------------------------------------------------------------------- examples/compose.py

def test_compose_learns_blocksworld_and_evaluates_every_task(tmp_path):
    env = {**os.environ, "PSALM_CACHE_DIR": str(tmp_path / "cache")}
    out = tmp_path / "run"
    result = _run([str(EXAMPLES / "compose.py"), "--domain", "blocksworld", "--seed", "0",
                   "--out", str(out)], cwd=tmp_path, env=env)
    text = result.stdout
    assert _number(r"^goal reached: (\w+) \((\w+)\)$", text) == ("True", "goal_reached")
    iterations, resets, steps = map(int, _number(
        r"^iterations: (\d+)  resets: (\d+)  executed steps: (\d+)$", text))
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["iterations"], summary["resets"], summary["executed_steps"]) == (
        iterations, resets, steps)
    assert summary["config"] == "compose-example"
    recall, precision = map(float, _number(r"^recall: (\S+)  precision: (\S+)", text))
    assert precision == 1.0 and recall >= 0.9  # the rules never guess

    # The built observer's counts agree with the failures in the log.
    failed = {}
    for line in (out / "log.jsonl").read_text().splitlines():
        for execution in json.loads(line)["executions"]:
            if execution["failure"]:
                name = execution["failure"]["action"].strip("()").split()[0]
                failed[name] = failed.get(name, 0) + 1
    printed = _number(r"^failures per action: (.*)$", text)[0]
    assert {k: int(v) for k, v in (item.split("=") for item in printed.split(", "))} \
        == failed
    assert sum(failed.values()) >= 1

    tasks = len(open_domain("blocksworld").task_files)
    learned = tuple(map(int, _number(r"^solved with the learned domain: (\d+)/(\d+)$", text)))
    true = tuple(map(int, _number(r"^solved with the true domain: (\d+)/(\d+)$", text)))
    assert true == (tasks, tasks)
    assert learned[1] == tasks and 1 <= learned[0] <= tasks
    if recall == 1.0:
        assert learned[0] == tasks  # the learned domain is the true one


# ---------------------------------------------------------------------- the plugin package

def _can_build_in_place() -> bool:
    """Whether this venv's setuptools builds a wheel without pip's isolated environment."""
    try:
        version = tuple(int(part) for part in metadata.version("setuptools").split(".")[:2])
    except (metadata.PackageNotFoundError, ValueError):
        return False
    return version >= (70, 1) or importlib.util.find_spec("wheel") is not None


@pytest.fixture(scope="module")
def novelty_site(tmp_path_factory) -> Path:
    """The plugin package installed by pip into a fresh target directory."""
    base = tmp_path_factory.mktemp("novelty")
    source = base / "src"  # a copy, so that the build leaves nothing in examples/
    shutil.copytree(NOVELTY, source, ignore=shutil.ignore_patterns("build", "*.egg-info",
                                                                  "__pycache__"))
    target = base / "site"
    command = [sys.executable, "-m", "pip", "install", "--no-deps", "--no-cache-dir",
               "--disable-pip-version-check", "--target", str(target)]
    # NOTE: --no-build-isolation needs a PEP 517 capable setuptools in the venv (with
    # setuptools < 70.1 also the `wheel` package for bdist_wheel); otherwise pip builds in an
    # isolated environment of its own. A venv made by `python -m venv` has no `wheel`: there
    # the first way is not tried.
    done = None
    if _can_build_in_place():
        done = subprocess.run([*command, "--no-build-isolation", str(source)],
                              capture_output=True, text=True, timeout=180)
    if done is None or done.returncode != 0:
        shutil.rmtree(target, ignore_errors=True)
        done = subprocess.run([*command, str(source)], capture_output=True, text=True,
                              timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert (target / "psalm_novelty.py").exists()
    return target


@pytest.fixture
def with_site(novelty_site, monkeypatch):
    """This process as one started with the plugin's site on PYTHONPATH: the site on sys.path
    and psalm's plugin manager not yet built (entry points are read when it is)."""
    import psalm_core.registry as registry_module

    monkeypatch.syspath_prepend(str(novelty_site))
    monkeypatch.delenv("PSALM_DISABLE_PLUGINS", raising=False)
    monkeypatch.setattr(registry_module, "_cached", None)
    return novelty_site


def _cli_json(capsys, *args: str):
    from psalm_core.cli import main

    assert main([*args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_installed_plugin_is_listed_by_components_and_plugins(with_site, capsys):
    components = _cli_json(capsys, "components")
    assert {"novelty", "random"} <= set(components["trajectory_sampler"])
    plugins = {row["name"]: row for row in _cli_json(capsys, "plugins")}
    version = tomllib.loads((NOVELTY / "pyproject.toml").read_text())["project"]["version"]
    assert plugins["novelty"]["distribution"] == "psalm-novelty-sampler"
    assert plugins["novelty"]["version"] == version
    assert plugins["novelty"]["hooks"] == ["psalm_register_trajectory_samplers"]
    assert plugins["random"]["distribution"] == "psalm-planning"


def test_disabled_plugin_is_hidden(with_site, monkeypatch, capsys):
    monkeypatch.setenv("PSALM_DISABLE_PLUGINS", "novelty")
    components = _cli_json(capsys, "components")
    assert "novelty" not in components["trajectory_sampler"]
    assert "random" in components["trajectory_sampler"]
    rows = _cli_json(capsys, "plugins")
    assert "random" in {row["name"] for row in rows}
    # Blocked, so not loaded: listed with no distribution and no hooks, if listed at all.
    assert all(row["hooks"] == [] and row["distribution"] == ""
               for row in rows if row["name"] == "novelty")


def test_learning_run_uses_the_installed_sampler(with_site, tmp_path):
    from psalm_core.config import LearnConfig
    from psalm_core.loop import Learner

    folder = open_domain("blocksworld")
    config = LearnConfig(sampler="novelty", max_iterations=100, seed=2)
    learner = Learner.create(config, folder.domain.skeleton(), folder.task(1),
                             true_domain=folder.domain, run_dir=tmp_path / "run",
                             domain_label=folder.name)
    summary = learner.run()
    outcome = {"success": summary.success, "iterations": summary.iterations,
               "sampler": type(learner.state.components.sampler).__name__}
    assert outcome["success"] is True
    assert outcome["sampler"] == "NoveltySampler"
    lines = [json.loads(line) for line in (tmp_path / "run" / "log.jsonl").read_text()
             .splitlines()]
    assert len(lines) == outcome["iterations"]
    sources = [e["source"] for line in lines for e in line["executions"]]
    sampled = [s for s in sources if not s.startswith("planner")]
    # One sampled trajectory per iteration (l = 1), each proposed by the novelty sampler.
    assert len(sampled) == outcome["iterations"]
    assert set(sampled) <= {"novelty", "novelty+prospection"}


# ---------------------------------------------------------------------- the sampler itself

@pytest.fixture
def novelty_module(monkeypatch):
    monkeypatch.syspath_prepend(str(NOVELTY))
    import psalm_novelty

    return psalm_novelty


def _view(beliefs: dict) -> LearnerView:
    folder = open_domain("blocksworld")
    task = folder.task(2)
    skeleton = folder.domain.skeleton()
    return LearnerView(skeleton=skeleton, task=task, index=GroundingIndex.build(skeleton, task),
                       hypothesis=Semantics({}), beliefs=beliefs, trajectory_length=40)


def test_novelty_sampler_is_deterministic_and_biased(novelty_module):
    # Beliefs about stack (a precondition) and unstack (an effect); an empty entry is no belief.
    known = {"stack": {"pre": {"(holding ?ob)": 1.0}, "eff": {}},
             "unstack": {"pre": {}, "eff": {"(holding ?ob)": 1.0}},
             "pickup": {"pre": {}, "eff": {}}}
    view = _view(known)
    sampler = novelty_module.build_novelty(None, bias=1.0)
    assert sampler.unknown_schemas(view) == ["pickup", "putdown"]
    first = sampler.propose(view, random.Random(7), 3)
    assert first == sampler.propose(view, random.Random(7), 3)
    assert first != sampler.propose(view, random.Random(8), 3)
    assert len(first) == 3 and all(len(t) == 40 and t.source == "novelty" for t in first)
    assert {a.name for t in first for a in t.actions} == {"pickup", "putdown"}

    # bias 0.5: half the steps from the unknown schemas, the other half uniform over all
    # ground actions, of which the one-argument pickup and putdown are a small share.
    uniform = sum(a.name in ("pickup", "putdown") for a in view.index.actions) \
        / len(view.index.actions)
    half = novelty_module.build_novelty(None).propose(view, random.Random(7), 25)
    share = sum(a.name in ("pickup", "putdown") for t in half for a in t.actions) / 1000
    assert abs(share - (0.5 + 0.5 * uniform)) < 0.05
    assert uniform < 0.35

    # With every schema known even bias 1.0 draws from all actions, after the longest
    # planner candidate, as the random sampler does.
    everything = {name: {"pre": {"(clear ?ob)": 1.0}, "eff": {}}
                  for name in ("pickup", "putdown", "stack", "unstack")}
    short, long = Trajectory(view.index.actions[:1]), Trajectory(view.index.actions[:2])
    view = attrs.evolve(_view(everything), candidates=(short, long))
    assert sampler.unknown_schemas(view) == []
    (proposal,) = sampler.propose(view, random.Random(7), 1)
    assert proposal.actions[:2] == long.actions and proposal.prefix_length == 2
    assert len(proposal) == 42
    assert {a.name for a in proposal.actions[2:]} == {"pickup", "putdown", "stack", "unstack"}


def test_novelty_sampler_rejects_bad_parameters(novelty_module):
    with pytest.raises(ConfigError, match="bias"):
        novelty_module.build_novelty(None, bias=1.5)
    with pytest.raises(ConfigError, match="allowed"):
        novelty_module.build_novelty(None, temperature=0.8)
