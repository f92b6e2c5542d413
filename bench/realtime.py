"""The realtime clock at 1 kHz: N runs of the default scenario, and this machine's wake-up latency
measured in the same session for context.

    python bench/realtime.py [--runs 3] [--duration-s 10] [-- EXTRA etc-cosim run FLAGS]

For each run: deadline misses, late estimates, commands applied a sample late, lost messages on
the (unimpaired) links, and the sample->command round trip (p50, p99, max over joints). Then the
median and the worst over runs. The context lines: how late a 1 ms `time.sleep` wakes up here, and
the round trip of a pipe between two processes that each sleep between messages (an idle
process woken by its peer), both as percentiles over a few thousand tries.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from etc_cosim.shell.launch import ETC_COSIM


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def sleep_overshoot_us(n: int = 2000) -> list[float]:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        time.sleep(0.001)
        out.append((time.perf_counter() - t0 - 0.001) * 1e6)
    return out


def idle_pipe_rtt_us(n: int = 2000, gap_s: float = 0.001) -> list[float]:
    """A child echoes each byte; the parent sleeps `gap_s` between pings, so both go idle."""
    a_r, a_w = os.pipe()
    b_r, b_w = os.pipe()
    pid = os.fork()
    if pid == 0:   # the echo
        os.close(a_w)
        os.close(b_r)
        while (c := os.read(a_r, 1)) != b"q":
            os.write(b_w, c)
        os._exit(0)
    os.close(a_r)
    os.close(b_w)
    out = []
    for _ in range(n):
        time.sleep(gap_s)
        t0 = time.perf_counter()
        os.write(a_w, b"x")
        os.read(b_r, 1)
        out.append((time.perf_counter() - t0) * 1e6)
    os.write(a_w, b"q")
    os.waitpid(pid, 0)
    return out


def run_once(duration_s: float, extra: list[str]) -> dict[str, float] | None:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.json"
        res = subprocess.run([*ETC_COSIM, "run", "--clock", "realtime", "--set",
                              f"run.duration_s={duration_s}", "--quiet", "--json", str(out),
                              *extra], timeout=120 + 10 * duration_s, capture_output=True,
                             text=True)
        if res.returncode != 0 or not out.exists():
            print(f"  run failed ({res.returncode}): {res.stderr.strip().splitlines()[-1:]}")
            return None
        rep = json.loads(out.read_text())
    rt = rep["realtime"]
    rtt = [p for p in rt["command_rtt_us"] if p["count"]]
    lost = sum(lk["lost_messages"] for lk in rep["links"].values())
    sent = {name: lk["sent_messages"] for name, lk in rep["links"].items()}
    received = {name: lk["received_messages"] for name, lk in rep["links"].items()}
    return {
        "samples": rt["samples"],
        "miss_pct": rt["deadline_miss_pct"],
        "late_estimates": rt["late_estimates"],
        "late_estimates_pct": 100.0 * rt["late_estimates"] / rt["samples"],
        "late_commands": rt["late_commands"],
        "lost": lost,
        "unreceived": sum(sent[k] - received[k] for k in sent),
        "rtt_p50_us": max(p["p50"] for p in rtt) if rtt else math.nan,
        "rtt_p99_us": max(p["p99"] for p in rtt) if rtt else math.nan,
        "rtt_max_us": max(p["max"] for p in rtt) if rtt else math.nan,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--duration-s", type=float, default=10.0)
    ap.add_argument("extra", nargs=argparse.REMAINDER, help="-- more flags for etc-cosim run")
    a = ap.parse_args()
    extra = a.extra[1:] if a.extra[:1] == ["--"] else a.extra
    sl = sleep_overshoot_us()
    pp = idle_pipe_rtt_us()
    print(f"context: time.sleep(1 ms) wakes late by p50 {_pct(sl, 0.5):.0f} us, p99 "
          f"{_pct(sl, 0.99):.0f} us; idle pipe round trip p50 {_pct(pp, 0.5):.0f} us, p99 "
          f"{_pct(pp, 0.99):.0f} us ({os.cpu_count()} CPUs, python {sys.version.split()[0]})")
    rows = []
    for i in range(a.runs):
        r = run_once(a.duration_s, extra)
        if r is None:
            continue
        rows.append(r)
        print(f"run {i + 1}: misses {r['miss_pct']:.3f} %, late estimates {r['late_estimates']} "
              f"({r['late_estimates_pct']:.2f} %), late commands {r['late_commands']}, lost "
              f"{r['lost']}, not received {r['unreceived']}, round trip p50 "
              f"{r['rtt_p50_us']:.0f} us p99 {r['rtt_p99_us']:.0f} us max {r['rtt_max_us']:.0f} us",
              flush=True)
    if not rows:
        print("every run failed")
        return
    print(f"\n{len(rows)} runs of {a.duration_s:g} s at 1 kHz {' '.join(extra)}")
    print(f"{'figure':28}{'median':>12}{'worst':>12}")
    for key, worst in (("miss_pct", max), ("late_estimates_pct", max), ("late_commands", max),
                       ("lost", max), ("unreceived", max), ("rtt_p50_us", max),
                       ("rtt_p99_us", max), ("rtt_max_us", max)):
        vals = [r[key] for r in rows]
        print(f"{key:28}{statistics.median(vals):>12.3f}{worst(vals):>12.3f}")


if __name__ == "__main__":
    main()
