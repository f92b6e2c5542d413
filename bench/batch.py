"""Throughput of batch studies: runs per second on one grid, four ways, interleaved.

    python bench/batch.py [--rounds 5] [--duration-s 10] [--seeds 2]

- `pool`: a bare process pool (`concurrent.futures`, one process per CPU) mapping `run_cell`
  over the cells, its start included;
- `executor`: the batch executor (`executor.compute`) on its embedded Dask LocalCluster, its
  start included, every row stored as it comes;
- `cluster`: the executor on a scheduler and two single-threaded workers started by hand
  (`dask scheduler`, `dask worker`), kept up across rounds;
- `command`: `etc-cosim sweep` end to end, for reference: the executor plus the command's own
  start, the figures and the tables it writes.

The same cells every way (a 3 x 2 grid of loss and delay, `--seeds` seeds), a fresh output folder
each time, so no stored row is reused. Prints every round, the medians and the ratios to the
pool, and the ratio of each round's pair (executor / pool) with its median.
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

from etc_cosim.outputs.store import Store
from etc_cosim.shell import executor, sweep
from etc_cosim.shell.batch import Cell, run_cell
from etc_cosim.shell.launch import ETC_COSIM, free_port

LOSSES, DELAYS = [0.0, 0.1, 0.2], [0.0, 5.0]


def _cells(duration_s: float, seeds: int) -> list[Cell]:
    axes = [*sweep.network_axes(LOSSES, DELAYS, ("sample", "command")), sweep.seed_axis(seeds)]
    return sweep.cells(None, [f"run.duration_s={duration_s}"], axes, "memory")


def _pool(cells: list[Cell], workers: int) -> int:
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return len(list(pool.map(run_cell, cells)))


def _executor(cells: list[Cell], workers: int, scheduler: str | None) -> int:
    with tempfile.TemporaryDirectory() as out:
        store = Store(Path(out), {"command": "bench", "fingerprint": "-"})
        rows, computed = executor.compute(cells, store, scheduler, workers, progress=False)
        assert computed == len(cells) and not any(r["error"] for r in rows)
        return computed


def _command(duration_s: float, seeds: int) -> int:
    grid = ["--loss", ",".join(map(str, LOSSES)), "--delay-ms", ",".join(map(str, DELAYS)),
            "--seeds", str(seeds), "--set", f"run.duration_s={duration_s}"]
    with tempfile.TemporaryDirectory() as out:
        subprocess.run([*ETC_COSIM, "sweep", *grid, "--out", out, "--quiet"], check=True,
                       capture_output=True)
        return sum(1 for _ in open(Path(out) / "runs.csv")) - 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--duration-s", type=float, default=10.0)
    ap.add_argument("--seeds", type=int, default=2)
    args = ap.parse_args()
    workers = len(os.sched_getaffinity(0))
    cells = _cells(args.duration_s, args.seeds)
    address = f"tcp://127.0.0.1:{free_port()}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                               "--port", address.rsplit(":", 1)[1], "--no-dashboard"], **quiet)]
    procs += [subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads",
                                "1", "--no-dashboard"], **quiet) for _ in range(workers)]
    try:
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(workers, timeout=60)
        ways = {"pool": lambda: _pool(cells, workers),
                "executor": lambda: _executor(cells, workers, None),
                "cluster": lambda: _executor(cells, workers, address),
                "command": lambda: _command(args.duration_s, args.seeds)}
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
          f"{len(cells)} runs of {args.duration_s:g} s each, {workers} workers)")
    for name, values in rates.items():
        med = statistics.median(values)
        print(f"{name:10}{med:>15.3f}{med / base:>15.2f}")
    pairs = [e / p for e, p in zip(rates["executor"], rates["pool"], strict=True)]
    print(f"executor / pool per round: {', '.join(f'{x:.2f}' for x in pairs)}; median "
          f"{statistics.median(pairs):.2f}")


if __name__ == "__main__":
    main()
