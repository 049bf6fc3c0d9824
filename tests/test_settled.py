"""The settling logic of the ``settled`` memory and its ``settling`` generator, on hand-made
feedback."""

from __future__ import annotations

import pickle
import random

import attrs
import pytest

from psalm_core.candidates import candidate_literals, parse_literal, precondition_candidates
from psalm_core.components import BuildContext, LearnerView
from psalm_core.errors import ConfigError
from psalm_core.grounding import GroundingIndex
from psalm_core.metrics import (
    IMPLIED,
    IMPLIED_ONE_REASON,
    IMPLIED_WITHOUT_REASONS,
    NEVER_FALSIFIABLE,
    NOT_TRIED,
    PROVEN_UNDECIDABLE,
    REPORTED_TOGETHER,
)
from psalm_core.pddl_io import parse_domain, parse_task
from psalm_core.statuses import LiteralBook, statuses_of
from psalm_core.types import (
    ActionFailure,
    Atom,
    Feedback,
    GroundAction,
    Literal,
    LiteralStatus,
    Transition,
)
from psalm_plugins.settled import SettledMemory, SettlingGenerator, build_settled

DOMAIN = """
(define (domain arm)
  (:requirements :strips :negative-preconditions)
  (:predicates (clear ?x) (table ?x) (empty) (holding ?x) (on ?x ?y) (heavy ?x))
  (:action pick :parameters (?x)
    :precondition (and (clear ?x) (table ?x) (empty))
    :effect (and (holding ?x) (not (clear ?x)) (not (table ?x)) (not (empty))))
  (:action stack :parameters (?x ?y)
    :precondition (and (holding ?x) (clear ?y))
    :effect (and (on ?x ?y) (clear ?x) (empty) (not (holding ?x)) (not (clear ?y)))))
"""
TASK = """
(define (problem two) (:domain arm) (:objects a b)
  (:init (clear a) (clear b) (table a) (table b) (empty))
  (:goal (and (on a b))))
"""


def lit(text: str) -> Literal:
    return parse_literal(text)


def atom(text: str) -> Atom:
    return parse_literal(text).atom


def setup(domain_text: str = DOMAIN, task_text: str = TASK):
    domain = parse_domain(domain_text)
    task = parse_task(task_text, domain)
    skeleton = domain.skeleton()
    view = LearnerView(skeleton=skeleton, task=task, index=GroundingIndex.build(skeleton, task),
                       hypothesis=skeleton.semantics, beliefs={})
    return skeleton, task, view, SettlingGenerator(skeleton, task), SettledMemory(skeleton)


def pick(arg: str) -> Transition:
    return Transition(GroundAction("pick", (arg,)),
                      added={atom(f"(holding {arg})")},
                      deleted={atom(f"(clear {arg})"), atom(f"(table {arg})"), atom("(empty)")})


def stack_a_on_b() -> Transition:
    return Transition(GroundAction("stack", ("a", "b")),
                      added={atom("(on a b)"), atom("(clear a)"), atom("(empty)")},
                      deleted={atom("(holding a)"), atom("(clear b)")})


def stack_a_on_b_twice(generator, view) -> None:
    """(pick a), (stack a b), then (stack a b) again: (holding a) and (clear b) false and
    reported."""
    stack = stack_a_on_b()
    failure = ActionFailure(2, stack.action, (lit("(holding a)"), lit("(clear b)")))
    generator.generate(Feedback(plan=(pick("a").action, stack.action, stack.action),
                                transitions=(pick("a"), stack), failure=failure,
                                effects_complete=True), view)


def test_candidates_cover_both_polarities_without_repeated_terms():
    skeleton, *_ = setup()
    stack = {str(x) for x in candidate_literals(skeleton, skeleton.action("stack"))}
    assert {"(on ?x ?y)", "(not (on ?y ?x))", "(empty)", "(not (empty))"} <= stack
    assert "(on ?x ?x)" not in stack
    assert len(stack) == 2 * (2 + 2 + 1 + 2 + 2 + 2)


