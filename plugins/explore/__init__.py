"""The ``explore`` trajectory sampler: trajectories chosen for what they settle.

See :mod:`.sampler`. It is meant to run with the ``settled`` memory and the ``settling``
generator (named configuration ``explore``).
"""

from __future__ import annotations

from psalm_core.hookspecs import Register, hookimpl
from psalm_plugins.explore.sampler import ExploreSampler, build_explore

__all__ = ["ExploreSampler", "build_explore"]


@hookimpl
def psalm_register_trajectory_samplers(register: Register) -> None:
    register("explore", build_explore)
