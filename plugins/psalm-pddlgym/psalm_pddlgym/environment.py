"""The ``pddlgym`` environment: psalm's plans executed step by step by a PDDLGym gym env.

A step that fails says only that it failed. PDDLGym's own signal decides it: the env is made
with ``raise_error_on_invalid_action=True``, so ``env.step`` raises ``InvalidAction`` where no
operator can execute the action, and leaves its state as it was. A psalm action whose operator
binds parameters of its own (:mod:`psalm_pddlgym.convert`) also fails, before ``env.step`` is
called, where psalm's values for them are not the ones the operator would take. Each
transition's added and deleted atoms are the difference of the states observed before and
after the step, so an effect that changes nothing is not reported.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import attrs

from psalm_core.config import RESET_MODES
from psalm_core.errors import BackendError, ConfigError
from psalm_core.plan_checking import PlanChecker
from psalm_core.types import (
    ActionFailure,
    Atom,
    Domain,
    Feedback,
    GroundAction,
    Task,
    Transition,
    restore_state,
    saved_state,
)
from psalm_pddlgym.convert import Translation, make_env, state_atoms, translate, translate_task


@attrs.define
class PddlGymEnvironment:
    """Problem ``problem_index`` of the PDDLGym environment ``env_id``, executing psalm plans.

    With ``resets="always"`` every plan starts from the problem's initial state (the env is
    reset to the same fixed problem); with ``"never"`` each plan goes on from where the last
    one left the env (:class:`~psalm_core.components.KeepsState`).
    """

    env_id: str
    problem_index: int = 0
    resets: str = attrs.field(default="always")
    task: Task = attrs.field(init=False)
    _state: frozenset[Atom] = attrs.field(init=False, repr=False)
    # Made again after unpickling (a gym env is not part of the saved run state).
    _env: Any = attrs.field(init=False, default=None, repr=False)
    _translation: Translation = attrs.field(init=False, default=None, repr=False)
    _checker: PlanChecker = attrs.field(init=False, default=None, repr=False)
    # Object name -> PDDLGym's typed object, to build the literals env.step takes.
    _objects: dict[str, Any] = attrs.field(init=False, factory=dict, repr=False)

    @resets.validator
    def _check_resets(self, attribute: attrs.Attribute, value: str) -> None:
        if value not in RESET_MODES:
            raise ConfigError(f"the pddlgym environment: resets must be one of "
                              f"{', '.join(RESET_MODES)}; got {value!r}")

    def __attrs_post_init__(self) -> None:
        self._open()
        self._state = self.task.init

    @property
    def domain(self) -> Domain:
        """The true domain: what this environment does, in psalm's words."""
        return self._translation.domain

    def state(self) -> frozenset[Atom]:
        """The state the next plan starts from: the initial one, unless resets are "never"."""
        return self._state if self.resets == "never" else self.task.init

    def __getstate__(self) -> dict:
        return saved_state(self, leave_out=("_env", "_translation", "_checker", "_objects"))

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)

    def execute(self, plan: Sequence[GroundAction]) -> Feedback:
        """Execute ``plan`` open loop, one ``env.step`` per action, up to the first failing
        action; from the initial state, or with resets "never" from where the env is."""
        env = self._ready()
        steps = self._checker.check(plan)
        online = self.resets == "never"
        if not online:
            env.reset()
        before = self.state()
        literals = env.unwrapped.get_state().literals
        transitions: list[Transition] = []
        failure = None
        for step, action in enumerate(steps):
            after_literals = self._step(env, action, literals)
            if after_literals is None:
                failure = ActionFailure(step, action)
                break
            after = state_atoms(after_literals)
            transitions.append(Transition(action, after - before, before - after))
            before, literals = after, after_literals
        start = self._state if online else None
        if online:
            self._state = before
        reached = failure is None and self.task.goal_reached(before)
        unsatisfied = self.task.unsatisfied_goals(before) if failure is None else ()
        return Feedback(steps, transitions, failure, goal_reached=reached,
                        unsatisfied_goals=unsatisfied, reasons="none", start=start)

    def _step(self, env: Any, action: GroundAction, literals: frozenset) -> frozenset | None:
        """The state's literals after ``action``, or None where it fails (state unchanged)."""
        from pddlgym.core import InvalidAction

        link = self._translation.links[action.name]
        if link.binds_own_parameters and not link.holds(action.args, self._objects, literals):
            return None
        try:
            observation, *_ = env.step(link.action_literal(action.args, self._objects))
        except InvalidAction:
            return None
        except AssertionError as exc:  # PDDLGym's check that the operator binds one way
            raise BackendError(f"PDDLGym could not execute {action} in {self.env_id}: "
                               f"{exc or 'the operator binds in more than one way'}") from exc
        return frozenset(observation.literals)

    def _open(self) -> None:
        env = make_env(self.env_id)
        translation = translate(self.env_id, env)
        self.task = translate_task(self.env_id, env, self.problem_index, translation.domain)
        env.unwrapped.fix_problem_index(self.problem_index)
        observation, _ = env.reset()
        self._env, self._translation = env, translation
        self._checker = PlanChecker(translation.domain, self.task)
        self._objects = {str(o.name): o for o in observation.objects}

    def _ready(self) -> Any:
        """The gym env, made again (in the state this environment is in) after unpickling."""
        if self._env is None:
            self._open()
            if self.resets == "never" and self._state != self.task.init:
                self._restore(self._state)
        return self._env

    def _restore(self, atoms: frozenset[Atom]) -> None:
        pddl_env = self._env.unwrapped
        predicates = pddl_env.domain.predicates
        current = pddl_env.get_state()
        equalities = {lit for lit in current.literals if lit.predicate.name == "="}
        literals = {predicates[atom.predicate](*(self._objects[arg] for arg in atom.args))
                    for atom in atoms}
        pddl_env.set_state(current.with_literals(frozenset(literals | equalities)))
