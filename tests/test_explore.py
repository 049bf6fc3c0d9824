"""End to end: the ``explore`` configuration learns blocksworld, grippers and storage exactly
from the reference training tasks, on the simulator, with the real Fast Downward."""

from __future__ import annotations

import json
import random

import attrs
import pytest

from psalm_core.components import LearnerView
from psalm_core.config import ComponentSpec, LearnConfig, named_config
from psalm_core.errors import ConfigError
from psalm_core.grounding import GroundingIndex
from psalm_core.hookspecs import hookimpl
from psalm_core.loop import Learner
from psalm_core.metrics import IMPLIED, NEVER_FALSIFIABLE
from psalm_core.problems import PAPER_TRAINING_TASK
from psalm_core.registry import Registry, get_plugin_manager
from psalm_core.testing import actions
from psalm_core.types import Feedback, GroundAction, Trajectory, Transition
from psalm_plugins.explore import ExploreSampler
from psalm_plugins.settled import SettledMemory, SettlingGenerator

# NES is deterministic per seed: 20, 15 and 20 on seeds 0-2 (`psalm bench explore`), with one
# step of room; storage took 24 before the end of a run was planned as a whole (the
# schedule). None of these domains declares :negative-preconditions, so explore-lean (which
# only changes how negative candidates are probed) gives the same; with negatives allowed
# (``allowing_negatives``), explore-lean needs 20, 17 and 28. The best published figures
# (blocksworld 20, grippers 11, storage 14) are printed by the benchmark beside them; the
# final plan alone is 6, 9 and 3.
NES_LIMIT = {"blocksworld": 21, "grippers": 16, "storage": 21}
# explore-lean proves what it leaves open over every reachable state; on grippers' training
# task that proof takes some 25 s, so the test learns grippers from task 1 (9 steps, with the
# same kind of literal left open) instead of task 2 (the 17 above).
LEAN_TASK = {**PAPER_TRAINING_TASK, "grippers": 1}
LEAN_NES_LIMIT = {"blocksworld": 21, "grippers": 10, "storage": 29}


def allowing_negatives(skeleton):
    """The skeleton as if its file declared :negative-preconditions."""
    return attrs.evolve(skeleton, requirements=(*skeleton.requirements,
                                                ":negative-preconditions"))


def learn(folder, domain, config, negatives=False, task=None):
    skeleton = folder.domain.skeleton()
    learner = Learner.create(config, allowing_negatives(skeleton) if negatives else skeleton,
                             folder.task(task or PAPER_TRAINING_TASK[domain]),
                             true_domain=folder.domain, domain_label=domain)
    return learner.run()


@pytest.mark.slow
@pytest.mark.parametrize("domain", sorted(NES_LIMIT))
@pytest.mark.parametrize("seed", [0, 1])
def test_explore_learns_the_domain_exactly(explore_run, domain, seed):
    summary, _ = explore_run(domain, seed)
    assert summary.success and summary.stop_reason == "goal_reached"
    assert summary.llm_calls == 0
    # Exact over what executions can decide: whatever is open must be proven undecidable.
    undecidable = {a: [k for k, reason in items.items() if reason != NEVER_FALSIFIABLE]
                   for a, items in summary.undecided.items()}
    assert not any(undecidable.values()), undecidable
    assert summary.recall == 1.0 and summary.precision == 1.0, (
        summary.missed_literals, summary.extra_literals)
    assert summary.executed_steps <= NES_LIMIT[domain]


def test_planning_the_end_as_a_whole_saves_steps_on_storage(reference, explore_run):
    """Once the effects of all actions but one are known, the rest of a storage run is one
    program: 20 steps against 24 probe by probe (``schedule_states=0``), with the goal met
    by an exploring execution, so no final plan is executed."""
    folder = reference("storage")
    greedy = named_config("explore").evolve(
        sampler=ComponentSpec("explore", {"schedule_states": 0}))
    alone = learn(folder, "storage", greedy)
    planned, run_dir = explore_run("storage")
    assert alone.executed_steps == 24 and planned.executed_steps == 20
    assert planned.recall == planned.precision == 1.0 and not planned.undecided
    assert planned.planner_calls == 0 and planned.goal_seen_at is not None
    records = [json.loads(line) for line in (run_dir / "log.jsonl").read_text().splitlines()]
    assert all(e["source"] == "explore" for r in records for e in r["executions"])


