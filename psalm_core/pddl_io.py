"""PDDL in and out.

Reading goes in two passes. A small S-expression reader of our own locates every token, so
unbalanced parentheses and the quirks of published benchmark files are reported with file, line
and column; the quirks are normalised on the tree, each with a warning that names it. The
normalised text is then parsed by the ``pddl`` package, whose formulas are converted to psalm's
value types (names and typed lists psalm takes from its own tree). Writing renders psalm's types
to plain typed STRIPS that Fast Downward and VAL accept.

What is read: typed STRIPS with negative preconditions and equality, ``(= ?x ?y)`` and
``(not (= ?x ?y))`` in preconditions and goals (never in effects), as ``Atom("=", (x, y))``;
constants anywhere; keywords in any case; a UTF-8 byte order mark, CRLF line ends, comments
anywhere; conjunctions nested to any depth (other lists at most MAX_NESTING deep). Anything
beyond (``or``, ``imply``, ``forall``, ``exists``, ``when``, numeric fluents, ``:derived``,
durative actions) is refused where it stands, with its line and column, and so is a requirement
that allows more (``:adl``, ``:fluents``, ``:conditional-effects`` ...), where it is declared.

What is checked, each error at its place: a domain declares each action and predicate once and
at least one action, whose atoms use declared predicates with their number of arguments, and
only the action's parameters as variables; a task names the domain, types its objects with the
domain's types, and states facts and goals of declared predicates over declared objects, each
of the parameter's type or one below it.

Quirks normalised (all seen in the LLM+P benchmark set):
- ``:types`` used without ``:typing`` (tyreworld);
- a type declared with the reserved name ``object`` (grippers), renamed;
- a type declared under two parents (storage's ``area``), the more specific one kept;
- ``(either a b)`` types (storage), replaced by the nearest common supertype;
- constants used in actions but never declared (tyreworld's ``wrench jack pump``), declared,
  with their type taken from the first task that names them;
- action costs (floortile), dropped: psalm learns STRIPS semantics;
- negative preconditions or equality used but not declared.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Self

import attrs
import structlog

from psalm_core.errors import PddlError
from psalm_core.types import (
    NEGATION_REQUIREMENTS,
    ActionSchema,
    ActionSemantics,
    Atom,
    Domain,
    Literal,
    Predicate,
    Task,
    TypedName,
)

log = structlog.get_logger(__name__)
_REPORTED_QUIRKS: set[tuple[str | None, str]] = set()  # (file, quirk) warned of


# --------------------------------------------------------------------------- S-expressions


class Symbol(str):
    """A token that remembers where it was read."""

    line: int
    column: int

    def __new__(cls, text: str, line: int = 0, column: int = 0) -> Self:
        token = super().__new__(cls, text)
        token.line = line
        token.column = column
        return token


class SList(list):
    """A parenthesised list that remembers where it opened, and (``start``, ``end``) the
    offsets of its parentheses in the text read."""

    line: int = 0
    column: int = 0
    start: int = 0
    end: int = 0


_BYTE_ORDER_MARK = "\ufeff"


def clean_text(text: str) -> str:
    """The text without a UTF-8 byte order mark, each line ended by LF (CRLF and a lone CR
    become LF, which keeps every line and column where an editor shows it)."""
    text = text.removeprefix(_BYTE_ORDER_MARK)
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    return text


def read_sexpr(text: str, file: str | None = None) -> SList:
    """Read one top-level S-expression of :func:`clean_text` text, lower-casing names as PDDL
    is case-insensitive."""
    text = clean_text(text)
    stack: list[SList] = []
    top: SList | None = None
    line, column = 1, 0
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch == "\n":
            line, column = line + 1, 0
            i += 1
            continue
        column += 1
        if ch.isspace():
            i += 1
        elif ch == ";":
            while i < n and text[i] != "\n":
                i += 1
        elif ch == "(":
            node = SList()
            node.line, node.column, node.start = line, column, i
            if stack:
                stack[-1].append(node)
            elif top is not None:
                raise PddlError("expected end of file after the closing ')'", file=file,
                                line=line, column=column)
            else:
                top = node
            stack.append(node)
            i += 1
        elif ch == ")":
            if not stack:
                raise PddlError("unexpected ')' with no matching '('", file=file, line=line,
                                column=column)
            stack.pop().end = i
            i += 1
        else:
            start_col = column
            j = i
            while j < n and not text[j].isspace() and text[j] not in "();":
                j += 1
            word = text[i:j]
            column += (j - i) - 1
            i = j
            if not stack:
                raise PddlError(f"expected '(' but found {word!r}", file=file, line=line,
                                column=start_col)
            stack[-1].append(Symbol(_lower_case(word), line, start_col))
    if stack:
        opened = stack[-1]
        raise PddlError("this '(' is never closed; expected ')' before the end of the file",
                        file=file, line=opened.line, column=opened.column)
    if top is None:
        raise PddlError("expected a PDDL definition, found an empty file", file=file, line=1,
                        column=1)
    _check_nesting(top, file)
    return top


# Deeper lists are refused, so that no pass over the tree (nor the pddl package) runs out of
# stack; an (and ...) directly inside another does not count, as conjunctions are flattened.
MAX_NESTING = 100


def _check_nesting(top: SList, file: str | None) -> None:
    stack = [(top, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_NESTING:
            raise PddlError(f"this list is nested more than {MAX_NESTING} levels deep; "
                            "expected shallower formulas (an (and ...) directly inside another "
                            "does not count)", file=file, **_where(node))
        conjunction = bool(node) and node[0] == "and"
        for item in reversed(node):
            if isinstance(item, list):
                nested_and = conjunction and bool(item) and item[0] == "and"
                stack.append((item, depth if nested_and else depth + 1))


def flat_conjunction(node: object) -> object:
    """``node`` with each (and ...) directly inside an (and ...) spliced into it, in order."""
    if not _is_conjunction(node) or not any(_is_conjunction(item) for item in node[1:]):
        return node
    flat = SList([node[0]])
    flat.line, flat.column, flat.start, flat.end = node.line, node.column, node.start, node.end
    stack = list(reversed(node[1:]))
    while stack:
        item = stack.pop()
        if _is_conjunction(item):
            stack.extend(reversed(item[1:]))
        else:
            flat.append(item)
    return flat


def _is_conjunction(node: object) -> bool:
    return isinstance(node, list) and bool(node) and node[0] == "and"


def _lower_case(text: str) -> str:
    """The text lower-cased character by character, so that positions stay where they were
    (``str.lower`` lengthens a few characters, such as a dotted capital I)."""
    lowered = text.lower()
    if len(lowered) == len(text):
        return lowered
    return "".join(ch if len(ch.lower()) != 1 else ch.lower() for ch in text)


def render_sexpr(node: object) -> str:
    if not isinstance(node, list):
        return str(node)
    parts: list[str] = []
    stack: list[tuple[list, int]] = [(node, 0)]  # (a list, the index of its next item)
    while stack:
        current, index = stack.pop()
        if index == 0:
            parts.append("(")
        if index == len(current):
            parts.append(")")
            continue
        if index:
            parts.append(" ")
        stack.append((current, index + 1))
        item = current[index]
        if isinstance(item, list):
            stack.append((item, 0))
        else:
            parts.append(str(item))
    return "".join(parts)


def _excerpt(node: object, limit: int = 60) -> str:
    """The node as written, cut short for a message."""
    text = render_sexpr(node)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _where(node: object) -> dict:
    return {"line": getattr(node, "line", None), "column": getattr(node, "column", None)}


def _parse_typed_list(items: Sequence[object], file: str | None) -> list[tuple[str, object]]:
    """``a b - t c`` as ``[(a, t), (b, t), (c, object)]``; a type may be ``(either ...)``."""
    result: list[tuple[str, object]] = []
    pending: list[str] = []
    i = 0
    while i < len(items):
        item = items[i]
        if item == "-":
            if i + 1 >= len(items):
                raise PddlError("expected a type name after '-'", file=file, **_where(item))
            type_node = items[i + 1]
            if not pending:
                raise PddlError("expected a name before '-'", file=file, **_where(item))
            result.extend((name, type_node) for name in pending)
            pending = []
            i += 2
            continue
        if isinstance(item, list):
            raise PddlError("expected a name, found a parenthesised list", file=file,
                            **_where(item))
        pending.append(str(item))
        i += 1
    result.extend((name, Symbol("object")) for name in pending)
    return result


def _render_typed_list(pairs: Iterable[tuple[str, str]], keep_object: bool = False) -> list[str]:
    out: list[str] = []
    for name, type_name in pairs:
        if type_name == "object" and not keep_object:
            out.append(name)
        else:
            out.extend([name, "-", type_name])
    return out


# --------------------------------------------------------------------------- supported fragment

# What psalm reads: typed STRIPS with negative preconditions and equality; action costs are
# read and dropped. Everything else is refused where it is declared or used, with its position.
SUPPORTED_REQUIREMENTS = (":strips", ":typing", ":negative-preconditions", ":equality",
                          ":action-costs")
# Accepted where declared, since many STRIPS domains declare them without using them: a
# disjunction, quantifier or conditional effect is refused where it stands instead.
PRECONDITION_LANGUAGE_REQUIREMENTS = (
    ":adl", ":disjunctive-preconditions", ":existential-preconditions",
    ":universal-preconditions", ":quantified-preconditions")
# Refused where they are declared: each allows more than psalm implements.
UNSUPPORTED_REQUIREMENTS = (
    ":conditional-effects", ":fluents", ":numeric-fluents", ":object-fluents",
    ":durative-actions", ":duration-inequalities",
    ":continuous-effects", ":derived-predicates", ":timed-initial-literals", ":preferences",
    ":constraints", ":non-deterministic")
# Requirements that allow equality in a precondition (NEGATION_REQUIREMENTS: negated atoms).
EQUALITY_REQUIREMENTS = frozenset({":equality", ":adl"})

_PRECONDITION_SHAPE = ("expected a conjunction of literals: (and ...) of atoms, (not ATOM), "
                       "(= ?x ?y) and (not (= ?x ?y))")
_EFFECT_SHAPE = ("expected a conjunction of atoms and (not ATOM); (increase (total-cost) ...) "
                 "is dropped")
_CONSTRUCTS = {
    "or": "a disjunction 'or' (:disjunctive-preconditions)",
    "imply": "an implication 'imply' (:disjunctive-preconditions)",
    "exists": "an existential 'exists' (:existential-preconditions)",
    "forall": "a universal 'forall' (:universal-preconditions)",
    "when": "a conditional effect 'when' (:conditional-effects)",
    "oneof": "a non-deterministic effect 'oneof' (:non-deterministic)",
    "preference": "a preference (:preferences)",
}
_NUMERIC = frozenset({"<", ">", "<=", ">=", "increase", "decrease", "assign", "scale-up",
                      "scale-down", "+", "-", "*", "/"})
_SECTIONS = (":requirements", ":types", ":constants", ":predicates", ":functions", ":action")
_REFUSED_SECTIONS = {
    ":derived": "derived predicates (:derived, :derived-predicates)",
    ":durative-action": "durative actions (:durative-action, :durative-actions)",
    ":constraints": "constraints (:constraints)",
    ":process": "processes (PDDL+)",
    ":event": "events (PDDL+)",
}


def _is_cost_increase(node: SList) -> bool:
    return node[0] in ("increase", "decrease") and len(node) == 3 \
        and isinstance(node[1], list) and list(node[1]) == ["total-cost"]


def check_literals(node: object, where: str, file: str | None, *, effect: bool = False,
                   functions: frozenset[str] = frozenset()) -> None:
    """Refuse, at its position, anything in a precondition, goal or (``effect``) effect that is
    not a conjunction of literals; ``functions`` are the declared numeric fluents."""
    shape = _EFFECT_SHAPE if effect else _PRECONDITION_SHAPE
    stack = [node]
    while stack:
        node = stack.pop()
        if not isinstance(node, list):
            raise PddlError(f"expected a parenthesised formula in {where}, found {node!r}; "
                            f"{shape}", file=file, **_where(node))
        if node and node[0] == "and":
            stack.extend(reversed(node[1:]))
        elif node:
            _check_literal(node, where, file, effect, functions, shape)


def _check_literal(node: SList, where: str, file: str | None, effect: bool,
                   functions: frozenset[str], shape: str) -> None:
    head = node[0]
    if effect and _is_cost_increase(node):
        return
    if head == "not":
        if len(node) != 2:
            raise PddlError(f"expected (not FORMULA) with one argument in {where}", file=file,
                            **_where(head))
        inner = node[1]
        if isinstance(inner, list) and inner and inner[0] in ("and", "not", *_CONSTRUCTS):
            raise PddlError(f"a negated formula (not ({inner[0]} ...)) in {where} is not "
                            f"supported; {shape}", file=file, **_where(inner))
        _check_atom(inner, where, file, effect, functions, shape)
        return
    _check_atom(node, where, file, effect, functions, shape)


def _check_atom(node: object, where: str, file: str | None, effect: bool,
                functions: frozenset[str], shape: str) -> None:
    if not isinstance(node, list) or not node or isinstance(node[0], list):
        raise PddlError(f"expected an atom like (p ?x) in {where}; {shape}", file=file,
                        **_where(node))
    head = node[0]
    if head in _CONSTRUCTS:
        construct = "a universal effect 'forall' (:conditional-effects)" \
            if effect and head == "forall" else _CONSTRUCTS[head]
        raise PddlError(f"{construct} in {where} is not supported; {shape}", file=file,
                        **_where(head))
    if head in _NUMERIC or head in functions or (
            head == "=" and any(isinstance(arg, list) for arg in node[1:])):
        raise PddlError(f"numeric fluents ({head} ...) in {where} are not supported "
                        f"(:numeric-fluents); {shape}", file=file, **_where(head))
    if head == "=":
        if effect:
            raise PddlError(f"an equality (= ...) cannot be an effect, in {where}; {shape}",
                            file=file, **_where(head))
        if len(node) != 3:
            raise PddlError(f"expected (= ?x ?y) with two arguments in {where}", file=file,
                            **_where(head))
        return
    for arg in node[1:]:
        if isinstance(arg, list):
            raise PddlError(f"expected a variable or a name as an argument of ({head} ...) in "
                            f"{where}, found a parenthesised term", file=file, **_where(arg))


def _tree_literals(formula: object, positive: bool = True) -> Iterator[tuple[bool, SList]]:
    """(polarity, atom) of every literal of a conjunction that :func:`check_literals` passed,
    in the file's order."""
    stack = [(formula, positive)]
    while stack:
        node, positive = stack.pop()
        if not isinstance(node, list) or not node:
            continue
        if node[0] == "and":
            stack.extend((item, positive) for item in reversed(node[1:]))
        elif node[0] == "not" and len(node) == 2:
            stack.append((node[1], not positive))
        elif not _is_cost_increase(node):
            yield positive, node


