"""Environments that do not reset (resets "never"): each plan goes on from where the last one
left the world, and the learner plans from there."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from psalm_core.cli import main
from psalm_core.components import BuildContext, LearnerView
from psalm_core.config import ComponentSpec, named_config
from psalm_core.errors import ConfigError
from psalm_core.grounding import GroundingIndex
from psalm_core.loop import Learner
from psalm_core.metrics import NEVER_FALSIFIABLE, NOT_TRIED
from psalm_core.pddl_io import parse_domain, parse_task
from psalm_core.problems import open_domain
from psalm_core.registry import default_registry
from psalm_core.stopping import STOP_RULES
from psalm_core.types import ActionFailure, Atom, Feedback, GroundAction, Literal, Transition
from psalm_plugins.report.writer import render_report
from psalm_plugins.settled import SettlingGenerator


def _environment(folder, name: str, resets: str):
    _, registry = default_registry()
    task = folder.task(1)
    context = BuildContext(skeleton=folder.domain.skeleton(), task=task,
                           true_domain=folder.domain, registry=registry, resets=resets)
    return context.build("environment", name), task


@pytest.mark.parametrize("name", ["simulator", "val"])
def test_an_environment_that_never_resets_goes_on_from_where_it_is(reference, name):
    folder = reference("grippers")
    online, task = _environment(folder, name, "never")
    resetting, _ = _environment(folder, name, "always")
    pick = GroundAction("pick", ("robot1", "ball1", "room1", "lgripper1"))
    move = GroundAction("move", ("robot1", "room1", "room2"))
    first = online.execute((pick, move))
    assert first.failure is None and first.start == task.init
    after = first.states(task.init)[-1]
    assert online.state() == after != task.init
    # The same pick again fails where the ball is held and the robot is elsewhere; the world
    # stays as it was before the failing action.
    second = online.execute((pick,))
    assert second.failure is not None and second.start == after
    assert online.state() == after
    # An environment that resets starts every plan from the initial state.
    assert resetting.execute((pick, move)).start is None
    assert resetting.execute((pick,)).failure is None and resetting.state() == task.init


@pytest.mark.parametrize("name,steps", [("blocksworld", 25), ("grippers", 21)])
def test_online_without_reasons_learns_exactly(reference, tmp_path, name, steps):
    folder = reference(name)
    config = named_config("explore").evolve(errors="none", resets="never")
    learner = Learner.create(config, folder.domain.skeleton(), folder.task(2),
                             true_domain=folder.domain, run_dir=tmp_path / "run")
    summary = learner.run()
    assert (summary.recall, summary.precision, summary.stop_reason) == (1.0, 1.0,
                                                                          "goal_reached")
    assert summary.resets == 0 and summary.undecided == {}
    assert summary.executed_steps == steps
    saved = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert (saved["errors"], saved["reset_mode"], saved["resets"]) == ("none", "never", 0)


@pytest.mark.parametrize("distinct", [True, False])
def test_online_a_success_that_binds_two_parameters_to_one_object_is_not_sought(
        llmp, tmp_path, distinct):
    # blocks-3op's (move-t-to-b b2 b2) succeeds and stacks b2 on itself: no action can move it
    # again. Tried as a probe that may succeed, it left the world with one movable block.
    # Task 3 is the first with an object for each parameter.
    folder = open_domain(llmp.parent / "ipc-dev" / "blocks-3op")
    sampler = ComponentSpec("explore", {"distinct_objects": distinct})
    config = named_config("explore").evolve(errors="none", resets="never", sampler=sampler)
    learner = Learner.create(config, folder.domain.skeleton(), folder.task(3),
                             true_domain=folder.domain, run_dir=tmp_path / "run")
    summary = learner.run()
    if distinct:
        # Once nothing else is left such groundings are tried too, and one stacks b2 then.
        assert (summary.stop_reason, summary.recall, summary.executed_steps) == (
            "goal_reached", 1.0, 22)
    else:
        assert summary.stop_reason == "undecided_left" and summary.recall < 0.9
        stacked_on_itself = [atom for atom in learner.state.components.environment.state()
                             if atom.predicate == "on" and len(set(atom.args)) == 1]
        assert len(stacked_on_itself) == 2


def test_a_clause_cover_counts_the_preconditions_that_explain_every_failure():
    from psalm_plugins.explore.sampler import _greedy_cover

    assert _greedy_cover([]) == 0
    assert _greedy_cover([0b011, 0b110, 0b010]) == 1  # option 1 is in every clause
    assert _greedy_cover([0b001, 0b010]) == 2
    assert _greedy_cover([0b0011, 0b0110, 0b1100]) == 2
    assert _greedy_cover([0b001, 0b000]) == 3  # a clause with no option left: no cover


@pytest.mark.parametrize("parsimony,steps", [(0.0, 32), (0.25, 25)])
def test_clause_parsimony_spares_blocksworld_steps_online_without_reasons(
        reference, tmp_path, parsimony, steps):
    # Before any success, each failure of stack is a clause that (holding ?x) explains: a
    # probe whose success needs more preconditions than that to explain them is not taken
    # for one likely to succeed.
    folder = reference("blocksworld")
    sampler = ComponentSpec("explore", {"clause_parsimony": parsimony})
    config = named_config("explore").evolve(errors="none", resets="never", sampler=sampler)
    learner = Learner.create(config, folder.domain.skeleton(), folder.task(2),
                             true_domain=folder.domain, run_dir=tmp_path / "run")
    summary = learner.run()
    assert (summary.recall, summary.precision, summary.stop_reason) == (1.0, 1.0,
                                                                          "goal_reached")
    assert summary.executed_steps == steps


@pytest.mark.parametrize("task,steps", [(1, 30), (2, 25)])
def test_clause_odds_learn_blocksworld_online_without_reasons(reference, tmp_path, task, steps):
    # With them, a probe that falsifies most of a clause a failure left is seldom taken for one
    # likely to succeed. Without them task 1 takes 24 steps, task 2 25.
    folder = reference("blocksworld")
    sampler = ComponentSpec("explore", {"clause_odds": True})
    config = named_config("explore").evolve(errors="none", resets="never", sampler=sampler)
    learner = Learner.create(config, folder.domain.skeleton(), folder.task(task),
                             true_domain=folder.domain, run_dir=tmp_path / "run")
    summary = learner.run()
    assert (summary.recall, summary.precision, summary.stop_reason) == (1.0, 1.0,
                                                                          "goal_reached")
    assert summary.executed_steps == steps


def test_copies_in_other_action_orders_learn_the_same_domain(reference, tmp_path,
                                                              olam_side_by_side):
    # OLAM breaks first-state ties by the reverse of the actions' names, psalm by their declared
    # order: the copies rename each action after its place, so that both orders follow it.
    folder = reference("blocksworld")
    text = (folder.path / "domain.pddl").read_text()
    commented = text.replace("(:action stack", "; (:action fake)\n(:action stack")
    copy = parse_domain(olam_side_by_side.reordered(commented, (3, 2, 1, 0)))
    assert [a.name for a in copy.actions] == ["a-unstack", "b-stack", "c-putdown", "d-pickup"]
    for action in copy.actions:
        assert action.semantics == folder.domain.action(action.name[2:]).semantics
    assert olam_side_by_side.tie_orders(4, 6) == [
        (0, 1, 2, 3), (3, 2, 1, 0), (2, 0, 3, 1), (1, 3, 0, 2), (2, 1, 0, 3), (3, 0, 1, 2)]
    assert len(set(olam_side_by_side.tie_orders(4, 100))) == 24
    names = [olam_side_by_side._prefix(place, 30) for place in range(30)]
    assert names[:2] == ["aa", "ab"] and names == sorted(names) and len(set(names)) == 30
    # Task p01 online without reasons: 24 steps in the declared order (pickup first), 20 with
    # unstack first, the one action that can run in its first state; the same domain learned.
    copies = dict(olam_side_by_side.ordered_copies(folder, 24, tmp_path))
    path = copies["unstack stack putdown pickup"]
    ordered = open_domain(path)
    assert [t.name for t in ordered.task_files] == [t.name for t in folder.task_files]
    config = named_config("explore").evolve(errors="none", resets="never")
    learner = Learner.create(config, ordered.domain.skeleton(), ordered.task(1),
                             true_domain=ordered.domain, run_dir=tmp_path / "run")
    summary = learner.run()
    assert (summary.executed_steps, summary.recall, summary.precision, summary.stop_reason) == (
        20, 1.0, 1.0, "goal_reached")


def test_the_reasonless_bound_counts_one_failure_per_decidable_precondition(reference,
                                                                            lower_bound):
    # Blocksworld p01: 22 reachable states, and each of the nine true preconditions is false
    # alone somewhere, with every other candidate false there ruled out by a success.
    folder = reference("blocksworld")
    found = lower_bound.reasonless_bound(folder.domain, folder.task(1), 10_000)
    assert found["decidable_preconditions"] == {
        ("pickup", "(arm-empty)"), ("pickup", "(clear ?ob)"), ("pickup", "(on-table ?ob)"),
        ("putdown", "(holding ?ob)"), ("stack", "(clear ?underob)"),
        ("stack", "(holding ?ob)"), ("unstack", "(arm-empty)"), ("unstack", "(clear ?ob)"),
        ("unstack", "(on ?ob ?underob)")}
    assert (found["states"], found["shortest_plan"], found["online"], found["resets"]) == (
        22, 0, 13, 14)
    assert len(found["decidable_non_preconditions"]) == 17
    # Storage: lift's (available ?h) holds wherever its other preconditions do, and its
    # (connected ...) is mirrored: neither is ever the one false.
    folder = reference("storage")
    found = lower_bound.reasonless_bound(folder.domain, folder.task(folder.training_task),
                                         10_000)
    assert {p for a, p in found["decidable_preconditions"] if a == "lift"} == {
        "(at ?h ?a2)", "(on ?c ?a1)"}
    assert (found["states"], found["online"], found["resets"]) == (355, 16, 28)
    assert lower_bound.reasonless_bound(folder.domain, folder.task(folder.training_task),
                                        100) is None
    # Cut short, the first 100 states show less (one precondition fewer), and bound lower.
    first = lower_bound.reasonless_bound(folder.domain, folder.task(folder.training_task),
                                         100, partial=True)
    assert (first["complete"], first["states"], first["online"], first["resets"]) == (
        False, 100, 15, 21)
    assert first["decidable_preconditions"] < found["decidable_preconditions"]
    assert found["complete"]


def test_the_reasonless_bound_joins_the_groundings_it_looks_at(llmp, lower_bound):
    # The ground actions missing at most one unchanging true precondition initially, found
    # by joins, are those a full enumeration keeps.
    from psalm_core.grounding import binding, enumerate_ground_actions

    folder = open_domain(llmp.parent / "ipc-dev" / "driverlog")
    domain, task = folder.domain, folder.task(1)
    changing = {lit.atom.predicate for s in domain.actions for lit in s.semantics.effects}
    init = frozenset(task.init)

    def missing(action) -> int:
        schema = domain.action(action.name)
        bind = binding(schema, action)
        return sum(1 for lit in schema.semantics.preconditions
                   if lit.positive and lit.atom.predicate not in changing
                   and not lit.atom.is_equality and lit.substitute(bind).atom not in init)

    everything = list(enumerate_ground_actions(domain, task))
    kept = [action for action in everything if missing(action) <= 1]
    joined = lower_bound._missing_at_most_one(domain, task, changing, 10_000)
    assert lower_bound._missing_at_most_one(domain, task, changing, 1_000) is None
    assert joined == kept
    assert (len(everything), len(joined)) == (21_296, 1_334)


def _learned_online_without_reasons(folder, tmp_path, lower_bound):
    """The summary, the learned domain and the lower bound of an online run without reasons
    on the training task, checked exact over the literals that can be decided there."""
    task = folder.task(folder.training_task)
    config = named_config("explore").evolve(errors="none", resets="never")
    learner = Learner.create(config, folder.domain.skeleton(), task, true_domain=folder.domain,
                             run_dir=tmp_path / "run")
    summary = learner.run()
    found = lower_bound.reasonless_bound(folder.domain, task, 10_000)
    learned = learner.state.components.memory.final()
    assert lower_bound.decidable_mismatches(found, learned, folder.domain.semantics) == []
    return summary, learned, found


@pytest.mark.long
def test_online_without_reasons_tyreworld_spends_its_one_inflate_where_it_rules_out_most(
        reference, tmp_path, lower_bound):
    # The one intact wheel is inflated once, and nothing makes it flat again. At even odds
    # the inflate was tried holding the wheel, the jack and the wrench, and (have ?x),
    # (have jack) and (have wrench) could never be ruled out after; with the odds read off
    # what is settled, it is tried with them put away.
    folder = reference("tyreworld")
    summary, learned, found = _learned_online_without_reasons(folder, tmp_path, lower_bound)
    assert set(map(str, learned["inflate"].preconditions)) == {
        "(have pump)", "(intact ?x)", "(not-inflated ?x)"}
    assert (summary.stop_reason, summary.executed_steps, found["online"]) == (
        "goal_reached", 153, 48)


def test_online_with_reasons_takes_fewer_steps_than_with_resets(reference, tmp_path):
    folder = reference("blocksworld")
    steps = {}
    for resets in ("always", "never"):
        out = tmp_path / resets
        assert main(["learn", str(folder.path), "--resets", resets, "--quiet", "--out",
                     str(out)]) == 0
        summary = json.loads((out / "summary.json").read_text())
        assert summary["recall"] == summary["precision"] == 1.0
        steps[resets] = summary["executed_steps"]
    assert steps == {"always": 20, "never": 17}


def test_learning_only_ends_once_nothing_is_left_to_try(reference, tmp_path):
    # Blocksworld p06 online without reasons: its beliefs are final at step 33; explore's own
    # rule then plans its way to the goal, learning only stops there, the planner never asked.
    folder = reference("blocksworld")
    ended = {}
    for rule in ("settled", "learned"):
        out = tmp_path / rule
        assert main(["learn", str(folder.path), "--task", "6", "--errors", "none", "--resets",
                     "never", "--stop-when", rule, "--quiet", "--out", str(out)]) == 0
        summary = json.loads((out / "summary.json").read_text())
        assert (summary["recall"], summary["precision"], summary["stop_when"]) == (1.0, 1.0,
                                                                                   rule)
        ended[rule] = (summary["executed_steps"], summary["stop_reason"], summary["success"],
                       summary["planner_calls"])
    assert ended == {"settled": (45, "goal_reached", True, 1),
                     "learned": (33, "model_learned", False, 0)}
    assert "model learned, goal not sought" in render_report(tmp_path / "learned")
    # The rule is the run's: a resumed run keeps it.
    assert main(["learn", "--resume", str(tmp_path / "learned"), "--stop-when", "settled",
                 "--quiet"]) == 1


@pytest.mark.parametrize("reason,goal,expected", [
    (NOT_TRIED, None, ("undecided_left", False)),
    (NEVER_FALSIFIABLE, (3, 1), ("model_learned", True)),
])
def test_learning_only_says_whether_all_left_open_is_proven(reason, goal, expected):
    rule = STOP_RULES["learned"]
    run = SimpleNamespace(success=False, stop_reason="", goal_seen_at=goal)
    left = {"stack": {"pre (clear ?ob)": reason}}
    assert rule.skip_planning(run, ["a proposal"], lambda: left)["reason"] == "exploring"
    assert run.stop_reason == ""
    assert rule.skip_planning(run, [], lambda: left)["status"] == "skipped"
    assert (run.stop_reason, run.success) == expected
    assert not rule.ends_at_goal


class _Forgetful:
    """An environment that cannot say which state it is in."""

    def execute(self, plan):
        raise AssertionError("never run")


def test_an_environment_that_cannot_say_its_state_cannot_run_online(reference):
    folder = reference("grippers")
    config = named_config("explore").evolve(resets="never", environment=_Forgetful())
    with pytest.raises(ConfigError, match="resets='never' needs an environment that goes on"):
        Learner.create(config, folder.domain.skeleton(), folder.task(1),
                       true_domain=folder.domain)


@pytest.mark.long
def test_online_without_reasons_learns_storage_exactly_over_what_can_be_decided(
        reference, tmp_path, lower_bound):
    folder = reference("storage")
    summary, learned, found = _learned_online_without_reasons(folder, tmp_path, lower_bound)
    assert (summary.executed_steps, found["online"]) == (39, 16)
    # Every literal left open is proven undecidable without reasons; the learned domain keeps
    # the ones that held before every success, (available ?h) for lift among them.
    assert summary.stop_reason == "goal_reached" and summary.recall == 1.0
    assert {"(available ?h)", "(in ?a1 ?p)", "(on ?c ?a1)"} <= set(
        map(str, learned["lift"].preconditions))


VASE = """
(define (domain vase)
  (:requirements :strips)
  (:predicates (whole ?x) (broken ?x) (filled ?x) (ready))
  (:action smash :parameters (?x) :precondition (whole ?x)
    :effect (and (broken ?x) (not (whole ?x))))
  (:action fill :parameters (?x) :precondition (and (whole ?x) (ready)) :effect (filled ?x))
  (:action prepare :parameters () :precondition (and) :effect (ready)))