@pytest.mark.slow
@pytest.mark.parametrize("domain", sorted(LEAN_NES_LIMIT))
def test_explore_lean_leaves_open_only_what_cannot_matter(reference, domain):
    summary = learn(reference(domain), domain, named_config("explore-lean"), negatives=True,
                    task=LEAN_TASK[domain])
    assert summary.success and summary.llm_calls == 0
    assert summary.recall == 1.0 and summary.precision == 1.0, (
        summary.missed_literals, summary.extra_literals)
    reasons = {reason for items in summary.undecided.values() for reason in items.values()}
    assert IMPLIED in reasons  # it did leave some open
    assert reasons <= {IMPLIED, NEVER_FALSIFIABLE}
    assert summary.executed_steps <= LEAN_NES_LIMIT[domain]


@pytest.mark.parametrize("name", ["explore", "explore-lean"])
def test_an_interrupted_explore_run_resumes_to_the_same_result(reference, explore_run,
                                                               tmp_path, name):
    folder = reference("blocksworld")
    task = folder.task(PAPER_TRAINING_TASK["blocksworld"])
    config = named_config(name)
    whole = explore_run("blocksworld")[0] if name == "explore" else Learner.create(
        config, folder.domain.skeleton(), task, true_domain=folder.domain).run()
    first = Learner.create(config.evolve(max_iterations=6), folder.domain.skeleton(), task,
                           true_domain=folder.domain, run_dir=tmp_path / "run")
    assert not first.run().success
    resumed = Learner.resume(tmp_path / "run", max_iterations=config.max_iterations).run()
    assert resumed.success
    assert (resumed.executed_steps, resumed.resets, resumed.recall, resumed.precision) == (
        whole.executed_steps, whole.resets, whole.recall, whole.precision)


def test_stop_rule_is_validated_and_reported(reference, tmp_path):
    with pytest.raises(ConfigError, match="stop_when"):
        LearnConfig(stop_when="never")
    folder = reference("grippers")
    config = named_config("explore")
    assert config.stop_when == "settled"
    learner = Learner.create(config, folder.domain.skeleton(), folder.task(2),
                             true_domain=folder.domain, run_dir=tmp_path / "run")
    summary = learner.run()
    assert summary.stop_when == "settled" and summary.success
    assert summary.stop_reason == "goal_reached"
    records = (tmp_path / "run" / "log.jsonl").read_text().splitlines()
    # While the sampler still proposes, the planner is not asked; once nothing is left to
    # try it plans, and the run ends in the iteration after (its plan might have taught
    # something), which finds nothing to try and the goal passed.
    assert '"status": "skipped"' in records[0]
    assert '"status": "solved"' in records[-2]
    last = json.loads(records[-2])["executions"][-1]
    assert last["source"] == "planner" and last["goal_reached"]
    assert summary.goal_seen_at == [len(records) - 1, last["executed_steps"]]
    final = json.loads(records[-1])
    assert final["executions"] == [] and final["planner"]["reason"] == "goal already reached"


class _FirstThroughTheGoal:
    """A sampler plugin: its first trajectory drops storage's crate in the depot (the goal)
    and then fails; after that, ``explore`` proposes."""

    @hookimpl
    def psalm_register_trajectory_samplers(self, register):
        register("first-through-the-goal", lambda context, **params: _ThroughTheGoal())


@attrs.define
class _ThroughTheGoal:
    explore: ExploreSampler = attrs.Factory(ExploreSampler)
    first: bool = True

    def propose(self, view, rng, count):
        if self.first:
            self.first = False
            return [Trajectory(actions(
                "(go-out hoist0 depot48-1-2 loadarea)",
                "(lift hoist0 crate0 container-0-0 loadarea container0)",
                "(drop hoist0 crate0 depot48-1-2 loadarea depot48)",
                "(drop hoist0 crate0 depot48-1-2 loadarea depot48)"), source="scripted")]
        return self.explore.propose(view, rng, count)


