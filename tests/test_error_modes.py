"""What a failure says (errors all, first or none), and what the learners make of it."""

from __future__ import annotations

import json
import re

import pytest

from psalm_core.candidates import parse_literal
from psalm_core.cli import main
from psalm_core.components import LearnerView
from psalm_core.config import LearnConfig, named_config
from psalm_core.errors import ConfigError
from psalm_core.grounding import GroundingIndex
from psalm_core.loop import Learner
from psalm_core.metrics import (
    FAILED_TOGETHER,
    IMPLIED_ONE_REASON,
    INDISTINGUISHABLE,
    NEVER_FALSIFIABLE,
    NEVER_SUCCEEDED,
    NOT_TRIED,
    PROVEN_UNDECIDABLE,
)
from psalm_core.pddl_io import parse_domain, parse_task
from psalm_core.problems import PAPER_TRAINING_TASK
from psalm_core.types import (
    ActionFailure,
    Atom,
    Feedback,
    GroundAction,
    LiteralStatus,
    Transition,
)
from psalm_plugins.settled import SettledMemory, SettlingGenerator

DOMAIN = """
(define (domain switches) (:requirements :strips)
  (:predicates (p ?x) (q ?x) (done ?x) (here ?x))
  (:action go :parameters (?x) :precondition (p ?x) :effect (done ?x))
  (:action set-p :parameters (?x) :precondition (here ?x) :effect (p ?x))
  (:action set-q :parameters (?x) :precondition (here ?x) :effect (q ?x)))
"""
# (here o) holds throughout: never false, it is in no clause and never ruled out.
TASK = ("(define (problem one) (:domain switches) (:objects o) (:init (here o))"
        " (:goal (done o)))")
GO, SET_P, SET_Q = (GroundAction(name, ("o",)) for name in ("go", "set-p", "set-q"))


def lit(text: str):
    return parse_literal(text)


def _setting(fact: str) -> Transition:
    action = SET_P if fact == "p" else SET_Q
    return Transition(action, added={Atom(fact, ("o",))})


def _run(*feedbacks: Feedback):
    generator, memory = _generate(*feedbacks)
    return generator.books["go"], memory


def _generate(*feedbacks: Feedback, errors: str = "all"):
    domain = parse_domain(DOMAIN)
    task = parse_task(TASK, domain)
    skeleton = domain.skeleton()
    view = LearnerView(skeleton=skeleton, task=task, index=GroundingIndex.build(skeleton, task),
                       hypothesis=skeleton.semantics, beliefs={})
    generator = SettlingGenerator(skeleton, task)
    memory = SettledMemory(skeleton, errors=errors)
    for feedback in feedbacks:
        memory.update(generator.generate(feedback, view))
    return generator, memory


def _failing(*before: str, reported=(), reasons="none") -> Feedback:
    transitions = tuple(_setting(fact) for fact in before)
    plan = (*(t.action for t in transitions), GO)
    return Feedback(plan=plan, transitions=transitions, effects_complete=True, reasons=reasons,
                    failure=ActionFailure(len(transitions), GO, tuple(map(lit, reported))))


def _succeeding(*before: str) -> Feedback:
    transitions = (*(_setting(fact) for fact in before),
                   Transition(GO, added={Atom("done", ("o",))}))
    return Feedback(plan=tuple(t.action for t in transitions), transitions=transitions,
                    effects_complete=True)


def test_a_reasonless_failure_is_a_clause_that_a_later_success_resolves():
    book, memory = _run(_failing())
    # Nothing held: one of (p ?x), (q ?x), (done ?x) is a precondition, none is settled.
    assert book.pre_pending == [frozenset(map(lit, ("(p ?x)", "(q ?x)", "(done ?x)")))]
    assert not book.pre_confirmed and not book.pre_ruled_out
    assert memory.statuses()["go"].ambiguous_preconditions == (
        frozenset(map(lit, ("(p ?x)", "(q ?x)", "(done ?x)"))),)
    # A success where only (p o) held rules out the other two: the clause is settled.
    book, memory = _run(_failing(), _succeeding("p"))
    assert book.pre_confirmed == {lit("(p ?x)")}
    assert book.pre_ruled_out == {lit("(q ?x)"), lit("(done ?x)")}
    assert book.pre_pending == []
    assert memory.statuses()["go"].preconditions[lit("(p ?x)")] is LiteralStatus.CONFIRMED
    assert memory.final()["go"].preconditions == {lit("(p ?x)")}


