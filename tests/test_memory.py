"""The forgetting memory against the paper's update rule."""

from __future__ import annotations

import random

import pytest

from psalm_core.errors import ConfigError
from psalm_core.types import Literal, SemanticsPrediction
from psalm_plugins.memory import ForgettingMemory

CLEAR = Literal.of("clear", "?x")
EMPTY = Literal.of("arm-empty")
ON = Literal.of("on", "?x", "?y")


def _llm(pre=(), eff=()):
    return SemanticsPrediction("pickup", preconditions=pre, effects=eff, source="llm")


def _rules(pre=(), eff=()):
    return SemanticsPrediction("pickup", preconditions=pre, effects=eff, source="rules")


def test_new_literal_starts_at_one_then_decays_with_gamma():
    memory = ForgettingMemory(gamma=0.8)
    memory.update([_llm(pre=[CLEAR, EMPTY])])
    assert memory.beliefs()["pickup"]["pre"] == {"(clear ?x)": 1.0, "(arm-empty)": 1.0}
    memory.update([_llm(pre=[CLEAR])])
    beliefs = memory.beliefs()["pickup"]["pre"]
    assert beliefs["(clear ?x)"] == pytest.approx(1.0)
    assert beliefs["(arm-empty)"] == pytest.approx(0.8)
    memory.update([_llm(pre=[CLEAR])])
    assert memory.beliefs()["pickup"]["pre"]["(arm-empty)"] == pytest.approx(0.64)
    memory.update([_llm(pre=[EMPTY])])
    # p = 0.8 * 0.64 + 0.2 * 1
    assert memory.beliefs()["pickup"]["pre"]["(arm-empty)"] == pytest.approx(0.712)
    assert memory.beliefs()["pickup"]["pre"]["(clear ?x)"] == pytest.approx(0.8)


def test_rule_literals_never_decay():
    memory = ForgettingMemory(gamma=0.5)
    memory.update([_rules(eff=[ON])])
    for _ in range(5):
        memory.update([_llm(eff=[CLEAR])])
    assert memory.beliefs()["pickup"]["eff"]["(on ?x ?y)"] == 1.0
    # An LLM literal later confirmed by the rules is pinned at 1.
    memory.update([_llm(pre=[EMPTY])])
    memory.update([_llm(pre=[])])
    assert memory.beliefs()["pickup"]["pre"]["(arm-empty)"] == pytest.approx(0.5)
    memory.update([_rules(pre=[EMPTY])])
    memory.update([_llm(pre=[])])
    assert memory.beliefs()["pickup"]["pre"]["(arm-empty)"] == 1.0


def test_sampling_keeps_each_literal_with_its_belief():
    memory = ForgettingMemory(gamma=0.8)
    memory.update([_llm(pre=[CLEAR, EMPTY])])
    memory.update([_llm(pre=[CLEAR])])
    memory.update([_llm(pre=[CLEAR])])
    memory.update([_llm(pre=[CLEAR])])  # (arm-empty) at 0.512
    rng = random.Random(7)
    kept = sum(EMPTY in memory.sample(rng)["pickup"].preconditions for _ in range(4000))
    assert kept / 4000 == pytest.approx(0.512, abs=0.03)
    assert all(CLEAR in memory.sample(rng)["pickup"].preconditions for _ in range(50))
    assert memory.final()["pickup"].preconditions == {CLEAR, EMPTY}


def test_actions_without_predictions_are_left_alone():
    memory = ForgettingMemory(gamma=0.8)
    memory.update([_llm(pre=[CLEAR])])
    memory.update([SemanticsPrediction("stack", preconditions=[ON], source="llm")])
    assert memory.beliefs()["pickup"]["pre"]["(clear ?x)"] == 1.0


def test_authors_code_rule_multiplies_then_adds_the_share():
    memory = ForgettingMemory(gamma=1.0, update_rule="authors_code")
    memory.update([_llm(pre=[CLEAR])])
    memory.update([_llm(pre=[CLEAR, EMPTY]), _llm(pre=[])])
    beliefs = memory.beliefs()["pickup"]["pre"]
    assert beliefs["(clear ?x)"] == 1.0
    assert beliefs["(arm-empty)"] == pytest.approx(0.5)


def test_bad_gamma_is_a_config_error():
    with pytest.raises(ConfigError, match="gamma"):
        ForgettingMemory(gamma=1.5)