# --------------------------------------------------------------------------- normalisation


@attrs.define
class _Normaliser:
    """Fixes benchmark quirks on the tree of a domain file, recording each one."""

    file: str | None
    type_renames: dict[str, str] = attrs.field(factory=dict)
    parents: dict[str, str] = attrs.field(factory=dict)
    declared_constants: set[str] = attrs.field(factory=set)
    undeclared_constants: list[str] = attrs.field(factory=list)
    quirks: list[str] = attrs.field(factory=list)
    requirements: list[str] = attrs.field(factory=list)
    functions: frozenset[str] = frozenset()  # declared numeric fluents but total-cost
    arities: dict[str, int] = attrs.field(factory=dict)  # declared predicates
    rewritten: bool = False  # a nested conjunction flattened: the pddl package reads the tree
    # The typed names as the file gives them, in its order (the pddl package reads
    # ``?x - object ?y - t`` as two t where ``- object`` must be left out for it).
    constant_types: dict[str, str] = attrs.field(factory=dict)
    predicate_parameters: dict[str, tuple[TypedName, ...]] = attrs.field(factory=dict)
    action_parameters: dict[str, tuple[TypedName, ...]] = attrs.field(factory=dict)

    def note(self, quirk: str, **data: object) -> None:
        if quirk not in self.quirks:
            # A warning the first time a process reads the file; a benchmark reads it per cell.
            first = self.file is None or (self.file, quirk) not in _REPORTED_QUIRKS
            _REPORTED_QUIRKS.add((self.file, quirk))
            (log.warning if first else log.debug)("pddl_quirk_normalised", file=self.file,
                                                   quirk=quirk, **data)
        self.quirks.append(quirk)

    def type_name(self, node: object, as_parent: bool = False) -> str:
        if isinstance(node, list):
            if not node or node[0] != "either":
                raise PddlError("expected a type name or (either ...)", file=self.file,
                                **_where(node))
            for member in node[1:]:
                if isinstance(member, list):
                    raise PddlError("expected type names in (either ...), found a "
                                    "parenthesised list", file=self.file, **_where(member))
            members = [self.type_renames.get(str(m), str(m)) for m in node[1:]]
            common = self.common_supertype(members)
            self.note("either_type", members=members, replaced_by=common)
            return common
        name = str(node)
        if as_parent and name == "object":
            return name
        return self.type_renames.get(name, name)

    def ancestors(self, name: str) -> list[str]:
        chain = [name]
        while chain[-1] != "object" and len(chain) < 64:
            chain.append(self.parents.get(chain[-1], "object"))
        return chain

    def common_supertype(self, members: list[str]) -> str:
        if not members:
            return "object"
        common = self.ancestors(members[0])
        for other in members[1:]:
            others = set(self.ancestors(other))
            common = [t for t in common if t in others]
        return common[0] if common else "object"

    def fix_types(self, section: SList) -> SList:
        pairs = _parse_typed_list(section[1:], self.file)
        names = {name for name, _ in pairs}
        if "object" in names:
            replacement = "thing"
            while replacement in names:
                replacement += "-type"
            self.type_renames["object"] = replacement
            self.note("type_named_object", renamed_to=replacement)
        for name, parent_node in pairs:
            name = self.type_renames.get(name, name)
            parent = self.type_name(parent_node, as_parent=True)
            if name in self.parents:
                kept = self.parents[name] if parent == "object" else parent
                if self.parents[name] != "object" and parent != "object":
                    kept = self.parents[name]
                self.note("type_with_two_parents", type=name, kept_parent=kept)
                self.parents[name] = kept
            else:
                self.parents[name] = parent
        fixed = SList([section[0], *_render_typed_list(self.parents.items(), keep_object=True)])
        fixed.line, fixed.column = section.line, section.column
        return fixed

    def fix_typed_section(self, section: SList,
                          head: int = 1) -> tuple[SList, tuple[TypedName, ...]]:
        """The section with its typed list normalised, and the typed names in it."""
        names = tuple(TypedName(n, self.type_name(t))
                      for n, t in _parse_typed_list(section[head:], self.file))
        fixed = SList([*section[:head], *_render_typed_list((t.name, t.type) for t in names)])
        fixed.line, fixed.column = section.line, section.column
        return fixed, names

    def fix_predicates(self, section: SList) -> SList:
        fixed = SList([section[0]])
        for pred in section[1:]:
            if not isinstance(pred, list) or not pred or isinstance(pred[0], list):
                raise PddlError("expected a predicate declaration like (name ?x - type)",
                                file=self.file, **_where(pred))
            fixed_pred, names = self.fix_typed_section(pred)
            self.predicate_parameters[str(pred[0])] = names
            fixed.append(fixed_pred)
        return fixed

    @staticmethod
    def strip_costs(formula: object) -> object:
        """A flat effect (see :func:`flat_conjunction`) without its cost increases, None if it
        is one: :func:`check_literals` allows them nowhere else."""
        if not isinstance(formula, list) or not formula:
            return formula
        if _is_cost_increase(formula):
            return None
        if formula[0] != "and":
            return formula
        kept = SList(item for item in formula
                     if not (isinstance(item, list) and item and _is_cost_increase(item)))
        kept.line, kept.column = formula.line, formula.column
        return kept

    def _declare_once(self, declared: dict[str, Symbol], name: Symbol, kind: str) -> None:
        """Note ``name`` as declared; a second declaration is an error at it."""
        if name in declared:
            raise PddlError(f"{kind} {name!r} is declared twice (first at line "
                            f"{declared[name].line}); expected each {kind} once",
                            file=self.file, **_where(name))
        declared[name] = name

    def read_predicates(self, sections: list[SList]) -> None:
        """Note each declared predicate's arity; a name declared twice is an error."""
        declared: dict[str, Symbol] = {}
        for section in sections:
            if section[0] != ":predicates":
                continue
            for pred in section[1:]:
                if not isinstance(pred, list) or not pred or isinstance(pred[0], list):
                    continue  # fix_predicates refuses it
                name = pred[0]
                self._declare_once(declared, name, "predicate")
                self.arities[str(name)] = len(_parse_typed_list(pred[1:], self.file))

    def check_actions(self, tree: SList, sections: list[SList]) -> None:
        """At least one action, each with a name of its own."""
        declared: dict[str, Symbol] = {}
        for section in sections:
            if section[0] != ":action":
                continue
            if len(section) < 2 or isinstance(section[1], list) or section[1].startswith(":"):
                raise PddlError("expected an action name after :action", file=self.file,
                                **_where(section[1] if len(section) > 1 else section))
            self._declare_once(declared, section[1], "action")
        if not declared:
            raise PddlError("expected at least one (:action ...) in the domain; psalm learns "
                            "the semantics of actions", file=self.file, **_where(tree))

    def check_atoms(self, formula: object, where: str, action: str,
                    variables: list[str]) -> None:
        """Refuse an atom of a predicate not declared, with another number of arguments than
        declared, or with a variable that is not a parameter of ``action``."""
        for _, atom in _tree_literals(formula):
            head = str(atom[0])
            if head != "=":
                if head not in self.arities:
                    known = ", ".join(sorted(self.arities)) or "none is declared"
                    raise PddlError(f"unknown predicate {head!r} in {where}; expected one of "
                                    f"the declared predicates: {known}", file=self.file,
                                    **_where(atom[0]))
                if len(atom) - 1 != self.arities[head]:
                    raise PddlError(f"{render_sexpr(atom)} in {where} has {len(atom) - 1} "
                                    f"arguments; expected {self.arities[head]}, as "
                                    f"(:predicates ...) declares {head}", file=self.file,
                                    **_where(atom))
            for arg in atom[1:]:
                if arg.startswith("?") and arg not in variables:
                    params = " ".join(variables) or "none"
                    raise PddlError(f"variable {arg!r} in {where} is not a parameter of "
                                    f"{action}; expected one of its parameters: {params}",
                                    file=self.file, **_where(arg))

    def collect_constants(self, formula: object) -> None:
        for _, atom in _tree_literals(formula):
            for arg in atom[1:]:
                if not arg.startswith("?") and arg not in self.declared_constants \
                        and arg not in self.undeclared_constants:
                    self.undeclared_constants.append(str(arg))

    def fix_action(self, section: SList) -> SList:
        fixed = SList([section[0]])
        fixed.line, fixed.column = section.line, section.column
        name = str(section[1]) if len(section) > 1 else "?"
        variables: list[str] = []
        self.action_parameters[name] = ()
        i = 1
        while i < len(section):
            key = section[i]
            fixed.append(key)
            if key == ":parameters" and i + 1 < len(section):
                params = section[i + 1]
                if not isinstance(params, list):
                    raise PddlError("expected a parameter list after :parameters",
                                    file=self.file, **_where(params))
                new_params, names = self.fix_typed_section(params, head=0)
                self.action_parameters[name] = names
                variables = [t.name for t in names if t.name.startswith("?")]
                fixed.append(new_params)
                i += 2
                continue
            if key in (":precondition", ":effect") and i + 1 < len(section):
                body = flat_conjunction(section[i + 1])
                self.rewritten |= body is not section[i + 1]
                effect = key == ":effect"
                where = f"the {key[1:]} of {name}"
                check_literals(body, where, self.file, effect=effect, functions=self.functions)
                self.check_atoms(body, where, name, variables)
                if effect:
                    stripped = self.strip_costs(body)
                    if stripped is None or len(stripped) != len(body):
                        self.note("action_costs", action=name)
                    body = stripped if stripped is not None else SList(["and"])
                self.collect_constants(body)
                fixed.append(body)
                i += 2
                continue
            i += 1
        return fixed

    def read_functions(self, section: SList) -> None:
        """Note the declared numeric fluents; only ``total-cost`` may be used (and dropped)."""
        for item in section[1:]:
            if isinstance(item, list) and (not item or any(isinstance(x, list) for x in item)):
                raise PddlError("expected a function declaration like (name ?x - type)",
                                file=self.file, **_where(item))
        names = [str(item[0]) for item in section[1:] if isinstance(item, list)]
        self.functions = frozenset(names) - {"total-cost"}
        if "total-cost" in names:
            self.note("action_costs")

    def check_requirements(self, section: SList | None) -> list[str]:
        """The declared requirements; one that PDDL does not define, or that allows more than
        psalm implements, is an error."""
        declared = list(section[1:]) if section is not None else []
        for requirement in declared:
            if requirement in UNSUPPORTED_REQUIREMENTS:
                raise PddlError(f"psalm does not support the requirement {requirement}; "
                                f"expected only {', '.join(SUPPORTED_REQUIREMENTS)}",
                                file=self.file, **_where(requirement))
            if isinstance(requirement, list) or (
                    requirement not in SUPPORTED_REQUIREMENTS
                    and requirement not in PRECONDITION_LANGUAGE_REQUIREMENTS):
                raise PddlError(f"unknown requirement {_excerpt(requirement)!r}; expected "
                                f"PDDL requirements such as {', '.join(SUPPORTED_REQUIREMENTS)}",
                                file=self.file, **_where(requirement))
        return [str(requirement) for requirement in declared]

    def normalise_domain(self, tree: SList) -> SList:
        if len(tree) < 2 or tree[0] != "define" or not isinstance(tree[1], list) \
                or len(tree[1]) != 2 or tree[1][0] != "domain":
            raise PddlError("expected (define (domain NAME) ...)", file=self.file,
                            **_where(tree))
        sections = list(tree[2:])
        for section in sections:
            if not isinstance(section, list) or not section or isinstance(section[0], list):
                raise PddlError("expected a section such as (:predicates ...)", file=self.file,
                                **_where(section))
            head = section[0]
            if head in _REFUSED_SECTIONS:
                raise PddlError(f"{_REFUSED_SECTIONS[head]} are not supported; psalm learns "
                                f"STRIPS actions, expected one of: {', '.join(_SECTIONS)}",
                                file=self.file, **_where(head))
            if head not in _SECTIONS:
                raise PddlError(f"unexpected section {_excerpt(head)!r}; expected one of: "
                                f"{', '.join(_SECTIONS)}", file=self.file, **_where(head))
        keys = [str(s[0]) for s in sections]
        out = SList([tree[0], tree[1]])
        requirements = next((s for s in sections if s[0] == ":requirements"), None)
        req_names = self.check_requirements(requirements)
        if ":types" in keys and ":typing" not in req_names:
            self.note("typing_not_declared")
            req_names.append(":typing")
        if ":action-costs" in req_names:
            req_names.remove(":action-costs")
        self.read_predicates(sections)
        self.check_actions(tree, sections)
        for section in sections:
            if section[0] == ":constants":
                self.declared_constants |= {n for n, _ in _parse_typed_list(section[1:],
                                                                             self.file)}
            elif section[0] == ":functions":
                self.read_functions(section)
        body: list[object] = []
        for section in sections:
            head = section[0]
            if head == ":requirements" or head == ":functions":
                continue
            if head == ":types":
                body.append(self.fix_types(section))
            elif head == ":constants":
                fixed_section, names = self.fix_typed_section(section)
                self.constant_types.update((t.name, t.type) for t in names)
                body.append(fixed_section)
            elif head == ":predicates":
                body.append(self.fix_predicates(section))
            elif head == ":action":
                body.append(self.fix_action(section))
            else:
                body.append(section)
        if self.undeclared_constants:
            self.note("undeclared_constants", constants=list(self.undeclared_constants))
            existing = next((s for s in body if isinstance(s, list) and s[0] == ":constants"),
                            None)
            extra = _render_typed_list((c, "object") for c in self.undeclared_constants)
            self.constant_types.update((c, "object") for c in self.undeclared_constants)
            if existing is not None:
                existing.extend(extra)
            else:
                insert_at = 1 if body and body[0][0] == ":types" else 0
                body.insert(insert_at, SList([":constants", *extra]))
        preconditions = [literal for section in body
                         if isinstance(section, list) and section[0] == ":action"
                         for literal in _tree_literals(_action_part(section, ":precondition"))]
        used = set()
        if any(not positive and atom[0] != "=" for positive, atom in preconditions):
            used.add(":negative-preconditions")
            if not NEGATION_REQUIREMENTS & set(req_names):
                self.note("negative_preconditions_not_declared")
                req_names.append(":negative-preconditions")
        if any(atom[0] == "=" for _, atom in preconditions):
            used.add(":equality")
            if not EQUALITY_REQUIREMENTS & set(req_names):
                self.note("equality_not_declared")
                req_names.append(":equality")
        if self.functions:
            self.note("functions_dropped", functions=sorted(self.functions))
        self.requirements = list(req_names)
        # The pddl package is told what psalm supports and what the domain uses of it.
        given = [r for r in req_names if r in SUPPORTED_REQUIREMENTS]
        given += sorted(used - set(given))
        if given:
            out.append(SList([":requirements", *given]))
        out.extend(body)
        return out


