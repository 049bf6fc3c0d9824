"""The contract between the core and its plugins: plugins compose through the registry, and
the core asks what a component can do through the protocols of psalm_core.components."""

from __future__ import annotations

import ast
import inspect
import json
import subprocess
import sys
from pathlib import Path
from typing import Protocol

import pytest

from psalm_core import components
from psalm_core.hookspecs import hookimpl
from psalm_core.registry import default_registry, installed_entry_points

ROOT = Path(__file__).resolve().parent.parent
PLUGINS = ROOT / "plugins"


def _imports(path: Path) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found.append((node.lineno, node.module))
    return found


def test_no_plugin_imports_another():
    crossing = []
    plugins = sorted(p for p in PLUGINS.iterdir() if (p / "__init__.py").exists())
    assert len(plugins) >= 10
    for plugin in plugins:
        for path in sorted(plugin.rglob("*.py")):
            for line, module in _imports(path):
                parts = module.split(".")
                if parts[0] == "psalm_plugins" and len(parts) > 1 and parts[1] != plugin.name:
                    crossing.append(f"{path.relative_to(ROOT)}:{line} imports {module}")
    assert crossing == []


def test_the_core_imports_no_plugin():
    found = [f"{path.name}:{line} imports {module}"
             for path in sorted((ROOT / "psalm_core").glob("*.py"))
             for line, module in _imports(path) if module.split(".")[0] == "psalm_plugins"]
    assert found == []


_BLOCK_EACH = """
import json, os, sys
from importlib import metadata
from psalm_core.registry import Registry, get_plugin_manager

names = [ep.name for ep in metadata.entry_points(group="psalm")]
full = Registry.from_plugin_manager(get_plugin_manager())
result = {}
for blocked in names:
    os.environ["PSALM_DISABLE_PLUGINS"] = blocked
    pm = get_plugin_manager()
    registry = Registry.from_plugin_manager(pm)
    result[blocked] = {
        "loaded": sorted(n for n, p in pm.list_name_plugin() if p is not None),
        "missing": sorted(f"{kind} {name}" for (kind, name), owner in full.owners.items()
                          if owner != blocked and name not in registry.names(kind)),
        "left_over": sorted(f"{kind} {name}" for (kind, name), owner in registry.owners.items()
                            if owner == blocked),
    }
print(json.dumps(result))
"""


def test_blocking_any_plugin_leaves_the_others_whole():
    names = [ep.name for ep in installed_entry_points()]
    out = subprocess.run([sys.executable, "-c", _BLOCK_EACH], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    result = json.loads(out)
    assert sorted(result) == sorted(names)
    for blocked, found in result.items():
        assert found["loaded"] == sorted(set(names) - {blocked}), blocked
        assert found["missing"] == [] and found["left_over"] == [], blocked


def _capability_words() -> set[str]:
    """Every method and attribute that a protocol of psalm_core.components names."""
    words = set()
    for _, value in inspect.getmembers(components, inspect.isclass):
        if issubclass(value, Protocol) and value is not Protocol and value.__module__ == \
                components.__name__:
            words |= {n for n in vars(value) if not n.startswith("_")}
            words |= set(getattr(value, "__annotations__", {}))
    return words


def test_the_capability_words_are_those_of_the_protocols():
    words = _capability_words()
    assert {"statuses", "prior", "undecided", "usage", "take_run_parts", "belief_threshold",
            "satisficing", "time_limits_hit", "execute", "plan", "propose", "generate",
            "update", "sample", "final", "beliefs"} <= words


# Objects that are no components but share a word: a litellm response has a ``usage``.
NOT_COMPONENTS = {("plugins/llm/client.py", "usage")}


def test_no_component_is_probed_for_a_capability():
    """``getattr``/``hasattr`` by a protocol's word (or a model's ``client``) would be a
    contract outside the protocols; ``isinstance`` with a protocol is the way to ask."""
    words = _capability_words() | {"client"}
    probes = []
    for path in sorted([*(ROOT / "psalm_core").glob("*.py"), *PLUGINS.rglob("*.py")]):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                    and node.func.id in ("getattr", "hasattr") and len(node.args) >= 2
                    and isinstance(node.args[1], ast.Constant)
                    and node.args[1].value in words
                    and (str(path.relative_to(ROOT)), node.args[1].value) not in NOT_COMPONENTS):
                probes.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.func.id} "
                              f"{node.args[1].value!r}")
    assert probes == []


@pytest.mark.parametrize("kind,name,capabilities", [
    ("memory_policy", "settled", {"ReportsStatuses"}),
    ("memory_policy", "forgetting", {"KeepsByThreshold"}),
    ("semantics_generator", "settling", {"ReportsUndecided"}),
    ("semantics_generator", "rules", {"ReportsUndecided", "LearnsFromErrors"}),
    ("environment", "simulator", {"KeepsState"}),
    ("environment", "val", {"KeepsState", "ReportsTimeLimits"}),
    ("planner", "fast_downward", {"OffersSatisficing", "ReportsTimeLimits"}),
])
def test_the_shipped_components_offer_their_capabilities(reference, kind, name, capabilities):
    _, registry = default_registry()
    folder = reference("grippers")
    domain, task = folder.domain, folder.task(1)
    context = components.BuildContext(skeleton=domain.skeleton(), task=task,
                                      true_domain=domain, registry=registry)
    built = context.build(kind, name)
    offered = {c.__name__ for c in components.CAPABILITIES if isinstance(built, c)}
    assert offered == capabilities


