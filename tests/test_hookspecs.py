"""Every hook spec has a test here (datasette's meta-test): a small plugin implements the hook,
is registered in a plugin manager, and the component it adds is then used by a run of the real
loop. These runs plan with the breadth-first fake (``psalm_core.testing.FakesPlugin``): what
they test is the plumbing; test_learning, test_explore and test_fast_downward run Fast
Downward itself."""

from __future__ import annotations

import ast
import inspect
import json
import shutil
from importlib import metadata
from pathlib import Path

import attrs
import pluggy
import pytest

from psalm_core import hookspecs
from psalm_core.config import ComponentSpec, LearnConfig
from psalm_core.errors import BackendError, ConfigError, UnknownComponentError
from psalm_core.hookspecs import hookimpl
from psalm_core.loop import IterationRecord, Learner, RunInfo
from psalm_core.metrics import EXIT_BACKEND_FAILED, EXIT_OUT_OF_BUDGET, RunSummary
from psalm_core.problems import open_domain
from psalm_core.registry import ENTRY_POINT_GROUP, Registry, get_plugin_manager
from psalm_core.testing import BreadthFirstPlanner, FakesPlugin, RecordingObserver
from psalm_plugins.memory import ForgettingMemory
from psalm_plugins.random import RandomSampler
from psalm_plugins.rules import build_rules
from psalm_plugins.simulator import SimulatorEnvironment

BUILT_IN_PLUGINS = {"fast_downward", "val", "simulator", "rules", "random", "memory",
                    "progress", "domains"}


def _specs() -> list[str]:
    return sorted(name for name, _ in inspect.getmembers(hookspecs, inspect.isfunction)
                  if name.startswith("psalm_"))


def test_every_hookspec_has_a_test():
    """A spec ``psalm_x`` needs a test named ``test_hook_psalm_x`` and a plugin class in this
    module that implements it with ``@hookimpl``."""
    tree = ast.parse(Path(__file__).read_text(encoding="utf-8"))
    tests = {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}
    implemented = {name for value in globals().values() if inspect.isclass(value)
                   for name, member in vars(value).items()
                   if name.startswith("psalm_") and hasattr(member, "psalm_impl")}
    assert _specs(), "no hook specs found"
    untested = [spec for spec in _specs() if f"test_hook_{spec}" not in tests]
    assert not untested, f"hook specs without a test_hook_<spec> test: {untested}"
    unimplemented = [spec for spec in _specs() if spec not in implemented]
    assert not unimplemented, f"hook specs no test plugin implements: {unimplemented}"


def test_hookspecs_are_the_managers_hooks():
    pm = get_plugin_manager(load_entry_points=False)
    assert {n for n in dir(pm.hook) if n.startswith("psalm_")} == set(_specs())


# ---------------------------------------------------------------------- helpers

def _manager(*plugins: object) -> tuple[pluggy.PluginManager, Registry]:
    pm = get_plugin_manager(plugins=(*plugins, FakesPlugin()))
    return pm, Registry.from_plugin_manager(pm)


def _learn(tmp_path: Path, pm: pluggy.PluginManager, registry: Registry, seed: int = 0,
           **changes) -> tuple[Learner, RunSummary]:
    folder = open_domain("blocksworld", registry)
    config = LearnConfig(**{"max_iterations": 100, "seed": seed, "planner": "breadth_first",
                            **changes})
    learner = Learner.create(config, folder.domain.skeleton(), folder.task(1),
                             true_domain=folder.domain, run_dir=tmp_path / "run",
                             registry=registry, pm=pm, domain_label=folder.name)
    return learner, learner.run()


def _executions(learner: Learner) -> list[dict]:
    lines = (learner.run_dir / "log.jsonl").read_text().splitlines()
    return [e for line in lines for e in json.loads(line)["executions"]]


def _sources(learner: Learner) -> list[str]:
    return [e["source"] for e in _executions(learner)]


