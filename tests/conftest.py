"""Shared fixtures: the reference benchmark set in ../shared, when it is there, and learning
runs on it that several tests assert on."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from pathlib import Path

import pytest

from psalm_core.config import named_config
from psalm_core.loop import Learner
from psalm_core.problems import PAPER_TRAINING_TASK, find_reference_set, load_domain_folder

# Tests may import litellm before psalm's client can say this: without it, litellm fetches its
# price map from the network in a background thread.
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")


# NOTE: a child started with a preexec_fn is forked, not vforked, and a fork copies the page
# tables of all the memory the process holds: VAL took 20 ms to run from a test process of
# 80 MB and 85 ms from one of 600 MB. psalm's backends need none where util-linux's setpriv is
# installed (see psalm_core.processes.start), but some tests start children that do. Hence two
# things. Tests that drive litellm (250 MB once imported, for good) are marked ``litellm``,
# and those of another large library ``heavy_import`` (pddlgym: 130 MB), and run after all
# others; and after each test the C heap gives back to the system what the test freed. Within
# each of the two groups, tests marked ``long`` (several seconds each) go first: under
# pytest-xdist, a long test handed out last keeps one worker busy while the others have
# nothing left to do.
def pytest_configure(config):
    config.addinivalue_line("markers", "litellm: drives litellm (run after the other tests)")
    config.addinivalue_line("markers",
                            "heavy_import: imports a large library (run after the other tests)")
    config.addinivalue_line("markers", "long: takes several seconds (run first in its group)")


def pytest_collection_modifyitems(config, items):
    def order(item) -> tuple[bool, bool]:
        late = (item.get_closest_marker("litellm") is not None
                or item.get_closest_marker("heavy_import") is not None)
        return late, item.get_closest_marker("long") is None

    items.sort(key=order)


def _load_malloc_trim():
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
    except (OSError, AttributeError):  # not glibc
        return None


_malloc_trim = _load_malloc_trim()


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item, nextitem):
    if _malloc_trim is not None:
        _malloc_trim(0)


DOMAINS = ("barman", "blocksworld", "floortile", "grippers", "storage", "termes", "tyreworld")
TRAINING_TASK = {"barman": 1, "blocksworld": 2, "floortile": 1, "grippers": 2, "storage": 3,
                 "termes": 1, "tyreworld": 1}


def reference_root() -> Path | None:
    return find_reference_set(__file__)


def _benchmark_module(name: str):
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def lower_bound():
    """benchmarks/lower_bound.py as a module: the bounds and the decidable literals."""
    return _benchmark_module("lower_bound")


@pytest.fixture(scope="session")
def olam_side_by_side():
    """benchmarks/olam_side_by_side.py as a module: the copies in other action orders."""
    return _benchmark_module("olam_side_by_side")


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


@pytest.fixture(scope="session")
def explore_run(reference, tmp_path_factory):
    """``explore_run("storage", seed=0)`` -> ``(summary, run_dir)``: the ``explore``
    configuration learning a reference domain from its training task, on the simulator with
    the real Fast Downward. Each run is made once a session; the tests that read it must not
    change its run directory."""
    runs = {}

    def run(name: str, seed: int = 0):
        if (name, seed) not in runs:
            folder = reference(name)
            run_dir = tmp_path_factory.mktemp(f"explore-{name}-s{seed}") / "run"
            learner = Learner.create(named_config("explore").evolve(seed=seed),
                                     folder.domain.skeleton(),
                                     folder.task(PAPER_TRAINING_TASK[name]),
                                     true_domain=folder.domain, run_dir=run_dir,
                                     domain_label=name)
            runs[name, seed] = (learner.run(), run_dir)
        return runs[name, seed]

    return run
