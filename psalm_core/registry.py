"""The plugin manager and the registry of named components it fills."""

from __future__ import annotations

import inspect
import os
import sys
from collections.abc import Callable, Iterable, Mapping
from importlib import metadata
from typing import Any

import attrs
import pluggy

from psalm_core import hookspecs
from psalm_core.components import PROTOCOLS, BuildContext
from psalm_core.config import ComponentSpec, as_component
from psalm_core.errors import ConfigError, UnknownComponentError
from psalm_core.hookspecs import Register

ENTRY_POINT_GROUP = "psalm"

# Component kind -> the registration hook that fills it.
REGISTRATION_HOOKS: dict[str, str] = {
    "environment": "psalm_register_environments",
    "planner": "psalm_register_planners",
    "trajectory_sampler": "psalm_register_trajectory_samplers",
    "semantics_generator": "psalm_register_semantics_generators",
    "memory_policy": "psalm_register_memory_policies",
    "observer": "psalm_register_observers",
    "domain": "psalm_register_domains",
}


def get_plugin_manager(load_entry_points: bool = True,
                       plugins: Iterable[object] | Mapping[str, object] = ()
                       ) -> pluggy.PluginManager:
    """A fresh manager with the hook specs, the installed plugins and ``plugins`` registered
    (a mapping registers each plugin under its key).

    ``PSALM_DISABLE_PLUGINS=a,b`` blocks entry points by name before they load. A hook
    implementation that matches no spec (a misspelt name) is a :class:`ConfigError`.
    """
    pm = pluggy.PluginManager("psalm")
    pm.add_hookspecs(hookspecs)
    disabled = [n.strip() for n in os.environ.get("PSALM_DISABLE_PLUGINS", "").split(",")
                if n.strip()]
    for name in disabled:
        pm.set_blocked(name)
    if load_entry_points:
        pm.load_setuptools_entrypoints(ENTRY_POINT_GROUP)
    named = plugins.items() if isinstance(plugins, Mapping) else ((None, p) for p in plugins)
    for name, plugin in named:
        pm.register(plugin, name=name)
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        raise ConfigError(f"plugin {pm.get_name(exc.plugin)}: {exc}") from exc
    return pm


@attrs.define
class Registry:
    """Named factories per component kind, filled by the registration hooks."""

    factories: dict[str, dict[str, Callable[..., Any]]] = attrs.field(factory=dict)
    owners: dict[tuple[str, str], str] = attrs.field(factory=dict)

    @classmethod
    def from_plugin_manager(cls, pm: pluggy.PluginManager) -> Registry:
        """The registrations of every plugin, through ``pm.hook``. Each is owned by the plugin
        whose hook implementation made it, and they are added in the order the plugins were
        registered (so that a duplicate name names the earlier owner first)."""
        registry = cls()
        for kind, hook_name in REGISTRATION_HOOKS.items():
            hook = getattr(pm.hook, hook_name)
            owners = _implementations(pm, hook)
            made: list[tuple[str, str, Any]] = []
            hook(register=_collector(made, owners))
            order = {_owner(pm, impl.plugin): n for n, impl in enumerate(hook.get_hookimpls())}
            for owner, name, factory in sorted(made, key=lambda m: order.get(m[0], len(order))):
                registry.add(kind, name, factory, owner)
        return registry

    def add(self, kind: str, name: str, factory: Callable[..., Any], owner: str = "") -> None:
        table = self.factories.setdefault(kind, {})
        if name in table:
            raise ConfigError(f"{kind} {name!r} is registered twice: by "
                              f"{self.owners.get((kind, name), '?')} and by {owner or '?'}")
        table[name] = factory
        self.owners[(kind, name)] = owner

    def build(self, kind: str, value: Any, context: BuildContext) -> Any:
        """A name or spec is built by its registered factory in ``context``; a built object is
        used as it is. Either must provide the protocol of ``kind``."""
        value = as_component(value)
        if isinstance(value, ComponentSpec):
            factory = self.factory(kind, value.name)
            if context.registry is not self:
                context = attrs.evolve(context, registry=self)
            component = factory(context, **value.params)
        else:
            component = value
        protocol = PROTOCOLS.get(kind)
        if protocol is not None and not isinstance(component, protocol):
            raise ConfigError(f"{kind} {value!s} does not provide the {protocol.__name__} "
                              "interface")
        return component

    def names(self, kind: str) -> list[str]:
        return sorted(self.factories.get(kind, {}))

    def factory(self, kind: str, name: str) -> Callable[..., Any]:
        try:
            return self.factories.get(kind, {})[name]
        except KeyError:
            raise UnknownComponentError(kind.replace("_", " "), name, self.names(kind)) from None


