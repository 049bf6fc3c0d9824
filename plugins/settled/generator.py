"""The ``settling`` semantics generator: what each execution settles, literal by literal.

For every action it keeps the candidate literals (:mod:`.candidates`) and their status:

- a precondition candidate is *confirmed* when an error reports its grounding unsatisfied;
- it is *ruled out* when its grounding is false in the state before a successful execution, or
  before a failing one whose error does not report it (the environments report every
  unsatisfied precondition of the failing action, VAL included, so an unreported literal held
  or is no precondition);
- an effect candidate is ruled out by a successful execution after which its grounding does not
  hold as an effect would make it hold, or, when the environment lists every applied effect
  (``Feedback.effects_complete``), by one that did not report it; it is confirmed when it is
  the only candidate left to explain a reported fact.

A reported fact (an unsatisfied literal, an added or deleted atom) may lift in several ways
when an object fills two parameters or a constant is also an argument; it is then kept as a
disjunction, settled when all options but one are ruled out. Each prediction carries the
settled literals of one action: ``preconditions`` and ``effects`` confirmed, and
``non_preconditions`` and ``non_effects`` ruled out.
"""

from __future__ import annotations

from collections.abc import Iterable

import attrs
import structlog

from psalm_core import reach
from psalm_core.candidates import (
    candidate_literals,
    canonical_equality,
    precondition_candidates,
)
from psalm_core.components import BuildContext, LearnerView
from psalm_core.errors import ConfigError
from psalm_core.grounding import lift_atom
from psalm_core.metrics import (
    AMBIGUOUS_LIFTING,
    FAILED_TOGETHER,
    IMPLIED,
    IMPLIED_ONE_REASON,
    IMPLIED_WITHOUT_REASONS,
    INDISTINGUISHABLE,
    NEVER_EXECUTABLE,
    NEVER_FALSIFIABLE,
    NEVER_SUCCEEDED,
    NOT_TRIED,
    REPORTED_TOGETHER,
)
from psalm_core.statuses import LiteralBook
from psalm_core.types import (
    Atom,
    Domain,
    Feedback,
    GroundAction,
    Literal,
    SemanticsPrediction,
    Task,
    restore_state,
    saved_state,
)

log = structlog.get_logger(__name__)

SOURCE = "settling"

# What the proof that a candidate is implied by the confirmed preconditions says of it, by
# what failures report.
_IMPLIED_BY_MODE = {"all": IMPLIED, "first": IMPLIED_ONE_REASON, "none": IMPLIED_WITHOUT_REASONS}


@attrs.frozen
class Execution:
    """One execution of an action: the state before it, and what the environment said."""

    action: GroundAction
    before: frozenset[Atom]
    succeeded: bool
    added: frozenset[Atom] = frozenset()
    deleted: frozenset[Atom] = frozenset()
    unsatisfied: frozenset[Literal] = frozenset()
    effects_complete: bool = True
    # What the failure's report holds (Feedback.reasons): "all", "first" or "none".
    reasons: str = "all"

    def __getstate__(self) -> dict:
        return saved_state(self)

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)  # saved before ``reasons`` was kept: "all"


