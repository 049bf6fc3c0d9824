"""Reading a model's answer: strict about what gets in, forgiving about how it is written.

Answers come with prose around the PDDL, numbered lists, code fences, unbalanced parentheses,
parameters without their ``?``, actions or predicates that do not exist, wrong arity or types,
duplicates, or nothing at all. Every such item is repaired when the repair is unambiguous
(closing a parenthesis, adding a ``?``) and dropped otherwise; each is counted by reason in a
:class:`ParseReport` and logged. Parsing never raises, and nothing that is not a well-formed
literal of the skeleton (or a well-typed ground action of the task) comes out.
"""

from __future__ import annotations

import collections
import re

import attrs
import structlog

from psalm_core.types import ActionSchema, Atom, Domain, GroundAction, Literal, Task

log = structlog.get_logger(__name__)

_FENCE = re.compile(r"```[a-zA-Z]*\s*\n?(.*?)```", re.DOTALL)
_NUMBERING = re.compile(r"^\s*(?:[-*•]\s*|(?:step\s*)?\d+\s*[.):]\s*|step\s*\d+\s*[-:]?\s*)",
                        re.IGNORECASE)
_CANDIDATE = re.compile(r"candidate\s*(?:number|no\.?|#)?\s*[:=]?\s*#?\s*(\d+)", re.IGNORECASE)
_NAME = re.compile(r"^[a-z][a-z0-9_\-]*$")


@attrs.define
class ParseReport:
    """What parsing kept, repaired and dropped, by reason."""

    kept: int = 0
    repaired: collections.Counter = attrs.field(factory=collections.Counter)
    dropped: collections.Counter = attrs.field(factory=collections.Counter)

    def drop(self, reason: str, item: str = "") -> None:
        self.dropped[reason] += 1
        log.info("llm_answer_item_dropped", reason=reason, item=item[:120])

    def repair(self, reason: str, item: str = "") -> None:
        self.repaired[reason] += 1
        log.debug("llm_answer_item_repaired", reason=reason, item=item[:120])

    def merge(self, other: ParseReport) -> None:
        self.kept += other.kept
        self.repaired.update(other.repaired)
        self.dropped.update(other.dropped)

    def to_json(self) -> dict:
        return {"kept": self.kept, "repaired": dict(sorted(self.repaired.items())),
                "dropped": dict(sorted(self.dropped.items()))}


def answer_body(text: str | None) -> str:
    """The fenced code blocks of an answer if it has any, else the whole answer."""
    if not text:
        return ""
    blocks = _FENCE.findall(text)
    if blocks:
        return "\n".join(blocks)
    # An opened fence that never closes: everything after it.
    if "```" in text:
        return text.split("```", 1)[1].split("\n", 1)[-1]
    return text


def _balanced_line(line: str, report: ParseReport) -> str:
    opened, closed = line.count("("), line.count(")")
    if opened > closed:
        report.repair("unbalanced_parentheses", line)
        return line + ")" * (opened - closed)
    if closed > opened:
        report.repair("unbalanced_parentheses", line)
        excess = closed - opened
        while excess and line.rstrip().endswith(")"):
            line = line.rstrip()[:-1]
            excess -= 1
    return line


# --------------------------------------------------------------------------- plans


def parse_candidate_choice(text: str | None) -> int | None:
    match = _CANDIDATE.search(text or "")
    return int(match.group(1)) if match else None


def parse_plan(text: str | None, domain: Domain, task: Task,
               report: ParseReport | None = None) -> list[GroundAction]:
    """The well-typed ground actions of an answer, in order; the rest dropped and counted."""
    report = report if report is not None else ParseReport()
    body = answer_body(text)
    if not body.strip():
        report.drop("empty_answer")
        return []
    schemas = {a.name: a for a in domain.actions}
    types = {o.name: o.type for o in (*domain.constants, *task.objects)}
    plan: list[GroundAction] = []
    for raw in body.splitlines():
        line = _balanced_line(raw.split(";", 1)[0], report)
        groups = [m.group(1).replace(",", " ").split() for m in
                  re.finditer(r"\(([^()]*)\)", line)]
        if not groups:
            # A bare "1. pickup b1" line: an action only when its first word names one.
            words = _NUMBERING.sub("", line).replace(",", " ").split()
            if words and words[0].lower() in schemas:
                report.repair("missing_parentheses", line)
                groups = [words]
        for tokens in groups:
            tokens = [t.lower() for t in tokens]
            if not tokens:
                continue
            action = _ground_action(tokens, schemas, types, domain, report)
            if action is not None:
                plan.append(action)
                report.kept += 1
    if not plan:
        report.drop("no_action_found", body[:120])
    return plan


