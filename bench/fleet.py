"""Many arms on one fabric: N concurrent lockstep runs (own run ids) sharing one router.

    python bench/fleet.py [--runs 1,2,4,8] [--duration-s 5]

Prints total samples per second for each N and the scaling efficiency against N x one run.
Run i pins its three roles to CPU i mod the CPU count (one run's roles share a core, as in the
single-run default).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from etc_cosim.shell.launch import free_port

CLI = [sys.executable, "-m", "etc_cosim.shell.cli"]


def fleet(n: int, duration_s: float, endpoint: str, tmp: Path) -> tuple[float, list[float]]:
    cpus = sorted(os.sched_getaffinity(0))
    t0 = time.perf_counter()
    procs = [subprocess.Popen([*CLI, "run", "--connect", endpoint, "--run-id", f"fleet-{n}-{i}",
                               "--pin-cpu", str(cpus[i % len(cpus)]), "--set",
                               f"run.duration_s={duration_s}", "--quiet",
                               "--json", str(tmp / f"{n}-{i}.json")])
             for i in range(n)]
    for p in procs:
        if p.wait(timeout=1200) != 0:
            raise SystemExit(f"a run of the fleet of {n} failed")
    span = time.perf_counter() - t0
    walls = [json.loads((tmp / f"{n}-{i}.json").read_text())["wall_time_s"] for i in range(n)]
    return span, walls


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", default="1,2,4,8")
    ap.add_argument("--duration-s", type=float, default=5.0)
    a = ap.parse_args()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen([*CLI, "router", "--listen", endpoint], stdout=subprocess.PIPE,
                              text=True)
    assert router.stdout is not None and router.stdout.readline().startswith("router ready")
    samples = round(a.duration_s / 0.001)
    base = None
    print(f"{'runs':>5}{'samples/s (total)':>20}{'slowest run [s]':>17}{'efficiency':>12}")
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for n in (int(x) for x in a.runs.split(",")):
                _, walls = fleet(n, a.duration_s, endpoint, Path(tmp))
                rate = n * samples / max(walls)   # every run's samples over the slowest run
                base = base or rate / n
                print(f"{n:>5}{rate:>20.0f}{max(walls):>17.2f}{rate / (n * base):>12.2f}",
                      flush=True)
    finally:
        router.terminate()
        router.wait(timeout=10)


if __name__ == "__main__":
    main()