def _action_part(section: SList, key: str) -> object:
    for i, item in enumerate(section[:-1]):
        if item == key:
            return section[i + 1]
    return None


# --------------------------------------------------------------------------- pddl package bridge


@functools.cache
def _domain_parser():
    from pddl.parser.domain import DomainParser

    return DomainParser()


@functools.cache
def _problem_parser():
    from pddl.parser.problem import ProblemParser

    return ProblemParser()


@functools.lru_cache(maxsize=256)
def _parsed(kind: str, text: str):
    """The pddl package's reading of ``text``, kept: the same files are read again and again
    (every task of a domain against it, a run's resume, an evaluation), and its parser takes
    most of the time of reading one. Failures are not kept."""
    parser = _domain_parser() if kind == "domain" else _problem_parser()
    return parser(text)


def _call_pddl(kind: str, text: str, file: str | None, exact_positions: bool):
    try:
        return _parsed(kind, _lower_case(text))
    except Exception as exc:  # lark and pddl raise many kinds; each becomes one line
        # The pddl package's transformer keeps state between files: a failure leaves it
        # refusing every later domain ("parser is in an unexpected state"). A fresh one is built.
        _domain_parser.cache_clear()
        _problem_parser.cache_clear()
        line = getattr(exc, "line", None) if exact_positions else None
        column = getattr(exc, "column", None) if exact_positions else None
        expected = getattr(exc, "expected", None) or getattr(exc, "allowed", None)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if expected:
            names = ", ".join(sorted(str(e) for e in expected)[:8])
            message = f"unexpected input; expected one of: {names}"
        else:
            message = first
        raise PddlError(message, file=file, line=line, column=column) from exc


