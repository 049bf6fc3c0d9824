"""STRIPS semantics over ground states: typed grounding, applicability, successor states.

tarski's grounders reject three of the seven benchmark domains (see README); these few
functions cover the typed STRIPS fragment psalm learns, and they are the only state semantics
in psalm: the simulator environment, prospection and the samplers all use them.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Iterator, Mapping, Sequence

from attrs import frozen

from psalm_core.types import (
    ActionSchema,
    ActionSemantics,
    Atom,
    Domain,
    GroundAction,
    Literal,
    Semantics,
    Task,
    TypedName,
)


def objects_by_type(domain: Domain, task: Task) -> dict[str, tuple[str, ...]]:
    """Every type (and ``object``) mapped to the objects and constants of that type or below."""
    members: dict[str, list[str]] = {"object": []}
    for item in (*domain.constants, *task.objects):
        for type_name in domain.ancestors(item.type):
            members.setdefault(type_name, [])
            if item.name not in members[type_name]:
                members[type_name].append(item.name)
    return {t: tuple(sorted(names)) for t, names in members.items()}


def binding(schema: ActionSchema, action: GroundAction) -> dict[str, str]:
    return dict(zip(schema.variables, action.args))


def ground_literals(literals: Iterable[Literal], bind: Mapping[str, str]) -> list[Literal]:
    return [lit.substitute(bind) for lit in literals]


@frozen
class GroundingIndex:
    """All ground actions of a task, enumerated once and shared by the samplers."""

    domain: Domain
    task: Task
    actions: tuple[GroundAction, ...]

    @classmethod
    def build(cls, domain: Domain, task: Task) -> GroundingIndex:
        return cls(domain, task, tuple(enumerate_ground_actions(domain, task)))

    def schema(self, name: str) -> ActionSchema:
        return self.domain.action(name)


def enumerate_ground_actions(domain: Domain, task: Task) -> Iterator[GroundAction]:
    members = objects_by_type(domain, task)
    for schema in domain.actions:
        pools = [members.get(p.type, ()) for p in schema.parameters]
        for args in itertools.product(*pools):
            yield GroundAction(schema.name, args)


def well_typed(domain: Domain, task: Task, action: GroundAction) -> bool:
    try:
        schema = domain.action(action.name)
    except KeyError:
        return False
    if len(schema.parameters) != len(action.args):
        return False
    types: dict[str, str] = {o.name: o.type for o in (*domain.constants, *task.objects)}
    return all(arg in types and domain.is_subtype(types[arg], p.type)
               for p, arg in zip(schema.parameters, action.args))


def unsatisfied_preconditions(semantics: ActionSemantics, schema: ActionSchema,
                              action: GroundAction, state: frozenset[Atom]) -> list[Literal]:
    bind = binding(schema, action)
    return [lit for lit in ground_literals(semantics.preconditions, bind)
            if not lit.holds_in(state)]


def is_applicable(semantics: ActionSemantics, schema: ActionSchema, action: GroundAction,
                  state: frozenset[Atom]) -> bool:
    bind = binding(schema, action)
    return all(lit.substitute(bind).holds_in(state) for lit in semantics.preconditions)


def ground_effects(semantics: ActionSemantics, schema: ActionSchema,
                   action: GroundAction) -> tuple[frozenset[Atom], frozenset[Atom]]:
    """(added, deleted) atoms of the action, as PDDL applies them: deletes first, then adds."""
    bind = binding(schema, action)
    added = frozenset(a.substitute(bind) for a in semantics.add_effects)
    deleted = frozenset(a.substitute(bind) for a in semantics.delete_effects)
    return added, deleted


def successor(state: frozenset[Atom], added: frozenset[Atom],
              deleted: frozenset[Atom]) -> frozenset[Atom]:
    return (state - deleted) | added


def simulate(domain: Domain, semantics: Semantics, task: Task,
             plan: Sequence[GroundAction]) -> tuple[list[frozenset[Atom]], int | None]:
    """Replay ``plan`` under ``semantics``; the states reached and the index of the first
    inapplicable action (None if all apply)."""
    states = [frozenset(task.init)]
    for index, action in enumerate(plan):
        schema = domain.action(action.name)
        sem = semantics[action.name]
        if not is_applicable(sem, schema, action, states[-1]):
            return states, index
        added, deleted = ground_effects(sem, schema, action)
        states.append(successor(states[-1], added, deleted))
    return states, None


def lift_atom(atom: Atom, schema: ActionSchema, action: GroundAction,
              constants: Iterable[str]) -> list[Atom]:
    """Every way to write a ground atom over the action's parameters (and domain constants).

    More than one result means the observation is ambiguous (an object bound to two
    parameters, or a constant that is also an argument).
    """
    constant_names = set(constants)
    options: list[list[str]] = []
    for arg in atom.args:
        choices = [var for var, value in zip(schema.variables, action.args) if value == arg]
        if arg in constant_names:
            choices.append(arg)
        if not choices:
            return []
        options.append(choices)
    return [Atom(atom.predicate, tuple(args)) for args in itertools.product(*options)]


def parameter_types(schema: ActionSchema) -> dict[str, str]:
    return {p.name: p.type for p in schema.parameters}


def typed_names(pairs: Iterable[tuple[str, str]]) -> tuple[TypedName, ...]:
    return tuple(TypedName(name, type_name) for name, type_name in pairs)
