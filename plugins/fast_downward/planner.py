"""Plan with the real Fast Downward, run from the ``up-fast-downward`` wheel as a subprocess.

When the full goal has no plan, the planner offers candidate partial trajectories: plans for
growing subsets of the goal. The paper's authors patched Fast Downward to log partial plans;
the stock binary cannot, so subsets of the goal are planned for instead.

No answer depends on how fast the machine is, unless a safety net fires: an optimal search is
bounded by the states it expands (Fast Downward's own counts), the subgoal calls are a fixed
sequence, and the Python reachability checks by the number of ground actions. Wall-clock
limits only keep a call from hanging; :meth:`FastDownwardPlanner.time_limits_hit` counts
each firing.
"""

from __future__ import annotations

import importlib.util
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from pathlib import Path

import attrs
import structlog
from attrs import field, frozen

from psalm_core import processes
from psalm_core.errors import BackendError, BackendUnavailableError, ConfigError
from psalm_core.grounding import simulate
from psalm_core.pddl_io import render_domain, render_task
from psalm_core.types import (
    Atom,
    Domain,
    GroundAction,
    Literal,
    PlanResult,
    Task,
    Trajectory,
    restore_state,
    saved_state,
)
from psalm_plugins.fast_downward.relaxed import (
    LiftedReachability,
    RelaxedAnalyser,
    RelaxedReachability,
    lifted_reachability,
)

log = structlog.get_logger(__name__)

PLANNER = "fast_downward"
DEFAULT_ALIAS = "lama-first"
OPTIMAL_SEARCH = "astar(lmcut())"

# Fast Downward's exit codes (driver/returncodes.py of the wheel).
_SOLVED = {0, 1, 2, 3}  # 1-3: an anytime search found a plan, then ran out of memory or time
_UNSOLVABLE = {10, 11, 12, 13}  # proven unsolvable, or incomplete search finished without plan
_OUT_OF_TIME = {21, 23}
_TIME_LIMIT_CODES = {2, 3, 21, 23, 24}  # a time limit stopped the search (1-3: after a plan)
_OUT_OF_MEMORY = {20, 22, 24}
_EXIT_MEANING = {
    30: "translator critical error", 31: "translator input error",
    32: "search critical error", 33: "search input error", 34: "search unsupported",
    35: "driver critical error", 36: "driver input error", 37: "driver unsupported",
}
# NOTE: a component killed by a signal makes the driver exit with 256 - signal. SIGXCPU is the
# soft CPU limit the driver sets itself; SIGKILL follows one second later at the hard limit.
_SIGXCPU_CODES = {-signal.SIGXCPU, 256 - signal.SIGXCPU}
_SIGKILL_CODES = {-signal.SIGKILL, 256 - signal.SIGKILL}

_MAY_HAVE_PLAN = _SOLVED | _OUT_OF_TIME | _OUT_OF_MEMORY | _SIGXCPU_CODES | _SIGKILL_CODES

_COST_LINE = re.compile(r";\s*cost\s*=\s*(\d+)")
# A* prints "[t=0.29s, 10808 KB] f = 21, 3793 evaluated, 2471 expanded, 1 reopened" when f or
# the best h changes, and "Expanded 74185 state(s)." at the end; counts only grow.
_EXPANDED = re.compile(rb"\b(\d+) expanded\b|\bExpanded (\d+) state\(s\)\.")
_POLL_SECONDS = 0.05
# The full goal's search gets what is left of the limit, but never less than this.
_MIN_CALL_SECONDS = 0.5
# The optimal search's safety net when it is bounded by expansions and optimal_seconds is 0.
OPTIMAL_SAFETY_SECONDS = 120.0


def find_driver() -> Path:
    """The ``fast-downward.py`` driver inside the installed ``up-fast-downward`` wheel.

    The package is located, not imported: its ``__init__`` imports unified-planning.
    """
    try:
        spec = importlib.util.find_spec("up_fast_downward")
    except (ImportError, ValueError) as exc:
        raise BackendUnavailableError(f"cannot locate up_fast_downward: {exc}") from exc
    if spec is None or not spec.submodule_search_locations:
        raise BackendUnavailableError(
            "Fast Downward is not installed: install the PyPI wheel up-fast-downward")
    driver = Path(next(iter(spec.submodule_search_locations))) / "downward" / "fast-downward.py"
    if not driver.is_file():
        raise BackendUnavailableError(f"the up-fast-downward wheel has no driver at {driver}")
    return driver


