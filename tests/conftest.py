"""Shared fixtures: the reference benchmark set in ../shared, when it is there."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from psalm_core.problems import find_reference_set, load_domain_folder

# Test modules import litellm (pytest.importorskip) before psalm's client can say this: without
# it, litellm fetches its price map from the network in a background thread.
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

DOMAINS = ("barman", "blocksworld", "floortile", "grippers", "storage", "termes", "tyreworld")
TRAINING_TASK = {"barman": 1, "blocksworld": 2, "floortile": 1, "grippers": 2, "storage": 3,
                 "termes": 1, "tyreworld": 1}


def reference_root() -> Path | None:
    return find_reference_set(__file__)


@pytest.fixture(scope="session")
def llmp() -> Path:
    root = reference_root()
    if root is None:
        pytest.skip("the reference benchmark set ../shared/benchmarks/llmp is not present")
    return root


@pytest.fixture(scope="session")
def reference(llmp):
    """``reference("grippers")`` -> the loaded DomainFolder of the reference set."""
    cache = {}

    def load(name: str):
        if name not in cache:
            cache[name] = load_domain_folder(llmp / name)
        return cache[name]

    return load