def test_a_success_rules_out_what_was_false_and_settles_the_effects():
    _skeleton, _task, view, generator, memory = setup()
    feedback = Feedback(plan=(pick("a").action,), transitions=(pick("a"),),
                        effects_complete=True)
    memory.update(generator.generate(feedback, view))
    status = memory.table["pick"]
    # False before the success: (holding a), (not (clear a)), (not (table a)), (not (empty)).
    assert {lit("(holding ?x)"), lit("(not (clear ?x))"), lit("(not (empty))")} <= \
        status.pre_ruled_out
    assert lit("(clear ?x)") in status.pre_open()
    assert status.eff_confirmed == {lit("(holding ?x)"), lit("(not (clear ?x))"),
                                    lit("(not (table ?x))"), lit("(not (empty))")}
    assert not status.eff_open()
    # final() holds only what is settled: the effects, and no open precondition.
    final = memory.final()["pick"]
    assert final.preconditions == frozenset()
    assert final.effects == status.eff_confirmed


def test_an_error_confirms_what_it_reports_and_rules_out_what_it_does_not():
    _skeleton, _task, view, generator, memory = setup()
    # (stack a b) in the initial state: (holding a) is false and reported; (not (clear a)),
    # (not (clear b)), (not (table a)) ... are false as well but not reported.
    failure = ActionFailure(0, GroundAction("stack", ("a", "b")), (lit("(holding a)"),))
    feedback = Feedback(plan=(failure.action,), failure=failure, effects_complete=True)
    memory.update(generator.generate(feedback, view))
    status = memory.table["stack"]
    assert status.pre_confirmed == {lit("(holding ?x)")}
    assert {lit("(not (clear ?x))"), lit("(not (clear ?y))"), lit("(not (empty))"),
            lit("(on ?x ?y)"), lit("(holding ?y)")} <= status.pre_ruled_out
    assert lit("(clear ?y)") in status.pre_open()  # true in that state: nothing learned
    assert memory.final()["stack"].preconditions == {lit("(holding ?x)")}
    assert not memory.final()["stack"].effects


def test_an_ambiguous_report_is_resolved_by_a_second_observation():
    _skeleton, _task, view, generator, memory = setup()
    # (stack a a) after (pick a): (clear a) is reported; it lifts to (clear ?x) or (clear ?y).
    failure = ActionFailure(1, GroundAction("stack", ("a", "a")), (lit("(clear a)"),))
    feedback = Feedback(plan=(pick("a").action, failure.action), transitions=(pick("a"),),
                        failure=failure, effects_complete=True)
    memory.update(generator.generate(feedback, view))
    status = memory.table["stack"]
    assert lit("(clear ?x)") in status.pre_open() and lit("(clear ?y)") in status.pre_open()
    assert not status.pre_confirmed
    reasons = generator.undecided()["stack"]
    assert reasons["pre (clear ?x)"] == reasons["pre (clear ?y)"] == REPORTED_TOGETHER
    assert reasons["pre (holding ?x)"] == NOT_TRIED
    # (stack a b) after (pick a) succeeds: (clear a) was false, so (clear ?x) is no
    # precondition, and the report of (clear a) must have meant (clear ?y).
    stack = stack_a_on_b()
    feedback = Feedback(plan=(pick("a").action, stack.action), transitions=(pick("a"), stack),
                        goal_reached=True, effects_complete=True)
    memory.update(generator.generate(feedback, view))
    assert lit("(clear ?x)") in status.pre_ruled_out
    assert lit("(clear ?y)") in status.pre_confirmed
    assert lit("(on ?x ?y)") in status.eff_confirmed


def test_an_ambiguous_effect_is_resolved_by_a_second_observation():
    _skeleton, _task, view, generator, memory = setup()
    same = Transition(GroundAction("stack", ("a", "a")),
                      added={atom("(clear a)"), atom("(empty)")},
                      deleted={atom("(holding a)"), atom("(clear a)")})
    feedback = Feedback(plan=(pick("a").action, same.action), transitions=(pick("a"), same),
                        effects_complete=True)
    memory.update(generator.generate(feedback, view))
    status = memory.table["stack"]
    assert {lit("(clear ?x)"), lit("(clear ?y)")} <= status.eff_open()
    assert lit("(empty)") in status.eff_confirmed
    stack = stack_a_on_b()
    feedback = Feedback(plan=(pick("a").action, stack.action), transitions=(pick("a"), stack),
                        effects_complete=True)
    memory.update(generator.generate(feedback, view))
    assert {lit("(clear ?x)"), lit("(not (clear ?y))")} <= status.eff_confirmed
    assert lit("(clear ?y)") in status.eff_ruled_out
    assert not status.eff_open()