def _ground_action(tokens: list[str], schemas: dict[str, ActionSchema], types: dict[str, str],
                   domain: Domain, report: ParseReport) -> GroundAction | None:
    name, args = tokens[0], tokens[1:]
    text = "(" + " ".join(tokens) + ")"
    if name not in schemas:
        report.drop("unknown_action", text)
        return None
    schema = schemas[name]
    if len(args) != len(schema.parameters):
        report.drop("wrong_arity", text)
        return None
    for arg, param in zip(args, schema.parameters):
        if arg not in types:
            report.drop("unknown_object", text)
            return None
        if not domain.is_subtype(types[arg], param.type):
            report.drop("wrong_type", text)
            return None
    return GroundAction(name, tuple(args))


# --------------------------------------------------------------------------- literals


def _types_overlap(domain: Domain, first: str, second: str) -> bool:
    return domain.is_subtype(first, second) or domain.is_subtype(second, first)


def parse_literals(text: str | None, domain: Domain, schema: ActionSchema,
                   report: ParseReport | None = None) -> frozenset[Literal]:
    """The literals of an answer that are valid over ``schema``'s parameters.

    A literal is kept when its predicate exists with that arity, each argument is one of the
    action's parameters or a domain constant, and each argument's type can be the predicate's.
    A literal given both positive and negated is ambiguous and dropped.
    """
    report = report if report is not None else ParseReport()
    body = answer_body(text)
    if not body.strip():
        report.drop("empty_answer")
        return frozenset()
    predicates = {p.name: p for p in domain.predicates}
    params = {p.name: p.type for p in schema.parameters}
    bare_params = {name[1:]: name for name in params}
    constants = {c.name: c.type for c in domain.constants}
    found: list[Literal] = []
    for raw in body.splitlines():
        line = _balanced_line(raw.split(";", 1)[0], report)
        # Mark negations: "(not (p ?x))" -> the atom group preceded by "not".
        for match in re.finditer(r"(\(\s*not\s*)?\(([^()]*)\)", line, re.IGNORECASE):
            negated = match.group(1) is not None
            tokens = match.group(2).replace(",", " ").split()
            if not tokens:
                continue
            tokens = [t.lower() for t in tokens]
            if tokens[0] in ("and", "not") or tokens[0].startswith(":"):
                continue
            literal = _literal(tokens, not negated, predicates, params, bare_params, constants,
                               domain, report)
            if literal is not None:
                found.append(literal)
    unique: list[Literal] = []
    seen: set[Literal] = set()
    for literal in found:
        if literal in seen:
            report.drop("duplicate", str(literal))
            continue
        seen.add(literal)
        unique.append(literal)
    result = set(unique)
    for literal in unique:
        if literal.positive and literal.negate() in result:
            report.drop("contradictory", str(literal))
            report.drop("contradictory", str(literal.negate()))
            result.discard(literal)
            result.discard(literal.negate())
    report.kept += len(result)
    return frozenset(result)


def _literal(tokens: list[str], positive: bool, predicates, params: dict[str, str],
             bare_params: dict[str, str], constants: dict[str, str], domain: Domain,
             report: ParseReport) -> Literal | None:
    name, args = tokens[0], tokens[1:]
    text = "(" + " ".join(tokens) + ")"
    if name not in predicates:
        report.drop("unknown_predicate", text)
        return None
    predicate = predicates[name]
    if len(args) != predicate.arity:
        report.drop("wrong_arity", text)
        return None
    fixed = []
    for arg, declared in zip(args, predicate.parameters):
        if arg in params:
            arg_type = params[arg]
        elif arg in constants:
            arg_type = constants[arg]
        elif arg in bare_params and arg not in constants:
            report.repair("missing_question_mark", text)
            arg = bare_params[arg]
            arg_type = params[arg]
        else:
            report.drop("unknown_argument", text)
            return None
        if not _types_overlap(domain, arg_type, declared.type):
            report.drop("wrong_type", text)
            return None
        fixed.append(arg)
    return Literal(Atom(name, tuple(fixed)), positive)


