"""The in-process environment: VAL's feedback without VAL's process.

It applies the STRIPS semantics of :mod:`psalm_core.grounding` and reports what VAL reports:
every ground add and delete effect of a successful action (no-op effects too, since VAL lists
every effect it applies), every unsatisfied precondition literal of the failing action, and,
when the whole plan executed, the goal literals that do not hold. Each ground action is compiled
once into frozensets of atoms; an execution is then a few set operations per step. Equality
literals are decided when the action is compiled, and reported as VAL reports them: a violated
``(not (= ?x ?y))`` of ``(drink a a)`` as ``(not (= a a))``.
"""

from __future__ import annotations

from collections.abc import Sequence

import attrs

from psalm_core.grounding import binding, ground_effects, ground_literals
from psalm_core.plan_checking import PlanChecker
from psalm_core.types import (
    ActionFailure,
    Atom,
    Domain,
    Feedback,
    GroundAction,
    Literal,
    Task,
    Transition,
    restore_state,
    saved_state,
)


@attrs.frozen(eq=False)
class _CompiledAction:
    required: frozenset[Atom]
    forbidden: frozenset[Atom]
    preconditions: tuple[Literal, ...]
    transition: Transition


def _required_and_forbidden(
        literals: tuple[Literal, ...]) -> tuple[frozenset[Atom], frozenset[Atom]]:
    """The atoms that must hold and those that must not, for literals over ground atoms.

    An equality literal is decided here, once: one that holds is left out, and one that does
    not goes into the required set, where it always fails, since no state holds an equality.
    """
    required, forbidden = set(), set()
    for lit in literals:
        if lit.atom.is_equality:
            if not lit.holds_in(frozenset()):
                required.add(lit.atom)
        else:
            (required if lit.positive else forbidden).add(lit.atom)
    return frozenset(required), frozenset(forbidden)


def canonical(literals) -> tuple[Literal, ...]:
    """Literals without repeats in a fixed order; both environments report them this way."""
    return tuple(sorted(set(literals)))


@attrs.define
class SimulatorEnvironment:
    """Executes plans on the true domain in process, with the same Feedback as ``val``."""

    domain: Domain
    task: Task
    # "never": each plan goes on from where the last one left the world (see state()).
    resets: str = "always"
    _checker: PlanChecker = attrs.field(init=False, repr=False)
    _compiled: dict[GroundAction, _CompiledAction] = attrs.field(init=False, factory=dict,
                                                                 repr=False)
    # One instance per atom, so that set operations find atoms by identity before equality.
    _atoms: dict[Atom, Atom] = attrs.field(init=False, factory=dict, repr=False)
    _init: frozenset[Atom] = attrs.field(init=False, repr=False)
    _goal: tuple[Literal, ...] = attrs.field(init=False, repr=False)
    _goal_true: frozenset[Atom] = attrs.field(init=False, repr=False)
    _goal_false: frozenset[Atom] = attrs.field(init=False, repr=False)
    _state: frozenset[Atom] = attrs.field(init=False, repr=False)

    def __attrs_post_init__(self) -> None:
        self._checker = PlanChecker(self.domain, self.task)
        self._init = frozenset(self._intern(atom) for atom in self.task.init)
        self._goal = self._literals(self.task.goal)
        self._goal_true, self._goal_false = _required_and_forbidden(self._goal)
        self._state = self._init

    def state(self) -> frozenset[Atom]:
        """The state the next plan starts from: the initial one, unless resets are "never"."""
        return self._state

    def __getstate__(self) -> dict:
        return saved_state(self)

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)
        if "_state" not in state:  # saved before the environment kept its state
            self._state = self._init

    def execute(self, plan: Sequence[GroundAction]) -> Feedback:
        """Execute ``plan`` open loop from the initial state (or, with resets "never", from
        where the last plan left off); stop at the first failing action."""
        steps = tuple(plan)
        try:
            compiled = [self._compiled[action] for action in steps]
        except (KeyError, TypeError):  # a step not seen before: check the plan, then compile
            self._checker.check(steps)
            compiled = [self._compile(action) for action in steps]
        online = self.resets == "never"
        start = self._state if online else None
        state = set(self._state)
        transitions: list[Transition] = []
        feedback = None
        for step, action in enumerate(compiled):
            if not (action.required <= state and state.isdisjoint(action.forbidden)):
                # Preconditions and goal are kept in canonical order; filtering keeps it.
                unsatisfied = [lit for lit in action.preconditions if not lit.holds_in(state)]
                feedback = Feedback(steps, transitions,
                                    ActionFailure(step, steps[step], unsatisfied),
                                    effects_complete=True, start=start)
                break
            transition = action.transition
            state -= transition.deleted
            state |= transition.added
            transitions.append(transition)
        if feedback is None:
            if self._goal_true <= state and state.isdisjoint(self._goal_false):
                feedback = Feedback(steps, transitions, goal_reached=True,
                                    effects_complete=True, start=start)
            else:
                unsatisfied_goals = [lit for lit in self._goal if not lit.holds_in(state)]
                feedback = Feedback(steps, transitions, unsatisfied_goals=unsatisfied_goals,
                                    effects_complete=True, start=start)
        if online:
            self._state = frozenset(state)
        return feedback

    def _intern(self, atom: Atom) -> Atom:
        return self._atoms.setdefault(atom, atom)

    def _literals(self, literals) -> tuple[Literal, ...]:
        return tuple(Literal(self._intern(lit.atom), lit.positive)
                     for lit in canonical(literals))

    def _compile(self, action: GroundAction) -> _CompiledAction:
        cached = self._compiled.get(action)
        if cached is not None:
            return cached
        schema = self.domain.action(action.name)
        preconditions = self._literals(ground_literals(schema.semantics.preconditions,
                                                       binding(schema, action)))
        # NOTE: like VAL, deletes apply before adds, so an atom both added and deleted holds
        # afterwards and is reported in both sets (VAL warns "adds and deletes the literal").
        added, deleted = ground_effects(schema.semantics, schema, action)
        transition = Transition(action, frozenset(map(self._intern, added)),
                                frozenset(map(self._intern, deleted)))
        required, forbidden = _required_and_forbidden(preconditions)
        compiled = _CompiledAction(required, forbidden, preconditions, transition)
        self._compiled[action] = compiled
        return compiled
