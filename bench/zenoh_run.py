"""Wall time of the default scenario on the memory transport and on Zenoh lockstep, side by side.

    python bench/zenoh_run.py [--runs 5] [--duration-s 40] [--variant pinned --variant unpinned]

Runs are interleaved (memory, then each Zenoh variant, repeated) so that machine noise hits all
alike; prints every run, the medians and the Zenoh/memory ratios. The wall time is the plant's
own (first sample to last), as the report gives it; start-up of the processes is not included.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

VARIANTS = {
    "default": [],                                  # every role pinned to CPU 0
    "lowlatency": ["--lowlatency"],
    "unpinned": ["--no-pin"],
}


def run_once(args: list[str], duration_s: float) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.json"
        subprocess.run([sys.executable, "-m", "common.cli", "run", *args, "--set",
                        f"run.duration_s={duration_s}", "--quiet", "--json", str(out)],
                       check=True, timeout=600)
        return float(json.loads(out.read_text())["wall_time_s"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--duration-s", type=float, default=40.0)
    ap.add_argument("--variant", action="append", choices=list(VARIANTS))
    a = ap.parse_args()
    variants = a.variant or ["default"]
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
        med = statistics.median(w)
        ratio = "" if k == "memory" else f"  ratio to memory {med / mem:.2f}"
        print(f"  {k:20} {med:7.2f} s  {1e6 * med / samples:6.1f} us/sample{ratio}")


if __name__ == "__main__":
    main()