def _formula_literals(formula, where: str, file: str | None) -> list[Literal]:
    from pddl.logic.base import And, Not
    from pddl.logic.predicates import EqualTo
    from pddl.logic.predicates import Predicate as PddlPredicate

    if formula is None:
        return []
    if isinstance(formula, And):
        result = []
        for operand in formula.operands:
            result.extend(_formula_literals(operand, where, file))
        return result
    if isinstance(formula, Not) and isinstance(formula.argument, (PddlPredicate, EqualTo)):
        return [Literal(_atom(formula.argument), positive=False)]
    if isinstance(formula, (PddlPredicate, EqualTo)):
        return [Literal(_atom(formula), positive=True)]
    raise PddlError(f"unsupported formula in {where}: {formula}; psalm handles conjunctions of "
                    "literals", file=file)


def _atom(predicate) -> Atom:
    from pddl.logic.predicates import EqualTo

    if isinstance(predicate, EqualTo):
        return Atom("=", (str(predicate.left).lower(), str(predicate.right).lower()))
    return Atom(str(predicate.name).lower(), tuple(str(term).lower() for term in predicate.terms))


# --------------------------------------------------------------------------- public reading


def read_text(path: str | Path) -> str:
    """The text of a file, which must be UTF-8; a byte that is not is reported where it is."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise PddlError(f"cannot read file: {exc.strerror}", file=str(path)) from exc
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line_start = data.rfind(b"\n", 0, exc.start) + 1
        column = len(data[line_start:exc.start].decode("utf-8", errors="replace")) + 1
        raise PddlError("expected UTF-8 text", file=str(path),
                        line=data.count(b"\n", 0, exc.start) + 1, column=column) from exc


_ROOT_TYPE = re.compile(r"-(\s+)object(?=[\s();]|$)", re.IGNORECASE)


def _blank_root_type(text: str, tree: SList) -> str:
    """Blank out ``- object`` outside ``:types`` (the implicit root type, which the ``pddl``
    package refuses to see written out), keeping every other character where it was so that
    error positions stay right; ``tree`` is the text read."""
    types = next((s for s in tree[2:] if isinstance(s, list) and s and s[0] == ":types"), None)
    low, high = (types.start, types.end) if types is not None else (0, 0)
    return _ROOT_TYPE.sub(
        lambda m: m.group(0) if low <= m.start() < high else " " * len(m.group(0)), text)


def parse_domain(text: str, file: str | None = None, description: str = "",
                 action_descriptions: dict[str, str] | None = None) -> Domain:
    """Parse domain text into a :class:`Domain`, normalising known quirks with warnings."""
    text = clean_text(text)
    tree = read_sexpr(text, file)
    if not _declares_object_type(tree, file):
        text = _blank_root_type(text, tree)  # for the pddl package; psalm reads the tree
    normaliser = _Normaliser(file)
    fixed = normaliser.normalise_domain(tree)
    exact = not normaliser.quirks and not normaliser.rewritten
    source = text if exact else render_sexpr(fixed)
    parsed = _call_pddl("domain", source, file, exact)
    renames = normaliser.type_renames
    types = {renames.get(str(k), str(k)): renames.get(str(v), str(v)) if v else "object"
             for k, v in parsed.types.items()}
    # Names and typed lists as psalm read them, in the file's order; formulas as the pddl
    # package read them.
    constants = tuple(sorted((TypedName(n, t) for n, t in normaliser.constant_types.items()),
                             key=lambda t: t.name))
    predicates = tuple(Predicate(name, params)
                       for name, params in normaliser.predicate_parameters.items())
    descriptions = action_descriptions or {}
    parsed_actions = {str(action.name).lower(): action for action in parsed.actions}
    actions = []
    for name, params in normaliser.action_parameters.items():
        action = parsed_actions[name]
        pre = _formula_literals(action.precondition, f"the precondition of {name}", file)
        eff = _formula_literals(action.effect, f"the effect of {name}", file)
        actions.append(ActionSchema(name, params, descriptions.get(name, ""),
                                    ActionSemantics(pre, eff)))
    return Domain(name=str(parsed.name).lower(), types=types, constants=constants,
                  predicates=predicates, actions=tuple(actions), description=description,
                  renamed_types=renames,
                  inferred_constants=tuple(normaliser.undeclared_constants),
                  requirements=normaliser.requirements)


def _declares_object_type(tree: SList, file: str | None) -> bool:
    for section in tree[2:]:
        if isinstance(section, list) and section and section[0] == ":types":
            return any(name == "object" for name, _ in _parse_typed_list(section[1:], file))
    return False


def parse_task(text: str, domain: Domain, file: str | None = None) -> Task:
    """Parse problem text against ``domain`` (whose type renames and constants it follows)."""
    text = clean_text(text)
    tree = read_sexpr(text, file)
    if "object" not in domain.renamed_types:
        text = _blank_root_type(text, tree)  # for the pddl package; psalm reads the tree
    if len(tree) < 2 or tree[0] != "define" or not isinstance(tree[1], list) \
            or len(tree[1]) != 2 or tree[1][0] != "problem":
        raise PddlError("expected (define (problem NAME) ...)", file=file, **_where(tree))
    quirks: list[str] = []
    fixed = SList(tree[:2])
    constants = {c.name for c in domain.constants}
    goal: list[Literal] = []
    goal_rewritten = False  # for the pddl package, which reads no equality in a goal
    declared: list[tuple[str, object]] = []  # (name, type) of :objects
    facts: list[tuple[str, object]] = []  # (where, atom) of the initial state and the goal
    for section in tree[2:]:
        if not isinstance(section, list) or not section:
            raise PddlError("expected a section such as (:init ...)", file=file,
                            **_where(section))
        head = section[0]
        if head == ":domain":
            _check_domain_name(section, domain, file)
        if head == ":constraints":
            raise PddlError("constraints (:constraints) are not supported; expected the sections "
                            ":domain, :objects, :init, :goal and :metric", file=file,
                            **_where(head))
        if head == ":metric":
            quirks.append("action_costs")
            continue
        if head == ":goal":
            flat = flat_conjunction(section[1]) if len(section) == 2 else None
            if flat is not None and flat is not section[1]:
                section, goal_rewritten = SList([head, flat]), True
            goal = _goal_literals(section, file)
            facts.extend(("the goal", atom) for _, atom in _tree_literals(section[1]))
            if any(lit.atom.is_equality for lit in goal):
                goal_rewritten = True
                section = SList([head, SList(["and"])])
            fixed.append(section)
            continue
        if head == ":init":
            kept = SList([head])
            for fact in section[1:]:
                if isinstance(fact, list) and fact and fact[0] == "=":
                    quirks.append("action_costs")
                    continue
                kept.append(fact)
                facts.append(("the initial state", fact))
            fixed.append(kept)
            continue
        if head == ":objects":
            pairs = _parse_typed_list(section[1:], file)
            _check_object_types(pairs, domain, file)
            declared.extend(pairs)
            shared = [n for n, _ in pairs if n in constants]
            if shared:
                quirks.append("objects_declared_as_domain_constants")
            renamed = any(str(t) in domain.renamed_types for _, t in pairs)
            if renamed:
                quirks.append("type_named_object")
            pairs = [(n, domain.renamed_types.get(str(t), str(t))) for n, t in pairs
                     if n not in constants]
            fixed.append(SList([head, *_render_typed_list(pairs)]))
            continue
        fixed.append(section)
    types = _task_types(declared, domain)
    _check_facts(facts, types, domain, file)
    for quirk in sorted(set(quirks)):
        log.warning("pddl_quirk_normalised", file=file, quirk=quirk)
    exact = not quirks and not goal_rewritten
    source = text if exact else render_sexpr(fixed)
    parsed = _call_pddl("problem", source, file, exact)
    # The objects as psalm read them (see _Normaliser.constant_types).
    objects = tuple(sorted({name: TypedName(name, types[name]) for name, _ in declared
                            if name not in constants}.values(), key=lambda t: t.name))
    init = []
    for fact in parsed.init:
        literals = _formula_literals(fact, "the initial state", file)
        init.extend(lit.atom for lit in literals if lit.positive)
    return Task(name=str(parsed.name).lower(), domain_name=str(parsed.domain_name).lower(),
                objects=objects, init=frozenset(init), goal=tuple(goal))


def _goal_literals(section: SList, file: str | None) -> list[Literal]:
    """The literals of ``(:goal FORMULA)``, read from the tree (the pddl package refuses
    equality in a goal), each once, in the file's order."""
    if len(section) != 2:
        raise PddlError("expected (:goal FORMULA) with one formula", file=file,
                        **_where(section))
    check_literals(section[1], "the goal", file)
    literals = (Literal(Atom(str(atom[0]), tuple(str(arg) for arg in atom[1:])), positive)
                for positive, atom in _tree_literals(section[1]))
    return list(dict.fromkeys(literals))


