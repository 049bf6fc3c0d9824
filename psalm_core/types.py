"""Value types shared by every part of psalm.

All of them are frozen attrs classes: they flow one way through the loop and are never mutated.
Variables are written with a leading ``?``; anything else in an argument position is an object
or a constant.
"""

from __future__ import annotations

import enum
import functools
from collections.abc import Iterable, Mapping

import attrs
from attrs import field, frozen


def saved_state(obj: object, leave_out: Iterable[str] = ()) -> dict[str, object]:
    """``__getstate__`` for attrs classes whose run state is pickled: every field but the
    caches named in ``leave_out``, which :func:`restore_state` rebuilds from their defaults."""
    skipped = set(leave_out)
    return {a.name: getattr(obj, a.name) for a in attrs.fields(type(obj)) if a.name not in skipped}


def restore_state(obj: object, state: Mapping[str, object]) -> None:
    """``__setstate__`` for attrs classes whose run state is pickled: the saved fields, and the
    defaults of fields left out or added since the state was saved (older runs still
    resume)."""
    for a in attrs.fields(type(obj)):
        if a.name in state:
            value = state[a.name]
        elif isinstance(a.default, attrs.Factory):
            value = a.default.factory(obj) if a.default.takes_self else a.default.factory()
        elif a.default is not attrs.NOTHING:
            value = a.default
        else:
            continue
        object.__setattr__(obj, a.name, value)


def _tuple(items: Iterable) -> tuple:
    return tuple(items)


def _requirement_names(items: Iterable[str] | None) -> tuple[str, ...] | None:
    return None if items is None else tuple(str(item).lower() for item in items)


def _frozenset(items: Iterable) -> frozenset:
    return frozenset(items)


@functools.total_ordering
@frozen
class Atom:
    """A predicate applied to arguments: ``(on ?x ?y)`` or ``(on b1 b2)``. Atoms order by
    predicate, then arguments."""

    predicate: str
    args: tuple[str, ...] = field(default=(), converter=_tuple)

    def __str__(self) -> str:
        return "(" + " ".join((self.predicate, *self.args)) + ")"

    # The order attrs would give (order=True), compared as plain tuples: literals are sorted
    # everywhere, and attrs' generated comparisons build their tuples field by field. (sorted
    # uses __lt__ only; total_ordering adds the rest.)
    def __lt__(self, other: object) -> bool:
        if other.__class__ is not Atom:
            return NotImplemented
        return (self.predicate, self.args) < (other.predicate, other.args)

    @property
    def is_equality(self) -> bool:
        """``(= a b)``: true when both arguments name the same object; never in a state."""
        return self.predicate == "="

    def substitute(self, binding: Mapping[str, str]) -> Atom:
        return Atom(self.predicate, tuple(binding.get(arg, arg) for arg in self.args))


@functools.total_ordering
@frozen
class Literal:
    """An atom or its negation. In effects a negative literal is a delete; an equality atom
    (preconditions and goals only) holds by its arguments, not by the state. Literals order
    by atom, the negative one of an atom first."""

    atom: Atom
    positive: bool = True

    def __lt__(self, other: object) -> bool:  # as Atom's
        if other.__class__ is not Literal:
            return NotImplemented
        return ((self.atom.predicate, self.atom.args, self.positive)
                < (other.atom.predicate, other.atom.args, other.positive))

    @classmethod
    def of(cls, predicate: str, *args: str, positive: bool = True) -> Literal:
        return cls(Atom(predicate, args), positive)

    def __str__(self) -> str:
        return str(self.atom) if self.positive else f"(not {self.atom})"

    def negate(self) -> Literal:
        return Literal(self.atom, not self.positive)

    def substitute(self, binding: Mapping[str, str]) -> Literal:
        return Literal(self.atom.substitute(binding), self.positive)

    def holds_in(self, state: frozenset[Atom] | set[Atom]) -> bool:
        atom = self.atom
        if atom.predicate == "=":
            return (atom.args[0] == atom.args[1]) == self.positive
        return (atom in state) == self.positive


@frozen
class TypedName:
    """A parameter, object or constant with its type (``object`` when untyped)."""

    name: str
    type: str = "object"

    def __str__(self) -> str:
        return f"{self.name} - {self.type}"


@frozen
class Predicate:
    name: str
    parameters: tuple[TypedName, ...] = field(default=(), converter=_tuple)

    @property
    def arity(self) -> int:
        return len(self.parameters)