def test_a_deletion_that_an_addition_of_the_same_atom_hides_is_not_ruled_out():
    # Seen as the change of state alone (a gym's step), a move from a room to itself changes
    # nothing: its (not (at ?from)) is hidden by its (at ?to), which PDDL applies after it.
    _skeleton, _task, view, generator, memory = setup("""
    (define (domain rooms) (:requirements :strips)
      (:predicates (at ?r))
      (:action go :parameters (?from ?to)
        :precondition (at ?from) :effect (and (not (at ?from)) (at ?to))))""", """
    (define (problem p) (:domain rooms) (:objects r1 r2) (:init (at r1)) (:goal (at r2)))""")
    stay = Transition(GroundAction("go", ("r1", "r1")))
    memory.update(generator.generate(Feedback(plan=(stay.action,), transitions=(stay,),
                                              effects_complete=False), view))
    status = memory.table["go"]
    assert lit("(not (at ?from))") in status.eff_open()
    assert lit("(not (at ?to))") in status.eff_open()
    go = Transition(GroundAction("go", ("r1", "r2")), added={atom("(at r2)")},
                    deleted={atom("(at r1)")})
    memory.update(generator.generate(Feedback(plan=(stay.action, go.action),
                                              transitions=(stay, go), effects_complete=False),
                                     view))
    assert status.eff_confirmed == {lit("(not (at ?from))"), lit("(at ?to)")}


def test_hypotheses_are_cautious_then_settled_only_when_nothing_is_executed():
    _skeleton, _task, view, generator, memory = setup()
    feedback = Feedback(plan=(pick("a").action,), transitions=(pick("a"),),
                        effects_complete=True)
    rng = random.Random(0)
    memory.update(generator.generate(feedback, view))
    cautious = memory.sample(rng)
    assert cautious["pick"].effects == memory.table["pick"].eff_confirmed
    # Cautious: every open candidate is kept, so a plan on it cannot fail on a precondition.
    assert lit("(clear ?x)") in cautious["pick"].preconditions
    assert lit("(not (holding ?x))") in cautious["pick"].preconditions
    assert not cautious["stack"].effects  # never succeeded: the planner cannot use it
    for _ in range(4):
        assert memory.sample(rng) == cautious
    # Two iterations (two samples each) with nothing executed: settled literals alone.
    assert memory.sample(rng) == memory.final()
    memory.update([])
    assert memory.sample(rng) == cautious


def test_statuses_are_typed_and_beliefs_say_the_same():
    _skeleton, _task, view, generator, memory = setup()
    # (stack b a) after (pick a): (holding b) and (clear a) are false, and reported.
    failure = ActionFailure(1, GroundAction("stack", ("b", "a")),
                            (lit("(holding b)"), lit("(clear a)")))
    feedback = Feedback(plan=(pick("a").action, failure.action), transitions=(pick("a"),),
                        failure=failure, effects_complete=True)
    memory.update(generator.generate(feedback, view))
    statuses = memory.statuses()
    assert statuses["pick"].preconditions[lit("(clear ?x)")] is LiteralStatus.OPEN
    assert statuses["pick"].preconditions[lit("(holding ?x)")] is LiteralStatus.RULED_OUT
    assert statuses["pick"].effects[lit("(holding ?x)")] is LiteralStatus.CONFIRMED
    assert statuses["pick"].effects_known
    assert statuses["stack"].preconditions[lit("(clear ?y)")] is LiteralStatus.CONFIRMED
    assert statuses["stack"].effects is None and not statuses["stack"].effects_known
    beliefs = memory.beliefs()
    assert beliefs["pick"]["pre"]["(clear ?x)"] == 0.5
    assert beliefs["pick"]["eff"]["(holding ?x)"] == 1.0
    assert "(holding ?x)" not in beliefs["pick"]["pre"]  # ruled out: left out
    assert beliefs["stack"]["eff"] == {}
    # the belief values read back by the stated rule agree, ruled-out literals being absent
    read_back = statuses_of(beliefs)
    for action, typed in statuses.items():
        kept = {t: x for t, x in typed.preconditions.items() if x is not LiteralStatus.RULED_OUT}
        assert read_back[action].preconditions == kept
    # Another memory's beliefs read by the stated rule: 1 confirmed, in between open,
    # 0 or absent ruled out; effects unknown while none is listed.
    plain = statuses_of({"pick": {"pre": {"(clear ?x)": 1.0, "(empty)": 0.3},
                                  "eff": {"(holding ?x)": 1.0, "(table ?x)": 0.0}},
                         "stack": {"pre": {}, "eff": {}}})
    assert plain["pick"].preconditions == {lit("(clear ?x)"): LiteralStatus.CONFIRMED,
                                           lit("(empty)"): LiteralStatus.OPEN}
    assert plain["pick"].effects_known and plain["stack"].effects is None