def _check_domain_name(section: SList, domain: Domain, file: str | None) -> None:
    if len(section) != 2 or isinstance(section[1], list):
        raise PddlError("expected (:domain NAME)", file=file, **_where(section))
    if section[1].lower() != domain.name.lower():
        raise PddlError(f"the task is for domain {str(section[1])!r}, not {domain.name!r}; "
                        f"expected (:domain {domain.name})", file=file, **_where(section[1]))


def _check_object_types(pairs: list[tuple[str, object]], domain: Domain,
                        file: str | None) -> None:
    """Refuse an object of a type the domain does not declare."""
    known = {"object", *domain.types}
    for name, type_node in pairs:
        if isinstance(type_node, list):
            raise PddlError(f"expected a type name for object {name!r}, found a parenthesised "
                            "list", file=file, **_where(type_node))
        if domain.renamed_types.get(str(type_node), str(type_node)) not in known:
            raise PddlError(f"unknown type {str(type_node)!r} of object {name!r}; expected a "
                            f"type the domain declares: {', '.join(sorted(known))}", file=file,
                            **_where(type_node))


def _task_types(pairs: list[tuple[str, object]], domain: Domain) -> dict[str, str]:
    """The type of each name a task may use: the domain's constants, and the task's objects
    (which also type a constant inferred from the actions, as in :func:`adopt_constant_types`)."""
    types = {c.name: c.type for c in domain.constants}
    for name, type_node in pairs:
        if name not in types or (name in domain.inferred_constants and types[name] == "object"):
            types[name] = domain.renamed_types.get(str(type_node), str(type_node))
    return types