def test_an_exploration_that_passes_the_goal_saves_the_final_plan(reference, tmp_path):
    """An execution that passes through the goal and fails later counts as reaching it: once
    exploration has nothing left to try, the run ends without executing a plan again."""
    folder = reference("storage")
    pm = get_plugin_manager(plugins=(_FirstThroughTheGoal(),))
    config = named_config("explore").evolve(sampler="first-through-the-goal")
    summary = Learner.create(config, folder.domain.skeleton(),
                             folder.task(PAPER_TRAINING_TASK["storage"]),
                             true_domain=folder.domain, run_dir=tmp_path / "run", pm=pm,
                             registry=Registry.from_plugin_manager(pm)).run()
    assert summary.success and summary.stop_reason == "goal_reached"
    records = [json.loads(line)
               for line in (tmp_path / "run" / "log.jsonl").read_text().splitlines()]
    first = records[0]["executions"][0]
    assert first["source"] == "scripted" and not first["goal_reached"]
    assert first["goal_seen_after"] == 3 and first["failure"]["step"] == 3
    assert summary.goal_seen_at == [1, 3]
    executions = [e for r in records for e in r["executions"]]
    assert all(e["source"] == "explore" for e in executions[1:])
    assert records[-1]["planner"] == {"status": "skipped", "reason": "goal already reached"}
    assert summary.planner_calls == 0
    assert sum(e["executed_steps"] for e in executions) == summary.executed_steps
    assert summary.recall == summary.precision == 1.0


def test_the_sampler_reads_typed_statuses_and_plain_beliefs_alike(reference):
    """The ``settled`` memory's beliefs carry typed statuses; another memory's plain belief
    values are read by the stated rule, and here they say the same, so the proposals agree."""
    folder = reference("blocksworld")
    skeleton = folder.domain.skeleton()
    task = folder.task(PAPER_TRAINING_TASK["blocksworld"])
    index = GroundingIndex.build(skeleton, task)
    memory, generator = SettledMemory(skeleton), SettlingGenerator(skeleton, task)
    unstack = GroundAction("unstack", ("b1", "b3"))
    after = folder.domain.semantics["unstack"]
    bind = dict(zip(skeleton.action("unstack").variables, unstack.args))
    transition = Transition(unstack,
                            added={x.atom.substitute(bind) for x in after.effects if x.positive},
                            deleted={x.atom.substitute(bind) for x in after.effects
                                     if not x.positive})
    view = LearnerView(skeleton=skeleton, task=task, index=index, hypothesis=memory.final(),
                       beliefs={})
    memory.update(generator.generate(Feedback(plan=(unstack,), transitions=(transition,),
                                              effects_complete=True), view))
    proposals = []
    for statuses in (memory.statuses(), None):
        sampler = ExploreSampler()
        proposals.append(sampler.propose(attrs.evolve(view, beliefs=memory.beliefs(),
                                                      statuses=statuses),
                                         random.Random(0), 1))
    assert proposals[0] and proposals[0] == proposals[1]


@pytest.mark.parametrize(("domain", "expected"), [("blocksworld", 11), ("storage", 8)])
def test_lower_bound_on_executed_steps(reference, explore_run, lower_bound, domain, expected):
    found = lower_bound.bound(reference(domain), max_states=10_000)
    # blocksworld: a 6-step plan; pickup and unstack can only miss (arm-empty) after a step.
    # storage: a 3-step plan; lift misses (available ?h) only while the hoist lifts a crate.
    assert found["bound"] == expected
    assert found["shortest_plan"] == {"blocksworld": 6, "storage": 3}[domain]
    assert found["failures"]["lift" if domain == "storage" else "pickup"] == \
        {"blocksworld": 2, "storage": 3}[domain]
    # What explore spends lies above the bound.
    summary, _ = explore_run(domain)
    assert summary.executed_steps >= found["bound"]


@attrs.define
class _Schedule:
    """A sampler that proposes the given executions, one per iteration, then nothing."""

    executions: list

    def propose(self, view, rng, count):
        if not self.executions:
            return []
        return [Trajectory(actions(*self.executions.pop(0)), source="scripted")]


@attrs.define
class _SchedulePlugin:
    executions: list

    @hookimpl
    def psalm_register_trajectory_samplers(self, register):
        register("schedule", lambda context, **params: _Schedule(list(self.executions)))