def test_unknown_parameters_are_refused():
    skeleton, task, *_ = setup()
    context = BuildContext(skeleton=skeleton, task=task)
    assert build_settled(context).sources == {"settling", "rules"}
    with pytest.raises(ConfigError, match="hold_plans"):
        build_settled(context, hold_plans=False)
    with pytest.raises(ConfigError, match="sources"):
        build_settled(context, gamma=0.5)


def test_undecided_names_the_reason():
    _skeleton, _task, view, generator, _memory = setup()
    feedback = Feedback(plan=(pick("a").action,), transitions=(pick("a"),),
                        effects_complete=True)
    generator.generate(feedback, view)
    undecided = generator.undecided()
    assert undecided["pick"]["pre (clear ?x)"] == NOT_TRIED
    assert undecided["stack"]["eff *"] == "never executed successfully"


def test_undecided_is_proven_once_between_two_feedbacks(monkeypatch):
    from psalm_core import reach

    _skeleton, _task, view, generator, _memory = setup()
    listed = []
    reachable = reach.reachable
    monkeypatch.setattr(reach, "reachable", lambda *a, **k: listed.append(1) or reachable(*a, **k))
    generator.generate(Feedback(plan=(pick("a").action,), transitions=(pick("a"),),
                                effects_complete=True), view)
    first = generator.undecided()
    assert generator.undecided() == first and len(listed) == 1
    stack = stack_a_on_b()
    generator.generate(Feedback(plan=(pick("a").action, stack.action),
                                transitions=(pick("a"), stack), effects_complete=True), view)
    after = generator.undecided()
    assert len(listed) == 2 and "eff *" in first["stack"] and "eff *" not in after["stack"]
    # A resumed run proves it again: the answer is not saved with the run state.
    assert pickle.loads(pickle.dumps(generator)).undecided() == after and len(listed) == 3


def test_a_literal_no_reachable_state_falsifies_is_proven_undecidable():
    _skeleton, _task, view, generator, _memory = setup()
    stack = stack_a_on_b()
    generator.generate(Feedback(plan=(pick("a").action, stack.action),
                                transitions=(pick("a"), stack), effects_complete=True), view)
    undecided = generator.undecided()
    # Effects are known, but not yet which preconditions hold: (heavy a) might be reachable
    # for all the proof can tell only if some action could add it; none can.
    assert undecided["pick"]["pre (not (heavy ?x))"] == NEVER_FALSIFIABLE
    assert undecided["stack"]["pre (not (heavy ?y))"] == NEVER_FALSIFIABLE
    # (holding b) is reachable (pick b), and (stack a b) can be tried there.
    assert undecided["stack"]["pre (not (holding ?y))"] == NOT_TRIED


def test_a_literal_the_confirmed_preconditions_imply_is_proven_irrelevant():
    _skeleton, _task, view, generator, _memory = setup()
    stack_a_on_b_twice(generator, view)
    # Wherever (holding ?x) and (clear ?y) hold, ?y is not held: whatever pick needs.
    assert generator.undecided()["stack"]["pre (not (holding ?y))"] == IMPLIED
    # Before pick's preconditions are known, a can be picked from under b (pick b, stack b a,
    # pick a): then (table ?y) is false where stack's confirmed preconditions hold.
    assert generator.undecided()["stack"]["pre (table ?y)"] == NOT_TRIED
    # (pick a) while holding a: (clear a), (table a) and (empty) are false and reported.
    failure = ActionFailure(1, GroundAction("pick", ("a",)),
                            (lit("(clear a)"), lit("(table a)"), lit("(empty)")))
    generator.generate(Feedback(plan=(pick("a").action, failure.action),
                                transitions=(pick("a"),), failure=failure,
                                effects_complete=True), view)
    # With two blocks, b is off the table only on a, and then a cannot be picked.
    assert generator.undecided()["stack"]["pre (table ?y)"] == IMPLIED


