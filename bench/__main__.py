"""Run every benchmark: `python -m bench [name ...]` (names: ingest, identify, gaps, traces, fleet)."""

from __future__ import annotations

import importlib
import sys
import time

BENCHES = ["bench_ingest", "bench_identify", "bench_gaps", "bench_fleet"]


def main(argv: list[str]) -> int:
    wanted = [f"bench_{a}" for a in argv] or BENCHES
    failed = []
    for name in wanted:
        try:
            mod = importlib.import_module(f"bench.{name}")
        except ModuleNotFoundError as exc:
            print(f"== {name}: not available ({exc})")
            failed.append(name)
            continue
        print(f"== {name}")
        t0 = time.perf_counter()
        mod.main()
        print(f"== {name} done in {time.perf_counter() - t0:.1f} s\n")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