# ---------------------------------------------------------------------- registration hooks

class PlannerPlugin:
    __name__ = "test-planner-plugin"  # the plugin's name in the manager and in errors

    @hookimpl
    def psalm_register_planners(self, register):
        register("bfs", lambda context, **params: BreadthFirstPlanner(**params))


def test_hook_psalm_register_planners(tmp_path):
    pm, registry = _manager(PlannerPlugin())
    assert "bfs" in registry.names("planner") and "fast_downward" in registry.names("planner")
    assert registry.owners[("planner", "bfs")] == "test-planner-plugin"
    learner, summary = _learn(tmp_path, pm, registry,
                              planner=ComponentSpec("bfs", {"max_states": 20_000}))
    planner = learner.state.components.planner
    assert isinstance(planner, BreadthFirstPlanner) and planner.max_states == 20_000
    assert summary.success and summary.stop_reason == "goal_reached"
    assert planner.calls == summary.planner_calls == summary.iterations


@attrs.define
class CountingEnvironment:
    """The simulator, counting the executions it answers."""

    inner: SimulatorEnvironment
    executions: int = 0

    def execute(self, plan):
        self.executions += 1
        return self.inner.execute(plan)


class EnvironmentPlugin:
    __name__ = "test-environment-plugin"

    @hookimpl
    def psalm_register_environments(self, register):
        def build(context, **params):
            return CountingEnvironment(SimulatorEnvironment(context.true_domain, context.task))

        register("counting", build)


def test_hook_psalm_register_environments(tmp_path):
    pm, registry = _manager(EnvironmentPlugin())
    assert {"counting", "simulator"} <= set(registry.names("environment"))
    learner, summary = _learn(tmp_path, pm, registry, environment="counting")
    environment = learner.state.components.environment
    assert isinstance(environment, CountingEnvironment)
    assert summary.success
    executions = _executions(learner)
    assert environment.executions == len(executions) >= summary.iterations + 1
    assert summary.resets == sum(not e["goal_reached"] for e in executions)
    assert summary.executed_steps == sum(e["executed_steps"] for e in executions)


@attrs.define
class TaggingSampler:
    """The random sampler, its trajectories marked as this plugin's."""

    inner: RandomSampler
    calls: int = 0

    def propose(self, view, rng, count):
        self.calls += 1
        return [attrs.evolve(t, source="tagged") for t in self.inner.propose(view, rng, count)]


class SamplerPlugin:
    __name__ = "test-sampler-plugin"

    @hookimpl
    def psalm_register_trajectory_samplers(self, register):
        register("tagged", lambda context, **params: TaggingSampler(RandomSampler(**params)))


def test_hook_psalm_register_trajectory_samplers(tmp_path):
    pm, registry = _manager(SamplerPlugin())
    assert {"random", "tagged"} <= set(registry.names("trajectory_sampler"))
    learner, summary = _learn(tmp_path, pm, registry, sampler=ComponentSpec("tagged",
                                                                           {"length": 6}))
    assert summary.success
    sampler = learner.state.components.sampler
    assert sampler.calls == summary.iterations and sampler.inner.length == 6
    sampled = [s for s in _sources(learner) if not s.startswith("planner")]
    assert len(sampled) == summary.iterations
    assert set(sampled) <= {"tagged", "tagged+prospection"}


@attrs.define
class CountingGenerator:
    """The rule-based generator, counting the feedback it reads."""

    inner: object
    calls: int = 0
    predicted: int = 0

    def generate(self, feedback, view):
        self.calls += 1
        predictions = self.inner.generate(feedback, view)
        self.predicted += sum(len(p.preconditions) + len(p.effects) for p in predictions)
        return predictions


class GeneratorPlugin:
    __name__ = "test-generator-plugin"

    @hookimpl
    def psalm_register_semantics_generators(self, register):
        register("counting_rules", lambda context: CountingGenerator(build_rules(context)))


