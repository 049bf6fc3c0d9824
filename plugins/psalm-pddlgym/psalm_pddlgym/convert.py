"""psalm's view of a PDDLGym environment: the domain and problems PDDLGym itself parsed.

PDDLGym gives an environment *action predicates* beside its operators. The domain file names
them in a comment, ``; (:actions pickup putdown stack unstack)``, declares them among the
predicates, and each operator's precondition holds one of them: ``pick-up(?x ?robot)`` needs
``(pickup ?x)``. ``env.step`` takes a ground action predicate, ``pickup(a)``; the operator binds
its other parameters (``?robot``) itself, to the one value its preconditions allow. Where the
environment takes operators as actions (``operators_as_actions``), each operator is its own
action predicate, with all its parameters.

Each action predicate becomes one psalm action of the same name, whose parameters are the
predicate's followed by the operator's own, in the operator's order: ``pickup ?x - block
?robot - robot``. Its true semantics are the operator's, less the action predicate. The
``pddlgym`` environment executes a psalm action only where the operator's preconditions hold
for every given value, its own parameters too (:meth:`ActionLink.holds`), so that the true
semantics say exactly what the environment does.

pddlgym is imported here only when a function needs it: loading psalm's plugins stays cheap.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import attrs

from psalm_core.errors import BackendUnavailableError, ConfigError
from psalm_core.types import (
    NEGATION_REQUIREMENTS,
    ActionSchema,
    ActionSemantics,
    Atom,
    Domain,
    Literal,
    Predicate,
    Task,
    TypedName,
)

# The entry point of the environments this adapter can read (pddlgym also registers custom
# environments, search and rescue, that are not PDDL-driven).
PDDL_ENTRY_POINT = "pddlgym.core:PDDLEnv"
# PDDLGym's type of every object and variable of an untyped domain.
UNTYPED = "default"


def import_pddlgym() -> Any:
    try:
        import pddlgym
    except ImportError as exc:
        raise BackendUnavailableError(
            "pddlgym is not installed; pip install psalm-pddlgym (or pddlgym==0.0.7)") from exc
    return pddlgym


def pddlgym_ids() -> list[str]:
    """Every PDDL-driven environment id that pddlgym registers, sorted."""
    import_pddlgym()
    import gym

    return sorted(name for name, spec in gym.envs.registry.items()
                  if str(spec.entry_point) == PDDL_ENTRY_POINT)


def make_env(env_id: str) -> Any:
    """The gym environment ``env_id``, made to raise ``InvalidAction`` for an action that no
    operator can execute (PDDLGym's own signal of a failed step)."""
    pddlgym = import_pddlgym()
    known = pddlgym_ids()
    if not isinstance(env_id, str) or env_id not in known:
        close = difflib.get_close_matches(str(env_id), known, n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else \
            f"; pddlgym has {len(known)}, such as {', '.join(known[:3])}"
        raise ConfigError(f"unknown PDDLGym environment {env_id!r}{hint}")
    return pddlgym.make(env_id, raise_error_on_invalid_action=True)


def check_problem_index(env_id: str, problem_index: object, count: int) -> int:
    if isinstance(problem_index, bool) or not isinstance(problem_index, int):
        raise ConfigError(f"problem index must be an integer; got {problem_index!r}")
    if not 0 <= problem_index < count:
        raise ConfigError(f"problem index {problem_index} is out of range: {env_id} has "
                          f"{count} problems, indexed 0 to {count - 1}")
    return problem_index


def _type_name(pddlgym_type: object) -> str:
    name = str(pddlgym_type)
    return "object" if name == UNTYPED else name


def _parts(formula: object, what: str, where: str) -> list[Any]:
    """The literals of a conjunction, or of a single literal; anything else (quantifiers,
    disjunctions, probabilistic effects) is a ConfigError."""
    from pddlgym.structs import Literal as GymLiteral
    from pddlgym.structs import LiteralConjunction

    if isinstance(formula, GymLiteral):
        return [formula]
    if isinstance(formula, LiteralConjunction):
        return [lit for part in formula.literals for lit in _parts(part, what, where)]
    raise ConfigError(f"{where}: its {what} is {type(formula).__name__} {formula}; psalm "
                      "reads conjunctions of literals only")


def atom_of(literal: Any) -> Atom:
    """A PDDLGym literal's atom: ``on(a:block,b:block)`` -> ``(on a b)``; variables keep their
    ``?``."""
    return Atom(literal.predicate.name, tuple(str(v.name) for v in literal.variables))


def _literal(literal: Any, where: str) -> Literal:
    if literal.negated_as_failure:
        raise ConfigError(f"{where}: {literal} is negated as failure; psalm reads "
                          "STRIPS literals only")
    return Literal(atom_of(literal), not (literal.is_negative or literal.is_anti))


@attrs.frozen
class ActionLink:
    """One psalm action and what executes it: a PDDLGym action predicate and its operator."""

    name: str
    # The psalm action's variables: the action predicate's, then the operator's own.
    variables: tuple[str, ...] = attrs.field(converter=tuple)
    # How many leading variables are the action predicate's arguments.
    arity: int
    # The operator's precondition literals other than the action predicate, as PDDLGym has
    # them (never saved: an environment leaves its links out of its state and makes them again).
    preconditions: tuple[Any, ...] = attrs.field(converter=tuple, eq=False, repr=False)
    predicate: Any = attrs.field(eq=False, repr=False)

    @property
    def binds_own_parameters(self) -> bool:
        return len(self.variables) > self.arity

    def action_literal(self, args: tuple[str, ...], objects: dict[str, Any]) -> Any:
        """The ground action predicate that ``env.step`` takes for psalm's ``args``."""
        return self.predicate(*(objects[arg] for arg in args[:self.arity]))

    def holds(self, args: tuple[str, ...], objects: dict[str, Any],
              state_literals: frozenset) -> bool:
        """Whether the operator's preconditions hold with every variable bound to ``args``;
        PDDLGym's operator binds its own parameters to the one value that satisfies them, so
        psalm's values must be that one."""
        from pddlgym.structs import ground_literal

        by_name = dict(zip(self.variables, args))
        for literal in self.preconditions:
            binding = {v: objects[by_name[v.name]] if v.name in by_name else v
                       for v in literal.variables}
            ground = ground_literal(literal, binding)
            if ground.predicate.name == "=":
                held = ground.variables[0].name == ground.variables[1].name
            else:
                held = ground.positive in state_literals
            if held == ground.is_negative:
                return False
        return True


@attrs.frozen
class Translation:
    """A PDDLGym domain in psalm's words: the true domain and how each action is executed."""

    env_id: str
    domain: Domain
    links: dict[str, ActionLink] = attrs.field(converter=dict, eq=False)


def _requirements(domain_file: str, schemas: list[ActionSchema]) -> tuple[str, ...]:
    """The requirements the domain file declares (PDDLGym does not keep them), and those its
    preconditions use without declaring, as psalm's own reader adds them."""
    text = re.sub(r";[^\n]*", "", Path(domain_file).read_text(encoding="utf-8").lower())
    found = re.search(r"\(:requirements([^)]*)\)", text)
    declared = list(found.group(1).split()) if found else []
    literals = [lit for schema in schemas for lit in schema.semantics.preconditions]
    if any(not lit.positive and not lit.atom.is_equality for lit in literals) \
            and not NEGATION_REQUIREMENTS & set(declared):
        declared.append(":negative-preconditions")
    if any(lit.atom.is_equality for lit in literals) \
            and not {":equality", ":adl"} & set(declared):
        declared.append(":equality")
    return tuple(declared)


def _types(gym_domain: Any) -> dict[str, str]:
    parents = {}
    for parent, children in gym_domain.type_hierarchy.items():
        for child in children:
            parents[str(child)] = _type_name(parent)
    types = {}
    for name in sorted(map(str, gym_domain.types)):
        if name not in (UNTYPED, "object"):
            types[name] = parents.get(name, "object")
    return types


def _link(env_id: str, gym_domain: Any, action_predicate: Any, operator: Any) -> tuple[
        ActionLink, ActionSchema]:
    where = f"{env_id}: operator {operator.name}"
    preconditions = _parts(operator.preconds, "precondition", where)
    params = {str(p.name): _type_name(p.var_type) for p in operator.params}
    if gym_domain.operators_as_actions:
        action_vars = list(params)
        rest = preconditions
    else:
        used = [lit for lit in preconditions if lit.predicate.name == action_predicate.name]
        action_vars = [str(v.name) for v in used[0].variables] if len(used) == 1 else []
        if len(used) != 1 or used[0].is_negative or len(set(action_vars)) != len(action_vars) \
                or not set(action_vars) <= set(params):
            raise ConfigError(f"{where}: psalm reads an operator whose precondition holds its "
                              "action predicate once, positive, over distinct parameters")
        rest = [lit for lit in preconditions if lit is not used[0]]
    variables = action_vars + [v for v in params if v not in action_vars]
    semantics = ActionSemantics(
        frozenset(_literal(lit, where) for lit in rest),
        frozenset(_literal(lit, where) for lit in _parts(operator.effects, "effect", where)))
    own = variables[len(action_vars):]
    signature = " ".join([action_predicate.name, *action_vars])
    description = f"The environment's action ({signature})"
    if own:
        description += (f", carried out by its operator {operator.name}, which binds "
                        f"{' '.join(own)} itself: the action fails unless "
                        f"{'it is' if len(own) == 1 else 'they are'} the value"
                        f"{'' if len(own) == 1 else 's'} the operator would take")
    schema = ActionSchema(action_predicate.name,
                          tuple(TypedName(v, params[v]) for v in variables),
                          description=description + ".", semantics=semantics)
    link = ActionLink(action_predicate.name, variables, len(action_vars), rest,
                      action_predicate)
    return link, schema


def _operator_of(env_id: str, gym_domain: Any, action_predicate: Any) -> Any:
    if gym_domain.operators_as_actions:
        return gym_domain.operators[action_predicate.name]
    holders = [op for op in gym_domain.operators.values()
               if any(lit.predicate.name == action_predicate.name
                      for lit in _parts(op.preconds, "precondition",
                                        f"{env_id}: operator {op.name}"))]
    if len(holders) != 1:
        names = ", ".join(sorted(op.name for op in holders)) or "none"
        raise ConfigError(f"{env_id}: the action {action_predicate.name} is carried out by "
                          f"{len(holders)} operators ({names}); psalm learns an action that "
                          "one operator carries out")
    return holders[0]


def translate(env_id: str, env: Any) -> Translation:
    """The true psalm domain of the PDDLGym environment ``env`` (a gym env or its
    ``unwrapped`` PDDLEnv), with the link from each psalm action to what ``env.step`` takes."""
    pddl_env = env.unwrapped
    gym_domain = pddl_env.domain
    if gym_domain.is_probabilistic:
        raise ConfigError(f"{env_id}: its operators have probabilistic effects; psalm learns "
                          "deterministic actions")
    derived = sorted(p.name for p in gym_domain.predicates.values() if p.is_derived)
    if derived:
        raise ConfigError(f"{env_id}: derived predicates ({', '.join(derived)}) are not "
                          "supported; psalm learns STRIPS actions")
    action_names = {p.name for p in pddl_env.action_predicates}
    links, schemas = {}, []
    for action_predicate in sorted(pddl_env.action_predicates, key=lambda p: p.name):
        operator = _operator_of(env_id, gym_domain, action_predicate)
        link, schema = _link(env_id, gym_domain, action_predicate, operator)
        links[link.name] = link
        schemas.append(schema)
    predicates = tuple(
        Predicate(p.name, tuple(TypedName(f"?x{n}", _type_name(t))
                                for n, t in enumerate(p.var_types or (), start=1)))
        for p in sorted(gym_domain.predicates.values(), key=lambda p: p.name)
        if p.name not in action_names and p.name != "=")
    constants = tuple(TypedName(str(c.name), _type_name(c.var_type))
                      for c in sorted(gym_domain.constants, key=lambda c: str(c.name)))
    domain = Domain(gym_domain.domain_name, types=_types(gym_domain), constants=constants,
                    predicates=predicates, actions=tuple(schemas),
                    description=f"The PDDLGym environment {env_id} (domain "
                                f"{gym_domain.domain_name}).",
                    requirements=_requirements(gym_domain.domain_fname, schemas))
    return Translation(env_id, domain, links)


def translate_task(env_id: str, env: Any, problem_index: int, domain: Domain) -> Task:
    """Problem ``problem_index`` of ``env`` (PDDLGym's order: its files sorted by name)."""
    problems = env.unwrapped.problems
    problem = problems[check_problem_index(env_id, problem_index, len(problems))]
    constants = {c.name for c in domain.constants}
    objects = tuple(TypedName(str(o.name), _type_name(o.var_type))
                    for o in sorted(problem.objects, key=lambda o: str(o.name))
                    if str(o.name) not in constants)
    where = f"{env_id}: problem {problem_index}"
    goal = tuple(_literal(lit, where) for lit in _parts(problem.goal, "goal", where))
    return Task(Path(problem.problem_fname).stem, domain.name, objects=objects,
                init=state_atoms(problem.initial_state), goal=goal)


def state_atoms(literals: Iterable[Any]) -> frozenset[Atom]:
    """A PDDLGym state's atoms, without the ``=`` facts PDDLGym adds for its own inference."""
    return frozenset(atom_of(lit) for lit in literals if lit.predicate.name != "=")
