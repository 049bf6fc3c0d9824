"""Trajectory prospection (paper section 4.2): check a proposal against a sampled hypothesis
before spending real executions on it.

The first ``prefix_length + steps`` actions are replayed under the hypothesis. If one is not
applicable, the trajectory is cut there and filled with random actions that are applicable
under the hypothesis, up to that same length. If all are applicable the proposal runs as is.
"""

from __future__ import annotations

import random

import attrs

from psalm_core.grounding import GroundingIndex, ground_effects, is_applicable, successor
from psalm_core.types import Atom, GroundAction, Semantics, Trajectory


def applicable_actions(index: GroundingIndex, hypothesis: Semantics,
                       state: frozenset[Atom]) -> list[GroundAction]:
    schemas = {a.name: a for a in index.domain.actions}
    return [action for action in index.actions
            if is_applicable(hypothesis[action.name], schemas[action.name], action, state)]


def random_applicable(index: GroundingIndex, hypothesis: Semantics, state: frozenset[Atom],
                      rng: random.Random, tries: int = 3000) -> GroundAction | None:
    """A uniformly random action applicable under the hypothesis, or None if there is none.

    Rejection sampling first (ground action sets run to tens of thousands, and usually a good
    share applies); the full scan only when that keeps missing.
    """
    schemas = {a.name: a for a in index.domain.actions}
    pool = index.actions
    if not pool:
        return None
    for _ in range(tries):
        action = pool[rng.randrange(len(pool))]
        if is_applicable(hypothesis[action.name], schemas[action.name], action, state):
            return action
    options = applicable_actions(index, hypothesis, state)
    return rng.choice(options) if options else None


def prospect(trajectory: Trajectory, index: GroundingIndex, hypothesis: Semantics, steps: int,
             rng: random.Random) -> Trajectory:
    if steps <= 0:
        return trajectory
    window = trajectory.prefix_length + steps
    domain = index.domain
    state = frozenset(index.task.init)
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