def _is_subtype(name: str, ancestor: str, parents: dict[str, str]) -> bool:
    seen: set[str] = set()
    while ancestor != "object" and name != ancestor:
        if name == "object" or name in seen:
            return False
        seen.add(name)
        name = parents.get(name, "object")
    return True


def _check_facts(facts: list[tuple[str, object]], types: dict[str, str], domain: Domain,
                 file: str | None) -> None:
    """Refuse a fact of the initial state or an atom of the goal whose predicate the domain does
    not declare, with another number of arguments than declared, or with an object that is not
    declared or whose type is neither the parameter's type nor below it."""
    parameters = {p.name: p.parameters for p in domain.predicates}
    for where, atom in facts:
        if isinstance(atom, list) and len(atom) == 2 and atom[0] == "not":
            atom = atom[1]
        if not isinstance(atom, list) or not atom or isinstance(atom[0], list):
            raise PddlError(f"expected a fact like (p a b) in {where}", file=file,
                            **_where(atom))
        head = str(atom[0])
        if head in ("and", "not", *_CONSTRUCTS):
            raise PddlError(f"expected a fact like (p a b) in {where}, found ({head} ...)",
                            file=file, **_where(atom))
        if head == "=":
            expected = (TypedName("?x"), TypedName("?y"))
        elif head in parameters:
            expected = parameters[head]
        else:
            raise PddlError(f"unknown predicate {head!r} in {where}; expected one of: "
                            f"{', '.join(sorted(parameters))}", file=file, **_where(atom[0]))
        for arg in atom[1:]:
            if isinstance(arg, list):
                raise PddlError(f"expected an object as an argument of ({head} ...) in "
                                f"{where}, found a parenthesised term", file=file,
                                **_where(arg))
        if len(atom) - 1 != len(expected):
            raise PddlError(f"{render_sexpr(atom)} in {where} has {len(atom) - 1} arguments; "
                            f"expected {len(expected)}", file=file, **_where(atom))
        for arg, parameter in zip(atom[1:], expected):
            if arg not in types:
                raise PddlError(f"unknown object {str(arg)!r} in {render_sexpr(atom)} of "
                                f"{where}; expected an object of :objects or a constant of "
                                "the domain", file=file, **_where(arg))
            if not _is_subtype(types[arg], parameter.type, domain.types):
                raise PddlError(f"object {str(arg)!r} of type {types[arg]} in "
                                f"{render_sexpr(atom)} of {where}; expected type "
                                f"{parameter.type} or one below it, as (:predicates ...) "
                                f"declares {head}",
                                file=file, **_where(arg))