def test_a_clause_of_one_candidate_confirms_it_at_once():
    # With (q o) true, (p ?x) and (done ?x) were false: a clause of the two.
    book, _ = _run(_failing("q"))
    assert book.pre_pending == [frozenset(map(lit, ("(p ?x)", "(done ?x)")))]
    # Once a success has ruled out (done ?x) (and, with (p o) and (q o) true, nothing else),
    # the same failure leaves (p ?x) alone: confirmed at once.
    book, _ = _run(_succeeding("p", "q"), _failing("q"))
    assert book.pre_ruled_out == {lit("(done ?x)")}
    assert book.pre_confirmed == {lit("(p ?x)")} and book.pre_pending == []


def test_a_clause_that_holds_a_smaller_one_is_dropped():
    # {p, done} says more than {p, q, done}: the larger goes, whichever came first.
    smaller = frozenset(map(lit, ("(p ?x)", "(done ?x)")))
    for order in ((_failing(), _failing("q")), (_failing("q"), _failing())):
        book, memory = _run(*order)
        assert book.pre_pending == [smaller]
        assert memory.statuses()["go"].ambiguous_preconditions == (smaller,)


FOUR = """
(define (domain four) (:requirements :strips)
  (:predicates (p ?x) (q ?x) (r ?x) (s ?x))
  (:action go :parameters (?x) :precondition (and (p ?x) (q ?x)) :effect (s ?x))
  (:action set-p :parameters (?x) :precondition (and) :effect (p ?x))
  (:action set-q :parameters (?x) :precondition (and) :effect (q ?x))
  (:action set-r :parameters (?x) :precondition (and) :effect (r ?x))
  (:action set-s :parameters (?x) :precondition (and) :effect (s ?x)))
"""


def test_a_clause_that_a_later_success_leaves_holding_another_is_dropped():
    domain = parse_domain(FOUR)
    task = parse_task("(define (problem one) (:domain four) (:objects o) (:init)"
                      " (:goal (s o)))", domain)
    generator = SettlingGenerator(domain.skeleton(), task, errors="none")

    def feedback(*facts: str, succeeds: bool = False) -> Feedback:
        setting = tuple(Transition(GroundAction(f"set-{f}", ("o",)), added={Atom(f, ("o",))})
                        for f in facts)
        if succeeds:
            transitions = (*setting, Transition(GO, added={Atom("s", ("o",))}))
            return Feedback(plan=tuple(t.action for t in transitions), transitions=transitions,
                            effects_complete=True)
        return Feedback(plan=(*(t.action for t in setting), GO), transitions=setting,
                        effects_complete=True, reasons="none",
                        failure=ActionFailure(len(setting), GO, ()))

    # Failures where (s o), then (r o) held: clauses {p, q, r} and {p, q, s}, neither in the
    # other. A success where (s o) was false rules (s ?x) out: {p, q} is left of the second,
    # and it says all the first says.
    for step in (feedback("s"), feedback("r"), feedback("p", "q", "r", succeeds=True)):
        generator.generate(step, _view_of(domain, task))
    book = generator.books["go"]
    assert book.pre_ruled_out == {lit("(s ?x)")}
    assert [options - book.pre_ruled_out for options in book.pre_pending] == [
        frozenset(map(lit, ("(p ?x)", "(q ?x)")))]
    assert generator.undecided()["go"]["pre (r ?x)"] == NOT_TRIED


def _view_of(domain, task) -> LearnerView:
    skeleton = domain.skeleton()
    return LearnerView(skeleton=skeleton, task=task, index=GroundingIndex.build(skeleton, task),
                       hypothesis=skeleton.semantics, beliefs={})


def test_an_open_clause_is_said_to_be_one_and_not_a_reported_fact():
    generator, _ = _generate(_failing("q"))
    assert generator.undecided()["go"] == {"pre (done ?x)": FAILED_TOGETHER,
                                           "pre (p ?x)": FAILED_TOGETHER,
                                           "pre (q ?x)": NOT_TRIED, "pre (here ?x)": NOT_TRIED,
                                           "eff *": NEVER_SUCCEEDED}
    assert FAILED_TOGETHER not in PROVEN_UNDECIDABLE