@attrs.define(getstate_setstate=False)
class ActionBook(LiteralBook):
    """The settling state of one action: its :class:`~psalm_core.statuses.LiteralBook`, with
    the executions that settled it."""

    constants: tuple[str, ...] = ()
    complete_failures: bool = True
    executions: list[Execution] = attrs.field(factory=list)
    # The sets of pre_pending that failures without reasons left (the others are liftings).
    clauses: set[frozenset[Literal]] = attrs.field(factory=set)

    def __setstate__(self, state: dict) -> None:
        super().__setstate__(state)
        if "executed" not in state:  # a run state saved before the flag was kept
            object.__setattr__(self, "executed", any(e.succeeded for e in self.executions))

    def _bind(self, action: GroundAction) -> dict[str, str]:
        return dict(zip(self.schema.variables, action.args))

    def _lift(self, literal: Literal, action: GroundAction) -> frozenset[Literal]:
        atoms = lift_atom(literal.atom, self.schema, action, self.constants)
        if literal.atom.is_equality:
            atoms = [found for atom in atoms
                     if (found := canonical_equality(atom, self.schema, self.constants))]
        return frozenset(Literal(atom, literal.positive) for atom in atoms)

    # ------------------------------------------------------------------ rules

    def _pre_ruled_out_by(self, literal: Literal, ex: Execution) -> bool:
        grounded = literal.substitute(self._bind(ex.action))
        if grounded.holds_in(ex.before):
            return False
        if ex.succeeded:
            return True
        # Only a report of every unsatisfied precondition says that an unreported one is none.
        return (self.complete_failures and ex.reasons == "all"
                and grounded not in ex.unsatisfied)

    def _eff_ruled_out_by(self, literal: Literal, ex: Execution) -> bool:
        if not ex.succeeded:
            return False
        atom = literal.atom.substitute(self._bind(ex.action))
        after = (ex.before - ex.deleted) | ex.added
        if literal.positive:
            return atom not in after or (ex.effects_complete and atom not in ex.added)
        if ex.effects_complete:
            return atom not in ex.deleted
        # It holds after: not deleted, unless an addition of the same atom won (an action's
        # additions apply after its deletions: ``(move l0 l0)`` changes nothing that shows).
        return atom in after and atom not in ex.added and not self._added_alike(atom, ex)

    def _added_alike(self, atom: Atom, ex: Execution) -> bool:
        """Some addition candidate not ruled out grounds to ``atom`` in ``ex``."""
        bind = self._bind(ex.action)
        return any(other.positive and other.atom.predicate == atom.predicate
                   and other.atom.substitute(bind) == atom
                   for other in self.eff_universe - self.eff_ruled_out)

    def _widen(self, kind: str, options: Iterable[Literal]) -> None:
        """Candidates outside the universe (a type that does not fit) join it, checked against
        every earlier execution."""
        universe = self.pre_universe if kind == "pre" else self.eff_universe
        for literal in options:
            if literal in universe:
                continue
            universe.add(literal)
            log.info("candidate_outside_universe", action=self.schema.name, kind=kind,
                     literal=str(literal))
            for ex in self.executions[:-1]:
                if kind == "pre" and self._pre_ruled_out_by(literal, ex):
                    self.pre_ruled_out.add(literal)
                if kind == "eff" and self._eff_ruled_out_by(literal, ex):
                    self.eff_ruled_out.add(literal)

    def observe(self, ex: Execution) -> None:
        self.executions.append(ex)
        self.executed = self.executed or ex.succeeded
        for literal in self.pre_universe - self.pre_confirmed - self.pre_ruled_out:
            if self._pre_ruled_out_by(literal, ex):
                self.pre_ruled_out.add(literal)
        if ex.succeeded:
            for literal in self.eff_universe - self.eff_ruled_out:
                if self._eff_ruled_out_by(literal, ex):
                    self.eff_ruled_out.add(literal)
            facts = [Literal(a, True) for a in ex.added] + [Literal(a, False) for a in ex.deleted]
            for fact in facts:
                options = self._lift(fact, ex.action)
                if not options:
                    log.warning("unliftable_effect", action=str(ex.action), literal=str(fact))
                    continue
                self._widen("eff", options)
                self.eff_pending.append(options)
        else:
            for fact in ex.unsatisfied:
                options = self._lift(fact, ex.action)
                if not options:
                    log.warning("unliftable_precondition", action=str(ex.action),
                                literal=str(fact))
                    continue
                self._widen("pre", options)
                self.pre_pending.append(options)
            if ex.reasons == "none":
                self._failed_without_reason(ex)
        self._resolve()

    def _failed_without_reason(self, ex: Execution) -> None:
        """A failure that says nothing: some precondition was false before it, so one of the
        candidates false there is a precondition (a clause, kept with the ambiguous sets and
        settled once all but one are ruled out). Nothing is learned where a confirmed
        precondition was false already. The clause holds only candidates: a precondition
        outside them (a negative one where the skeleton's requirements allow none) cannot be
        found this way."""
        bind = self._bind(ex.action)
        false = frozenset(literal for literal in self.pre_universe - self.pre_ruled_out
                          if not literal.substitute(bind).holds_in(ex.before))
        if false & self.pre_confirmed:
            return
        if not false:
            log.warning("unexplained_failure", action=str(ex.action))
            return
        # A clause that holds all of a smaller one says nothing new; one that holds part of
        # another makes the other say nothing new.
        known = [options for options in self.pre_pending if options in self.clauses]
        if any(options - self.pre_ruled_out <= false for options in known):
            return
        self.pre_pending[:] = [options for options in self.pre_pending
                               if options not in self.clauses
                               or not false < options - self.pre_ruled_out]
        self.pre_pending.append(false)
        self.clauses.add(false)

    def _resolve(self) -> None:
        for kind in ("pre", "eff"):
            pending = self.pre_pending if kind == "pre" else self.eff_pending
            confirmed = self.pre_confirmed if kind == "pre" else self.eff_confirmed
            ruled_out = self.pre_ruled_out if kind == "pre" else self.eff_ruled_out
            still = []
            for options in pending:
                left = options - ruled_out
                if not left:
                    log.warning("contradictory_observations", action=self.schema.name,
                                kind=kind, options=sorted(str(o) for o in options))
                elif len(left) == 1:
                    confirmed.update(left)
                elif not left & confirmed:
                    still.append(options)
            if kind == "pre":
                still = self._unsubsumed(still)
            pending[:] = still

    def _unsubsumed(self, pending: list[frozenset[Literal]]) -> list[frozenset[Literal]]:
        """``pending`` without the clauses that, less what is ruled out, hold all of another
        set: that one says all they say (a later success may have made it the smaller)."""
        left = [options - self.pre_ruled_out for options in pending]
        return [options for i, options in enumerate(pending)
                if options not in self.clauses
                or not any(other < left[i] or (other == left[i] and j < i)
                           for j, other in enumerate(left) if j != i)]

    def prediction(self) -> SemanticsPrediction:
        return SemanticsPrediction(
            action=self.schema.name, preconditions=self.pre_confirmed,
            effects=self.eff_confirmed, non_preconditions=self.pre_ruled_out,
            non_effects=self.eff_ruled_out if self.succeeded else frozenset(), source=SOURCE,
            succeeded=self.succeeded,
            ambiguous_preconditions={options - self.pre_ruled_out
                                     for options in self.pre_pending},
            ambiguous_effects={options - self.eff_ruled_out for options in self.eff_pending}
            if self.succeeded else frozenset())