def test_hook_psalm_register_semantics_generators(tmp_path):
    pm, registry = _manager(GeneratorPlugin())
    assert {"counting_rules", "rules"} <= set(registry.names("semantics_generator"))
    learner, summary = _learn(tmp_path, pm, registry, generators=("counting_rules",))
    (generator,) = learner.state.components.generators
    assert isinstance(generator, CountingGenerator)
    assert summary.success and summary.precision == 1.0
    assert generator.calls == len(_sources(learner))
    assert generator.predicted >= summary.learned_literals > 0


@attrs.define
class CountingMemory(ForgettingMemory):
    """The forgetting memory, counting updates and samples."""

    updates: int = 0
    samples: int = 0

    def update(self, predictions):
        self.updates += 1
        super().update(predictions)

    def sample(self, rng):
        self.samples += 1
        return super().sample(rng)


class MemoryPlugin:
    __name__ = "test-memory-plugin"

    @hookimpl
    def psalm_register_memory_policies(self, register):
        register("counting", lambda context, **params: CountingMemory(**params))


def test_hook_psalm_register_memory_policies(tmp_path):
    pm, registry = _manager(MemoryPlugin())
    assert {"counting", "forgetting"} <= set(registry.names("memory_policy"))
    learner, summary = _learn(tmp_path, pm, registry,
                              memory=ComponentSpec("counting", {"gamma": 0.7}))
    memory = learner.state.components.memory
    assert isinstance(memory, CountingMemory) and memory.gamma == 0.7
    assert summary.success
    assert memory.updates == len(_sources(learner))
    assert memory.samples == 2 * summary.iterations  # one for prospection, one for the planner


class ObserverPlugin:
    __name__ = "test-observer-plugin"

    @hookimpl
    def psalm_register_observers(self, register):
        register("recorder", lambda context, **params: RecordingObserver())


def test_hook_psalm_register_observers(tmp_path):
    pm, registry = _manager(ObserverPlugin())
    assert {"progress", "recorder"} <= set(registry.names("observer"))
    learner, summary = _learn(tmp_path, pm, registry, observers=("recorder",))
    (observer,) = learner.observers
    assert isinstance(observer, RecordingObserver)
    assert [r.iteration for r in observer.records] == list(range(1, summary.iterations + 1))
    assert observer.records[-1].success and summary.success
    assert len(observer.runs) == 1 and observer.summaries == [summary]


class DomainPlugin:
    __name__ = "test-domain-plugin"

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    @hookimpl
    def psalm_register_domains(self, register):
        register("tiny-blocks", self.folder)
        register("lazy-blocks", lambda: self.folder)  # a callable returning the folder


def test_hook_psalm_register_domains(tmp_path):
    bundled = open_domain("blocksworld").path
    folder = tmp_path / "tiny"
    folder.mkdir()
    for name in ("domain.pddl", "p01.pddl", "p02.pddl"):
        shutil.copy(bundled / name, folder / name)
    pm, registry = _manager(DomainPlugin(folder))
    assert {"blocksworld", "lazy-blocks", "tiny-blocks"} <= set(registry.names("domain"))
    for name in ("tiny-blocks", "lazy-blocks"):
        found = open_domain(name, registry)
        assert found.name == name and found.bundled
        assert found.path == folder.resolve()
        assert [p.name for p in found.task_files] == ["p01.pddl", "p02.pddl"]
        assert [a.name for a in found.domain.actions] == ["pickup", "putdown", "stack",
                                                          "unstack"]
    with pytest.raises(UnknownComponentError, match="tiny-blocks"):
        open_domain("tiny-block", registry)
    # A registered domain is learned from like a bundled one.
    found = open_domain("tiny-blocks", registry)
    learner = Learner.create(LearnConfig(max_iterations=100, planner="breadth_first"),
                             found.domain.skeleton(), found.task(2), true_domain=found.domain,
                             registry=registry, pm=pm, domain_label=found.name)
    summary = learner.run()
    assert summary.success and summary.domain == "tiny-blocks"