@frozen
class ActionSemantics:
    """Preconditions and effects of one action, as literals over its parameters."""

    preconditions: frozenset[Literal] = field(default=frozenset(), converter=_frozenset)
    effects: frozenset[Literal] = field(default=frozenset(), converter=_frozenset)

    @property
    def add_effects(self) -> frozenset[Atom]:
        return frozenset(lit.atom for lit in self.effects if lit.positive)

    @property
    def delete_effects(self) -> frozenset[Atom]:
        return frozenset(lit.atom for lit in self.effects if not lit.positive)

    def __len__(self) -> int:
        return len(self.preconditions) + len(self.effects)


@frozen
class ActionSchema:
    """An action: name, typed parameters, plain-language description and semantics."""

    name: str
    parameters: tuple[TypedName, ...] = field(default=(), converter=_tuple)
    description: str = ""
    semantics: ActionSemantics = ActionSemantics()

    @property
    def variables(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def signature(self) -> str:
        params = " ".join(str(p) for p in self.parameters)
        return f"({self.name} {params})" if params else f"({self.name})"


@frozen
class Semantics:
    """The semantics of every action of a domain, by action name."""

    by_action: Mapping[str, ActionSemantics] = field(
        factory=dict, converter=lambda m: dict(sorted(dict(m).items())))

    def __getitem__(self, action: str) -> ActionSemantics:
        return self.by_action.get(action, ActionSemantics())

    def __iter__(self):
        return iter(self.by_action)

    def literal_count(self) -> int:
        return sum(len(sem) for sem in self.by_action.values())


NEGATION_REQUIREMENTS = frozenset({":negative-preconditions", ":disjunctive-preconditions",
                                   ":adl"})


@frozen
class Domain:
    """A typed STRIPS domain (negative preconditions allowed).

    ``types`` maps each declared type to its parent; ``object`` is the implicit root.
    A *skeleton* is a domain whose actions carry no semantics.
    """

    name: str
    types: Mapping[str, str] = field(factory=dict, converter=dict)
    constants: tuple[TypedName, ...] = field(default=(), converter=_tuple)
    predicates: tuple[Predicate, ...] = field(default=(), converter=_tuple)
    actions: tuple[ActionSchema, ...] = field(default=(), converter=_tuple)
    description: str = ""
    # How the source file was normalised (see pddl_io); tasks of the domain follow the same.
    renamed_types: Mapping[str, str] = field(factory=dict, converter=dict, eq=False)
    inferred_constants: tuple[str, ...] = field(default=(), converter=_tuple, eq=False)
    # As the file declares them, normalised by the reader (which adds one a file uses but does
    # not declare); None where not known, as for a domain built in code.
    requirements: tuple[str, ...] | None = field(default=None, eq=False,
                                                  converter=_requirement_names)

    # NOTE: run states are pickled; a field added since (``requirements``) gets its default
    # when an older state is read.
    def __getstate__(self) -> dict:
        return saved_state(self)

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)

    @property
    def allows_negative_preconditions(self) -> bool:
        """False only where the declared requirements rule them out: PDDL allows ``(not ...)``
        in a precondition under ``:negative-preconditions``, ``:disjunctive-preconditions`` or
        ``:adl``, and a file without ``:requirements`` declares ``:strips`` alone."""
        if self.requirements is None:
            return True
        return bool(NEGATION_REQUIREMENTS & set(self.requirements))

    @property
    def allows_equality(self) -> bool:
        """True where the declared requirements allow ``(= ?x ?y)`` in a precondition
        (``:equality`` or ``:adl``); a domain built in code declares none."""
        return bool(self.requirements) and bool({":equality", ":adl"} & set(self.requirements))

    def action(self, name: str) -> ActionSchema:
        for schema in self.actions:
            if schema.name == name:
                return schema
        raise KeyError(name)

    def predicate(self, name: str) -> Predicate:
        for pred in self.predicates:
            if pred.name == name:
                return pred
        raise KeyError(name)

    @property
    def semantics(self) -> Semantics:
        return Semantics({a.name: a.semantics for a in self.actions})

    def skeleton(self) -> Domain:
        """The same domain with every precondition and effect removed."""
        return self.with_semantics(Semantics())

    def with_semantics(self, semantics: Semantics) -> Domain:
        actions = tuple(attrs.evolve(a, semantics=semantics[a.name]) for a in self.actions)
        return attrs.evolve(self, actions=actions)

    def ancestors(self, type_name: str) -> tuple[str, ...]:
        """The type itself and all its supertypes, up to ``object``."""
        chain = [type_name]
        seen = {type_name}
        while chain[-1] != "object":
            parent = self.types.get(chain[-1], "object")
            if parent in seen:
                break
            chain.append(parent)
            seen.add(parent)
        return tuple(chain)

    def is_subtype(self, sub: str, sup: str) -> bool:
        return sup in self.ancestors(sub)