# set-both makes (p o) and (q o) true together, and nothing makes them false.
TOGETHER = """
(define (domain together) (:requirements :strips)
  (:predicates (p ?x) (q ?x) (done ?x) (here ?x))
  (:action go :parameters (?x) :precondition (p ?x) :effect (done ?x))
  (:action set-both :parameters (?x) :precondition (here ?x) :effect (and (p ?x) (q ?x))))
"""


@pytest.mark.parametrize("together", [True, False])
def test_a_clause_whose_options_agree_wherever_the_action_can_apply_is_proven_undecidable(
        together):
    text = TOGETHER if together else DOMAIN
    domain = parse_domain(text)
    task = parse_task(TASK.replace("switches", domain.name), domain)
    skeleton = domain.skeleton()
    view = LearnerView(skeleton=skeleton, task=task, index=GroundingIndex.build(skeleton, task),
                       hypothesis=skeleton.semantics, beliefs={})
    generator = SettlingGenerator(skeleton, task, errors="none")
    setting = (Transition(GroundAction("set-both", ("o",)),
                          added={Atom("p", ("o",)), Atom("q", ("o",))}),) if together else (
        _setting("p"), _setting("q"))
    failure = Feedback(plan=(GO,), reasons="none", failure=ActionFailure(0, GO, ()))
    success = Feedback(plan=(*(t.action for t in setting), GO),
                       transitions=(*setting, Transition(GO, added={Atom("done", ("o",))})),
                       effects_complete=True)
    for feedback in (failure, success):
        generator.generate(feedback, view)
    book = generator.books["go"]
    clause = frozenset(map(lit, ("(p ?x)", "(q ?x)")))
    assert book.pre_ruled_out == {lit("(done ?x)")}
    assert [options - book.pre_ruled_out for options in book.pre_pending] == [clause]
    undecided = generator.undecided()["go"]
    if together:
        # Wherever go can apply, (p o) and (q o) are both true: no execution tells them apart.
        assert undecided == {"pre (p ?x)": INDISTINGUISHABLE, "pre (q ?x)": INDISTINGUISHABLE,
                             "pre (here ?x)": NEVER_FALSIFIABLE}
    else:
        # set-p alone makes (p o) true without (q o): a success of go there would tell.
        assert undecided == {"pre (p ?x)": FAILED_TOGETHER, "pre (q ?x)": FAILED_TOGETHER,
                             "pre (here ?x)": NEVER_FALSIFIABLE}


def test_without_every_reason_the_learned_domain_keeps_what_held_before_every_success():
    # (p o), (q o) and (here o) held before the one success; (done ?x) did not.
    kept = set(map(lit, ("(p ?x)", "(q ?x)", "(here ?x)")))
    _, memory = _generate(_succeeding("p", "q"), errors="none")
    assert memory.final()["go"].preconditions == kept
    assert memory.final()["set-p"].preconditions == {lit("(here ?x)")}
    # An action that never succeeded keeps its confirmed preconditions, and one candidate
    # of each clause (here (p ?x) or (done ?x)).
    _, memory = _generate(_failing("q"), errors="none")
    chosen = memory.final()["go"].preconditions
    assert len(chosen) == 1 and chosen <= {lit("(p ?x)"), lit("(done ?x)")}
    # With every reason, open candidates are not kept.
    _, memory = _generate(_succeeding("p", "q"))
    assert memory.final()["go"].preconditions == set()


def test_a_failure_where_a_confirmed_precondition_was_false_adds_no_clause():
    book, _ = _run(_succeeding("p", "q"), _failing("q"), _failing())
    assert book.pre_confirmed == {lit("(p ?x)")} and book.pre_pending == []


@pytest.mark.parametrize("reasons,ruled_out", [("all", {"(q ?x)", "(done ?x)"}),
                                               ("first", set())])
def test_only_a_report_of_every_reason_rules_out_the_unreported(reasons, ruled_out):
    book, _ = _run(_failing(reported=("(p o)",), reasons=reasons))
    assert book.pre_confirmed == {lit("(p ?x)")}
    assert book.pre_ruled_out == set(map(lit, ruled_out))
    assert book.pre_pending == []


