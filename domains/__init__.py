"""The seven domains of the PSALM paper, written for psalm, with ten generated tasks each.

Each folder holds ``domain.pddl`` (semantically equal to the published benchmark domain, but
needing none of the loader's quirk fixes), ``domain.nl`` (a plain-language description with
one ``action-name: ...`` line per action) and tasks ``p01.pddl`` .. ``p10.pddl`` made by
:mod:`psalm_domains.generators`. They are registered like any plugin's domains.
"""

from __future__ import annotations

from pathlib import Path

from psalm_core.errors import UnknownComponentError
from psalm_core.hookspecs import Register, hookimpl

DOMAIN_NAMES = ("barman", "blocksworld", "floortile", "grippers", "storage", "termes",
                "tyreworld")


def bundled_domain_dir(name: str) -> Path:
    """The folder of a bundled domain, holding ``domain.pddl``, ``domain.nl`` and tasks."""
    if name not in DOMAIN_NAMES:
        raise UnknownComponentError("bundled domain", name, DOMAIN_NAMES)
    return Path(__file__).resolve().parent / name


@hookimpl
def psalm_register_domains(register: Register) -> None:
    for name in DOMAIN_NAMES:
        register(name, bundled_domain_dir(name))
