"""Compare two domains: what a candidate (a learned or hand-written domain) gets wrong.

Used to check the bundled domains against the published ones and to show a learned domain
beside the true one. Actions are matched by name and their parameters by position: the
candidate's variables are renamed to the reference's before literals are compared, so
``(on ?a ?b)`` in a candidate matches ``(on ?x ?y)`` in the reference when ``?a`` and ``?x``
are both the first parameter. Each difference is one line that names the action or
predicate first, for example ``stack: precondition (clear ?y) missing``.
"""

from __future__ import annotations

from collections.abc import Iterable

from psalm_core.types import ActionSchema, Domain, Literal, TypedName


def domain_differences(reference: Domain, candidate: Domain) -> list[str]:
    """Every way ``candidate`` differs from ``reference``; empty when they mean the same.

    Type names are compared as the loader left them. A predicate argument or constant whose
    type is a sub- or supertype of the reference's counts as equal: published domains often
    type predicates more loosely than their actions use them (storage's ``in``, tyreworld's
    untyped predicates), and that changes no plan.
    """
    lines: list[str] = []
    lines += _type_differences(reference, candidate)
    lines += _constant_differences(reference, candidate)
    lines += _predicate_differences(reference, candidate)
    lines += _action_differences(reference, candidate)
    return lines


def semantically_equal(a: Domain, b: Domain) -> bool:
    """Whether ``a`` and ``b`` have the same types, predicates, actions and literals."""
    return not domain_differences(a, b)


def _type_differences(reference: Domain, candidate: Domain) -> list[str]:
    lines = []
    for name in sorted(reference.types.keys() - candidate.types.keys()):
        lines.append(f"type {name} missing")
    for name in sorted(candidate.types.keys() - reference.types.keys()):
        lines.append(f"type {name} extra")
    for name in sorted(reference.types.keys() & candidate.types.keys()):
        expected, found = reference.types[name], candidate.types[name]
        if expected != found:
            lines.append(f"type {name}: parent {found}, expected {expected}")
    return lines


def _related(reference: Domain, candidate: Domain, expected: str, found: str) -> bool:
    """Whether one type lies above the other in either domain's hierarchy."""
    return any(domain.is_subtype(found, expected) or domain.is_subtype(expected, found)
               for domain in (reference, candidate))


def _constant_differences(reference: Domain, candidate: Domain) -> list[str]:
    expected = {c.name: c.type for c in reference.constants}
    found = {c.name: c.type for c in candidate.constants}
    lines = [f"constant {name} missing" for name in sorted(expected.keys() - found.keys())]
    lines += [f"constant {name} extra" for name in sorted(found.keys() - expected.keys())]
    for name in sorted(expected.keys() & found.keys()):
        if not _related(reference, candidate, expected[name], found[name]):
            lines.append(f"constant {name}: type {found[name]}, expected {expected[name]}")
    return lines


def _predicate_differences(reference: Domain, candidate: Domain) -> list[str]:
    expected = {p.name: p for p in reference.predicates}
    found = {p.name: p for p in candidate.predicates}
    lines = [f"predicate {name} missing" for name in sorted(expected.keys() - found.keys())]
    lines += [f"predicate {name} extra" for name in sorted(found.keys() - expected.keys())]
    for name in sorted(expected.keys() & found.keys()):
        want, got = expected[name], found[name]
        if want.arity != got.arity:
            lines.append(f"predicate {name}: arity {got.arity}, expected {want.arity}")
            continue
        for position, (w, g) in enumerate(zip(want.parameters, got.parameters), start=1):
            if not _related(reference, candidate, w.type, g.type):
                lines.append(f"predicate {name}: argument {position} type {g.type}, "
                             f"expected {w.type}")
    return lines


def _action_differences(reference: Domain, candidate: Domain) -> list[str]:
    expected = {a.name: a for a in reference.actions}
    found = {a.name: a for a in candidate.actions}
    lines = [f"action {name} missing" for name in sorted(expected.keys() - found.keys())]
    lines += [f"action {name} extra" for name in sorted(found.keys() - expected.keys())]
    for schema in reference.actions:
        if schema.name in found:
            lines += _schema_differences(schema, found[schema.name])
    return lines


def _schema_differences(reference: ActionSchema, candidate: ActionSchema) -> list[str]:
    name = reference.name
    lines = []
    if len(reference.parameters) != len(candidate.parameters):
        lines.append(f"{name}: {len(candidate.parameters)} parameters, expected "
                     f"{len(reference.parameters)}")
    for position, (want, got) in enumerate(zip(reference.parameters, candidate.parameters),
                                           start=1):
        if want.type != got.type:
            lines.append(f"{name}: parameter {position} ({want.name}) type {got.type}, "
                         f"expected {want.type}")
    renaming = _renaming(reference.parameters, candidate.parameters)
    for part, want_literals, got_literals in (
            ("precondition", reference.semantics.preconditions,
             candidate.semantics.preconditions),
            ("effect", reference.semantics.effects, candidate.semantics.effects)):
        got_renamed = {lit.substitute(renaming) for lit in got_literals}
        lines += [f"{name}: {part} {lit} missing" for lit in _sorted(want_literals - got_renamed)]
        lines += [f"{name}: {part} {lit} extra" for lit in _sorted(got_renamed - want_literals)]
    return lines


def _renaming(reference: Iterable[TypedName], candidate: Iterable[TypedName]) -> dict[str, str]:
    """The candidate's variable at each position mapped to the reference's variable there."""
    return {got.name: want.name for want, got in zip(reference, candidate)}


def _sorted(literals: Iterable[Literal]) -> list[Literal]:
    return sorted(literals, key=lambda lit: (lit.atom, not lit.positive))
