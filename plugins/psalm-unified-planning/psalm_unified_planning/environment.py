"""The ``unified_planning`` environment: psalm's plans executed by UP's ``SequentialSimulator``.

Each psalm ground action becomes a UP action instance of the original problem. A failing
action is reported with every unsatisfied precondition where the simulator can list them
(UP's own ``get_unsatisfied_conditions``; ``reasons="all"``), else with none
(``reasons="none"``). A successful action is reported with every add and delete effect its
grounding applied, no-op ones too, as VAL reports them (``effects_complete``); the state after
it is the simulator's, and the two are checked against each other.
"""

from __future__ import annotations

from collections.abc import Sequence

import attrs
import structlog
from unified_planning.engines.compilers.grounder import GrounderHelper
from unified_planning.engines.mixins.sequential_simulator import SequentialSimulatorMixin
from unified_planning.exceptions import UPException, UPInvalidActionError
from unified_planning.model import FNode, Problem, UPState
from unified_planning.model.walkers import StateEvaluator
from unified_planning.plans import ActionInstance

from psalm_core.config import RESET_MODES
from psalm_core.errors import BackendError, BackendUnavailableError, ConfigError
from psalm_core.plan_checking import PlanChecker
from psalm_core.types import (
    ActionFailure,
    Atom,
    Feedback,
    GroundAction,
    Literal,
    Transition,
)
from psalm_unified_planning.translation import Translation, psalm_translation

log = structlog.get_logger(__name__)

ENVIRONMENT = "unified_planning"


def _canonical(literals) -> tuple[Literal, ...]:
    """Literals without repeats in a fixed order, as psalm's other environments give them."""
    return tuple(sorted(set(literals)))


