"""`etc-cosim montecarlo`: N runs of one scenario with settings drawn from distributions.

Draws are given as `KEY=DIST(ARGS)` (in the scenario's `[montecarlo] draw` list or with `--draw`),
for any setting, one entry of a list setting included (`initial.q[0]=uniform(-0.5, 0.5)`).
Run i draws from its own generator, seeded by (seed, i), in the order the draws are given: the
same command gives the same runs, and adding runs leaves the earlier ones as they were. The
report is the distribution of each figure over the runs and the fraction that converged within
the horizon.
"""

from __future__ import annotations

import csv
import json
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from etc_cosim import config
from etc_cosim.config import ConfigError
from etc_cosim.outputs import metrics
from etc_cosim.outputs.store import Store
from etc_cosim.shell import executor
from etc_cosim.shell.batch import Cell, fingerprint, make_cell

Sampler = Callable[[np.random.Generator], Any]


def _uniform(a: float, b: float) -> Sampler:
    return lambda g: float(g.uniform(a, b))


def _normal(mean: float, std: float) -> Sampler:
    return lambda g: float(g.normal(mean, std))


def _integers(low: int, high: int) -> Sampler:
    return lambda g: int(g.integers(low, high))


def _choice(*values: Any) -> Sampler:
    return lambda g: values[int(g.integers(len(values)))]


# name: (sampler, how many arguments, their check) -- `None` arguments: one or more of any type
DISTRIBUTIONS: dict[str, tuple[Callable[..., Sampler], int | None, str]] = {
    "uniform": (_uniform, 2, "uniform(LOW, HIGH), LOW < HIGH"),
    "normal": (_normal, 2, "normal(MEAN, STD), STD >= 0"),
    "integers": (_integers, 2, "integers(LOW, HIGH), whole numbers, LOW < HIGH (HIGH excluded)"),
    "choice": (_choice, None, "choice(V1, V2, ...)"),
}
_DRAW = re.compile(r"^\s*([\w.\[\]]+)\s*=\s*(\w+)\s*\((.*)\)\s*$")


@dataclass(frozen=True)
class Draw:
    key: str
    text: str            # as given, for the study's fingerprint and the table
    sample: Sampler


def parse_draw(text: str) -> Draw:
    """`KEY=DIST(ARGS)`; a bad distribution or range names the setting."""
    m = _DRAW.match(text)
    if not m:
        raise ConfigError(f"--draw {text!r}: expected KEY=DIST(ARGS), e.g. "
                          "initial.q[0]=uniform(-0.5, 0.5)")
    key, name, args_text = m.groups()
    if name not in DISTRIBUTIONS:
        raise ConfigError(f"{key} = {name}(...): unknown distribution (known: "
                          f"{', '.join(DISTRIBUTIONS)})")
    make, nargs, usage = DISTRIBUTIONS[name]
    try:
        args = tomllib.loads(f"v = [{args_text}]")["v"] if args_text.strip() else []
    except tomllib.TOMLDecodeError:
        raise ConfigError(f"{key} = {name}({args_text}): arguments must be numbers or "
                          f"quoted strings; {usage}") from None
    numeric = name != "choice"
    ok = (len(args) == nargs if nargs is not None else len(args) >= 1) and (
        not numeric or all(isinstance(a, int | float) and not isinstance(a, bool)
                           for a in args))
    if ok and name in ("uniform", "integers"):
        ok = args[0] < args[1] and (name == "uniform" or all(isinstance(a, int) for a in args))
    if ok and name == "normal":
        ok = args[1] >= 0
    if not ok:
        raise ConfigError(f"{key} = {name}({args_text}): expected {usage}")
    shown = ", ".join(config.toml_value(a) for a in args)
    return Draw(key, f"{key}={name}({shown})", make(*args))


def draws_of(sc: config.Scenario, extra: list[str]) -> list[Draw]:
    """The scenario's draws, then those of the command line (a later draw of a key wins)."""
    by_key = {d.key: d for d in map(parse_draw, (*sc.montecarlo.draw, *extra))}
    return list(by_key.values())


def cells(scenario: str | None, base: list[str], draws: list[Draw], runs: int, seed: int,
          transport: str) -> list[Cell]:
    out = []
    for i in range(runs):
        g = np.random.default_rng([seed, i])
        values = {d.key: d.sample(g) for d in draws}
        sets = [f"{k}={config.toml_value(v)}" for k, v in values.items()]
        out.append(make_cell({"run": i, **values}, scenario, [*base, *sets], transport))
    return out


def run(scenario: str | None, base: list[str], extra_draws: list[str], runs: int | None,
        seed: int | None, transport: str, out_dir: Path, workers: int | None,
        scheduler: str | None, fresh: bool = False,
        progress: bool = True) -> tuple[list[dict[str, Any]], dict[str, Any], int]:
    """Run the study (what the store lacks); its rows, its summary, how many ran now."""
    sc = config.load(scenario, base)
    runs = sc.montecarlo.runs if runs is None else runs
    seed = sc.montecarlo.seed if seed is None else seed
    if runs < 1:
        raise ConfigError(f"--runs = {runs}: must be >= 1")
    draws = draws_of(sc, extra_draws)
    grid = cells(scenario, base, draws, runs, seed, transport)
    study = {"command": "montecarlo", "transport": transport, "seed": seed,
             "draws": [d.text for d in draws],
             "fingerprint": fingerprint({**sc.to_dict(), "montecarlo": None})}
    rows, computed = executor.compute(grid, Store(out_dir, study), scheduler, workers, fresh,
                                      progress)
    summary = summarise(rows, sc.run.duration_s)
    summary.update(runs=runs, seed=seed, draws=[d.text for d in draws])
    write(rows, summary, out_dir)
    return rows, summary, computed


def summarise(rows: list[dict[str, Any]], horizon_s: float) -> dict[str, Any]:
    ok = [r for r in rows if not r["error"]]
    return {
        "horizon_s": horizon_s,
        "failed": len(rows) - len(ok),
        "converged_fraction": (sum(bool(r["converged"]) for r in ok) / len(ok)) if ok else None,
        "figures": {k: metrics.distribution([float(r[k]) for r in ok]) for k in metrics.FIGURES},
    }


def format_summary(s: dict[str, Any]) -> str:
    conv = s["converged_fraction"]
    lines = [f"{s['runs']} runs (seed {s['seed']}), {s['failed']} failed; converged within the "
             f"{s['horizon_s']:g} s horizon: "
             + ("-" if conv is None else f"{100 * conv:.1f} %"),
             *(f"  draw {d}" for d in s["draws"]), "",
             f"{'figure':44}{'runs':>6}{'mean':>11}{'std':>11}{'min':>11}{'p5':>11}"
             f"{'median':>11}{'p95':>11}{'max':>11}"]
    for key, title in metrics.FIGURES.items():
        d = s["figures"][key]
        cells = "".join(f"{'-' if d[c] is None else format(d[c], '.4g'):>11}"
                        for c in ("mean", "std", "min", "p5", "p50", "p95", "max"))
        lines.append(f"{title:44}{d['count']:>6}{cells}")
    lines.append("(a figure's runs leave out NaN: a run that never converged has no "
                 "convergence time)")
    return "\n".join(lines)


def write(rows: list[dict[str, Any]], summary: dict[str, Any], out_dir: Path) -> None:
    table = [{k: v for k, v in r.items() if k != "key"} for r in rows]
    with open(out_dir / "montecarlo.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(table[0]))
        w.writeheader()
        w.writerows(table)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
