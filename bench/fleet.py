"""Many arms: what a fleet costs against its arms run one by one.

    python bench/fleet.py [--arms 1,2,4,8] [--duration-s 2] [--reps 5] [--network ideal,can]
    python bench/fleet.py --fabric [--runs 1,2,4,8] [--duration-s 5]

Default: a memory fleet of N arms (one process, the network component between them) against N
times one arm's plain run (no network component), for each network model. Each repetition runs
the plain arm and then the fleet, so that both see the same machine; the medians over the
repetitions are printed, in CPU time of this process (what the runs cost, whatever else the
machine runs) and in wall time. The target is a fleet of N arms at most 1.2 N one-arm runs.

--fabric: N concurrent Zenoh runs (own run ids) sharing one router, total samples per second
and the scaling efficiency against N x one run; run i pins its three roles to CPU i mod the CPU
count (one run's roles share a core, as in the single-run default).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from etc_cosim.shell.launch import free_port

CLI = [sys.executable, "-m", "etc_cosim.shell.cli"]
TARGET = 1.2
NETWORKS = {"ideal": [], "can": ['network.model="can"', "network.bit_rate=1e6",
                                 "network.payload_bytes=8"]}


def _timed(fn) -> tuple[float, float]:
    c0, w0 = time.process_time(), time.perf_counter()
    fn()
    return time.process_time() - c0, time.perf_counter() - w0


def memory_fleet(arms: list[int], duration_s: float, reps: int, networks: list[str]) -> None:
    from etc_cosim import config
    from etc_cosim.shell.fleet import run_fleet
    from etc_cosim.shell.reference import run_memory

    one = config.load(None, [f"run.duration_s={duration_s}"])
    print(f"memory fleet against N one-arm runs: {duration_s:g} s scenario, {reps} "
          "repetitions, each a one-arm run and then the fleet; medians")
    rows, ones_cpu, ones_wall = [], [], []
    for name in networks:
        for n in arms:
            sc = config.load(None, [f"run.duration_s={duration_s}", f"fleet.arms={n}",
                                    *NETWORKS[name]])
            cpu1, wall1, cpun, walln = [], [], [], []
            for _ in range(reps):
                c, w = _timed(lambda: run_memory(one))
                cpu1.append(c)
                wall1.append(w)
                c, w = _timed(lambda sc=sc: run_fleet(sc))
                cpun.append(c)
                walln.append(w)
            ones_cpu += cpu1
            ones_wall += wall1
            rows.append((name, n, statistics.median(cpu1), statistics.median(cpun),
                         statistics.median(walln)))
    # the one-arm run is the same run every time: its median over the whole benchmark is the
    # steadiest baseline on a shared machine; the repetition's own is shown beside it
    base_cpu, base_wall = statistics.median(ones_cpu), statistics.median(ones_wall)
    print(f"one arm: median {base_cpu:.3f} s CPU, {base_wall:.3f} s wall over "
          f"{len(ones_cpu)} runs")
    print(f"{'network':9}{'arms':>5}{'fleet cpu [s]':>15}{'cpu / (N one)':>15}"
          f"{'wall / (N one)':>16}{'same-rep cpu ratio':>20}  target <= {TARGET:g}")
    for name, n, c1, cn, wn in rows:
        ratio = cn / (n * base_cpu)
        print(f"{name:9}{n:>5}{cn:>15.3f}{ratio:>15.3f}{wn / (n * base_wall):>16.3f}"
              f"{cn / (n * c1):>20.3f}  {'ok' if ratio <= TARGET else 'MISSED'}", flush=True)


def fabric(n: int, duration_s: float, endpoint: str, tmp: Path) -> tuple[float, list[float]]:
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


def fabric_runs(runs: list[int], duration_s: float) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen([*CLI, "router", "--listen", endpoint], stdout=subprocess.PIPE,
                              text=True)
    assert router.stdout is not None and router.stdout.readline().startswith("router ready")
    samples = round(duration_s / 0.001)
    base = None
    print(f"{'runs':>5}{'samples/s (total)':>20}{'slowest run [s]':>17}{'efficiency':>12}")
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for n in runs:
                _, walls = fabric(n, duration_s, endpoint, Path(tmp))
                rate = n * samples / max(walls)   # every run's samples over the slowest run
                base = base or rate / n
                print(f"{n:>5}{rate:>20.0f}{max(walls):>17.2f}{rate / (n * base):>12.2f}",
                      flush=True)
    finally:
        router.terminate()
        router.wait(timeout=10)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fabric", action="store_true",
                    help="N concurrent Zenoh runs on one router instead")
    ap.add_argument("--arms", default="1,2,4,8")
    ap.add_argument("--runs", default="1,2,4,8", help="--fabric: the numbers of runs")
    ap.add_argument("--duration-s", type=float)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--network", default="ideal,can", help=f"of {', '.join(NETWORKS)}")
    a = ap.parse_args()
    if a.fabric:
        fabric_runs([int(x) for x in a.runs.split(",")], a.duration_s or 5.0)
        return
    networks = [x.strip() for x in a.network.split(",")]
    unknown = [x for x in networks if x not in NETWORKS]
    if unknown:
        raise SystemExit(f"--network: unknown {unknown}, expected some of {list(NETWORKS)}")
    memory_fleet([int(x) for x in a.arms.split(",")], a.duration_s or 2.0, a.reps, networks)


if __name__ == "__main__":
    main()
