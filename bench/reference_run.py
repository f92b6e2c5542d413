"""Wall time of the default 40 s scenario on the memory transport (median of N runs).

    python bench/reference_run.py [--runs 5] [--profile]

Prints every run, the median, the speed-up over real time and, with --profile, where the time
goes (cProfile, top functions by own time).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import time

from etc_cosim import config
from etc_cosim.shell.reference import run_memory


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args()
    sc = config.load(None, args.overrides)
    walls = []
    for i in range(args.runs):
        t0 = time.perf_counter()
        run_memory(sc)
        walls.append(time.perf_counter() - t0)
        print(f"run {i + 1}: {walls[-1]:.3f} s")
    med = statistics.median(walls)
    print(f"memory transport, {sc.run.samples} samples: median {med:.3f} s over {args.runs} runs, "
          f"{sc.run.duration_s / med:.1f}x real time, {1e6 * med / sc.run.samples:.1f} us/sample")
    if args.profile:
        prof = cProfile.Profile()
        prof.runcall(run_memory, sc)
        pstats.Stats(prof).sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    main()