"""


def test_a_world_explored_into_a_dead_end_stops_short_and_says_why(tmp_path):
    from psalm_core.metrics import EXIT_STOPPED_SHORT
    from psalm_core.pddl_io import parse_domain, parse_task

    domain = parse_domain(VASE)
    task = parse_task("(define (problem one) (:domain vase) (:objects v) (:init (whole v))"
                      " (:goal (filled v)))", domain)
    config = named_config("explore").evolve(resets="never")
    summary = Learner.create(config, domain.skeleton(), task, true_domain=domain,
                             run_dir=tmp_path / "run").run()
    # The first probe smashes the vase (nothing said it would); it can never be filled then.
    assert (summary.stop_reason, summary.success, summary.executed_steps) == (
        "nothing_to_settle", False, 4)
    assert summary.exit_code == EXIT_STOPPED_SHORT
    assert "does not reset" in summary.stop_detail and "(filled v)" in summary.stop_detail


# burn takes (p o) for good: once it has run, clear-q can never make (q o) false again.
BURNING = """
(define (domain burning) (:requirements :strips)
  (:predicates (p ?x) (q ?x) (done ?x))
  (:action set-q :parameters (?x) :precondition (p ?x) :effect (q ?x))
  (:action clear-q :parameters (?x) :precondition (p ?x) :effect (not (q ?x)))
  (:action burn :parameters (?x) :precondition (p ?x) :effect (not (p ?x)))
  (:action go :parameters (?x) :precondition (p ?x) :effect (done ?x)))
