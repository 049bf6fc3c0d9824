"""The test suite's wall time here beside an earlier checkout's, measured in turns.

    python benchmarks/suite_time.py --baseline-dir DIR --baseline-python PY [--rounds N]
        [--baseline-args "-q"] [--args "-q -n auto"]

DIR is a checkout of an earlier commit (``git worktree add DIR COMMIT``) and PY the Python of
a virtual environment with that checkout installed as the README of then said. Each round
runs the earlier suite and then this one (``python -m pytest ARGS`` in each folder, with the
environment ``.ci/run`` exports), and prints both wall times and their ratio. A machine that
others share runs faster and slower by the minute: only times taken in turns compare.
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def _run(python: str, folder: Path, args: list[str]) -> tuple[float, str]:
    env = {**os.environ, "PSALM_REQUIRE_BROWSER": "1", "PSALM_REQUIRE_ADAPTERS": "1"}
    started = time.perf_counter()
    done = subprocess.run([python, "-m", "pytest", "-p", "no:cacheprovider", *args], cwd=folder,
                          env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - started
    last = (done.stdout.strip().splitlines() or ["(no output)"])[-1]
    if done.returncode != 0:
        sys.exit(f"suite_time: the suite in {folder} failed (exit {done.returncode}): {last}")
    return seconds, last


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-dir", type=Path, required=True)
    parser.add_argument("--baseline-python", required=True)
    parser.add_argument("--baseline-args", default="-q")
    parser.add_argument("--python", default=sys.executable)
    parser.add_argument("--args", default="-q -n auto")
    parser.add_argument("--rounds", type=int, default=1)
    options = parser.parse_args(argv)
    print("round  baseline s  this s  ratio")
    ratios = []
    for number in range(1, options.rounds + 1):
        before, before_line = _run(options.baseline_python, options.baseline_dir,
                                   shlex.split(options.baseline_args))
        now, now_line = _run(options.python, HERE, shlex.split(options.args))
        ratios.append(now / before)
        print(f"{number:5d}  {before:10.1f}  {now:6.1f}  {now / before:5.2f}"
              f"    ({before_line} | {now_line})", flush=True)
    if len(ratios) > 1:
        print(f"ratio over {len(ratios)} rounds: {min(ratios):.2f} to {max(ratios):.2f}")


if __name__ == "__main__":
    main()