@attrs.define
class UnifiedPlanningEnvironment:
    """Executes plans on a UP problem with one of UP's sequential simulators.

    :param translation: the UP problem (typed STRIPS) with psalm's names for its actions,
        fluents and objects (:func:`translate` or :func:`psalm_translation`).
    :param resets: ``"always"``: each plan starts from the initial state; ``"never"``: from
        where the last one left the world (after a failure, the state before it).
    :param simulator: the UP engine name of the simulator; None lets UP choose by the
        problem's kind (its own ``sequential_simulator``).
    """

    translation: Translation
    resets: str = "always"
    simulator: str | None = None
    _engine: object = attrs.field(init=False, default=None, repr=False)
    _grounder: GrounderHelper = attrs.field(init=False, default=None, repr=False)
    _state: frozenset[Atom] = attrs.field(init=False, repr=False)
    _up_state: UPState | None = attrs.field(init=False, default=None, repr=False)

    def __attrs_post_init__(self) -> None:
        if self.resets not in RESET_MODES:
            raise ConfigError(f"the unified_planning environment: resets must be one of "
                              f"{', '.join(RESET_MODES)}; got {self.resets!r}")
        if self.simulator is not None:
            factory = self.problem.environment.factory
            known = [n for n in factory.engines
                     if issubclass(factory.engine(n), SequentialSimulatorMixin)]
            if self.simulator not in known:
                raise ConfigError(f"the unified_planning environment: no installed UP "
                                  f"simulator {self.simulator!r}; installed: "
                                  f"{', '.join(known) or 'none'}")
        self._state = self.translation.task.init

    @property
    def problem(self) -> Problem:
        return self.translation.problem

    @property
    def reasons(self) -> str:
        """What a failure reports: "all" where the simulator lists unsatisfied conditions."""
        return "all" if self._lists_conditions() else "none"

    def state(self) -> frozenset[Atom]:
        """The state the next plan starts from: the initial one, unless resets are "never"."""
        return self._state

    # NOTE: the run state is pickled after every iteration. UP's objects belong to a UP
    # environment and do not survive it: the saved state keeps psalm's domain and task (with
    # the names of the translation) and the current state, and a restored environment runs
    # on the problem UP reads from psalm's PDDL of them, the same problem under the same names.
    def __getstate__(self) -> dict:
        return {"domain": self.translation.domain, "task": self.translation.task,
                "resets": self.resets, "simulator": self.simulator, "state": self._state}

    def __setstate__(self, saved: dict) -> None:
        self.translation = psalm_translation(saved["domain"], saved["task"])
        self.resets, self.simulator = saved["resets"], saved["simulator"]
        self._engine = self._grounder = self._up_state = None
        self._state = saved["state"]

    # ------------------------------------------------------------------ executing

    def execute(self, plan: Sequence[GroundAction]) -> Feedback:
        """Execute ``plan`` open loop from the initial state (or, with resets "never", from
        where the last plan left off); stop at the first failing action."""
        translation = self.translation
        steps = PlanChecker(translation.domain, translation.task).check(plan)
        engine = self._simulator()
        online = self.resets == "never"
        start = self._state if online else None
        atoms = self._state if online else translation.task.init
        current = self._current_up_state() if online else engine.get_initial_state()
        transitions: list[Transition] = []
        failure = None
        reasons = "all"
        for step, action in enumerate(steps):
            instance = translation.action_instance(action)
            unsatisfied, reasons = self._unsatisfied(engine, current, instance)
            after = None if unsatisfied is not None else self._apply(engine, current, instance)
            if after is None:
                # Refused with no condition unsatisfied (conflicting effects, say): the
                # failure names no reason.
                reasons = reasons if unsatisfied else "none"
                failure = ActionFailure(step, action, unsatisfied or ())
                break
            transition = self._transition(action, instance, after)
            atoms = (atoms - transition.deleted) | transition.added
            transitions.append(transition)
            current = after
        if online:
            self._state, self._up_state = atoms, current
        if failure is not None:
            return Feedback(steps, transitions, failure, effects_complete=True,
                            reasons=reasons, start=start)
        goal = _canonical(translation.task.goal)
        return Feedback(steps, transitions, goal_reached=self._is_goal(engine, current),
                        unsatisfied_goals=[g for g in goal if not g.holds_in(atoms)],
                        effects_complete=True, start=start)

    def _simulator(self):
        if self._engine is None:
            try:
                self._engine = self.problem.environment.factory.SequentialSimulator(
                    problem=self.problem, name=self.simulator)
            except UPException as exc:
                raise BackendUnavailableError(
                    f"UP has no sequential simulator {self.simulator or 'for this problem'}: "
                    f"{exc}", command=("unified_planning", "SequentialSimulator")) from exc
            self._grounder = GrounderHelper(self.problem)
        return self._engine

    def _lists_conditions(self) -> bool:
        return callable(getattr(self._simulator(), "get_unsatisfied_conditions", None))

    def _current_up_state(self) -> UPState:
        """The simulator's state of ``state()``: kept, or made again from the atoms after the
        environment was restored from a saved run."""
        if self._up_state is None:
            manager = self.problem.environment.expression_manager
            values = {fluent: manager.Bool(self.translation.atom(fluent) in self._state)
                      for fluent, value in self.problem.initial_values.items()
                      if value.is_bool_constant()}
            self._up_state = UPState(values, self.problem)
        return self._up_state

    def _unsatisfied(self, engine, state, instance: ActionInstance
                     ) -> tuple[tuple[Literal, ...] | None, str]:
        """The unsatisfied preconditions of ``instance`` in ``state`` (None if it applies),
        and what they are: "all" of them, or "none" where the simulator cannot list them."""
        if not self._lists_conditions():
            return (None if engine.is_applicable(state, instance) else ()), "none"
        try:
            conditions, reason = engine.get_unsatisfied_conditions(state, instance)
        except UPInvalidActionError:
            # A grounding whose preconditions simplify to false, as (not (= a a)) does: UP
            # does not ground it, so its conditions are evaluated one by one here.
            violated = self._violated(state, instance)
            return violated, "all" if violated else "none"
        if reason is None:
            return None, "all"
        return _canonical(self.translation.literal(c) for c in conditions), "all"

    def _violated(self, state, instance: ActionInstance) -> tuple[Literal, ...]:
        binding = dict(zip(instance.action.parameters, instance.actual_parameters))
        evaluator = StateEvaluator(self.problem)
        violated = []
        for condition in _conjuncts(instance.action.preconditions):
            ground = condition.substitute(binding)
            if not evaluator.evaluate(ground, state).is_true():
                violated.append(self.translation.literal(ground))
        return _canonical(violated)

    def _apply(self, engine, state, instance: ActionInstance):
        try:
            return engine.apply(state, instance)
        except UPException as exc:
            raise BackendError(f"UP's simulator failed on {instance}: {exc}",
                               command=("unified_planning", engine.name)) from exc

    def _transition(self, action: GroundAction, instance: ActionInstance,
                    after) -> Transition:
        """Every add and delete effect of the grounded action, checked against the state the
        simulator reached."""
        grounded = self._grounder.ground_action(instance.action, instance.actual_parameters)
        if grounded is None:
            raise BackendError(f"UP's simulator applied {instance}, which UP's grounder "
                               "refuses", command=("unified_planning", ENVIRONMENT))
        added, deleted = set(), set()
        for effect in grounded.effects:
            (added if effect.value.is_true() else deleted).add(effect.fluent)
        for fluent in added | deleted:
            if after.get_value(fluent).bool_constant_value() != (fluent in added):
                raise BackendError(f"UP's simulator and the effects of {instance} disagree "
                                   f"on {fluent}", command=("unified_planning", ENVIRONMENT))
        atom = self.translation.atom
        return Transition(action, frozenset(map(atom, added)), frozenset(map(atom, deleted)))

    @staticmethod
    def _is_goal(engine, state) -> bool:
        return bool(engine.is_goal(state))


def _conjuncts(conditions: Sequence[FNode]) -> list[FNode]:
    """The conditions with every conjunction opened up."""
    found: list[FNode] = []
    for condition in conditions:
        if condition.is_and():
            found.extend(_conjuncts(condition.args))
        else:
            found.append(condition)
    return found