# --------------------------------------------------------------------------- hooks


class _Renamer:
    """Changes the configuration's name; registered plugins are called last first."""

    def __init__(self, suffix: str) -> None:
        self.__name__ = f"renamer{suffix}"
        self.suffix = suffix

    @hookimpl
    def psalm_cli_learn_config(self, args):
        return lambda config: config.evolve(name=config.name + self.suffix)


class _LastRenamer(_Renamer):
    @hookimpl(trylast=True)
    def psalm_cli_learn_config(self, args):
        return lambda config: config.evolve(name=config.name + self.suffix)


def test_configuration_changes_apply_in_hook_order_each_to_the_one_before():
    import argparse

    from psalm_core.cli import plugin_config
    from psalm_core.config import named_config
    from psalm_core.registry import get_plugin_manager

    pm = get_plugin_manager(load_entry_points=False,
                            plugins=[_Renamer("-a"), _Renamer("-b"), _LastRenamer("-c")])
    config = plugin_config(pm, named_config("explore"), argparse.Namespace(config=None))
    assert config.name == "explore-b-a-c"


class _Watcher:
    """A wrapper around a registration hook: it runs only when psalm calls through pm.hook."""

    __name__ = "watcher"

    def __init__(self) -> None:
        self.calls = 0

    @hookimpl(wrapper=True)
    def psalm_register_planners(self, register):
        self.calls += 1
        return (yield)

    @hookimpl
    def psalm_register_environments(self, register):
        register("watched", lambda context, **params: None)


def test_the_registry_is_filled_through_the_hooks_and_knows_each_owner():
    from psalm_core.registry import Registry, get_plugin_manager

    watcher = _Watcher()
    pm = get_plugin_manager(plugins=[watcher])
    registry = Registry.from_plugin_manager(pm)
    assert watcher.calls == 1
    assert registry.owners[("environment", "watched")] == "watcher"
    assert registry.owners[("planner", "fast_downward")] == "fast_downward"
    assert "fast_downward" in registry.names("planner")


# --------------------------------------------------------------------------- the core's shape


def _module_imports() -> dict[str, set[str]]:
    """Module -> psalm modules it imports at module level (the imports that can cycle)."""
    found = {}
    paths = [*(ROOT / "psalm_core").glob("*.py"), *PLUGINS.glob("*/*.py")]
    for path in paths:
        if path.parts[-2] == "psalm_core":
            name = f"psalm_core.{path.stem}"
        else:
            name = f"psalm_plugins.{path.parts[-2]}" + ("" if path.stem == "__init__"
                                                          else f".{path.stem}")
        deps = set()
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                deps.add(node.module)
                # ``from psalm_core import reach`` imports the module psalm_core.reach
                deps.update(f"{node.module}.{alias.name}" for alias in node.names)
            elif isinstance(node, ast.Import):
                deps.update(alias.name for alias in node.names)
        found[name] = {d for d in deps if d.split(".")[0] in ("psalm_core", "psalm_plugins")}
    return found


def test_no_module_imports_itself_round_a_cycle():
    graph = _module_imports()
    cycles, done, on_path = [], set(), []

    def visit(module: str) -> None:
        on_path.append(module)
        for dep in sorted(graph.get(module, ())):
            if dep in on_path:
                cycles.append([*on_path[on_path.index(dep):], dep])
            elif dep in graph and dep not in done:
                visit(dep)
        on_path.pop()
        done.add(module)

    for module in sorted(graph):
        if module not in done:
            visit(module)
    assert len(graph) > 40 and cycles == []


def test_the_core_holds_no_grid_machinery():
    names = {path.stem for path in (ROOT / "psalm_core").glob("*.py")}
    assert not names & {"bench", "grids", "tables", "plots"}
    heavy = [f"{module} imports {dep}" for module, deps in _module_imports().items()
             if module.startswith("psalm_core.")
             for dep in deps if dep.startswith("psalm_plugins")]
    assert heavy == []
    text = "\n".join(path.read_text() for path in (ROOT / "psalm_core").glob("*.py"))
    assert "matplotlib" not in text and "dask" not in text and "tqdm" not in text


class _Recorder:
    def __init__(self, name: str, calls: list) -> None:
        self.name, self.calls = name, calls

    def psalm_on_run_start(self, run) -> None:
        self.calls.append(self.name)


class _PluginWatcher:
    __name__ = "plugin-watcher"

    def __init__(self, calls: list) -> None:
        self.calls = calls

    @hookimpl
    def psalm_on_run_start(self, run) -> None:
        self.calls.append("plugin")


def test_observers_are_called_in_their_order_in_the_one_hook_call(reference):
    from psalm_core.config import named_config
    from psalm_core.loop import Learner
    from psalm_core.registry import Registry, get_plugin_manager

    calls: list[str] = []
    pm = get_plugin_manager(plugins=[_PluginWatcher(calls)])
    folder = reference("grippers")
    learner = Learner.create(named_config("explore").evolve(max_iterations=0),
                             folder.domain.skeleton(), folder.task(1), true_domain=folder.domain,
                             pm=pm, registry=Registry.from_plugin_manager(pm))
    learner.observers = [_Recorder(name, calls) for name in ("first", "second", "third")]
    learner._notify("psalm_on_run_start", run=None)
    assert calls == ["first", "second", "third", "plugin"]
