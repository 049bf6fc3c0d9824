"""Trajectory prospection (paper section 4.2): check a proposal against a sampled hypothesis
before spending real executions on it.

The first ``prefix_length + steps`` actions are replayed under the hypothesis. If one is not
applicable, the trajectory is cut there and filled with random actions that are applicable
under the hypothesis, up to that same length. If all are applicable the proposal runs as is.
"""

from __future__ import annotations

import random

import attrs

from psalm_core.grounding import (
    GroundingIndex,
    facts_by_predicate,
    ground_effects,
    is_applicable,
    matching_groundings,
    successor,
)
from psalm_core.types import Atom, GroundAction, Semantics, Trajectory


def applicable_actions(index: GroundingIndex, hypothesis: Semantics,
                       state: frozenset[Atom]) -> list[GroundAction]:
    """The ground actions applicable in ``state`` under the hypothesis, in enumeration order;
    found by joining each action's positive preconditions with the state's facts."""
    facts = facts_by_predicate(state)
    found = []
    for schema in index.domain.actions:
        semantics = hypothesis[schema.name]
        groundings = index.by_action[schema.name]
        required = [lit.atom for lit in semantics.preconditions if lit.positive]
        for number in matching_groundings(schema, groundings, required, facts):
            action = GroundAction(schema.name, groundings.args(number))
            if is_applicable(semantics, schema, action, state):
                found.append(action)
    return found


def random_applicable(index: GroundingIndex, hypothesis: Semantics, state: frozenset[Atom],
                      rng: random.Random, tries: int = 3000) -> GroundAction | None:
    """A uniformly random action applicable under the hypothesis, or None if there is none.

    Rejection sampling first (ground action sets run to tens of thousands, and usually a good
    share applies); the join of :func:`applicable_actions` only when that keeps missing.
    """
    schemas = {a.name: a for a in index.domain.actions}
    if not len(index):
        return None
    for _ in range(tries):
        action = index.random_action(rng)
        if is_applicable(hypothesis[action.name], schemas[action.name], action, state):
            return action
    options = applicable_actions(index, hypothesis, state)
    return rng.choice(options) if options else None


def prospect(trajectory: Trajectory, index: GroundingIndex, hypothesis: Semantics, steps: int,
             rng: random.Random, start: frozenset[Atom] | None = None) -> Trajectory:
    """The trajectory cut where the hypothesis says it fails, and continued at random, from
    ``start`` (the task's initial state by default)."""
    if steps <= 0:
        return trajectory
    window = trajectory.prefix_length + steps
    domain = index.domain
    state = frozenset(index.task.init if start is None else start)
    kept: list[GroundAction] = []
    for action in trajectory.actions[:window]:
        schema = domain.action(action.name)
        semantics = hypothesis[action.name]
        if not is_applicable(semantics, schema, action, state):
            break
        kept.append(action)
        state = successor(state, *ground_effects(semantics, schema, action))
    else:
        return trajectory
    while len(kept) < window:
        action = random_applicable(index, hypothesis, state, rng)
        if action is None:
            break
        schema = domain.action(action.name)
        kept.append(action)
        state = successor(state, *ground_effects(hypothesis[action.name], schema, action))
    return attrs.evolve(trajectory, actions=tuple(kept),
                        prefix_length=min(trajectory.prefix_length, len(kept)),
                        source=trajectory.source + "+prospection")
