"""The input fuzz tests (tests/test_fuzz.py) run long: many random examples a test, a new random
seed each run, for a maintainer to leave running for minutes.

    python benchmarks/fuzz_long.py                 # 2000 examples a test
    python benchmarks/fuzz_long.py --examples 20000 -k actions

The suite runs the same tests derandomized with a few dozen examples each, in seconds. A
failure prints hypothesis's smallest failing input and the ``@reproduce_failure`` line that
replays it; fix the defect and add the input to a test.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=2000, help="random examples a test (default 2000)")
    parser.add_argument("-k", default=None, help="only the tests whose names match (pytest -k)")
    args = parser.parse_args()
    if args.examples < 1:
        parser.error("--examples must be >= 1")
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(ROOT / "tests" / "test_fuzz.py"),
               "--hypothesis-show-statistics"]
    if args.k:
        command += ["-k", args.k]
    start = time.perf_counter()
    done = subprocess.run(command, env={**os.environ, "TROOPERS_FUZZ_EXAMPLES": str(args.examples)})
    print(f"{args.examples} examples a test in {time.perf_counter() - start:.0f} s: "
          f"{'no input raised anything but a TroopersError' if done.returncode == 0 else 'FAILED'}")
    return done.returncode


if __name__ == "__main__":
    sys.exit(main())