def _collector(made: list[tuple[str, str, Any]], owners: dict) -> Register:
    """The ``register(name, factory)`` a registration hook is given: it keeps each call with
    the plugin that made it."""

    def register(name: str, factory: Any) -> None:
        made.append((_caller(owners), name, factory))

    return register


def _owner(pm: pluggy.PluginManager, plugin: object) -> str:
    return pm.get_name(plugin) or repr(plugin)


def _implementations(pm: pluggy.PluginManager, hook: Any) -> dict[Any, list[tuple[Any, str]]]:
    """code object -> [(plugin, name)] of each implementation of ``hook`` (one without code,
    a builtin, is found by no caller: its registrations are owned by nobody)."""
    found: dict[Any, list[tuple[Any, str]]] = {}
    for impl in hook.get_hookimpls():
        code = getattr(getattr(impl.function, "__func__", impl.function), "__code__", None)
        if code is not None:
            found.setdefault(code, []).append((impl.plugin, _owner(pm, impl.plugin)))
    return found


def _caller(owners: dict[Any, list[tuple[Any, str]]]) -> str:
    """The plugin whose implementation is on the stack of the current ``register`` call."""
    frame = sys._getframe(2)
    while frame is not None:
        candidates = owners.get(frame.f_code)
        if candidates:
            if len(candidates) == 1:
                return candidates[0][1]
            this = frame.f_locals.get("self")  # one class's method, in several plugins
            for plugin, name in candidates:
                if plugin is this:
                    return name
            return candidates[0][1]
        frame = frame.f_back
    return ""


OBSERVER_HOOKS = ("psalm_on_run_start", "psalm_on_iteration", "psalm_on_run_end")


def observer_methods(observers: Iterable[object], hook: str) -> list[Callable[..., Any]]:
    """The methods named ``hook`` of built observers (an observer implements the observer
    hooks it needs, marked with ``hookimpl`` or not), found as pluggy finds a plugin's."""
    if hook not in OBSERVER_HOOKS:
        raise ValueError(f"{hook} is no observer hook")
    found = []
    for observer in observers:
        method = inspect.getattr_static(observer, hook, None)
        if method is not None:
            found.append(getattr(observer, hook))
    return found


def observer_manager() -> pluggy.PluginManager:
    """A manager with psalm's hook specs and no plugins: the run's observers are called
    through it when the run was given no manager."""
    pm = pluggy.PluginManager("psalm")
    pm.add_hookspecs(hookspecs)
    return pm


def plugin_versions(pm: pluggy.PluginManager) -> list[dict[str, Any]]:
    """Loaded plugins with their distribution, version and the hooks they implement."""
    dists = {id(plugin): dist for plugin, dist in pm.list_plugin_distinfo()}
    rows = []
    for name, plugin in sorted(pm.list_name_plugin(), key=lambda item: item[0]):
        if plugin is None:  # blocked by PSALM_DISABLE_PLUGINS
            rows.append({"name": name, "distribution": "", "version": "", "hooks": [],
                         "blocked": True})
            continue
        dist = dists.get(id(plugin))
        hooks = sorted(h.name for h in pm.get_hookcallers(plugin) or ())
        rows.append({
            "name": name,
            "distribution": dist.metadata["Name"] if dist else "",
            "version": dist.version if dist else "",
            "hooks": hooks,
            "blocked": False,
        })
    return rows


def installed_entry_points() -> list[metadata.EntryPoint]:
    return sorted(metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda ep: ep.name)


_cached: tuple[pluggy.PluginManager, Registry] | None = None


def default_registry() -> tuple[pluggy.PluginManager, Registry]:
    """The manager and registry of the installed plugins, built once per process."""
    global _cached
    if _cached is None:
        pm = get_plugin_manager()
        _cached = (pm, Registry.from_plugin_manager(pm))
    return _cached
