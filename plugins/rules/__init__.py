"""The rule-based semantics generator: exact inferences from feedback, no guessing.

- A failing action's unsatisfied literals are preconditions of its schema.
- A successful action's added and deleted atoms are its add and delete effects.
Both are lifted onto the action's parameters (and domain constants). When an object fills
two parameters, or a constant is also an argument, a ground atom lifts in several ways; such
an observation is kept pending until other observations rule out all but one option:
- an add effect option is ruled out by an execution after which its grounding is false (a
  delete option: after which its grounding is true without being added); when the environment
  reports every applied effect (``Feedback.effects_complete``, as VAL does), an option whose
  grounding was not reported is ruled out too;
- a precondition option is ruled out by a successful execution in a state where its grounding
  did not hold.
"""

from __future__ import annotations

import attrs
import structlog

from psalm_core.components import BuildContext, LearnerView
from psalm_core.config import check_parameters
from psalm_core.grounding import lift_atom
from psalm_core.hookspecs import hookimpl
from psalm_core.metrics import AMBIGUOUS_LIFTING
from psalm_core.types import (
    ActionSchema,
    Atom,
    Domain,
    Feedback,
    GroundAction,
    Literal,
    SemanticsPrediction,
)

log = structlog.get_logger(__name__)


@attrs.frozen
class Observation:
    """One successful execution of an action, with the state before it."""

    action: GroundAction
    before: frozenset[Atom]
    added: frozenset[Atom]
    deleted: frozenset[Atom]
    effects_complete: bool = False

    @property
    def after(self) -> frozenset[Atom]:
        return (self.before - self.deleted) | self.added


@attrs.define
class PendingLifting:
    """A ground literal that lifts in several ways; resolved when one option is left."""

    kind: str  # "pre" or "eff"
    options: list[Literal]


def _bind(schema: ActionSchema, action: GroundAction) -> dict[str, str]:
    return dict(zip(schema.variables, action.args))


def _ruled_out(kind: str, option: Literal, schema: ActionSchema, obs: Observation) -> bool:
    grounded = option.substitute(_bind(schema, obs.action))
    if kind == "pre":
        return not grounded.holds_in(obs.before)
    atom = grounded.atom
    if option.positive:
        return atom not in obs.after or (obs.effects_complete and atom not in obs.added)
    return (atom in obs.after and atom not in obs.added) or (
        obs.effects_complete and atom not in obs.deleted)


@attrs.define
class RuleBasedGenerator:
    """Preconditions from errors, effects from transitions, lifted and disambiguated."""

    skeleton: Domain
    max_observations: int = 200
    observations: dict[str, list[Observation]] = attrs.field(factory=dict)
    pending: dict[str, list[PendingLifting]] = attrs.field(factory=dict)
    ambiguities_seen: set[tuple] = attrs.field(factory=set)
    emitted: int = 0

    def _lift(self, literal: Literal, schema: ActionSchema, action: GroundAction) -> list[Literal]:
        constants = [c.name for c in self.skeleton.constants]
        return [Literal(atom, literal.positive)
                for atom in lift_atom(literal.atom, schema, action, constants)]

    @staticmethod
    def _surviving(kind: str, options: list[Literal], schema: ActionSchema,
                   observations) -> list[Literal]:
        return [option for option in options
                if not any(_ruled_out(kind, option, schema, obs) for obs in observations)]

    def generate(self, feedback: Feedback, view: LearnerView | None = None
                 ) -> list[SemanticsPrediction]:
        init = view.task.init if view is not None else frozenset()
        states = feedback.states(init)
        found: dict[str, dict[str, set[Literal]]] = {}

        def add(action: str, kind: str, literal: Literal) -> None:
            found.setdefault(action, {"pre": set(), "eff": set()})[kind].add(literal)

        fresh: list[PendingLifting] = []
        new_observations: dict[str, list[Observation]] = {}

        def consider(action: GroundAction, kind: str, literal: Literal) -> None:
            schema = self.skeleton.action(action.name)
            options = self._lift(literal, schema, action)
            if not options:
                log.warning("unliftable_literal", action=str(action), literal=str(literal))
                return
            if len(options) > 1:
                # A new ambiguity is checked against everything seen so far, once; the same
                # ambiguous observation seen again adds nothing.
                key = (action.name, kind, tuple(options))
                if key in self.ambiguities_seen:
                    return
                self.ambiguities_seen.add(key)
                options = self._surviving(kind, options, schema,
                                          self.observations.get(action.name, ()))
            if len(options) == 1:
                add(action.name, kind, options[0])
            elif options:
                item = PendingLifting(kind, options)
                self.pending.setdefault(action.name, []).append(item)
                fresh.append(item)

        for index, transition in enumerate(feedback.transitions):
            action = transition.action
            observation = Observation(action, states[index], transition.added,
                                      transition.deleted, feedback.effects_complete)
            seen = self.observations.setdefault(action.name, [])
            seen.append(observation)
            # NOTE: the run state holding these is pickled every iteration; the most recent
            # observations per action are enough to settle ambiguous liftings.
            del seen[:-self.max_observations]
            new_observations.setdefault(action.name, []).append(observation)
            for atom in transition.added:
                consider(action, "eff", Literal(atom, True))
            for atom in transition.deleted:
                consider(action, "eff", Literal(atom, False))
        if feedback.failure is not None:
            for literal in feedback.failure.unsatisfied:
                consider(feedback.failure.action, "pre", literal)

        # Older ambiguities only need checking against this execution's observations.
        for action_name, items in self.pending.items():
            schema = self.skeleton.action(action_name)
            observations = new_observations.get(action_name, ())
            still: list[PendingLifting] = []
            for item in items:
                if observations and not any(item is f for f in fresh):
                    item.options = self._surviving(item.kind, item.options, schema,
                                                   observations)
                if len(item.options) == 1:
                    add(action_name, item.kind, item.options[0])
                elif item.options:
                    still.append(item)
            items[:] = still

        predictions = [
            SemanticsPrediction(action=name, preconditions=kinds["pre"], effects=kinds["eff"],
                                source="rules")
            for name, kinds in sorted(found.items())]
        self.emitted += sum(len(p.preconditions) + len(p.effects) for p in predictions)
        return predictions

    def error_modes(self) -> frozenset[str]:
        """Preconditions come from the reported errors alone: without them, none."""
        return frozenset({"all", "first"})

    def undecided(self) -> dict[str, dict[str, str]]:
        """Observations still ambiguous, for the summary: ``"pre one of (a) | (b)"`` and the
        like, each with the reason ``ambiguous lifting``."""
        return {name: {f"{item.kind} one of " + " | ".join(str(o) for o in item.options):
                       AMBIGUOUS_LIFTING for item in items}
                for name, items in self.pending.items() if items}


def build_rules(context: BuildContext, **params: object) -> RuleBasedGenerator:
    check_parameters("the rules generator", params, ())
    return RuleBasedGenerator(context.skeleton)


@hookimpl
def psalm_register_semantics_generators(register) -> None:
    register("rules", build_rules)

