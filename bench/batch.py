"""Throughput of batch studies: runs per second on one grid, three ways, interleaved.

    python bench/batch.py [--rounds 3] [--duration-s 10]

- `pool`: the hand-written process pool the sweep used before Dask (one process per CPU,
  `concurrent.futures`), running the same cells;
- `embedded`: `etc-cosim sweep` on its embedded Dask LocalCluster (the default);
- `cluster`: `etc-cosim sweep --scheduler` on a scheduler and two single-threaded workers
  started by hand (`dask scheduler`, `dask worker`), kept up across rounds.

Each round runs all three in turn on a fresh output folder, so no stored row is reused. Prints
every round, the medians and the ratios to the pool.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from etc_cosim.shell import sweep
from etc_cosim.shell.batch import run_cell
from etc_cosim.shell.launch import ETC_COSIM, free_port

GRID = ["--loss", "0,0.1,0.2", "--delay-ms", "0,5", "--seeds", "2"]


def _pool(duration_s: float) -> int:
    axes = [*sweep.network_axes([0.0, 0.1, 0.2], [0.0, 5.0], ("sample", "command")),
            sweep.seed_axis(2)]
    cells = sweep.cells(None, [f"run.duration_s={duration_s}"], axes, "memory")
    with ProcessPoolExecutor(max_workers=len(os.sched_getaffinity(0))) as pool:
        return len(list(pool.map(run_cell, cells)))


def _sweep(duration_s: float, extra: list[str]) -> int:
    with tempfile.TemporaryDirectory() as out:
        subprocess.run([*ETC_COSIM, "sweep", *GRID, "--set", f"run.duration_s={duration_s}",
                        "--out", out, "--quiet", *extra], check=True, capture_output=True)
        return sum(1 for _ in open(Path(out) / "runs.csv")) - 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--duration-s", type=float, default=10.0)
    args = ap.parse_args()
    address = f"tcp://127.0.0.1:{free_port()}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                               "--port", address.rsplit(":", 1)[1], "--no-dashboard"], **quiet)]
    procs += [subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads",
                                "1", "--no-dashboard"], **quiet) for _ in range(2)]
    try:
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        ways = {"pool": lambda: _pool(args.duration_s),
                "embedded": lambda: _sweep(args.duration_s, []),
                "cluster": lambda: _sweep(args.duration_s, ["--scheduler", address])}
        rates: dict[str, list[float]] = {w: [] for w in ways}
        for r in range(args.rounds):
            for name, fn in ways.items():
                t0 = time.perf_counter()
                n = fn()
                wall = time.perf_counter() - t0
                rates[name].append(n / wall)
                print(f"round {r + 1} {name:9} {n} runs in {wall:6.2f} s: {n / wall:.3f} runs/s",
                      flush=True)
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
    base = statistics.median(rates["pool"])
    print(f"\n{'way':10}{'median runs/s':>15}{'ratio to pool':>15}   ({args.rounds} rounds, "
          f"12 runs of {args.duration_s:g} s each)")
    for name, values in rates.items():
        med = statistics.median(values)
        print(f"{name:10}{med:>15.3f}{med / base:>15.2f}")


if __name__ == "__main__":
    main()