@pytest.mark.parametrize("domain", ["blocksworld", "storage"])
def test_the_oracle_schedule_settles_everything_in_its_steps(reference, lower_bound, domain):
    """The oracle schedule of ``benchmarks/lower_bound.py`` (a mixed integer program over the
    true domain's state graph) is a lower bound only if its model of what a step settles is
    the learner's: replayed through the real simulator and settling generator, it leaves
    nothing open, passes the goal, and costs the steps it claims."""
    folder = reference(domain)
    # Executions of at most 10 steps: the longest one needed has 8, and the program grows
    # fast with the bound (storage takes seconds at 14).
    schedule = lower_bound.schedule_bound(folder, max_states=2_000, longest=10)
    # blocksworld: a 6-step plan, one step more, then unstack again (the arm is full), beside
    # three failures from the initial state or one step from it. storage: four failures in
    # the initial state, and one execution that drops the crate in the depot (the goal), has
    # another hoist lift it and move, and fails to lift again while lifting.
    assert schedule["steps"] == 12 and schedule["settled"] == schedule["requirements"]
    assert [len(steps) for steps, _ in schedule["executions"]] == \
        {"blocksworld": [1, 1, 2, 8], "storage": [1, 1, 1, 1, 8]}[domain]
    assert all(failed for _, failed in schedule["executions"])
    plugin = _SchedulePlugin([steps for steps, _ in schedule["executions"]])
    pm = get_plugin_manager(plugins=(plugin,))
    summary = Learner.create(named_config("explore").evolve(sampler="schedule"),
                             folder.domain.skeleton(),
                             folder.task(PAPER_TRAINING_TASK[domain]),
                             true_domain=folder.domain, pm=pm,
                             registry=Registry.from_plugin_manager(pm)).run()
    assert summary.executed_steps == 12 and summary.planner_calls == 0
    assert summary.success and summary.stop_reason == "goal_reached"
    assert summary.recall == summary.precision == 1.0
    assert not summary.undecided
    # explore, not knowing the domain, needs more.
    assert NES_LIMIT[domain] - 1 > schedule["steps"]


def test_states_saved_before_a_field_existed_still_load(reference):
    # The run state is pickled after every iteration; a field added since (lean, the memory's
    # predictions) takes its default when an older state is loaded.
    from psalm_plugins.fast_downward import FastDownwardPlanner

    folder = reference("grippers")
    sampler = ExploreSampler(lean=True)
    state = sampler.__getstate__()
    del state["lean"]
    old = ExploreSampler.__new__(ExploreSampler)
    old.__setstate__(state)
    assert old.lean is False and old._model is None
    memory = SettledMemory(folder.domain.skeleton())
    state = memory.__getstate__()
    del state["hints"], state["hint_sources"]
    loaded = SettledMemory.__new__(SettledMemory)
    loaded.__setstate__(state)
    assert loaded.hints == {} and loaded.statuses().keys() == memory.statuses().keys()
    planner = FastDownwardPlanner()
    state = planner.__getstate__()
    del state["optimal_seconds"]
    restored = FastDownwardPlanner.__new__(FastDownwardPlanner)
    restored.__setstate__(state)
    assert restored.optimal_seconds == 0.0 and restored._options()[-1] == 0.0


def test_lean_settles_what_it_cannot_prove_implied(reference, monkeypatch):
    import psalm_core.reach as reach
    import psalm_plugins.explore.sampler as sampler

    folder = reference("blocksworld")
    lean = learn(folder, "blocksworld", named_config("explore-lean"), negatives=True)
    # A proof that never succeeds (as past its budget on a large task): lean then settles the
    # literals it had left open, and ends as exact as explore.
    for module in (reach, sampler):
        monkeypatch.setattr(module, "implied_by_confirmed", lambda *args, **kwargs: {})
    unproven = learn(folder, "blocksworld", named_config("explore-lean"), negatives=True)
    assert unproven.recall == 1.0 and not any(unproven.undecided.values())
    assert lean.executed_steps < unproven.executed_steps


def test_the_goal_is_seen_wherever_an_execution_passes_it():
    from psalm_core.loop import goal_seen_after
    from psalm_core.types import ActionFailure, Atom, Literal, Task

    task = Task("t", "d", init={Atom("at", ("a",))}, goal=(Literal(Atom("at", ("b",))),))
    go_b = Transition(GroundAction("go", ("a", "b")), added={Atom("at", ("b",))},
                      deleted={Atom("at", ("a",))})
    go_c = Transition(GroundAction("go", ("b", "c")), added={Atom("at", ("c",))},
                      deleted={Atom("at", ("b",))})
    stuck = ActionFailure(2, GroundAction("go", ("c", "d")), ())
    passed = Feedback(plan=(go_b.action, go_c.action, stuck.action),
                      transitions=(go_b, go_c), failure=stuck)
    assert goal_seen_after(passed, task) == 1
    assert goal_seen_after(attrs.evolve(passed, transitions=(go_b,), failure=None,
                                        goal_reached=True), task) == 1
    # Met after step 1, left after step 2 and met again at the end: the first time counts.
    back = Transition(GroundAction("go", ("c", "b")), added={Atom("at", ("b",))},
                      deleted={Atom("at", ("c",))})
    assert goal_seen_after(attrs.evolve(passed, transitions=(go_b, go_c, back), failure=None,
                                        goal_reached=True), task) == 1
    assert goal_seen_after(Feedback(plan=(go_b.action,), transitions=()), task) is None
    reached_at_start = attrs.evolve(task, goal=(Literal(Atom("at", ("a",))),))
    assert goal_seen_after(passed, reached_at_start) == 0