def adopt_constant_types(domain: Domain, task_text: str, file: str | None = None) -> Domain:
    """Give constants inferred from actions the type a task declares for the same name."""
    if not domain.inferred_constants:
        return domain
    tree = read_sexpr(task_text, file)
    declared: dict[str, str] = {}
    for section in tree[2:]:
        if isinstance(section, list) and section and section[0] == ":objects":
            for name, type_node in _parse_typed_list(section[1:], file):
                if not isinstance(type_node, list):  # parse_task refuses it
                    declared[name] = domain.renamed_types.get(str(type_node), str(type_node))
    constants = tuple(
        TypedName(c.name, declared[c.name])
        if c.name in domain.inferred_constants and c.name in declared and c.type == "object"
        else c
        for c in domain.constants)
    return attrs.evolve(domain, constants=constants)


def load_domain(path: str | Path, description: str | None = None) -> Domain:
    """Read a domain file, and the plain-language descriptions in ``domain.nl`` beside it."""
    path = Path(path)
    text = read_text(path)
    if description is None:
        nl = path.with_suffix(".nl")
        description = read_text(nl) if nl.exists() else ""
    domain = parse_domain(text, file=str(path), description=description.strip())
    return attrs.evolve(domain, actions=tuple(
        attrs.evolve(a, description=describe_action(a.name, description)) for a in domain.actions))


