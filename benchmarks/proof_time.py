"""Time the proofs behind a run's ``undecided`` on the state saved in its directory.

The settled stop rule asks, of every literal left open, whether a proof over the task's
reachable states calls it undecidable (:mod:`psalm_core.reach`). This loads a run's saved
state and times that question, as the run asks it when its sampler has nothing left to try
and in its summary::

    python benchmarks/proof_time.py RUN_DIR [RUN_DIR ...]

It prints the seconds, the open items and a digest of what they say, so that two versions of
the proofs can be compared on one saved run (their answers must agree). The run directory
is only read.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import time

import structlog

from psalm_core.loop import load_state, undecided_of


def time_proofs(run_dir: str) -> dict:
    state = load_state(run_dir, "to time")
    started = time.perf_counter()
    undecided = undecided_of(state.components)
    seconds = time.perf_counter() - started
    digest = hashlib.sha256(json.dumps(undecided, sort_keys=True).encode()).hexdigest()[:12]
    return {"run_dir": run_dir, "iteration": state.iteration, "seconds": round(seconds, 2),
            "open_items": sum(len(items) for items in undecided.values()), "digest": digest}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    args = parser.parse_args()
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR))
    for run_dir in args.run_dirs:
        print(json.dumps(time_proofs(run_dir)), flush=True)


if __name__ == "__main__":
    main()