def test_an_ambiguous_effect_is_probed_only_where_a_grounding_tells_it_apart(reference):
    """tyreworld's ``fetch jack boot`` adds ``(have jack)``: ``(have ?x)`` or the constant
    ``(have jack)``? Fetching jack again cannot tell; fetching another object can, and only
    such a probe earns the bonus for learning effects."""
    from psalm_core.testing import actions
    from psalm_plugins.explore.sampler import _Model
    from psalm_plugins.simulator.environment import SimulatorEnvironment

    folder = reference("tyreworld")
    skeleton, task = folder.domain.skeleton(), folder.task(1)
    index = GroundingIndex.build(skeleton, task)
    memory, generator = SettledMemory(skeleton), SettlingGenerator(skeleton, task)
    environment = SimulatorEnvironment(folder.domain, task)
    view = LearnerView(skeleton=skeleton, task=task, index=index, hypothesis=memory.final(),
                       beliefs={})
    memory.update(generator.generate(
        environment.execute(actions("(open boot)", "(fetch jack boot)")), view))
    model = _Model(index)
    model.load(memory.statuses())
    fetch = model.schemas["fetch"]
    assert not fetch.known and fetch.ambiguous
    telling = {args: bool(fetch.ambiguous & fetch.unique(g))
               for g, args in ((g, fetch.args(g)) for g in range(fetch.count))
               if args[1] == "boot"}
    assert not telling[("jack", "boot")] and telling[("r1", "boot")]

    sampler = ExploreSampler(lean=True)
    for number in range(30):
        proposals = sampler.propose(attrs.evolve(view, statuses=memory.statuses(),
                                                 beliefs=memory.beliefs()),
                                    random.Random(number), 1)
        if not proposals or memory.statuses()["fetch"].effects_known:
            break
        memory.update(generator.generate(environment.execute(proposals[0].actions), view))
    assert memory.statuses()["fetch"].effects_known


def test_a_first_success_is_tried_where_its_effects_can_be_told_apart():
    """``(go r1 r1)`` would succeed but show nothing of ``(at ?from)`` against ``(at ?to)``;
    ``(go r1 r2)`` tells them apart."""
    from psalm_core.pddl_io import parse_domain, parse_task
    from psalm_core.types import ActionFailure, Atom, Literal

    domain = parse_domain("""
    (define (domain rooms) (:requirements :strips)
      (:predicates (at ?r))
      (:action go :parameters (?from ?to)
        :precondition (at ?from) :effect (and (not (at ?from)) (at ?to))))""")
    task = parse_task("(define (problem p) (:domain rooms) (:objects r1 r2 r3)"
                      " (:init (at r1)) (:goal (at r1)))", domain)
    skeleton = domain.skeleton()
    view = LearnerView(skeleton=skeleton, task=task, index=GroundingIndex.build(skeleton, task),
                       hypothesis=skeleton.semantics, beliefs={})
    memory, generator = SettledMemory(skeleton), SettlingGenerator(skeleton, task)
    failure = ActionFailure(0, GroundAction("go", ("r2", "r3")),
                            (Literal(Atom("at", ("r2",))),))
    memory.update(generator.generate(Feedback(plan=(failure.action,), failure=failure,
                                              effects_complete=True), view))
    assert not memory.table["go"].pre_open()
    proposals = ExploreSampler().propose(
        attrs.evolve(view, statuses=memory.statuses(), beliefs=memory.beliefs()),
        random.Random(0), 1)
    assert proposals[0].actions[0].args[:1] == ("r1",)
    assert proposals[0].actions[0].args[1] != "r1"


