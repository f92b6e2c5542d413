"""One run of a batch study, as a task any Dask worker can take: the full settings in, one row out.

A cell carries the fully resolved scenario (not a file path, so a worker on another machine needs
only etc_cosim installed), the transport, and the parameters it shows in the table. Its key is a
hash of exactly what determines its result, so a stored row can stand in for a run.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from etc_cosim import config
from etc_cosim.outputs import metrics
from etc_cosim.registry import REGISTRIES
from etc_cosim.shell import wiring
from etc_cosim.shell.launch import ETC_COSIM
from etc_cosim.shell.options import DEFAULTS


class ExecutorError(RuntimeError):
    """The batch cluster cannot be reached or started."""


METRICS_VERSION = 1   # bump when the figures of a row change meaning: old rows are then recomputed


def fingerprint(data: Any) -> str:
    """A short hash of a JSON-able value, independent of key order."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=list)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


FIGURE_SETS = ("study", "compare", "front", "capacity")   # metrics.study (sweep, montecarlo),
# metrics.compare (compare; front: no series), metrics.capacity


@dataclass(frozen=True)
class Cell:
    """One run of a study.

    `figures` names what its row keeps: "study" (the sweep's and Monte Carlo's figures) or
    "compare" (`metrics.compare` from the scenario's compare.settle_s on, and the trace columns
    `metrics.SERIES` returned beside the row for the overlays) or "front" (the same figures
    without the series) or "capacity" (a fleet run: `metrics.capacity` from the scenario's
    compare.settle_s on).
    """

    params: dict[str, Any]                 # what this cell varies, as the table shows it
    settings: dict[str, Any] = field(repr=False)   # Scenario.to_dict() of the run
    transport: str = "memory"
    figures: str = "study"
    plugins: tuple[dict[str, str], ...] = ()      # the manifest of the plugins it runs
    # classes registered at run time in the client (a notebook's), shipped to the worker by value
    local: tuple[tuple[str, str, Any], ...] = field(default=(), repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.figures not in FIGURE_SETS:
            raise ValueError(f"figures = {self.figures!r}: expected one of {FIGURE_SETS}")

    @property
    def key(self) -> str:
        run = {k: v for k, v in self.settings["run"].items() if k != "run_id"}   # a mere name
        extra = {} if self.figures == "study" else {"figures": self.figures}
        return fingerprint({"settings": {**self.settings, "run": run},
                            "transport": self.transport, "metrics": METRICS_VERSION,
                            "plugins": list(self.plugins), **extra})


def make_cell(params: dict[str, Any], scenario: str | None, overrides: list[str],
              transport: str, figures: str = "study") -> Cell:
    """Resolve a cell's scenario and its plugins now, in the client, so that bad settings fail
    before any run and a changed plugin changes the cell's key."""
    sc = config.load(scenario, overrides)
    wiring.check(sc)
    local = tuple((kind, name, cls) for kind, name in wiring.plugins_in_use(sc)
                  if (cls := REGISTRIES[kind].runtime(name)) is not None)
    if local and transport != "memory":
        names = ", ".join(f"{kind} {name!r}" for kind, name, _ in local)
        raise config.ConfigError(f"{names}: registered in this process only, so it cannot run in "
                                 f"the {transport} transport's processes; install it as a "
                                 "package (an entry point) or name it as 'module:Class'")
    return Cell(params, sc.to_dict(), transport, figures, tuple(wiring.manifest(sc)), local)


def run_cell(cell: Cell) -> dict[str, Any]:
    """Run one cell (on whichever worker) and return its row: key, params, figures, timing.

    A compare cell's row also holds "series": the trace columns of `metrics.SERIES` as arrays,
    which the client stores beside the row (`Store.append`), never in it."""
    t0 = time.perf_counter()
    error = ""
    series: dict[str, np.ndarray] | None = None
    for kind, name, cls in cell.local:
        if REGISTRIES[kind].runtime(name) is not cls:
            REGISTRIES[kind].register(name, cls)
    try:
        if cell.figures == "capacity":
            reps, traces = (_fleet_memory if cell.transport == "memory" else _fleet_zenoh)(cell)
            figures = metrics.capacity(reps, traces, cell.settings["compare"]["settle_s"])
            return {"key": cell.key, **cell.params, **figures, "error": error,
                    "wall_s": time.perf_counter() - t0, "worker": _worker_name()}
        rep, trace = (_memory if cell.transport == "memory" else _zenoh)(cell)
        if cell.figures in ("compare", "front"):
            figures = metrics.compare(rep, trace, cell.settings["compare"]["settle_s"])
            if cell.figures == "compare":
                series = {k: trace[k] for k in metrics.SERIES}
        else:
            figures = metrics.study(rep, trace)
    except Exception as exc:   # a run that fails is a result of its own, stored like the others
        keys = {"compare": metrics.compare_keys(), "front": metrics.compare_keys(),
                "capacity": metrics.capacity_keys()}.get(cell.figures,
                                                         (*metrics.FIGURES, "converged"))
        figures = {k: float("nan") for k in keys}
        if cell.figures != "capacity":
            figures["converged"] = False
        error = " ".join(f"{type(exc).__name__}: {exc}".split())
    row = {"key": cell.key, **cell.params, **figures, "error": error,
           "wall_s": time.perf_counter() - t0, "worker": _worker_name()}
    return row if series is None else {**row, "series": series}


def _worker_name() -> str:
    """The Dask worker running this, for the record (empty outside a worker)."""
    try:
        from distributed import get_worker

        return str(get_worker().name)
    except (ImportError, ValueError):
        return ""


Run = tuple[Mapping[str, Any], dict[str, np.ndarray]]   # a run's report and trace


def _memory(cell: Cell) -> Run:
    from etc_cosim.shell.reference import run_memory

    out = run_memory(config.from_dict(cell.settings))
    return out.report, out.trace


Runs = tuple[list[Mapping[str, Any]], list[dict[str, np.ndarray]]]   # a fleet's, per arm


def _fleet_memory(cell: Cell) -> Runs:
    from etc_cosim.shell.fleet import run_fleet

    out = run_fleet(config.from_dict(cell.settings))
    return [o.report for o in out.arms], [o.trace for o in out.arms]


def _fleet_zenoh(cell: Cell) -> Runs:
    sc = config.from_dict(cell.settings)
    with tempfile.TemporaryDirectory() as tmp:
        scenario, js, tr = Path(tmp) / "s.toml", Path(tmp) / "r.json", Path(tmp) / "r.npz"
        scenario.write_text(config.dumps(sc))
        cmd = [*ETC_COSIM, "run", "--scenario", str(scenario), "--quiet", "--json", str(js),
               "--trace", str(tr), "--run-id", f"batch-{cell.key}"]
        res = subprocess.run(cmd, timeout=DEFAULTS.sweep_run_s * sc.n_arms,
                             capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"etc-cosim run exited {res.returncode}: {res.stderr.strip()}")
        names = ["r"] if sc.n_arms == 1 else [f"r.arm{a}" for a in range(sc.n_arms)]
        reps, traces = [], []
        for name in names:
            reps.append(json.loads((Path(tmp) / f"{name}.json").read_text()))
            with np.load(Path(tmp) / f"{name}.npz") as data:
                traces.append({k: data[k] for k in data.files})
        return reps, traces


def _zenoh(cell: Cell) -> Run:
    with tempfile.TemporaryDirectory() as tmp:
        scenario, js, tr = Path(tmp) / "s.toml", Path(tmp) / "r.json", Path(tmp) / "r.npz"
        scenario.write_text(config.dumps(config.from_dict(cell.settings)))
        cmd = [*ETC_COSIM, "run", "--scenario", str(scenario), "--quiet", "--json", str(js),
               "--trace", str(tr), "--run-id", f"batch-{cell.key}"]
        res = subprocess.run(cmd, timeout=DEFAULTS.sweep_run_s, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"etc-cosim run exited {res.returncode}: {res.stderr.strip()}")
        with np.load(tr) as data:
            trace = {k: data[k] for k in data.files}
        return json.loads(js.read_text()), trace