@pytest.mark.parametrize("errors, reason", [("all", IMPLIED), ("first", IMPLIED_ONE_REASON),
                                            ("none", IMPLIED_WITHOUT_REASONS)])
def test_what_an_implied_literal_is_called_follows_what_failures_report(errors, reason):
    skeleton, task, view, _generator, _memory = setup()
    generator = SettlingGenerator(skeleton, task, errors=errors)
    stack_a_on_b_twice(generator, view)
    assert generator.undecided()["stack"]["pre (not (holding ?y))"] == reason
    # With every reason a failure where it is false decides it; with one, the failure may
    # name the confirmed precondition that is false there too; with none it says nothing.
    assert (reason in PROVEN_UNDECIDABLE) == (errors != "all")


STRIPS_DOMAIN = DOMAIN.replace("(:requirements :strips :negative-preconditions)",
                               "(:requirements :strips)")


@pytest.mark.parametrize(("requirements", "allowed"), [
    ("(:requirements :strips)", False),
    ("", False),  # no :requirements declares :strips alone
    ("(:requirements :strips :negative-preconditions)", True),
    # The reader refuses these two, which allow more than psalm implements; a domain built in
    # code may still declare them.
    ((":adl",), True),
    ((":typing", ":disjunctive-preconditions"), True),
])
def test_the_declared_requirements_say_whether_negative_preconditions_are_candidates(
        requirements, allowed):
    if isinstance(requirements, str):
        text = DOMAIN.replace("(:requirements :strips :negative-preconditions)", requirements)
        skeleton = parse_domain(text).skeleton()
    else:
        skeleton = attrs.evolve(parse_domain(STRIPS_DOMAIN).skeleton(),
                                requirements=requirements)
    assert skeleton.allows_negative_preconditions is allowed
    stack = skeleton.action("stack")
    negatives = {str(x) for x in precondition_candidates(skeleton, stack) if not x.positive}
    assert bool(negatives) is allowed
    # Effects keep both polarities: a negative effect is a delete.
    assert "(not (holding ?x))" in {str(x) for x in candidate_literals(skeleton, stack)}
    memory = SettledMemory(skeleton)
    pre = memory.statuses()["stack"].preconditions
    # :adl allows equality too: (= ?x ?y) and (not (= ?x ?y)) for stack's two blocks.
    assert len(pre) == (22 if allowed else 11) + (2 if ":adl" in requirements else 0)
    # A domain built in code says nothing: negatives stay candidates.
    assert attrs.evolve(skeleton, requirements=None).allows_negative_preconditions


def test_a_reported_negative_precondition_joins_a_strips_skeleton():
    """The declaration is a bias, not a blindfold: an error that reports ``(not (on a b))``
    unsatisfied confirms it even where no negative candidate was made."""
    _, _, view, generator, memory = setup(STRIPS_DOMAIN)
    assert lit("(not (on ?x ?y))") not in memory.table["stack"].pre_universe
    failure = ActionFailure(0, GroundAction("stack", ("a", "b")),
                            (lit("(holding a)"), lit("(not (table b))")))
    memory.update(generator.generate(Feedback(plan=(failure.action,), failure=failure,
                                              effects_complete=True), view))
    assert memory.table["stack"].pre_confirmed == {lit("(holding ?x)"),
                                                   lit("(not (table ?y))")}
    assert memory.statuses()["stack"].preconditions[lit("(not (table ?y))")] is \
        LiteralStatus.CONFIRMED


ROOMS = """
(define (domain rooms) (:requirements :strips)
  (:predicates (at ?r))
  (:action go :parameters (?from ?to)
    :precondition (at ?from) :effect (and (not (at ?from)) (at ?to))))
"""


