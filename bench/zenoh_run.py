"""Wall time of the default scenario on the memory transport and on Zenoh lockstep, side by side.

    python bench/zenoh_run.py [--runs 5] [--duration-s 40] [--variant default --variant pinned]

Runs are interleaved (memory, then each Zenoh variant, repeated) so that machine noise hits all
alike; prints every run, the medians and the Zenoh/memory ratios. The wall time is the plant's
own (first sample to last), as the report gives it; start-up of the processes is not included.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import tempfile
from pathlib import Path

from etc_cosim.shell.launch import ETC_COSIM

VARIANTS = {
    "default": [],                                  # unpinned, the hot link on
    "callbacks": ["--no-hot-link"],                 # every link through a Python callback
    "pinned": ["--pin-cpu", "0"],                   # every role on CPU 0
    "callbacks-pinned": ["--no-hot-link", "--pin-cpu", "0"],
    "lowlatency": ["--lowlatency"],
    "fifo": ["--rt-priority", "10"],                # every process SCHED_FIFO (needs root)
    "fifo-pinned": ["--rt-priority", "10", "--pin-cpu", "0"],
    "secure": ["--secure", "CERTS"],                # mutual TLS, client mode, the router's ACL
}


def run_once(args: list[str], duration_s: float) -> float:
    """The plant's wall time, or NaN (printed, and left out of the median) if the run failed."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.json"
        res = subprocess.run([*ETC_COSIM, "run", *args, "--set",
                              f"run.duration_s={duration_s}", "--quiet", "--json", str(out)],
                             timeout=600, capture_output=True, text=True)
        if res.returncode != 0:
            print(f"  run {' '.join(args)} failed: {res.stderr.strip().splitlines()[-1:]}")
            return math.nan
        return float(json.loads(out.read_text())["wall_time_s"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--duration-s", type=float, default=40.0)
    ap.add_argument("--variant", action="append", choices=list(VARIANTS))
    a = ap.parse_args()
    variants = a.variant or ["default"]
    certs_dir = Path(tempfile.mkdtemp()) / "certs"
    if "secure" in variants:
        from etc_cosim.security.certs import make_all

        make_all(certs_dir)
        VARIANTS["secure"] = ["--secure", str(certs_dir)]
    walls: dict[str, list[float]] = {"memory": [], **{v: [] for v in variants}}
    for i in range(a.runs):
        walls["memory"].append(run_once(["--transport", "memory"], a.duration_s))
        for v in variants:
            walls[v].append(run_once(VARIANTS[v], a.duration_s))
        print(f"round {i + 1}: " + ", ".join(f"{k} {w[-1]:.2f} s" for k, w in walls.items()),
              flush=True)
    samples = round(a.duration_s / 0.001)
    mem = statistics.median(walls["memory"])
    print(f"\n{samples} samples, median of {a.runs}:")
    for k, w in walls.items():
        ok = [x for x in w if not math.isnan(x)]
        if not ok:
            print(f"  {k:20} every run failed")
            continue
        med = statistics.median(ok)
        k = k if len(ok) == len(w) else f"{k} ({len(w) - len(ok)} failed)"
        ratio = "" if k == "memory" else f"  ratio to memory {med / mem:.2f}"
        print(f"  {k:20} {med:7.2f} s  {1e6 * med / samples:6.1f} us/sample{ratio}")


if __name__ == "__main__":
    main()
