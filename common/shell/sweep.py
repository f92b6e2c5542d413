"""`etc-cosim sweep`: one scenario over a grid of loss, delay and seeds, run in parallel.

Each cell impairs the chosen gated links with Bernoulli loss and a fixed delay, under its own
impairment seed, and keeps a few figures of its report. The table goes to CSV and JSON; the
median over seeds of each figure becomes a heat map (common/plots.py).
"""

from __future__ import annotations

import csv
import itertools
import json
import os
import statistics
import subprocess
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from etc_cosim import config
from etc_cosim.shell.launch import ETC_COSIM
from etc_cosim.shell.options import DEFAULTS

WORST_FROM_S = 10.0
FIGURES = {
    "final_abs_e_p": "final |e_p| [rad]",
    "worst_abs_e_p_after_10s": "worst |e_p| after 10 s [rad]",
    "messages_saved_pct": "gated messages saved [%]",
    "commands_lost": "commands lost (samples or commands dropped)",
}


@dataclass(frozen=True)
class Cell:
    loss: float
    delay_ms: float
    seed: int

    def overrides(self, links: tuple[str, ...]) -> list[str]:
        sets = [f"impair.seed={self.seed}"]
        for link in links:
            sets += [f"impair.{link}.loss={self.loss}", f"impair.{link}.delay_ms={self.delay_ms}"]
        return sets


def figures(rep: dict[str, Any], trace: dict[str, np.ndarray]) -> dict[str, float]:
    late = trace["t"] >= WORST_FROM_S
    e_p = np.abs(trace["e_p"])
    links = rep["links"]
    sent = links["sample"]["sent_messages"] + links["command"]["sent_messages"]
    base = links["sample"]["baseline_messages"] + links["command"]["baseline_messages"]
    return {
        "final_abs_e_p": float(e_p[-1].max()),
        "worst_abs_e_p_after_10s": float(e_p[late].max()) if late.any() else float("nan"),
        "messages_saved_pct": 100.0 * (base - sent) / base,
        "commands_lost": links["sample"]["lost_messages"] + links["command"]["lost_messages"],
    }


def _run_memory(scenario: str | None, base: list[str], cell: Cell,
                links: tuple[str, ...]) -> dict[str, Any]:
    from etc_cosim.shell.reference import run_memory

    out = run_memory(config.load(scenario, [*base, *cell.overrides(links)]))
    return {**cell.__dict__, **figures(out.report, out.trace)}


def _run_zenoh(scenario: str | None, base: list[str], cell: Cell,
               links: tuple[str, ...]) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        js, tr = Path(tmp) / "r.json", Path(tmp) / "r.npz"
        sets = [a for s in [*base, *cell.overrides(links)] for a in ("--set", s)]
        cmd = [*ETC_COSIM, "run", *sets, "--quiet", "--json", str(js),
               "--trace", str(tr), "--run-id", f"sweep-{os.getpid()}-{id(cell)}"]
        if scenario:
            cmd += ["--scenario", scenario]
        subprocess.run(cmd, check=True, timeout=DEFAULTS.sweep_run_s, capture_output=True)
        with np.load(tr) as data:
            trace = {k: data[k] for k in data.files}
        return {**cell.__dict__, **figures(json.loads(js.read_text()), trace)}


def run(scenario: str | None, base: list[str], losses: list[float], delays: list[float],
        seeds: int, links: tuple[str, ...], transport: str, jobs: int,
        out_dir: Path) -> list[dict[str, Any]]:
    config.load(scenario, [*base, *Cell(max(losses), max(delays), 0).overrides(links)])  # fail now
    cells = [Cell(lo, d, s) for lo, d, s in itertools.product(losses, delays, range(seeds))]
    fn = _run_memory if transport == "memory" else _run_zenoh
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(fn, scenario, base, c, links) for c in cells]
        for i, fut in enumerate(as_completed(futures), 1):
            rows.append(fut.result())
            _progress(i, len(cells))
    rows.sort(key=lambda r: (r["loss"], r["delay_ms"], r["seed"]))
    _write(rows, losses, delays, out_dir)
    return rows


def _progress(done: int, total: int) -> None:
    width = 30
    filled = round(width * done / total)
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def medians(rows: list[dict[str, Any]], losses: list[float], delays: list[float],
            key: str) -> np.ndarray:
    """grid[i, j] = median over seeds at losses[i], delays[j]."""
    grid = np.full((len(losses), len(delays)), np.nan)
    for i, lo in enumerate(losses):
        for j, d in enumerate(delays):
            vals = [r[key] for r in rows if r["loss"] == lo and r["delay_ms"] == d]
            grid[i, j] = statistics.median(vals)
    return grid


def _write(rows: list[dict[str, Any]], losses: list[float], delays: list[float],
           out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / "sweep.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (out_dir / "sweep.json").write_text(json.dumps(rows, indent=1) + "\n")
    from etc_cosim.outputs import plots

    for key, title in FIGURES.items():
        plots.heat_map(medians(rows, losses, delays, key), losses, delays, title,
                       out_dir / f"{key}.png")