@frozen
class Task:
    """One planning task: objects, initial state and a conjunctive goal."""

    name: str
    domain_name: str
    objects: tuple[TypedName, ...] = field(default=(), converter=_tuple)
    init: frozenset[Atom] = field(default=frozenset(), converter=_frozenset)
    goal: tuple[Literal, ...] = field(default=(), converter=_tuple)

    def goal_reached(self, state: frozenset[Atom] | set[Atom]) -> bool:
        return all(lit.holds_in(state) for lit in self.goal)

    def unsatisfied_goals(self, state: frozenset[Atom] | set[Atom]) -> tuple[Literal, ...]:
        return tuple(lit for lit in self.goal if not lit.holds_in(state))


@frozen(order=True)
class GroundAction:
    """An action applied to objects: ``(stack b1 b2)``."""

    name: str
    args: tuple[str, ...] = field(default=(), converter=_tuple)

    def __str__(self) -> str:
        return "(" + " ".join((self.name, *self.args)) + ")"

    @classmethod
    def parse(cls, text: str) -> GroundAction:
        inner = text.strip()
        if inner.startswith("(") and inner.endswith(")"):
            inner = inner[1:-1]
        parts = inner.split()
        if not parts:
            raise ValueError(f"empty action {text!r}")
        return cls(parts[0].lower(), tuple(p.lower() for p in parts[1:]))


@frozen
class Transition:
    """What one successful action did: the facts it added and deleted, as reported."""

    action: GroundAction
    added: frozenset[Atom] = field(default=frozenset(), converter=_frozenset)
    deleted: frozenset[Atom] = field(default=frozenset(), converter=_frozenset)


@frozen
class ActionFailure:
    """The first action whose preconditions did not hold, with every unsatisfied literal."""

    step: int
    action: GroundAction
    unsatisfied: tuple[Literal, ...] = field(default=(), converter=_tuple)


# What a failure's report can hold, from least to most (config.ERROR_MODES names them).
REASONS = ("none", "first", "all")


@frozen
class Feedback:
    """What the environment reports after executing a plan open loop: from the initial state,
    or, where the environment does not reset, from ``start``."""

    plan: tuple[GroundAction, ...] = field(converter=_tuple)
    transitions: tuple[Transition, ...] = field(default=(), converter=_tuple)
    failure: ActionFailure | None = None
    goal_reached: bool = False
    unsatisfied_goals: tuple[Literal, ...] = field(default=(), converter=_tuple)
    # True when transitions list every effect applied, no-op ones too (as VAL does), not only
    # the facts that changed; learners may then rule out effects that were not reported.
    effects_complete: bool = False
    # What ``failure.unsatisfied`` holds: "all" the unsatisfied preconditions of the failing
    # action, "first" one of them, "none" nothing (only that the action failed).
    reasons: str = "all"
    # The state the plan started from, where it was not the task's initial state (an
    # environment that does not reset).
    start: frozenset[Atom] | None = field(
        default=None, converter=attrs.converters.optional(frozenset))

    # NOTE: run states keep failed executions' feedback; one saved before a field was added
    # (``reasons``, ``start``) gets its default.
    def __getstate__(self) -> dict:
        return saved_state(self)

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)

    def with_reasons(self, mode: str) -> Feedback:
        """This feedback with no more of the failure's reasons than ``mode`` gives: "first"
        keeps the first unsatisfied literal, "none" none."""
        if self.failure is None or REASONS.index(mode) >= REASONS.index(self.reasons):
            return self
        kept = self.failure.unsatisfied[:1] if mode == "first" else ()
        return attrs.evolve(self, failure=attrs.evolve(self.failure, unsatisfied=kept),
                            reasons=mode)

    @property
    def executed_steps(self) -> int:
        """Actions executed, the failing one included (the NES contribution)."""
        return len(self.transitions) + (1 if self.failure is not None else 0)

    def states(self, init: frozenset[Atom]) -> list[frozenset[Atom]]:
        """The states before each transition and after the last one, replayed from ``start``,
        or from ``init`` (the task's initial state) where the plan started there."""
        states = [frozenset(init if self.start is None else self.start)]
        for transition in self.transitions:
            current = (states[-1] - transition.deleted) | transition.added
            states.append(frozenset(current))
        return states


