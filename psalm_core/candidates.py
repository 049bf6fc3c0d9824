"""The literals an action could have as preconditions or effects, before anything is observed.

A candidate is a predicate applied to distinct terms of the action: its parameters and the
domain's constants, each placed only where its type fits the predicate's argument type (a
subtype of it). Both polarities are effect candidates (a negative effect is a delete), and
precondition candidates where the domain's requirements allow negative preconditions (termes
declares ``:negative-preconditions``; a domain declaring only ``:strips`` and ``:typing`` has
positive ones alone). Literals that repeat a term, such as ``(on ?x ?x)``,
are left out: none of the benchmark domains uses one, and with them every action would carry a
set of literals that no execution can ever decide.

Where the domain declares ``:equality``, ``(= ?x ?y)`` over two terms whose types can hold the
same object is a precondition candidate in both polarities (``(not (= ?x ?y))`` needs no
``:negative-preconditions``), written with its terms in the action's order, parameters before
constants. Equality is never an effect.
"""

from __future__ import annotations

import functools
import itertools
import re

from psalm_core.types import ActionSchema, Atom, Domain, Literal


def candidate_atoms(domain: Domain, schema: ActionSchema) -> tuple[Atom, ...]:
    """Every atom over the action's parameters and the domain's constants, sorted."""
    terms = _terms(domain, schema)
    found: list[Atom] = []
    for predicate in domain.predicates:
        pools = [[name for name, type_name in terms if domain.is_subtype(type_name, p.type)]
                 for p in predicate.parameters]
        for args in itertools.product(*pools):
            if len(set(args)) == len(args):
                found.append(Atom(predicate.name, args))
    return tuple(sorted(set(found)))


def _terms(domain: Domain, schema: ActionSchema) -> list[tuple[str, str]]:
    return [(p.name, p.type) for p in schema.parameters] + [(c.name, c.type)
                                                            for c in domain.constants]


def equality_atoms(domain: Domain, schema: ActionSchema) -> tuple[Atom, ...]:
    """``(= s t)`` for two distinct terms, not both constants, of types that can hold the same
    object; none unless the domain's requirements allow equality."""
    if not domain.allows_equality:
        return ()
    terms = _terms(domain, schema)
    variables = len(schema.parameters)
    found = []
    for i in range(variables):
        first, first_type = terms[i]
        for second, second_type in terms[i + 1:]:
            if domain.is_subtype(first_type, second_type) or \
                    domain.is_subtype(second_type, first_type):
                found.append(Atom("=", (first, second)))
    return tuple(found)


def canonical_equality(atom: Atom, schema: ActionSchema, constants: tuple[str, ...]
                       ) -> Atom | None:
    """An equality over the action's terms in candidate order; None where both terms are the
    same (always true)."""
    first, second = atom.args
    if first == second:
        return None
    order = {name: i for i, name in enumerate((*schema.variables, *constants))}
    if order.get(first, len(order)) > order.get(second, len(order)):
        first, second = second, first
    return Atom("=", (first, second))


def candidate_literals(domain: Domain, schema: ActionSchema) -> tuple[Literal, ...]:
    """Both polarities of every candidate atom (the effect candidates)."""
    return tuple(Literal(atom, positive) for atom in candidate_atoms(domain, schema)
                 for positive in (True, False))


def precondition_candidates(domain: Domain, schema: ActionSchema) -> tuple[Literal, ...]:
    """The candidate literals a precondition may hold: negative ones only where the domain's
    requirements allow them. An error that reports a negative one anyway widens the set."""
    equalities = tuple(Literal(atom, positive) for atom in equality_atoms(domain, schema)
                       for positive in (True, False))
    if domain.allows_negative_preconditions:
        return candidate_literals(domain, schema) + equalities
    return tuple(Literal(atom, True) for atom in candidate_atoms(domain, schema)) + equalities


@functools.lru_cache(maxsize=262144)
def as_literal(value: Literal | str) -> Literal:
    """A literal, or its text as older run states saved it, as a literal."""
    return parse_literal(value) if isinstance(value, str) else value


def literal_text(literal: Literal) -> str:
    """``str(literal)``, cached: the run state is pickled every iteration, literals as text."""
    return str(literal)


_TOKEN = re.compile(r"[()]|[^\s()]+")


@functools.lru_cache(maxsize=65536)
def parse_literal(text: str) -> Literal:
    """The inverse of ``str(Literal)``: ``(on ?x b)`` or ``(not (on ?x b))``."""
    tokens = _TOKEN.findall(text.lower())
    positive = True
    if len(tokens) > 2 and tokens[1] == "not":
        positive = False
        tokens = tokens[2:-1]
    if len(tokens) < 3 or tokens[0] != "(" or tokens[-1] != ")":
        raise ValueError(f"not a literal: {text!r}")
    return Literal(Atom(tokens[1], tuple(tokens[2:-1])), positive)