def test_the_loop_passes_on_no_more_reasons_than_the_mode_gives():
    failure = ActionFailure(0, GO, (lit("(p o)"), lit("(q o)")))
    feedback = Feedback(plan=(GO,), failure=failure)
    assert feedback.with_reasons("all") is feedback
    first = feedback.with_reasons("first")
    assert (first.failure.unsatisfied, first.reasons) == ((lit("(p o)"),), "first")
    none = feedback.with_reasons("none")
    assert (none.failure.unsatisfied, none.reasons) == ((), "none")
    assert none.with_reasons("all") is none  # what is withheld is not made up
    success = Feedback(plan=(SET_P,), transitions=(_setting("p"),))
    assert success.with_reasons("none") is success


def test_an_unknown_mode_and_a_generator_that_needs_reasons_are_refused(reference):
    with pytest.raises(ConfigError, match="errors must be one of all, first, none"):
        LearnConfig(errors="some")
    folder = reference("grippers")
    config = named_config("paper-random").evolve(errors="none")
    with pytest.raises(ConfigError, match=re.escape("learns only where failures say "
                                                    "errors=all|first; this run's errors "
                                                    "are 'none'")):
        Learner.create(config, folder.domain.skeleton(), folder.task(1),
                       true_domain=folder.domain)


def test_the_mode_is_given_on_the_command_line_and_recorded(reference, tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["learn", str(reference("grippers").path), "--errors", "first", "--quiet",
                 "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["errors"] == "first" and code == summary["exit_code"]
    for line in (out / "log.jsonl").read_text().splitlines():
        for execution in json.loads(line)["executions"]:
            if execution["failure"] is not None:
                assert len(execution["failure"]["unsatisfied"]) <= 1


def test_with_one_reason_and_resets_storage_reaches_the_goal_with_what_is_left_proven(
        reference, tmp_path):
    # The paper's setting: one unsatisfied precondition named, a reset after each failure.
    # What is left open is implied by the confirmed preconditions, where a failure may name
    # one of those instead; and the schedule's program stays within its bound of variables
    # (unbounded, one of 146,000 took HiGHS 87 s, and the run 45 steps).
    from psalm_core.components import BuildContext
    from psalm_plugins.explore.sampler import build_explore

    folder = reference("storage")
    task = folder.task(PAPER_TRAINING_TASK["storage"])
    context = BuildContext(skeleton=folder.domain.skeleton(), task=task, resets="always",
                           errors="first")
    assert build_explore(context).schedule_columns == 20_000
    config = named_config("explore").evolve(errors="first", resets="always")
    learner = Learner.create(config, folder.domain.skeleton(), task, true_domain=folder.domain,
                             run_dir=tmp_path / "run")
    summary = learner.run()
    assert (summary.stop_reason, summary.recall, summary.executed_steps) == ("goal_reached",
                                                                            1.0, 43)
    reasons = {reason for items in summary.undecided.values() for reason in items.values()}
    assert IMPLIED_ONE_REASON in reasons and reasons <= PROVEN_UNDECIDABLE
    assert not any(summary.time_limits_hit.values())


def test_with_resets_and_no_reasons_the_odds_of_a_probe_read_its_clauses(reference, tmp_path):
    # A failure costs its whole execution with resets: there a probe whose success the clauses
    # make unlikely waits (termes is learned so, where its 300 iterations ran out before).
    from psalm_core.components import BuildContext
    from psalm_plugins.explore.sampler import build_explore

    folder = reference("grippers")
    task = folder.task(PAPER_TRAINING_TASK["grippers"])

    def built(errors: str, resets: str, **params):
        return build_explore(BuildContext(skeleton=folder.domain.skeleton(), task=task,
                                          resets=resets, errors=errors), **params)

    assert built("none", "always").clause_odds
    assert not built("none", "never").clause_odds and not built("first", "always").clause_odds
    assert not built("none", "always", clause_odds=False).clause_odds
    config = named_config("explore").evolve(errors="none", resets="always")
    learner = Learner.create(config, folder.domain.skeleton(), task, true_domain=folder.domain,
                             run_dir=tmp_path / "run")
    summary = learner.run()
    assert (summary.stop_reason, summary.recall, summary.precision) == ("goal_reached", 1.0,
                                                                          1.0)
    assert summary.executed_steps == 20 and summary.undecided == {}