"""


@pytest.mark.parametrize("resets", ["always", "never"])
def test_what_is_left_to_learn_is_read_from_where_the_world_is(resets):
    domain = parse_domain(BURNING)
    task = parse_task("(define (problem b1) (:domain burning) (:objects o) (:init (p o))"
                      " (:goal (done o)))", domain)
    skeleton = domain.skeleton()
    q, p, done = (Atom(name, ("o",)) for name in ("q", "p", "done"))
    steps = (("set-q", {q}, set()), ("clear-q", set(), {q}), ("set-q", {q}, set()),
             ("go", {done}, set()), ("burn", set(), {p}))
    transitions = tuple(Transition(GroundAction(name, ("o",)), added=added, deleted=deleted)
                        for name, added, deleted in steps)
    # clear-q then fails on (p o): that precondition is confirmed.
    clear = GroundAction("clear-q", ("o",))
    feedback = Feedback(plan=(*(t.action for t in transitions), clear),
                        transitions=transitions, effects_complete=True,
                        failure=ActionFailure(len(transitions), clear, (Literal(p, True),)))
    generator = SettlingGenerator(skeleton, task, resets=resets)
    view = LearnerView(skeleton=skeleton, task=task, index=GroundingIndex.build(skeleton, task),
                       hypothesis=skeleton.semantics, beliefs={})
    generator.generate(feedback, view)
    assert generator.books["clear-q"].pre_confirmed == {Literal(Atom("p", ("?x",)), True)}
    # go ran where (q o) held. From the initial state clear-q can make it false where go may
    # apply; online, burn has left the world where clear-q never runs again.
    reason = generator.undecided()["go"]["pre (q ?x)"]
    assert reason == (NOT_TRIED if resets == "always" else NEVER_FALSIFIABLE)


@pytest.mark.parametrize("limit, proof, planned", [(1_000_000_000, False, 8), (0, False, 0),
                                                   (1_000_000_000, True, 0)])
def test_a_probe_task_with_more_groundings_than_allowed_is_not_planned_for(
        llmp, tmp_path, monkeypatch, limit, proof, planned):
    from psalm_plugins.fast_downward import FastDownwardPlanner

    probes = []
    plan = FastDownwardPlanner.plan

    def counting(self, domain, task, time_limit=None):
        if any(p.name.startswith("psalm-probe-reached") for p in domain.predicates):
            probes.append(domain.name)
        return plan(self, domain, task, time_limit)

    monkeypatch.setattr(FastDownwardPlanner, "plan", counting)
    # Hanoi online without reasons: its search asks for planned probes (none is found) unless
    # it proves that what they would ask holds wherever the confirmed preconditions do.
    from psalm_plugins.explore.sampler import ExploreSampler
    if not proof:
        monkeypatch.setattr(ExploreSampler, "_prove_undecidable", lambda *args: False)
    folder = open_domain(llmp.parent / "ipc-dev" / "hanoi")
    sampler = ComponentSpec("explore", {"planned_groundings": limit})
    config = named_config("explore").evolve(errors="none", resets="never", sampler=sampler)
    summary = Learner.create(config, folder.domain.skeleton(), folder.task(1),
                             true_domain=folder.domain, run_dir=tmp_path / "run").run()
    assert summary.stop_reason == "goal_reached" and summary.recall == 1.0
    assert summary.executed_steps == 6
    # Its probe tasks are small: planned for by default, never with 0, and not at all where
    # the proof shows they would ask for what no execution can decide.
    assert len(probes) == planned