@attrs.define
class SettlingGenerator:
    """Settles candidate literals from each execution's feedback (see the module docstring).

    :param complete_failures: where a failure's report holds every unsatisfied precondition
        (``Feedback.reasons`` "all": VAL and the simulator unless ``errors`` says less), an
        unreported false candidate is ruled out. Set it False for an environment that claims
        "all" and reports only some.
    """

    skeleton: Domain
    task: Task | None = None
    complete_failures: bool = True
    # What a failure says in this run (BuildContext.errors).
    errors: str = "all"
    # Whether the environment resets (BuildContext.resets): where it never does, what is
    # left to learn is read from the state the last execution left it in.
    resets: str = "always"
    books: dict[str, ActionBook] = attrs.field(factory=dict)
    # Online, the task from the state the last execution left the world in (else None: the
    # world is back at the task's initial state).
    _now: Task | None = attrs.field(default=None, repr=False)
    # The last answer of undecided(), until the next feedback is read: the stop rule and the
    # summary ask for it with nothing read in between, and its proofs can take a minute.
    _undecided_memo: dict[str, dict[str, str]] | None = attrs.field(default=None, repr=False)

    def __getstate__(self) -> dict:
        return saved_state(self, leave_out=("_undecided_memo",))

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)  # saved before ``resets`` was kept: "always"

    def __attrs_post_init__(self) -> None:
        constants = tuple(c.name for c in self.skeleton.constants)
        for schema in self.skeleton.actions:
            self.books[schema.name] = ActionBook(
                schema, pre_universe=set(precondition_candidates(self.skeleton, schema)),
                eff_universe=set(candidate_literals(self.skeleton, schema)),
                constants=constants, complete_failures=self.complete_failures)

    def generate(self, feedback: Feedback, view: LearnerView | None = None
                 ) -> list[SemanticsPrediction]:
        task = view.task if view is not None else self.task
        if task is None:
            raise ConfigError("the settling generator needs the task (its initial state)")
        self.task = task
        self._undecided_memo = None
        states = feedback.states(task.init)
        touched: list[str] = []
        for index, transition in enumerate(feedback.transitions):
            book = self.books[transition.action.name]
            book.observe(Execution(transition.action, states[index], True, transition.added,
                                   transition.deleted,
                                   effects_complete=feedback.effects_complete))
            touched.append(book.schema.name)
        if feedback.failure is not None:
            failure = feedback.failure
            book = self.books[failure.action.name]
            book.observe(Execution(failure.action, states[len(feedback.transitions)], False,
                                   unsatisfied=frozenset(failure.unsatisfied),
                                   reasons=feedback.reasons))
            touched.append(book.schema.name)
        if self.resets == "never":
            self._now = attrs.evolve(task, init=states[-1])
        return [self.books[name].prediction() for name in sorted(set(touched))]

    def open_literals(self) -> dict[str, dict[str, set[Literal]]]:
        return {name: {"pre": book.pre_open(), "eff": book.eff_open()}
                for name, book in sorted(self.books.items())}

    def undecided(self) -> dict[str, dict[str, str]]:
        """Open literals per action with the reason they are open, for the run summary: the
        proofs read the states reachable from where the environment is."""
        if self._undecided_memo is None:
            self._undecided_memo = self._undecided()
        return self._undecided_memo

    def _undecided(self) -> dict[str, dict[str, str]]:
        task = self._now or self.task
        proven: dict[str, set[Literal]] = {}
        implied: dict[str, set[Literal]] = {}
        inert: set[str] = set()
        agreeing: dict[str, set[frozenset[Literal]]] = {}
        if task is not None and any(book.pre_open() or not book.succeeded
                                    for book in self.books.values()):
            states = reach.reachable(self.skeleton, task, self.books)
            proven = reach.never_falsifiable(self.skeleton, task, self.books, states)
            implied = reach.implied_by_confirmed(self.skeleton, task, self.books, states)
            inert = reach.never_executable(self.skeleton, task, self.books, states)
            if self.errors == "none":
                agreeing = reach.clauses_never_told_apart(self.skeleton, task,
                                                          self.books, states)
        static = (reach.static_predicates(self.skeleton, self.books, inert)
                  if task is not None else set())
        found: dict[str, dict[str, str]] = {}
        for name, book in sorted(self.books.items()):
            items: dict[str, str] = {}
            for literal in sorted(book.pre_open()):
                if literal in proven.get(name, ()):
                    items[f"pre {literal}"] = NEVER_FALSIFIABLE
                elif (self._told_apart_never(book, literal, book.pre_pending,
                                             book.pre_ruled_out, static)
                      or self._agrees_always(book, literal, agreeing.get(name, set()))):
                    items[f"pre {literal}"] = INDISTINGUISHABLE
                elif literal in implied.get(name, ()):
                    # Where it is false a confirmed precondition is too: with every reason a
                    # failure there decides it, with one it may name the other, with none
                    # it says nothing.
                    items[f"pre {literal}"] = _IMPLIED_BY_MODE[self.errors]
                elif any(literal in options for options in book.clauses
                         if options in book.pre_pending):
                    items[f"pre {literal}"] = FAILED_TOGETHER
                elif any(literal in options for options in book.pre_pending):
                    # (connected ?from ?to) or (connected ?to ?from), where every connection
                    # goes both ways.
                    items[f"pre {literal}"] = REPORTED_TOGETHER
                else:
                    items[f"pre {literal}"] = NOT_TRIED
            if not book.succeeded:
                items["eff *"] = NEVER_EXECUTABLE if name in inert else NEVER_SUCCEEDED
            else:
                for literal in sorted(book.eff_open()):
                    told = self._told_apart_never(book, literal, book.eff_pending,
                                                  book.eff_ruled_out, static, effect=True)
                    items[f"eff {literal}"] = INDISTINGUISHABLE if told else AMBIGUOUS_LIFTING
            if items:
                found[name] = items
        return found

    @staticmethod
    def _agrees_always(book: ActionBook, literal: Literal,
                       agreeing: set[frozenset[Literal]]) -> bool:
        """``literal`` is in a clause left open, and every such clause is one whose options
        no execution in the task can tell apart
        (:func:`~psalm_core.reach.clauses_never_told_apart`)."""
        sets = _sets_holding(literal, book.pre_pending, book.pre_ruled_out)
        return bool(sets) and all(options in agreeing for options in sets)

    def _told_apart_never(self, book: ActionBook, literal: Literal,
                          pending: list[frozenset[Literal]], ruled_out: set[Literal],
                          static: set[str], effect: bool = False) -> bool:
        """``literal`` is one of the options of a reported fact, and no execution in the task
        can show it differ from any other option left
        (:func:`~psalm_core.reach.never_told_apart`)."""
        sets = _sets_holding(literal, pending, ruled_out)
        return bool(sets) and all(
            reach.never_told_apart(self.skeleton, self.task, book.schema, literal, other,
                                   static, book.pre_confirmed, effect)
            for options in sets for other in options if other != literal)


def _sets_holding(literal: Literal, pending: list[frozenset[Literal]],
                  ruled_out: set[Literal]) -> list[frozenset[Literal]]:
    """The ambiguous sets that hold ``literal``, less their options ruled out."""
    return [options - ruled_out for options in pending if literal in options]


def build_settling(context: BuildContext, **params: object) -> SettlingGenerator:
    unknown = set(params) - {"complete_failures"}
    if unknown:
        raise ConfigError(f"unknown parameters for generator 'settling': {sorted(unknown)}; "
                          "allowed: ['complete_failures']")
    return SettlingGenerator(context.skeleton, context.task, errors=context.errors,
                             resets=context.resets, **params)