# ---------------------------------------------------------------------- registration rules

class DuplicatePlugin:
    __name__ = "test-duplicate-plugin"

    @hookimpl
    def psalm_register_trajectory_samplers(self, register):
        register("random", lambda context, **params: RandomSampler())


def test_duplicate_name_is_an_error_naming_both_owners():
    pm = get_plugin_manager(plugins=[DuplicatePlugin()])
    with pytest.raises(ConfigError, match="registered twice") as caught:
        Registry.from_plugin_manager(pm)
    message = str(caught.value)
    assert "'random'" in message
    assert "by random" in message and "test-duplicate-plugin" in message


class MisspeltPlugin:
    @hookimpl
    def psalm_register_planer(self, register):  # sic: the spec is psalm_register_planners
        register("bfs", lambda context: BreadthFirstPlanner())


def test_misspelt_hookimpl_fails_loudly():
    with pytest.raises(ConfigError, match="psalm_register_planer"):
        get_plugin_manager(plugins=[MisspeltPlugin()])


# ---------------------------------------------------------------------- observer hooks

@attrs.define
class HookObserver:
    """Watches runs as a plugin in the manager, not as a config observer; presses Ctrl-C
    after iteration ``interrupt_at``, once."""

    __name__ = "test-hook-observer"
    interrupt_at: int | None = None
    runs: list = attrs.field(factory=list)
    records: list = attrs.field(factory=list)
    summaries: list = attrs.field(factory=list)

    @hookimpl
    def psalm_on_run_start(self, run):
        self.runs.append(run)

    @hookimpl
    def psalm_on_iteration(self, record):
        self.records.append(record)
        if record.iteration == self.interrupt_at:
            self.interrupt_at = None
            raise KeyboardInterrupt

    @hookimpl
    def psalm_on_run_end(self, summary):
        self.summaries.append(summary)


@pytest.fixture(scope="module")
def capped_run(tmp_path_factory):
    """A run stopped by its iteration cap, watched through the plugin manager."""
    observer = HookObserver()
    pm, registry = _manager(observer)
    learner, summary = _learn(tmp_path_factory.mktemp("capped"), pm, registry, max_iterations=3)
    assert learner.observers == []  # the plugin is in the manager only
    return observer, summary


@pytest.fixture(scope="module")
def resumed_run(tmp_path_factory):
    """A run interrupted after iteration 3, then resumed to the goal."""
    observer = HookObserver(interrupt_at=3)
    pm, registry = _manager(observer)
    run_dir = tmp_path_factory.mktemp("resumed")
    with pytest.raises(KeyboardInterrupt):
        _learn(run_dir, pm, registry)
    ends_when_interrupted = len(observer.summaries)
    summary = Learner.resume(run_dir / "run", registry=registry, pm=pm).run()
    return observer, summary, ends_when_interrupted


def test_hook_psalm_on_run_start(capped_run, resumed_run):
    observer, _ = capped_run
    assert len(observer.runs) == 1 and isinstance(observer.runs[0], RunInfo)
    run = observer.runs[0]
    assert (run.domain, run.task, run.seed, run.resumed_from) == (
        "blocksworld", "blocksworld-p01", 0, 0)
    assert run.config["max_iterations"] == 3 and run.run_dir.name == "run"
    # Called again on resume, with the iteration it resumes after.
    observer, _, _ = resumed_run
    assert all(isinstance(run, RunInfo) for run in observer.runs)
    assert [run.resumed_from for run in observer.runs] == [0, 3]
    assert observer.runs[0].run_dir == observer.runs[1].run_dir


