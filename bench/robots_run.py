"""Wall time of the 40 s scenario of each arm on the memory transport, side by side.

    python bench/robots_run.py [--runs 3] [--duration-s 40] [--arm panda --arm chain3 ...]

Runs are interleaved (one of each arm per round), so the machine's noise falls on all of them
alike. Prints every run, the median wall time per arm, us per sample, the ratio to the paper's
closed-form two-link arm, the speed-up over real time, and the ratio of CPU times (steadier than
wall time on a shared machine). Targets: the Panda <= 4 s, the 3-link chain <= 3 s.
Needs the robots extra.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from etc_cosim import config
from etc_cosim.shell.reference import run_memory

SCENARIOS = Path(__file__).parents[1] / "scenarios"
ARMS = {"two_link": None, "chain3": SCENARIOS / "chain3.toml", "panda": SCENARIOS / "panda.toml",
        "ur5": SCENARIOS / "ur5.toml"}
TARGET_S = {"panda": 4.0, "chain3": 3.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--duration-s", type=float, default=40.0)
    ap.add_argument("--arm", action="append", choices=list(ARMS),
                    help="arms to run (default: all); two_link is always run, as the reference")
    args = ap.parse_args()
    arms = ["two_link", *[a for a in (args.arm or list(ARMS)) if a != "two_link"]]
    scs = {a: config.load(ARMS[a], [f"run.duration_s={args.duration_s}"]) for a in arms}
    walls: dict[str, list[float]] = {a: [] for a in arms}
    cpus: dict[str, list[float]] = {a: [] for a in arms}
    for i in range(args.runs):
        for a in arms:
            t0, c0 = time.perf_counter(), time.process_time()
            out = run_memory(scs[a])
            walls[a].append(time.perf_counter() - t0)
            cpus[a].append(time.process_time() - c0)
            worst = max(out.report["tracking"]["abs_e_p_final"])
            print(f"round {i + 1} {a:9} {walls[a][-1]:7.3f} s wall {cpus[a][-1]:7.3f} s CPU   "
                  f"final max |e_p| {worst:.2e} rad", flush=True)
    ref = statistics.median(walls["two_link"])
    cpu_ref = statistics.median(cpus["two_link"])
    print(f"\n{'arm':9} {'joints':>6} {'median':>9} {'us/sample':>10} {'x two_link':>11} "
          f"{'x real time':>12} {'CPU x two_link':>15}  target")
    for a in arms:
        med, sc = statistics.median(walls[a]), scs[a]
        cpu_ratio = statistics.median(cpus[a]) / cpu_ref
        target = (f"<= {TARGET_S[a] * args.duration_s / 40:g} s: "
                  f"{'met' if med <= TARGET_S[a] * args.duration_s / 40 else 'MISSED'}"
                  if a in TARGET_S else "")
        print(f"{a:9} {sc.n_joints:6d} {med:8.3f}s {1e6 * med / sc.run.samples:10.1f} "
              f"{med / ref:11.2f} {sc.run.duration_s / med:12.1f} {cpu_ratio:15.2f}  {target}")


if __name__ == "__main__":
    main()
