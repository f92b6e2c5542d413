"""`etc-cosim capacity`: how many arms can share the scenario's network under each policy.

For each policy (the paper's triggers, periodic at the sample rate, periodic at the paper's
message budget, any trigger kind), the largest N for which a fleet of N arms on the network
keeps, after settling (compare.settle_s), every arm's worst |e_p| within `max_error` and the
p99 latency of every arm and link within `max_p99_ms`, with no message overflowing a queue,
and no arm stopped. (The start, where every arm samples at once, is left out of the latency
and the overflows by network.measure_from_s = the settling time; its overflows are reported.)

The search assumes that an arm more never helps: it doubles N from 1 until a fleet fails (or
`max_arms` passes), then bisects between the largest passing and the smallest failing N. Each
round runs the next N of every policy still searching on the batch executor, and every run is
a row of the study's store: a search started again replays what is stored and computes only
the rest, and other bounds re-judge the same rows without running anything.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from etc_cosim import config
from etc_cosim.config import ConfigError, FleetConfig, NetworkConfig, Scenario
from etc_cosim.outputs.store import Store
from etc_cosim.registry import TRIGGERS, PluginError
from etc_cosim.shell import wiring
from etc_cosim.shell.batch import Cell, fingerprint
from etc_cosim.shell.options import OptionError

SAMPLE_RATE, BUDGET = "sample-rate", "budget"
DEFAULT_POLICIES = ("paper", SAMPLE_RATE, BUDGET)
BUDGET_REFERENCE = "budget-reference"    # the row the budget's period comes from


@dataclass(frozen=True)
class Bounds:
    max_error: float = 0.02        # rad, every arm's worst |e_p| after settling
    max_p99_ms: float = 5.0        # every arm's and link's p99 latency
    max_arms: int = 64             # the search stops here: "at least max_arms"

    def __post_init__(self) -> None:
        for name in ("max_error", "max_p99_ms"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise OptionError(f"--{name.replace('_', '-')} = {v!r}: must be > 0")
        if not 1 <= self.max_arms <= 4096:
            raise OptionError(f"--max-arms = {self.max_arms!r}: must be in 1..4096")

    def judge(self, row: dict[str, Any]) -> str:
        """Why a fleet run fails the bounds ("" when it passes)."""
        if row.get("error"):
            return f"the run failed: {row['error'][:200]}"
        why = []
        if row["stopped_arms"]:
            why.append(f"{row['stopped_arms']} arms stopped")
        if row["overflow"]:
            why.append(f"{row['overflow']} messages overflowed after settling")
        if not row["worst_abs_e_p"] <= self.max_error:
            why.append(f"worst |e_p| {row['worst_abs_e_p']:.3g} rad > {self.max_error:g}")
        if not row["p99_latency_ms"] <= self.max_p99_ms:
            why.append(f"p99 latency {row['p99_latency_ms']:.3g} ms > {self.max_p99_ms:g}")
        return "; ".join(why)


@dataclass
class Search:
    """The search of one policy: the largest passing N so far, the smallest failing one."""

    policy: str
    lo: int = 0
    hi: int | None = None
    tried: dict[int, dict[str, Any]] = field(default_factory=dict)

    def next_n(self, max_arms: int) -> int | None:
        """The next fleet size to run, None once the answer is known."""
        if self.hi is None:
            if self.lo >= max_arms:
                return None
            return min(max_arms, max(1, 2 * self.lo))
        return None if self.hi - self.lo <= 1 else (self.lo + self.hi) // 2

    def record(self, n: int, row: dict[str, Any], bounds: Bounds) -> None:
        self.tried[n] = row
        if bounds.judge(row):
            self.hi = n if self.hi is None else min(self.hi, n)
        else:
            self.lo = max(self.lo, n)

    @property
    def capped(self) -> bool:
        return self.hi is None


def policy_sets(policy: str, period: int | None = None) -> list[str]:
    """The trigger settings of a policy (the budget's with its period)."""
    if policy == SAMPLE_RATE:
        return ["trigger.etc=false"]
    if policy == BUDGET:
        assert period is not None
        return ["trigger.etc=true", 'trigger.kind="periodic"', 'trigger.kind_p=""',
                'trigger.kind_nu=""', f"trigger.periodic.period_samples={period}"]
    return ["trigger.etc=true", f"trigger.kind={json.dumps(policy)}", 'trigger.kind_p=""',
            'trigger.kind_nu=""']


def check_policies(policies: list[str]) -> list[str]:
    """The policies, each once; an unknown one is refused naming it."""
    out = list(dict.fromkeys(p.strip() for p in policies if p.strip()))
    if not out:
        raise OptionError("--policy: give at least one policy")
    for p in out:
        if p in (SAMPLE_RATE, BUDGET):
            continue
        try:
            TRIGGERS.load(p)
        except PluginError:
            raise OptionError(f"--policy = {p!r}: unknown policy, expected {SAMPLE_RATE!r}, "
                              f"{BUDGET!r} or a trigger kind "
                              f"({', '.join(sorted(TRIGGERS.names()))})") from None
    return out


def _cell(params: dict[str, Any], sc: Scenario, transport: str) -> Cell:
    wiring.check(sc)
    return Cell(params, sc.to_dict(), transport, "capacity", tuple(wiring.manifest(sc)))


def fleet_cell(scenario: str | None, base: list[str], policy: str, arms: int,
               transport: str, period: int | None = None) -> Cell:
    """A fleet of `arms` arms on the scenario's network under `policy`."""
    sc = config.load(scenario, [*base, *policy_sets(policy, period), f"fleet.arms={arms}"])
    return _cell({"policy": policy, "arms": arms}, sc, transport)


def budget_cell(scenario: str | None, base: list[str], transport: str) -> Cell:
    """One arm of the paper's triggers on an ideal network: its messages are the budget."""
    sc = config.load(scenario, [*base, *policy_sets("paper")])
    sc = dataclasses.replace(sc, network=NetworkConfig(), fleet=FleetConfig(arms=1))
    return _cell({"policy": BUDGET_REFERENCE, "arms": 1}, sc, transport)


def budget_period(row: dict[str, Any]) -> int:
    """The period (in samples) at which periodic sampling sends what the paper's triggers sent:
    the samples of the run over the samples each joint sent."""
    if row.get("error"):
        raise ConfigError(f"the paper's triggers did not run on an ideal network, so their "
                          f"message budget is unknown: {row['error'][:300]}")
    per_joint = row["sample_messages_per_joint"]
    samples = row["samples_run"]
    return max(1, round(samples / per_joint)) if per_joint else samples


def run(scenario: str | None, base: list[str], policies: list[str], bounds: Bounds,
        transport: str, out_dir: Path, workers: int | None, scheduler: str | None,
        fresh: bool = False, progress: bool = True) -> dict[str, Any]:
    """Search every policy's capacity; write capacity.csv, capacity.json and a figure per
    policy; return the summary."""
    policies = check_policies(policies)
    sc = config.load(scenario, base)
    settle = sc.compare.settle_s
    if sc.network.measure_from_s == 0.0:    # the start, where every arm samples at once, out
        base = [*base, f"network.measure_from_s={settle!r}"]
        sc = config.load(scenario, base)
    if not settle < sc.run.duration_s:
        raise ConfigError(f"compare.settle_s = {settle:g}: the worst |e_p| is taken from then "
                          f"on, so it must be below run.duration_s = {sc.run.duration_s:g} "
                          "(--settle-s)")
    if sc.fleet.arms:
        raise ConfigError(f"fleet.arms = {sc.fleet.arms}: the capacity study chooses the "
                          "number of arms; leave fleet.arms out")
    study = {"command": "capacity", "transport": transport,
             "fingerprint": fingerprint(sc.to_dict())}
    store = Store(out_dir, study)
    searches = {p: Search(p) for p in policies}
    samples = round(sc.run.duration_s / sc.run.period_s)
    from etc_cosim.shell import executor  # Dask: only when something runs

    lazy = executor.Lazy(scheduler, workers, quiet=not progress)
    try:
        searched = _search(scheduler, workers, fresh, progress, scenario, base, transport,
                           bounds, store, searches, samples, lazy)
    finally:
        lazy.close()
    period, budget, computed, every = searched
    store.write_parquet([r for r, _ in every.values()], {k: st for k, (_, st) in every.items()})
    summary = _summary(sc, searches, bounds, period, budget, transport)
    summary["computed_now"] = computed
    write(summary, searches, bounds, out_dir)
    return summary


def _search(scheduler: str | None, workers: int | None, fresh: bool, progress: bool,
            scenario: str | None, base: list[str], transport: str, bounds: Bounds, store: Store,
            searches: dict[str, Search], samples: int, lazy: Any) -> tuple[
                int | None, dict[str, Any] | None, int, dict[str, Any]]:
    """The rounds of the search, until every policy's answer is known."""
    from etc_cosim.shell import executor

    period: int | None = None
    budget: dict[str, Any] | None = None
    first, computed = True, 0
    every: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {}   # key -> row, settings
    while True:
        cells: list[tuple[str, int, Cell]] = []
        if BUDGET in searches and period is None:
            cells.append((BUDGET_REFERENCE, 1, budget_cell(scenario, base, transport)))
        for p, s in searches.items():
            if p == BUDGET and period is None:
                continue
            n = s.next_n(bounds.max_arms)
            if n is not None:
                cells.append((p, n, fleet_cell(scenario, base, p, n, transport, period)))
        if not cells:
            return period, budget, computed, every
        rows, now = executor.compute([c for _, _, c in cells], store, scheduler, workers,
                                     fresh=fresh and first, progress=progress, lazy=lazy)
        first, computed = False, computed + now
        for (p, n, c), row in zip(cells, rows, strict=True):
            every[c.key] = (row, c.settings)
            if p == BUDGET_REFERENCE:
                budget = row
                period = budget_period({**row, "samples_run": samples})
            else:
                searches[p].record(n, row, bounds)


def _summary(sc: Scenario, searches: dict[str, Search], bounds: Bounds, period: int | None,
             budget: dict[str, Any] | None, transport: str) -> dict[str, Any]:
    net = {k: v for k, v in sc.to_dict()["network"].items()}
    out: dict[str, Any] = {
        "network": net, "transport": transport, "duration_s": sc.run.duration_s,
        "settle_s": sc.compare.settle_s, "bounds": dataclasses.asdict(bounds),
        "budget_period_samples": period,
        "budget_reference": budget, "policies": {}}
    for p, s in searches.items():
        best = s.tried.get(s.lo)
        fail = s.tried.get(s.hi) if s.hi is not None else None
        out["policies"][p] = {
            "largest_arms": s.lo, "capped": s.capped,
            "at_largest": best, "first_failing_arms": s.hi,
            "why_it_fails": bounds.judge(fail) if fail is not None else None,
            "tried": sorted(s.tried)}
    return out


def write(summary: dict[str, Any], searches: dict[str, Search], bounds: Bounds,
          out_dir: Path) -> list[Path]:
    """capacity.csv (every fleet run, judged), capacity.json (the summary), and a figure per
    policy: N against the worst |e_p|, the busiest medium's utilisation and the p99 latency."""
    from etc_cosim.outputs import plots

    out_dir.mkdir(parents=True, exist_ok=True)
    table = []
    for p, s in searches.items():
        for n in sorted(s.tried):
            row = s.tried[n]
            table.append({"policy": p, "arms": n, "passes": not bounds.judge(row),
                          "why": bounds.judge(row),
                          **{k: v for k, v in row.items() if k not in ("key", "policy", "arms")}})
    columns = list(dict.fromkeys(k for r in table for k in r))
    with open(out_dir / "capacity.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns, restval="")
        w.writeheader()
        w.writerows(table)
    (out_dir / "capacity.json").write_text(json.dumps(summary, indent=1, default=str) + "\n")
    written = [out_dir / "capacity.csv", out_dir / "capacity.json"]
    for p, s in searches.items():
        path = out_dir / f"capacity-{p}.png"
        points = [(n, s.tried[n]) for n in sorted(s.tried)]
        plots.capacity(p, points, bounds.max_error, bounds.max_p99_ms, s.lo, s.capped,
                       summary["network"], path)
        written.append(path)
    return written


def format_summary(summary: dict[str, Any]) -> str:
    """The study as a terminal table: a row per policy."""
    net = summary["network"]
    settings = ", ".join(f"{k} {v}" for k, v in net.items()
                         if k in ("bit_rate", "controllers", "payload_bytes", "queue_depth",
                                  "port_depth", "slot_s"))
    b = summary["bounds"]
    lines = [f"capacity of network {net['model']} ({settings}); {summary['duration_s']:g} s "
             f"runs; from {summary['settle_s']:g} s on: |e_p| <= {b['max_error']:g} rad, p99 "
             f"latency <= {b['max_p99_ms']:g} ms, no overflow; at most {b['max_arms']} arms"]
    if summary["budget_period_samples"] is not None:
        lines.append(f"budget: periodic every {summary['budget_period_samples']} samples (what "
                     "the paper's triggers send, one arm on an ideal network)")
    lines += ["", f"{'policy':14}{'largest N':>10}{'worst |e_p|':>13}{'utilisation':>13}"
                  f"{'p99 [ms]':>10}{'msgs/arm/s':>12}{'start ovf':>11}   first failing N: why"]
    for p, r in summary["policies"].items():
        at = r["at_largest"]
        n = f"{'>=' if r['capped'] else ''}{r['largest_arms']}"
        cells = (f"{at['worst_abs_e_p']:>13.3e}{at['utilisation_max']:>13.3f}"
                 f"{at['p99_latency_ms']:>10.3f}{at['gated_messages_per_arm_s']:>12.1f}"
                 f"{at['overflow_total'] - at['overflow']:>11d}"
                 if at else f"{'-':>13}{'-':>13}{'-':>10}{'-':>12}{'-':>11}")
        fail = (f"{r['first_failing_arms']}: {r['why_it_fails']}"
                if r["first_failing_arms"] is not None else "none up to the limit")
        lines.append(f"{p:14}{n:>10}{cells}   {fail}")
    return "\n".join(lines)
