"""`make fuzz`: the reader fuzz targets of tests/fuzz_targets.py with 10^4 examples each."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from hypothesis import HealthCheck, given, settings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from fuzz_targets import check_ingest, mutated, random_bytes, random_text, tag_text  # noqa: E402

N = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000


def main() -> None:
    for name, strat in (("random_bytes", random_bytes), ("random_text", random_text), ("mutated", mutated()),
                          ("tag_text", tag_text)):
        t0 = time.perf_counter()

        @settings(max_examples=N, deadline=None, suppress_health_check=list(HealthCheck), database=None)
        @given(strat)
        def target(case):
            check_ingest(*case)

        target()
        print(f"fuzz {name}: {N} examples, no crash, no hang ({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