def test_a_success_that_settles_no_effect_still_counts_as_executed():
    """``(go r1 r1)`` lifts each change to both ``?from`` and ``?to``: no effect is settled,
    yet the action has run, so its effects are open (not unknown) and exploration looks for a
    grounding that tells them apart."""
    _, _, view, generator, memory = setup(
        ROOMS, "(define (problem p) (:domain rooms) (:objects r1 r2) (:init (at r1))"
               " (:goal (at r2)))")
    same = Transition(GroundAction("go", ("r1", "r1")), added={atom("(at r1)")},
                      deleted={atom("(at r1)")})
    memory.update(generator.generate(Feedback(plan=(same.action,), transitions=(same,),
                                              effects_complete=True), view))
    status = memory.table["go"]
    assert not status.eff_confirmed and not status.eff_ruled_out
    effects = memory.statuses()["go"].effects
    assert effects == {lit(text): LiteralStatus.OPEN for text in (
        "(at ?from)", "(at ?to)", "(not (at ?from))", "(not (at ?to))")}
    assert not memory.statuses()["go"].effects_known
    # Pickled with the run state and back, it still knows.
    restored = pickle.loads(pickle.dumps(memory))
    assert restored.table["go"].executed and restored.statuses()["go"].effects is not None


def test_a_skeleton_pickled_before_requirements_existed_still_loads():
    """Run states saved by an older psalm hold a skeleton without ``requirements``: it reads
    back as not known, which keeps negative candidates, as those runs had them."""
    skeleton = parse_domain(STRIPS_DOMAIN).skeleton()
    assert skeleton.requirements == (":strips",)
    assert pickle.loads(pickle.dumps(skeleton)).requirements == (":strips",)
    state = skeleton.__getstate__()
    del state["requirements"]
    old = type(skeleton).__new__(type(skeleton))
    old.__setstate__(state)
    assert old.requirements is None and old.allows_negative_preconditions
    assert old.with_semantics(skeleton.semantics) == skeleton
    assert attrs.evolve(skeleton, requirements=[":STRIPS", ":ADL"]).requirements == (
        ":strips", ":adl")


def test_a_generator_saved_before_it_knew_the_reset_mode_still_loads():
    """A run state saved before the generator kept ``resets`` (and where the world is) reads
    back as resetting, and proves what is open from the task's initial state."""
    *_, generator, _ = setup()
    state = generator.__getstate__()
    del state["resets"], state["_now"]
    old = type(generator).__new__(type(generator))
    old.__setstate__(state)
    assert (old.resets, old._now) == ("always", None)
    assert old.undecided() == generator.undecided()


def test_generator_and_memory_keep_one_book_and_agree_on_it():
    """Both sides settle with :class:`LiteralBook`; folding the generator's predictions leaves
    the memory's sets equal to the generator's, pickled or not."""
    _, _, view, generator, memory = setup()
    failure = ActionFailure(0, GroundAction("stack", ("a", "b")), (lit("(holding a)"),))
    feedbacks = [Feedback(plan=(pick("a").action,), transitions=(pick("a"),),
                          effects_complete=True),
                 Feedback(plan=(failure.action,), failure=failure, effects_complete=True)]
    for feedback in feedbacks:
        memory.update(generator.generate(feedback, view))
    fields = ("pre_universe", "eff_universe", "pre_confirmed", "pre_ruled_out",
              "eff_confirmed", "eff_ruled_out")
    for name in ("pick", "stack"):
        ours, theirs = memory.table[name], generator.books[name]
        assert type(ours) is LiteralBook and isinstance(theirs, LiteralBook)
        assert {f: getattr(ours, f) for f in fields} == {f: getattr(theirs, f) for f in fields}
        assert ours.succeeded == theirs.succeeded == (name == "pick")
        assert pickle.loads(pickle.dumps(ours)) == ours
        assert pickle.loads(pickle.dumps(theirs)) == theirs
    assert lit("(holding ?x)") in memory.table["stack"].pre_confirmed


def test_a_memory_book_saved_under_its_older_names_still_loads():
    book = LiteralBook.__new__(LiteralBook)
    book.__setstate__({"universe": ["(clear ?x)", "(empty)"], "eff_universe": [],
                       "pre_confirmed": ["(clear ?x)"], "pre_ruled_out": [],
                       "eff_confirmed": [], "eff_ruled_out": [], "executed": False,
                       "pending": [["(empty)", "(table ?x)"]], "eff_pending": []})
    assert book.pre_open() == {lit("(empty)")} and book.schema is None
    assert book.pre_pending == [frozenset({lit("(empty)"), lit("(table ?x)")})]