@frozen
class FdOutcome:
    """What one Fast Downward subprocess did."""

    status: str  # "solved", "unsolvable", "timeout", "error", "expansion_limit"
    plan: tuple[GroundAction, ...] | None = None
    cost: int | None = None
    returncode: int | None = None
    seconds: float = 0.0
    message: str = ""
    expanded: int | None = None  # when watched: the last count, or the first past the limit
    time_limit_hit: bool = False  # a time limit, Fast Downward's or the wall clock's, fired


def parse_plan(text: str) -> tuple[tuple[GroundAction, ...], int | None]:
    """Actions of a Fast Downward plan file and the cost its ``; cost = N`` line states."""
    actions = []
    cost = None
    for raw in text.splitlines():
        line = raw.strip()
        if not line:
            continue
        if line.startswith(";"):
            match = _COST_LINE.match(line)
            if match:
                cost = int(match.group(1))
            continue
        actions.append(GroundAction.parse(line))
    return tuple(actions), cost


def _tail(path: Path, lines: int = 20) -> str:
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ""
    return "\n".join(text.strip().splitlines()[-lines:])


class _ExpansionWatch:
    """The expansion count a growing Fast Downward output file shows: the latest, or the first
    past ``limit`` once there is one (the same on every run, however fast it is read)."""

    def __init__(self, path: Path, limit: int) -> None:
        self.path = path
        self.limit = limit
        self.offset = 0
        self.partial = b""
        self.expanded = 0

    def update(self, final: bool = False) -> int:
        if self.expanded > self.limit:
            return self.expanded
        with self.path.open("rb") as handle:
            handle.seek(self.offset)
            data = handle.read()
        self.offset += len(data)
        lines = (self.partial + data).split(b"\n")
        # A line still being written waits for its end, unless the process has ended.
        self.partial = b"" if final else lines.pop()
        for line in lines:
            for match in _EXPANDED.finditer(line):
                self.expanded = max(self.expanded, int(match.group(1) or match.group(2)))
                if self.expanded > self.limit:
                    return self.expanded
        return self.expanded