@frozen
class Trajectory:
    """A sequence of ground actions proposed for execution, and who proposed it."""

    actions: tuple[GroundAction, ...] = field(default=(), converter=_tuple)
    source: str = ""
    # Leading steps taken from a planner candidate rather than chosen by the sampler.
    prefix_length: int = 0

    def __len__(self) -> int:
        return len(self.actions)


@frozen
class PlanResult:
    """A planner's answer: a plan, or the candidate partial trajectories it found."""

    status: str  # "solved", "unsolvable", "timeout", "error"
    plan: tuple[GroundAction, ...] | None = None
    candidates: tuple[Trajectory, ...] = field(default=(), converter=_tuple)
    seconds: float = 0.0
    message: str = ""

    @property
    def solved(self) -> bool:
        return self.plan is not None


@frozen
class SemanticsPrediction:
    """Literals a generator predicts for one action from one piece of feedback."""

    action: str
    preconditions: frozenset[Literal] = field(default=frozenset(), converter=_frozenset)
    effects: frozenset[Literal] = field(default=frozenset(), converter=_frozenset)
    source: str = "rules"
    non_preconditions: frozenset[Literal] = field(default=frozenset(), converter=_frozenset)
    non_effects: frozenset[Literal] = field(default=frozenset(), converter=_frozenset)
    # The action has executed successfully: its effects were observed, even where they settle
    # no literal (``move`` from a room to itself changes nothing).
    succeeded: bool = False
    # Reported facts whose lifting is still ambiguous: of each set, one literal is a
    # precondition (``(next ?l2 ?l1)`` or ``(next ?l4 ?l3)``, where both ground alike). The
    # generator's current sets, replacing those it predicted before.
    ambiguous_preconditions: frozenset[frozenset[Literal]] = field(
        default=frozenset(), converter=lambda sets: frozenset(frozenset(s) for s in sets))
    # Observed changes whose lifting is still ambiguous: of each set, one literal is an effect
    # (``(loaded ?g ?t ?l1)`` or ``(loaded ?g ?t ?l3)``). Replacing those predicted before.
    ambiguous_effects: frozenset[frozenset[Literal]] = field(
        default=frozenset(), converter=lambda sets: frozenset(frozenset(s) for s in sets))


class LiteralStatus(enum.Enum):
    """What a memory that settles literals knows of one candidate literal."""

    CONFIRMED = "confirmed"
    OPEN = "open"
    RULED_OUT = "ruled_out"


@frozen
class ActionStatuses:
    """The status of each candidate literal of one action.

    ``effects`` is None while the action has never executed successfully: nothing is known
    about its effects then, not even which candidates are open. The literals of each mapping
    come in the order the memory gives them (the settled memory: the order of their text).

    ``predicted_preconditions`` and ``predicted_effects`` are guesses that no feedback has
    settled (a language model's, say): a sampler may use them to choose what to try, never to
    conclude anything.
    """

    preconditions: Mapping[Literal, LiteralStatus] = field(factory=dict, converter=dict)
    effects: Mapping[Literal, LiteralStatus] | None = field(
        default=None, converter=attrs.converters.optional(dict))
    predicted_preconditions: frozenset[Literal] = field(default=frozenset(),
                                                        converter=frozenset)
    predicted_effects: frozenset[Literal] = field(default=frozenset(), converter=frozenset)
    # Of each set one literal is a precondition: a reported fact whose lifting no execution
    # has told apart yet. The action fails where all literals of a set are false.
    ambiguous_preconditions: tuple[frozenset[Literal], ...] = field(
        default=(), converter=lambda sets: tuple(sorted(
            (frozenset(s) for s in sets), key=lambda s: sorted(map(str, s)))))

    @property
    def effects_known(self) -> bool:
        """Every effect candidate is settled."""
        return self.effects is not None and LiteralStatus.OPEN not in self.effects.values()