def test_hook_psalm_on_iteration(capped_run, resumed_run):
    observer, summary = capped_run
    assert all(isinstance(record, IterationRecord) for record in observer.records)
    assert [r.iteration for r in observer.records] == [1, 2, 3]
    assert observer.records[-1].executed_steps == summary.executed_steps
    assert observer.records[-1].resets == summary.resets
    # Across an interruption: every iteration exactly once, the last one the successful one.
    observer, summary, _ = resumed_run
    assert [r.iteration for r in observer.records] == list(range(1, summary.iterations + 1))
    assert [r.success for r in observer.records] == [False] * (summary.iterations - 1) + [True]
    assert observer.records[-1].executed_steps == summary.executed_steps


def test_hook_psalm_on_run_end(capped_run, resumed_run):
    observer, summary = capped_run
    assert observer.summaries == [summary]
    assert isinstance(summary, RunSummary)
    assert (summary.iterations, summary.stop_reason, summary.success) == (
        3, "max_iterations", False)
    observer, summary, _ = resumed_run
    assert observer.summaries[-1] == summary and isinstance(summary, RunSummary)
    assert summary.success and summary.stop_reason == "goal_reached" and summary.iterations > 3


def test_run_end_is_called_when_a_run_is_interrupted(resumed_run):
    _, _, ends_when_interrupted = resumed_run
    assert ends_when_interrupted == 1


def test_resume_with_a_higher_cap_continues_a_capped_run(tmp_path):
    observer = HookObserver()
    pm, registry = _manager(observer)
    _learn(tmp_path, pm, registry, max_iterations=3)
    summary = Learner.resume(tmp_path / "run", registry=registry, pm=pm,
                             max_iterations=100).run()
    assert [run.resumed_from for run in observer.runs] == [0, 3]
    assert summary.iterations > 3


# ---------------------------------------------------------------------- entry points

