"""Deadline misses of the realtime clock (1 kHz on the wall clock), run after run.

    python bench/realtime.py [--runs 3] [--duration-s 10]

Prints, per run and as medians: the deadline-miss rate (target 0.5 %), late estimates, commands
applied a sample late, and the sample->command round trip (p50, p99) per joint. These are
figures of the machine, not properties of the code, so they live here and not in a test.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import tempfile
from pathlib import Path

from etc_cosim.shell.launch import ETC_COSIM

TARGET_MISS_PCT = 0.5


def run_once(duration_s: float) -> dict | None:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.json"
        res = subprocess.run([*ETC_COSIM, "run", "--clock", "realtime", "--set",
                              f"run.duration_s={duration_s}", "--quiet", "--json", str(out)],
                             timeout=60 + 10 * duration_s, capture_output=True, text=True)
        if res.returncode != 0:
            print(f"  run failed: {res.stderr.strip().splitlines()[-1:]}")
            return None
        return json.loads(out.read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--duration-s", type=float, default=10.0)
    a = ap.parse_args()
    misses: list[float] = []
    for i in range(a.runs):
        rep = run_once(a.duration_s)
        if rep is None:
            continue
        rt = rep["realtime"]
        rtt = ", ".join(f"joint {j + 1} p50 {p['p50']:.0f} us p99 {p['p99']:.0f} us"
                        for j, p in enumerate(rt["command_rtt_us"]) if p["count"])
        print(f"run {i + 1}: {rt['deadline_misses']} deadline misses in {rt['samples']} samples "
              f"({rt['deadline_miss_pct']:.2f} %), {rt['late_estimates']} late estimates, "
              f"{rep['plant']['late_commands']} late commands; round trip {rtt}", flush=True)
        misses.append(rt["deadline_miss_pct"])
    if misses:
        med = statistics.median(misses)
        print(f"\nmedian deadline misses over {len(misses)} runs: {med:.2f} % "
              f"(target {TARGET_MISS_PCT} %: {'met' if med <= TARGET_MISS_PCT else 'missed'})")


if __name__ == "__main__":
    main()