def test_between_equal_probes_the_one_that_meets_the_goal_is_taken(reference):
    """storage: dropping the crate in the depot or back where it came from teaches as much;
    the first meets the goal, and so spares the run its final plan."""
    from psalm_plugins.explore.sampler import ExploreSampler as Sampler
    from psalm_plugins.explore.sampler import _effect_lists, _Model

    folder = reference("storage")
    skeleton, task = folder.domain.skeleton(), folder.task(PAPER_TRAINING_TASK["storage"])
    model = _Model(GroundingIndex.build(skeleton, task))
    drop = model.schemas["drop"]
    to_depot = drop.index_of(("hoist0", "crate0", "depot48-1-2", "loadarea", "depot48"))
    back = drop.index_of(("hoist0", "crate0", "container-0-0", "loadarea",
                                  "container0"))
    state = model.init
    # Effects not known yet: it may meet the goal only where it can touch (in crate0 depot48).
    assert Sampler._completes_goal(model, drop, to_depot, state) == 0.5
    assert Sampler._completes_goal(model, drop, back, state) == 0.0
    drop.effects = _effect_lists(drop, folder.domain.action("drop").semantics.effects)
    assert Sampler._completes_goal(model, drop, to_depot, state) == 1.0
    assert Sampler._completes_goal(model, drop, back, state) == 0.0


@pytest.mark.parametrize("size", [7, 1300, 4117, 4118, 20_000])
def test_the_probe_sampler_draws_what_random_sample_draws(size):
    # Probe pools are cut down by psalm's own sampler, which keeps the draws (and so the
    # counters) of random.sample, in both of its ways of drawing.
    from psalm_plugins.explore.sampler import _sample

    population = sorted(random.Random(size).sample(range(10 * size), size))
    k = min(size - 1, 1200)
    for seed in range(3):
        ours, theirs = random.Random(seed), random.Random(seed)
        drawn = _sample(ours, population, k)
        assert drawn == theirs.sample(population, k)
        assert len(set(drawn)) == k and set(drawn) <= set(population)
        assert ours.getrandbits(64) == theirs.getrandbits(64)  # the stream goes on alike


def test_learned_odds_are_the_share_of_settled_candidates_that_are_no_precondition():
    from psalm_core.candidates import parse_literal
    from psalm_core.types import ActionStatuses, LiteralStatus
    from psalm_plugins.explore.sampler import _settled_odds

    confirmed, ruled_out, open_ = (LiteralStatus.CONFIRMED, LiteralStatus.RULED_OUT,
                                   LiteralStatus.OPEN)
    statuses = {
        "a": ActionStatuses({parse_literal("(p ?x)"): confirmed,
                             parse_literal("(q ?x)"): ruled_out,
                             parse_literal("(r ?x)"): open_}),
        "b": ActionStatuses({parse_literal(f"(s{i} ?y)"): ruled_out for i in range(5)},
                            ambiguous_preconditions=[{parse_literal("(t ?y)"),
                                                      parse_literal("(u ?y)")}]),
    }
    # 6 ruled out, 1 confirmed and 1 clause, one of each added: 7 / 10. Nothing settled: even.
    assert _settled_odds(statuses) == pytest.approx(7 / 10)
    assert _settled_odds({"a": ActionStatuses()}) == 0.5


@pytest.mark.parametrize("resets,errors,learned", [("never", "none", True),
                                                   ("never", "first", True),
                                                   ("never", "all", False),
                                                   ("always", "none", False)])
def test_learned_odds_are_on_by_default_online_without_every_reason(reference, resets, errors,
                                                                      learned):
    from psalm_core.components import BuildContext
    from psalm_plugins.explore.sampler import build_explore

    folder = reference("blocksworld")
    context = BuildContext(skeleton=folder.domain.skeleton(), task=folder.task(1),
                           resets=resets, errors=errors)
    assert build_explore(context).learned_odds is learned
    assert build_explore(context, learned_odds=False).learned_odds is False


def test_where_nothing_else_finds_a_probe_the_wider_search_looks_once_more(reference):
    # Barman with bounds so small that the wider search cannot reach a shaken shaker: the
    # run is stuck with actions that never succeeded, unless it looks once more, wider.
    folder = reference("barman")
    bounds = {"max_depth": 2, "max_states": 20, "deep_states": 40, "planned_probes": 0}

    def run(last_resort: int):
        config = named_config("explore").evolve(
            max_iterations=300,
            sampler=ComponentSpec("explore", {**bounds, "last_resort": last_resort}))
        return learn(folder, "barman", config)

    alone, wider = run(1), run(50)
    assert (alone.stop_reason, alone.executed_steps, round(alone.recall, 4)) == (
        "stuck", 80, 0.7938)
    assert wider.executed_steps == 86 and wider.recall > alone.recall