def test_every_built_in_plugin_is_an_entry_point():
    entry_points = {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
    assert set(entry_points) >= BUILT_IN_PLUGINS
    pm = get_plugin_manager()
    for name in sorted(BUILT_IN_PLUGINS):
        assert entry_points[name].dist.name == "psalm-planning"
        plugin = pm.get_plugin(name)
        assert plugin is entry_points[name].load()
        assert any(h.name.startswith("psalm_register_") for h in pm.get_hookcallers(plugin))


def test_disabled_plugin_is_not_loaded(monkeypatch):
    monkeypatch.setenv("PSALM_DISABLE_PLUGINS", "random, progress")
    pm = get_plugin_manager()
    registry = Registry.from_plugin_manager(pm)
    assert pm.is_blocked("random") and pm.is_blocked("progress")
    assert "random" not in registry.names("trajectory_sampler")
    assert "progress" not in registry.names("observer")
    assert "fast_downward" in registry.names("planner")
    folder = open_domain("blocksworld", registry)
    with pytest.raises(UnknownComponentError, match="random"):
        Learner.create(LearnConfig(), folder.domain.skeleton(), folder.task(1),
                       true_domain=folder.domain, registry=registry, pm=pm)


# ---------------------------------------------------------------------- protocols

class NotAPlanner:
    def solve(self, domain, task):
        return None


class WrongKindPlugin:
    __name__ = "test-wrong-kind-plugin"

    @hookimpl
    def psalm_register_planners(self, register):
        register("not_a_planner", lambda context: NotAPlanner())


@pytest.mark.parametrize("planner", [NotAPlanner(), "not_a_planner"])
def test_component_without_its_protocol_is_a_config_error(planner):
    pm, registry = _manager(WrongKindPlugin())
    folder = open_domain("blocksworld", registry)
    with pytest.raises(ConfigError, match="Planner"):
        Learner.create(LearnConfig(planner=planner), folder.domain.skeleton(), folder.task(1),
                       true_domain=folder.domain, registry=registry, pm=pm)



# ---------------------------------------------------------------------- command line


class BrokenPlanner:
    """A planner whose every call fails as a backend does when its binary is gone."""

    def plan(self, domain, task, time_limit):
        raise BackendError("planner 'broken' failed: fast-downward: command not found")


class CliPlugin:
    """Adds a subcommand, a learn flag that changes the configuration, and a resume step."""

    __name__ = "cli-plugin"

    def __init__(self) -> None:
        self.resumed: list[int] = []

    @hookimpl
    def psalm_cli_commands(self, subparsers) -> None:
        hello = subparsers.add_parser("hello")
        hello.set_defaults(func=lambda args: print("hello from a plugin") or 0)

    @hookimpl
    def psalm_cli_learn_arguments(self, parser) -> None:
        parser.add_argument("--forgetting-gamma", type=float)
        parser.add_argument("--broken-planner", action="store_true")

    @hookimpl
    def psalm_register_planners(self, register) -> None:
        register("broken", lambda context, **params: BrokenPlanner())

    @hookimpl
    def psalm_cli_learn_config(self, args):
        if getattr(args, "broken_planner", False):
            return lambda config: config.evolve(planner="broken")
        if args.forgetting_gamma is None:
            return None
        return lambda config: config.evolve(memory=ComponentSpec(
            "forgetting", {"gamma": args.forgetting_gamma}))

    @hookimpl
    def psalm_cli_resume(self, learner, args) -> None:
        self.resumed.append(learner.state.iteration)


@pytest.fixture
def cli_plugin(monkeypatch):
    import psalm_core.registry as registry_module

    plugin = CliPlugin()
    monkeypatch.setattr(registry_module, "_cached", _manager(plugin))
    return plugin


def _cli(*argv: str) -> int:
    from psalm_core.cli import main

    return main(list(argv))


def test_hook_psalm_cli_commands(cli_plugin, capsys):
    assert _cli("hello") == 0
    assert capsys.readouterr().out.strip() == "hello from a plugin"


def test_hook_psalm_cli_learn_arguments(cli_plugin, capsys):
    assert _cli("learn", "--help") == 0
    assert "--forgetting-gamma" in capsys.readouterr().out


def test_hook_psalm_cli_learn_config(cli_plugin, tmp_path):
    out = tmp_path / "run"
    # Two iterations end the run short of the goal (out of iterations), with its state saved.
    assert _cli("learn", "blocksworld", "--forgetting-gamma", "0.5", "--max-iterations", "2",
                "--quiet", "--out", str(out)) == EXIT_OUT_OF_BUDGET
    state = Learner.resume(out).state
    assert state.config.memory == ComponentSpec("forgetting", {"gamma": 0.5})
    assert state.components.memory.gamma == 0.5
    assert state.config.max_iterations == 2  # the core's flags still apply after the plugin's


def test_a_backend_that_keeps_failing_exits_3_with_the_command_that_resumes(cli_plugin, tmp_path,
                                                                          capsys):
    out = tmp_path / "run"
    assert _cli("learn", "blocksworld", "--config", "paper-random", "--broken-planner",
                "--quiet", "--out", str(out)) == EXIT_BACKEND_FAILED
    captured = capsys.readouterr()
    assert f"go on with: psalm learn --resume {out}" in captured.err
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["stop_reason"], summary["exit_code"], summary["backend_errors"],
            summary["iterations"]) == ("backend_error", EXIT_BACKEND_FAILED, 3, 3)
    assert "stopped without the goal (backend_error)" in captured.out


def test_hook_psalm_cli_resume(cli_plugin, tmp_path):
    out = tmp_path / "run"
    assert _cli("learn", "blocksworld", "--max-iterations", "2", "--quiet", "--out",
                str(out)) == EXIT_OUT_OF_BUDGET
    assert _cli("learn", "--resume", str(out), "--max-iterations", "4",
                "--quiet") == EXIT_OUT_OF_BUDGET
    assert cli_plugin.resumed == [2]