@attrs.define
class FastDownwardPlanner:
    """The ``fast_downward`` planner: Fast Downward on the hypothesised domain.

    :param alias: a Fast Downward alias (``--alias``); ``lama-first`` unless ``search`` is given.
    :param search: a search string passed with ``--search`` (the translator runs first).
    :param time_limit: seconds per :meth:`plan` call when the caller gives none. It bounds the
        answer for the full goal, the Python checks included; the optimal search and the
        subgoal calls have limits of their own.
    :param memory_limit: Fast Downward's ``--overall-memory-limit`` (MiB, or with a unit: "4G").
    :param candidates: how many candidate partial trajectories to return at most (paper: k=3).
    :param max_fd_calls: Fast Downward subprocesses per :meth:`plan` call, the full goal's
        included.
    :param candidate_time_limit: the safety net of each subgoal call, in seconds; by default
        the time limit shared out over ``max_fd_calls``, at least 2 s. A call that hits it
        counts as not reaching its subgoal.
    :param memo_size: entries of the in-process memo of solved and unsolvable results.
    :param optimal_expansions: when positive, an optimal search (A* with LM-cut) runs on the
        full goal first, and its answer, a shortest plan or a proof that there is none, is
        taken if and only if it finishes having expanded at most this many states (Fast
        Downward is stopped as soon as its progress shows more); otherwise the configured
        search runs with the time limit. On small tasks the plan executed is then a shortest
        one, whatever the machine's load. This search comes on top of the time limit.
    :param optimal_seconds: the optimal search's wall-clock limit. With
        ``optimal_expansions`` it is only a safety net (``OPTIMAL_SAFETY_SECONDS`` when 0),
        counted when it fires; alone, when positive, it decides: A* gets this many seconds
        and the configured search runs if it finds nothing in time, so which search answers
        depends on the machine's speed.
    :param relaxed_ground_limit: the most ground actions (products of the parameters'
        domains, over schemas with effects) the Python reachability check enumerates; above
        it only the lifted check runs before Fast Downward.
    :param driver: path of ``fast-downward.py``; the wheel's own by default.
    """

    alias: str | None = None
    search: str | None = None
    time_limit: float = 30.0
    memory_limit: int | str | None = None
    candidates: int = 3
    max_fd_calls: int = 8
    candidate_time_limit: float | None = None
    memo_size: int = 512
    optimal_expansions: int = 0
    optimal_seconds: float = 0.0
    relaxed_ground_limit: int = 200_000
    driver: str | None = None
    fd_calls: int = field(default=0, init=False)
    memo_hits: int = field(default=0, init=False)
    relaxed_skipped: int = field(default=0, init=False)  # tasks too large to ground in Python
    _limits_hit: dict = field(factory=dict, init=False, repr=False)
    _memo: OrderedDict = field(factory=OrderedDict, init=False, repr=False)
    _relaxed: RelaxedAnalyser = field(
        default=attrs.Factory(lambda self: RelaxedAnalyser(ground_limit=self.relaxed_ground_limit),
                              takes_self=True),
        init=False, repr=False)

    def __attrs_post_init__(self) -> None:
        if self.alias is not None and self.search is not None:
            raise ConfigError("planner fast_downward takes either 'alias' or 'search', not both")
        if not self.time_limit > 0:
            raise ConfigError(f"planner fast_downward: time_limit must be positive, "
                              f"got {self.time_limit!r}")
        for name in ("candidates", "memo_size", "optimal_expansions", "relaxed_ground_limit"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise ConfigError(f"planner fast_downward: {name} must be an integer >= 0, "
                                  f"got {value!r}")
        if self.candidate_time_limit is not None and not self.candidate_time_limit > 0:
            raise ConfigError(f"planner fast_downward: candidate_time_limit must be positive, "
                              f"got {self.candidate_time_limit!r}")
        if not isinstance(self.optimal_seconds, (int, float)) or self.optimal_seconds < 0:
            raise ConfigError(f"planner fast_downward: optimal_seconds must be a number >= 0, "
                              f"got {self.optimal_seconds!r}")
        if not isinstance(self.max_fd_calls, int) or self.max_fd_calls < 1:
            raise ConfigError(f"planner fast_downward: max_fd_calls must be an integer >= 1, "
                              f"got {self.max_fd_calls!r}")

    # ------------------------------------------------------------------ public

    def plan(self, domain: Domain, task: Task, time_limit: float | None = None) -> PlanResult:
        """Plan for ``task`` on ``domain``; candidates for goal subsets when no plan is found.

        ``time_limit`` bounds the answer for the full goal, the Python checks included; with
        ``optimal_expansions`` the optimal search comes first, and with ``candidates`` the
        subgoal calls after, each under its own safety net.

        Raises :class:`BackendError` when Fast Downward fails (bad input, crash) and
        :class:`BackendUnavailableError` when it is not installed.
        """
        limit = self.time_limit if time_limit is None else float(time_limit)
        if not limit > 0:
            raise ConfigError(f"planner fast_downward: time limit must be positive, got {limit!r}")
        start = time.perf_counter()
        domain_text = render_domain(domain)
        task_text = render_task(task, domain)
        key = (domain_text, task_text, self._options(), limit)
        cached = self._memo.get(key)
        if cached is not None:
            self._memo.move_to_end(key)
            self.memo_hits += 1
            result = attrs.evolve(cached, seconds=time.perf_counter() - start)
            log.debug("plan_memo_hit", planner=PLANNER, status=result.status)
            return result
        result, deterministic = self._plan(domain, task, domain_text, task_text, limit, start)
        if deterministic and result.status in ("solved", "unsolvable") and self.memo_size:
            self._memo[key] = result
            while len(self._memo) > self.memo_size:
                self._memo.popitem(last=False)
        if result.solved:
            log.info("plan_found", planner=PLANNER, length=len(result.plan),
                     seconds=round(result.seconds, 3))
        else:
            log.info("plan_not_found", planner=PLANNER, status=result.status,
                     candidates=len(result.candidates), seconds=round(result.seconds, 3))
        return result

    def command(self, plan_file: str | Path, domain_file: str | Path, problem_file: str | Path,
                time_limit: float, search: str | None = None) -> list[str]:
        """The Fast Downward command line for one call (``search`` overrides the configured
        alias or search)."""
        # NOTE: the driver rounds the time left for each component *down* to whole seconds, so
        # --overall-time-limit 1 leaves the translator 0 s and it dies of SIGXCPU at once.
        # Fast Downward gets at least 2 s; the subprocess timeout enforces the real limit.
        fd_limit = max(2, math.ceil(time_limit))
        cmd = [sys.executable, str(self._driver()), "--overall-time-limit", f"{fd_limit}s"]
        if self.memory_limit is not None:
            cmd += ["--overall-memory-limit", str(self.memory_limit)]
        cmd += ["--plan-file", str(plan_file)]
        search = search or self.search
        if search is None:
            cmd += ["--alias", self.alias or DEFAULT_ALIAS]
        cmd += [str(domain_file), str(problem_file)]
        if search is not None:
            cmd += ["--search", search]
        return cmd

    def run_fd(self, domain_text: str, task_text: str, time_limit: float,
               search: str | None = None, max_expansions: int | None = None) -> FdOutcome:
        """Run Fast Downward once on rendered PDDL.

        Fast Downward's own limit is ``time_limit`` CPU seconds (at least 2); the subprocess is
        killed, with its children, if it is still running a second (plus 5%) after that. With
        ``max_expansions``, its output is watched and it is killed as soon as it shows more
        expansions than that, and an answer it gives after more is refused: the status is
        then ``expansion_limit``, decided by Fast Downward's counts alone.
        """
        try:
            work = processes.scratch_folder("fd")
        except OSError as exc:
            raise BackendError(f"cannot create a folder for Fast Downward's files: "
                               f"{exc}") from exc
        try:
            return self._run_fd(work, domain_text, task_text, time_limit, search,
                                max_expansions)
        finally:
            shutil.rmtree(work, ignore_errors=True)

    def _run_fd(self, work: Path, domain_text: str, task_text: str, time_limit: float,
                search: str | None, max_expansions: int | None) -> FdOutcome:
        domain_file, problem_file = work / "domain.pddl", work / "problem.pddl"
        plan_file, out_file, err_file = work / "plan", work / "stdout", work / "stderr"
        domain_file.write_text(domain_text, encoding="utf-8")
        problem_file.write_text(task_text, encoding="utf-8")
        cmd = self.command(plan_file, domain_file, problem_file, time_limit, search)
        # NOTE: the translator iterates over sets of strings; a fixed hash seed keeps its
        # output, and so the plan, the same from run to run (the memo relies on that).
        env = {**os.environ, "PYTHONHASHSEED": "0"}
        wall_limit = time_limit + 1.0 + 0.05 * time_limit
        watch = None if max_expansions is None else _ExpansionWatch(out_file, max_expansions)
        self.fd_calls += 1
        started = time.perf_counter()
        timed_out = over = False
        with out_file.open("wb") as out, err_file.open("wb") as err:
            # The driver starts the translator and the search as children in its own
            # process group; it is run so that the whole group dies with psalm, and is
            # killed on a limit or any way out of this block.
            try:
                proc = processes.start(processes.python_command(cmd[1], cmd[2:]),
                                       cwd=work, stdin=subprocess.DEVNULL, stdout=out,
                                       stderr=err, env=env)
            except OSError as exc:
                raise BackendUnavailableError(f"cannot start Fast Downward: {exc}",
                                              command=cmd) from exc
            with processes.running(proc):
                timed_out, over = self._wait(proc, started + wall_limit, watch)
        seconds = time.perf_counter() - started
        code = proc.returncode
        expanded = None
        if watch is not None:
            expanded = watch.update(final=True)
            # Counts only grow: one past the limit, seen at any time, decides.
            over = expanded > max_expansions
            timed_out = timed_out and not over
        log.debug("fd_call", planner=PLANNER, returncode=None if timed_out or over else code,
                  seconds=round(seconds, 3), timed_out=timed_out, expanded=expanded)
        if over:
            return FdOutcome("expansion_limit", seconds=seconds, expanded=expanded,
                             message=f"more than {max_expansions} states expanded")
        # NOTE: an anytime alias (lama) may have written plans before a limit stopped it,
        # and then exits 23 (or is killed); the best complete plan is still a plan.
        best = self._best_plan(plan_file)
        time_hit = timed_out or code in _TIME_LIMIT_CODES or code in _SIGXCPU_CODES or (
            code in _SIGKILL_CODES and seconds >= time_limit)
        if best is not None and (timed_out or code in _MAY_HAVE_PLAN):
            plan, cost = best
            return FdOutcome("solved", plan=plan, cost=cost,
                             returncode=None if timed_out else code, seconds=seconds,
                             message=f"plan cost {cost}", expanded=expanded,
                             time_limit_hit=time_hit)
        if timed_out:
            return FdOutcome("timeout", seconds=seconds, expanded=expanded,
                             time_limit_hit=True,
                             message=f"no answer within {wall_limit:.1f} s; killed")
        if code in _SOLVED:
            raise BackendError("Fast Downward reported a plan but wrote no complete plan file",
                               command=cmd, returncode=code,
                               output=_tail(err_file) + "\n" + _tail(out_file))
        if code in _UNSOLVABLE:
            return FdOutcome("unsolvable", returncode=code, seconds=seconds,
                             expanded=expanded,
                             message=f"Fast Downward found no plan (exit code {code})")
        if time_hit:
            return FdOutcome("timeout", returncode=code, seconds=seconds, expanded=expanded,
                             time_limit_hit=True,
                             message=f"Fast Downward ran out of time (exit code {code})")
        if code in _OUT_OF_MEMORY:
            return FdOutcome("error", returncode=code, seconds=seconds, expanded=expanded,
                             message=f"Fast Downward ran out of memory (exit code {code})")
        meaning = _EXIT_MEANING.get(code, "unexpected exit")
        raise BackendError(f"Fast Downward failed: {meaning}", command=cmd, returncode=code,
                           output=_tail(err_file) + "\n" + _tail(out_file))

    def satisficing(self) -> FastDownwardPlanner:
        """This planner without the optimal search, for plans where any plan will do (the
        explore sampler's planned probes); its safety nets count with this one's."""
        copy = attrs.evolve(self, optimal_expansions=0, optimal_seconds=0.0)
        copy._limits_hit = self._limits_hit
        return copy

    def time_limits_hit(self) -> Mapping[str, int]:
        """How often each safety net fired: ``optimal_search`` (A*'s wall clock), ``search``
        (the configured search on the full goal) and ``candidate_search`` (a subgoal call).

        With ``optimal_seconds`` alone, ``optimal_search`` counts the A* calls it stopped,
        which is how that setting decides rather than a safety net.
        """
        return {name: count for name, count in self._limits_hit.items() if count}

    def _limit_hit(self, name: str) -> None:
        self._limits_hit[name] = self._limits_hit.get(name, 0) + 1
        log.info("time_limit_hit", planner=PLANNER, limit=name)

    @staticmethod
    def _wait(proc: subprocess.Popen, deadline: float,
              watch: _ExpansionWatch | None) -> tuple[bool, bool]:
        """Wait for Fast Downward until it ends, passes ``deadline`` or (with a watch) shows
        more expansions than the watch's limit; the last two kill it. (timed out, over)"""
        while True:
            left = max(0.0, deadline - time.perf_counter())
            if processes.wait_for(proc, left if watch is None else min(left, _POLL_SECONDS)):
                return False, False
            over = watch is not None and watch.update() > watch.limit
            if over or time.perf_counter() >= deadline:
                processes.kill_group(proc)
                proc.wait()
                return not over, over

    def __getstate__(self) -> dict:
        # NOTE: the run state is pickled after every iteration; the memo and the grounding
        # cache are large and can be rebuilt (Fast Downward is deterministic here), so they
        # are left out.
        return saved_state(self, leave_out=("_memo", "_relaxed"))

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)

    # ------------------------------------------------------------------ internals

    def _driver(self) -> Path:
        if self.driver is None:
            return find_driver()
        path = Path(self.driver)
        if not path.is_file():
            raise BackendUnavailableError(
                f"Fast Downward driver not found at {path}",
                command=[sys.executable, str(path)])
        return path

    def _options(self) -> tuple:
        # NOTE: optimal_seconds stays last; states saved before it existed are tested so.
        return (self.driver, self.alias, self.search, self.memory_limit, self.candidates,
                self.max_fd_calls, self.candidate_time_limit, self.optimal_expansions,
                self.relaxed_ground_limit, self.optimal_seconds)

    @staticmethod
    def _best_plan(plan_file: Path) -> tuple[tuple[GroundAction, ...], int | None] | None:
        """The last complete plan Fast Downward wrote, if any.

        A single search writes ``plan``; an anytime one writes ``plan.1``, ``plan.2``, ..., each
        better than the one before. A file without its closing ``; cost`` line is incomplete.
        """
        paths = [plan_file] if plan_file.is_file() else []
        paths += sorted((p for p in plan_file.parent.glob(plan_file.name + ".*")
                         if p.suffix[1:].isdigit()), key=lambda p: int(p.suffix[1:]))
        for path in reversed(paths):
            plan, cost = parse_plan(path.read_text(encoding="utf-8", errors="replace"))
            if cost is not None:
                return plan, cost
        return None

    def _plan(self, domain: Domain, task: Task, domain_text: str, task_text: str, limit: float,
              start: float) -> tuple[PlanResult, bool]:
        """The uncached answer, and whether it may be memoised.

        An answer may be memoised when its status does not depend on timing: a plan from a
        search that ran to its end, the optimal search's decided by its expansions, or a proof
        that there is none. The candidates of an unsolvable answer are memoised with it even if
        a subgoal call hit its safety net (counted): they are suggestions, and repeating the
        calls would cost their time again.
        """
        def result(status: str, plan=None, candidates=(), message: str = "") -> PlanResult:
            return PlanResult(status, plan=plan, candidates=candidates,
                              seconds=time.perf_counter() - start, message=message)

        if task.goal_reached(task.init):
            return result("solved", plan=(), message="the goal holds in the initial state"), True
        open_goals = [g for g in task.goal if not g.holds_in(task.init)]
        lifted = lifted_reachability(domain, task)
        stuck = [g for g in open_goals if not lifted.achievable(g)]
        if len(stuck) == len(open_goals):
            # No reachable action can change any open goal literal: nothing to plan for, not
            # even a part.
            return result("unsolvable", message=self._unreachable_message(
                stuck, "no reachable action can change them")), True
        reach = self._relaxed.analyse(domain, task)
        if reach is None:
            self.relaxed_skipped += 1
            log.debug("relaxed_check_skipped", planner=PLANNER,
                      ground_actions=self._relaxed.ground_actions(domain, task))
            reach = lifted
        unreachable = [g for g in task.goal if not reach.achievable(g)]
        calls = 0
        if unreachable:
            status = "unsolvable"
            message = self._unreachable_message(unreachable, "unreachable even without deletes")
        else:
            # The time limit bounds the answer, the checks above included.
            left = max(_MIN_CALL_SECONDS, limit - (time.perf_counter() - start))
            outcome, calls, deterministic = self._full_goal(domain_text, task_text, left)
            if outcome.status == "solved":
                # Exit codes 1-3: an anytime search stopped at a limit, so the plan it had
                # found by then depends on timing.
                return (result("solved", plan=outcome.plan, message=outcome.message),
                        deterministic and outcome.returncode == 0)
            status, message = outcome.status, outcome.message
            if status == "timeout":
                # A safety net fired (and was counted): the subgoals, in the same state space,
                # are not searched.
                return result(status, message=message), False
        candidates = self._candidates(domain, task, domain_text, reach, limit, calls,
                                      full_goal_unsolvable=calls > 0 and status == "unsolvable")
        log.debug("plan_candidates", planner=PLANNER, count=len(candidates),
                  lengths=[len(c) for c in candidates])
        return result(status, candidates=candidates, message=message), status == "unsolvable"

    def _full_goal(self, domain_text: str, task_text: str,
                   limit: float) -> tuple[FdOutcome, int, bool]:
        """Fast Downward's answer for the full goal, the calls it took, and whether the answer
        is free of timing (no limit decided which search gave it)."""
        calls = 0
        deterministic = True
        if self.optimal_expansions > 0 or self.optimal_seconds > 0:
            # A* runs to its end: a shortest plan, or a proof that there is none. It is refused
            # past its expansions (deterministic) or, as a safety net, its seconds.
            seconds = self.optimal_seconds or OPTIMAL_SAFETY_SECONDS
            optimal = self.run_fd(domain_text, task_text, seconds, search=OPTIMAL_SEARCH,
                                  max_expansions=self.optimal_expansions or None)
            calls += 1
            if optimal.time_limit_hit:
                self._limit_hit("optimal_search")
            if optimal.status in ("solved", "unsolvable"):
                return optimal, calls, not optimal.time_limit_hit
            log.debug("optimal_search_refused", planner=PLANNER, status=optimal.status,
                      expanded=optimal.expanded)
            deterministic = optimal.status == "expansion_limit"
        outcome = self.run_fd(domain_text, task_text, limit)
        calls += 1
        if outcome.time_limit_hit:
            self._limit_hit("search")
        return outcome, calls, deterministic and not outcome.time_limit_hit

    @staticmethod
    def _unreachable_message(literals: Sequence[Literal], reason: str) -> str:
        shown = " ".join(str(lit) for lit in literals[:5])
        more = f" and {len(literals) - 5} more" if len(literals) > 5 else ""
        return f"{len(literals)} goal literal(s) {reason}: {shown}{more}"

    def _candidates(self, domain: Domain, task: Task, domain_text: str,
                    reach: RelaxedReachability | LiftedReachability, limit: float, calls: int,
                    full_goal_unsolvable: bool = False) -> tuple[Trajectory, ...]:
        """Plans for a greedily grown subset of the goal, the ``candidates`` longest first.

        The goal literals that already hold come first, so that every plan recorded keeps them
        and adds at least one more: each candidate makes progress on the goal under the
        hypothesis. A literal is kept when the plan found so far, or else Fast Downward, reaches
        the subset with it added; literals the relaxation cannot reach are skipped unplanned.
        The calls depend on Fast Downward's answers alone, never on the time left: each has its
        own safety net, and one that hits it (counted) leaves its literal out, as a proof of
        unsolvability would.
        """
        if self.candidates == 0:
            return ()
        per_call = self.candidate_time_limit
        if per_call is None:
            per_call = max(2.0, limit / self.max_fd_calls)
        holding = [g for g in task.goal if g.holds_in(task.init)]
        order = holding + [g for g in task.goal
                           if not g.holds_in(task.init) and reach.achievable(g)]
        subset: list[Literal] = []
        state: frozenset[Atom] = frozenset(task.init)
        found: list[tuple[GroundAction, ...]] = []
        for literal in order:
            trial = [*subset, literal]
            if all(g.holds_in(state) for g in trial):
                subset = trial
                continue
            if len(trial) == len(task.goal) and full_goal_unsolvable:
                continue
            if calls >= self.max_fd_calls:
                break
            sub_task = attrs.evolve(task, goal=tuple(trial))
            outcome = self.run_fd(domain_text, render_task(sub_task, domain), per_call)
            calls += 1
            if outcome.time_limit_hit:
                self._limit_hit("candidate_search")
            if outcome.status != "solved":
                continue
            subset = trial
            states, failed_at = simulate(domain, domain.semantics, task, outcome.plan)
            if failed_at is not None:
                log.warning("fd_plan_not_replayable", planner=PLANNER, step=failed_at,
                            action=str(outcome.plan[failed_at]))
            state = states[-1]
            if outcome.plan:
                found.append(outcome.plan)
        distinct: list[tuple[GroundAction, ...]] = []
        for plan in sorted(found, key=len, reverse=True):
            if plan not in distinct:
                distinct.append(plan)
        return tuple(Trajectory(plan, source=PLANNER) for plan in distinct[:self.candidates])
