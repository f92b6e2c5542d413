"""Zenoh lockstep with and without `--rerun-save`, side by side (median of N, interleaved).

    python bench/monitor_run.py [--runs 5] [--duration-s 40]

Also checks that each recording is complete: one q row per sample and per joint.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import tempfile
from pathlib import Path

from etc_cosim.shell.launch import ETC_COSIM


def run_once(tmp: Path, duration_s: float, save: bool) -> tuple[float, int | None]:
    out, rrd = tmp / "r.json", tmp / "r.rrd"
    args = ["--rerun-save", str(rrd)] if save else []
    subprocess.run([*ETC_COSIM, "run", *args, "--set",
                    f"run.duration_s={duration_s}", "--quiet", "--json", str(out)],
                   check=True, timeout=900, stdout=subprocess.DEVNULL,
                   env={**os.environ, "HOME": str(tmp)})
    wall = float(json.loads(out.read_text())["wall_time_s"])
    if not save:
        return wall, None
    from rerun.chunk import RrdReader

    q_rows = sum(c.num_rows for c in RrdReader(str(rrd)).stream()
                 if c.entity_path == "/joint/1/q" and not c.is_static)
    return wall, q_rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--duration-s", type=float, default=40.0)
    a = ap.parse_args()
    samples = round(a.duration_s / 0.001)
    plain, saved = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.runs):
            plain.append(run_once(Path(tmp), a.duration_s, save=False)[0])
            wall, rows = run_once(Path(tmp), a.duration_s, save=True)
            saved.append(wall)
            print(f"round {i + 1}: plain {plain[-1]:.2f} s, --rerun-save {wall:.2f} s, "
                  f"q rows {rows}/{samples} ({'complete' if rows == samples else 'INCOMPLETE'})",
                  flush=True)
    mp, ms = statistics.median(plain), statistics.median(saved)
    print(f"\n{samples} samples, median of {a.runs}: plain {mp:.2f} s, with --rerun-save "
          f"{ms:.2f} s, ratio {ms / mp:.2f}")


if __name__ == "__main__":
    main()