def describe_action(action: str, description: str) -> str:
    """The sentence of a domain description that speaks about ``action``, if one does."""
    for raw in description.splitlines():
        line = raw.strip().strip('"')
        lowered = line.lower()
        for prefix in (f"{action}:", f"{action} :", f'{action}" action:', f"the {action} action:",
                       f"{action} action:"):
            if lowered.startswith(prefix):
                return line[len(prefix):].strip() if ":" in prefix else line
    return ""


def load_task(path: str | Path, domain: Domain) -> Task:
    path = Path(path)
    return parse_task(read_text(path), domain, file=str(path))


# --------------------------------------------------------------------------- writing


def _typed(names: Iterable[TypedName]) -> str:
    return " ".join(f"{t.name} - {t.type}" for t in names)


def _conjunction(literals: Iterable[Literal], indent: str) -> str:
    items = sorted(literals, key=lambda lit: (not lit.positive, lit.atom))
    if not items:
        return "(and)"
    return "(and\n" + "".join(f"{indent}  {lit}\n" for lit in items) + f"{indent})"


def render_domain(domain: Domain) -> str:
    """Typed STRIPS PDDL with negative preconditions (and equality where a precondition uses
    it), as Fast Downward and VAL accept it."""
    equality = any(lit.atom.is_equality for action in domain.actions
                   for lit in action.semantics.preconditions)
    requirements = ":strips :typing :negative-preconditions" + (" :equality" if equality else "")
    lines = [f"(define (domain {domain.name})", f"  (:requirements {requirements})"]
    if domain.types:
        by_parent: dict[str, list[str]] = {}
        for name, parent in domain.types.items():
            by_parent.setdefault(parent, []).append(name)
        rendered = " ".join(f"{' '.join(sorted(children))} - {parent}"
                            for parent, children in sorted(by_parent.items()))
        lines.append(f"  (:types {rendered})")
    if domain.constants:
        lines.append(f"  (:constants {_typed(domain.constants)})")
    lines.append("  (:predicates")
    for pred in domain.predicates:
        params = _typed(pred.parameters)
        lines.append(f"    ({pred.name}{' ' + params if params else ''})")
    lines.append("  )")
    for action in domain.actions:
        lines.append(f"  (:action {action.name}")
        lines.append(f"    :parameters ({_typed(action.parameters)})")
        lines.append(f"    :precondition {_conjunction(action.semantics.preconditions, '    ')}")
        lines.append(f"    :effect {_conjunction(action.semantics.effects, '    ')}")
        lines.append("  )")
    lines.append(")")
    return "\n".join(lines) + "\n"


def render_task(task: Task, domain: Domain) -> str:
    constants = {c.name for c in domain.constants}
    objects = [o for o in task.objects if o.name not in constants]
    init = "\n".join(f"    {atom}" for atom in sorted(task.init))
    goal = _conjunction(task.goal, "  ")
    return (f"(define (problem {task.name})\n  (:domain {domain.name})\n"
            f"  (:objects {_typed(objects)})\n  (:init\n{init}\n  )\n  (:goal {goal})\n)\n")


def render_plan(plan: Iterable[object]) -> str:
    return "".join(f"{step}\n" for step in plan)
