"""A unified-planning ``Problem`` seen by psalm: the skeleton, the task and the true domain, and
the names that join the two sides.

The problem goes through UP's ``PDDLWriter`` and psalm's own PDDL reader. The writer makes every
name a valid PDDL name (lower case, ``_`` for other characters, a suffix where a name is a
keyword, is taken, or is a type named ``object``); psalm uses the written names, and
:class:`Translation` maps each of them back to the UP action, fluent or object it came from, so
that psalm's ground actions run on the original problem and UP's conditions read as psalm's
literals.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path

import attrs
from attrs import field, frozen
from unified_planning.environment import Environment, get_environment
from unified_planning.exceptions import UPException
from unified_planning.io import PDDLReader, PDDLWriter
from unified_planning.model import FNode, Problem
from unified_planning.plans import ActionInstance, SequentialPlan

from psalm_core.errors import ConfigError, PddlError
from psalm_core.pddl_io import parse_domain, parse_task, render_domain, render_task
from psalm_core.types import (
    ActionSchema,
    ActionSemantics,
    Atom,
    Domain,
    GroundAction,
    Literal,
    Task,
    TypedName,
)

# What psalm learns: typed STRIPS with negative preconditions and equality. A UP problem with
# any other feature of ``problem.kind`` is refused.
STRIPS_FEATURES = frozenset({"ACTION_BASED", "FLAT_TYPING", "HIERARCHICAL_TYPING",
                             "NEGATIVE_CONDITIONS", "EQUALITIES"})

_PDDL_NAME = re.compile(r"^\?[a-z][a-z0-9_-]*$")


def check_strips(problem: Problem) -> None:
    """Refuse a problem that is not typed STRIPS, naming the features psalm cannot learn."""
    if not isinstance(problem, Problem):
        raise ConfigError(f"expected a unified_planning Problem, got {type(problem).__name__}")
    beyond = sorted(set(problem.kind.features) - STRIPS_FEATURES)
    if beyond:
        raise ConfigError(f"psalm learns typed STRIPS domains; the UP problem {problem.name!r} has "
                          f"{', '.join(beyond)}")


@frozen(eq=False)
class Translation:
    """One UP problem as psalm sees it, and the names between them.

    ``domain`` is the true domain (for scoring; the learner gets ``skeleton``), ``task`` the
    task; ``domain_text`` and ``problem_text`` are the problem's PDDL, as UP's ``PDDLWriter``
    wrote it (:func:`translate`) or psalm (:func:`psalm_translation`). The mappings go from
    psalm's names to the problem's actions, fluents and objects.
    """

    problem: Problem
    domain: Domain
    task: Task
    domain_text: str
    problem_text: str
    actions: Mapping[str, object] = field(converter=dict)
    fluents: Mapping[str, object] = field(converter=dict)
    objects: Mapping[str, object] = field(converter=dict)
    _fluent_names: dict = field(init=False, repr=False)
    _object_names: dict = field(init=False, repr=False)

    def __attrs_post_init__(self) -> None:
        object.__setattr__(self, "_fluent_names", {f: n for n, f in self.fluents.items()})
        object.__setattr__(self, "_object_names", {o: n for n, o in self.objects.items()})

    @property
    def skeleton(self) -> Domain:
        """The domain without preconditions and effects: what the learner is given."""
        return self.domain.skeleton()

    # ------------------------------------------------------------------ psalm -> UP

    def action_instance(self, action: GroundAction) -> ActionInstance:
        """The UP action instance of a psalm ground action (names as psalm reads them)."""
        try:
            up_action = self.actions[action.name]
            args = tuple(self.objects[arg] for arg in action.args)
        except KeyError as exc:
            raise ConfigError(f"{action} names {exc.args[0]!r}, which the UP problem "
                              f"{self.problem.name!r} does not have") from None
        return ActionInstance(up_action, args)

    def plan(self, actions: Iterable[GroundAction]) -> SequentialPlan:
        """A psalm plan as a UP ``SequentialPlan`` of the original problem (for its
        validator)."""
        return SequentialPlan([self.action_instance(a) for a in actions],
                              self.problem.environment)

    # ------------------------------------------------------------------ UP -> psalm

    def atom(self, node: FNode) -> Atom:
        """The psalm atom of a ground fluent expression (``on(a, b)``) or an equality."""
        if node.is_fluent_exp():
            return Atom(self._fluent_names[node.fluent()],
                        tuple(self._object_names[arg.object()] for arg in node.args))
        if node.is_equals():
            return Atom("=", tuple(self._object_names[arg.object()] for arg in node.args))
        raise ConfigError(f"psalm reads ground atoms and equalities only; got {node}")

    def literal(self, node: FNode) -> Literal:
        """The psalm literal of a ground condition: an atom, an equality, or its negation."""
        if node.is_not():
            return Literal(self.atom(node.arg(0)), positive=False)
        return Literal(self.atom(node))

    def ground_action(self, instance: ActionInstance) -> GroundAction:
        """The psalm ground action of a UP action instance of this problem."""
        names = {a: n for n, a in self.actions.items()}
        return GroundAction(names[instance.action],
                            tuple(self._object_names[p.object()]
                                  for p in instance.actual_parameters))


def translate(problem: Problem) -> Translation:
    """psalm's skeleton, task and true domain of a UP problem, with the names between them.

    Raises :class:`ConfigError` for a problem beyond typed STRIPS, and :class:`PddlError`
    (naming UP's written text) where psalm's reader refuses what UP wrote.
    """
    check_strips(problem)
    writer = PDDLWriter(problem)
    try:
        domain_text, problem_text = writer.get_domain(), writer.get_problem()
    except UPException as exc:
        raise ConfigError(f"UP's PDDLWriter cannot write the problem {problem.name!r}: "
                          f"{exc}") from exc
    label = problem.name or "problem"
    domain = parse_domain(domain_text, file=f"<PDDLWriter domain of {label}>")
    task = parse_task(problem_text, domain, file=f"<PDDLWriter problem of {label}>")
    if domain.renamed_types:
        # psalm would rename a type UP named ``object``; the writer renames that one itself.
        raise ConfigError(f"the UP problem {label!r} has a type psalm renames: "
                          f"{', '.join(sorted(domain.renamed_types))}")
    domain = attrs.evolve(domain, actions=tuple(_original_parameters(a, writer)
                                                 for a in domain.actions))
    return Translation(
        problem=problem, domain=domain, task=task, domain_text=domain_text,
        problem_text=problem_text,
        actions={writer.get_pddl_name(a): a for a in problem.actions},
        fluents={writer.get_pddl_name(f): f for f in problem.fluents},
        objects={writer.get_pddl_name(o): o for o in problem.all_objects})


def _original_parameters(schema: ActionSchema, writer: PDDLWriter) -> ActionSchema:
    """The action with its parameters named as in the UP problem, where the writer renamed
    them only to keep its names unique across the whole domain (``?a1`` of a predicate and of
    an action become ``?a1`` and ``?a1_0``)."""
    renames = {}
    for parameter in schema.parameters:
        original = "?" + writer.get_item_named(parameter.name).name.lower()
        renames[parameter.name] = original if _PDDL_NAME.match(original) else parameter.name
    if len(set(renames.values())) < len(renames):
        return schema
    semantics = ActionSemantics(
        frozenset(lit.substitute(renames) for lit in schema.semantics.preconditions),
        frozenset(lit.substitute(renames) for lit in schema.semantics.effects))
    parameters = tuple(TypedName(renames[p.name], p.type) for p in schema.parameters)
    return attrs.evolve(schema, parameters=parameters, semantics=semantics)


def read_problem(domain_file: str | Path, problem_file: str | Path) -> Problem:
    """A UP problem from PDDL files, read by UP's ``PDDLReader``; one line when it cannot."""
    for path in (domain_file, problem_file):
        if not Path(path).is_file():
            raise ConfigError(f"PDDL file {path} does not exist")
    try:
        return PDDLReader().parse_problem(str(domain_file), str(problem_file))
    except Exception as exc:  # the reader raises pyparsing's and UP's errors alike
        raise ConfigError(f"UP's PDDLReader cannot read {domain_file} with {problem_file}: "
                          f"{_one_line(exc)}") from exc


def up_environment() -> Environment:
    """A UP environment of psalm's own, for the problems its planner reads: no credits
    printed, and names shared between a predicate and an action allowed, as PDDL allows
    them (tyreworld's ``open``)."""
    environment = Environment()
    environment.credits_stream = None
    environment.error_used_name = False
    return environment


def up_problem(domain: Domain, task: Task, environment: Environment | None = None) -> Problem:
    """A psalm domain and task as a UP problem, read by UP's ``PDDLReader`` from psalm's PDDL;
    the names are psalm's. A learned domain loads back into UP this way.

    Without ``environment`` the problem belongs to UP's global environment.
    """
    domain_text, task_text = render_domain(domain), render_task(task, domain)
    environment = environment or get_environment()
    # NOTE: UP's simulator grounds actions in the global environment whatever the problem's
    # (unified-planning 1.3.0), so a problem to simulate must live there; and UP refuses a
    # name shared by a predicate and an action unless error_used_name is off, which is set
    # here for the reading only.
    shared_names = environment.error_used_name
    environment.error_used_name = False
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Name .* already defined")
            return PDDLReader(environment).parse_problem_string(domain_text, task_text)
    except Exception as exc:  # the reader raises pyparsing's and UP's errors alike
        raise PddlError(f"UP's PDDLReader cannot read psalm's PDDL of domain {domain.name!r} "
                        f"and task {task.name!r}: {_one_line(exc)}") from exc
    finally:
        environment.error_used_name = shared_names


def psalm_translation(domain: Domain, task: Task) -> Translation:
    """The translation of a psalm domain and task, run as a UP problem read from psalm's PDDL
    (:func:`up_problem`): every name is the same on both sides."""
    problem = up_problem(domain, task)
    objects = (*domain.constants, *task.objects)
    return Translation(
        problem=problem, domain=domain, task=task, domain_text=render_domain(domain),
        problem_text=render_task(task, domain),
        actions={a.name: problem.action(a.name) for a in domain.actions},
        fluents={p.name: problem.fluent(p.name) for p in domain.predicates},
        objects={o.name: problem.object(o.name) for o in objects})


def learned_problem(learned_domain_file: str | Path, translation: Translation) -> Problem:
    """The task of ``translation`` on the domain psalm learned (``learned-domain.pddl``), as a
    UP problem that any UP planner can solve."""
    path = Path(learned_domain_file)
    if not path.is_file():
        raise ConfigError(f"learned domain {path} does not exist")
    learned = parse_domain(path.read_text(encoding="utf-8"), file=str(path))
    return up_problem(learned, translation.task)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
