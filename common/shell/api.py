"""The Python API: load a scenario, run it on either transport, study it; results as data.

    import etc_cosim

    r = etc_cosim.run(overrides={"run.duration_s": 5.0})        # the reference run, in memory
    r.report["links"]["sample"]["saved_messages_pct"]
    ds = r.dataset()              # xarray.Dataset, time x joint, units in attributes
    rows = etc_cosim.compare(vary=["trigger.kind=paper,dynamic"])       # a pandas DataFrame

The command line is a thin layer over the same functions (`etc_cosim.shell.cli`). pandas and
xarray come with the `data` extra and are imported only by the functions that return them.
"""

from __future__ import annotations

import contextlib
import json
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from etc_cosim import config
from etc_cosim.config import ConfigError, Scenario
from etc_cosim.outputs.report import Report
from etc_cosim.registry import PluginError

if TYPE_CHECKING:
    import pandas as pd
    import xarray as xr

__all__ = ["ConfigError", "PluginError", "Result", "Scenario", "compare", "load", "montecarlo",
           "register", "run", "sweep"]

Overrides = Mapping[str, Any] | Iterable[str]
DATA_EXTRA = "pip install 'etc-cosim[data]'"

# The trace's columns: what each holds, and its unit (per joint, one row per sample).
UNITS = {"q": "rad", "qd": "rad/s", "qdd": "rad/s^2", "tau": "N m", "x_d": "rad", "e_p": "rad",
         "e_nu": "rad/s", "w": "N m", "w_hat": "N m", "etm_p": "1", "etm_nu": "1",
         "q_meas": "rad", "qd_meas": "rad/s", "qdd_meas": "rad/s^2"}
MEANING = {"q": "joint position", "qd": "joint velocity", "qdd": "joint acceleration",
           "tau": "applied torque (36)", "x_d": "desired position", "e_p": "position error (24)",
           "e_nu": "velocity error (34)", "w": "lumped disturbance (4)",
           "w_hat": "disturbance estimate (19)", "etm_p": "ETM-p fired (29)",
           "etm_nu": "ETM-nu fired (39)", "q_meas": "joint position as the encoder read it",
           "qd_meas": "joint velocity as measured", "qdd_meas": "joint acceleration as measured"}


def overrides_of(overrides: Overrides) -> list[str]:
    """`{"run.duration_s": 5.0}` or `["run.duration_s=5"]` as the `--set` strings they mean."""
    if isinstance(overrides, Mapping):
        return [f"{k}={config.toml_value(v)}" for k, v in overrides.items()]
    if isinstance(overrides, str):
        raise config.ConfigError(f"overrides = {overrides!r}: expected a mapping or a list of "
                                 "KEY=VALUE strings")
    return list(overrides)


def load(scenario: str | Path | None = None, overrides: Overrides = ()) -> Scenario:
    """A scenario: the defaults (the paper's Section 4), a TOML file, then the overrides."""
    return config.load(scenario, overrides_of(overrides))


@dataclass(frozen=True)
class Result:
    """One run: its report (as `etc-cosim run --json` writes it), its trace, its scenario."""

    report: Report
    trace: dict[str, np.ndarray]
    scenario: Scenario

    def dataset(self) -> xr.Dataset:
        """The trace as an `xarray.Dataset`: one variable per traced quantity, over time [s] and
        joint (1-based, with the joint's name), units and meaning in each variable's attributes."""
        xr = _need("xarray")
        names = self.report.get("arm", {}).get("joints") or [
            f"joint{j + 1}" for j in range(self.scenario.n_joints)]
        coords = {"time": ("time", self.trace["t"], {"units": "s"}),
                  "joint": ("joint", np.arange(1, len(names) + 1)),
                  "joint_name": ("joint", list(names))}
        data = {k: (("time", "joint"), self.trace[k], {"units": UNITS[k], "long_name": MEANING[k]})
                for k in UNITS if k in self.trace}
        return xr.Dataset(data, coords=coords,
                          attrs={"run_id": self.scenario.run.run_id,
                                 "transport": self.report["scenario"]["transport"],
                                 "period_s": self.scenario.run.period_s})

    def frame(self) -> pd.DataFrame:
        """The trace as a pandas DataFrame: one row per sample, a column per quantity and joint
        (`q_1`, `q_2`, ...), the time in seconds as its index."""
        pd = _need("pandas")
        cols = {f"{k}_{j + 1}": self.trace[k][:, j] for k in UNITS if k in self.trace
                for j in range(self.trace[k].shape[1])}
        return pd.DataFrame(cols, index=pd.Index(self.trace["t"], name="time_s"))


def run(scenario: str | Path | None = None, overrides: Overrides = (), *,
        transport: str = "memory", clock: str = "lockstep", timeout_s: float | None = None,
        progress: bool = False) -> Result:
    """Run a scenario end to end and return its report and trace.

    transport "memory" is the single-process reference run; "zenoh" starts a router and the
    three role processes, exactly as `etc-cosim run` does, and reads their outputs back.
    """
    sc = load(scenario, overrides)
    from etc_cosim.shell import wiring

    wiring.check(sc)
    wiring.check_trace_budget(sc)
    if transport == "memory":
        if clock != "lockstep":
            raise config.ConfigError(f"clock = {clock!r}: the memory transport runs in virtual "
                                     "time only (clock = 'lockstep')")
        from etc_cosim.shell.reference import run_memory

        out = run_memory(sc, progress=progress)
        return Result(out.report, out.trace, sc)
    if transport != "zenoh":
        raise config.ConfigError(f"transport = {transport!r}: expected 'memory' or 'zenoh'")
    return _run_zenoh(sc, clock, timeout_s)


def _run_zenoh(sc: Scenario, clock: str, timeout_s: float | None) -> Result:
    import subprocess

    from etc_cosim.shell.launch import ETC_COSIM
    from etc_cosim.shell.options import DEFAULTS

    with tempfile.TemporaryDirectory() as tmp:
        path, js, tr = Path(tmp) / "s.toml", Path(tmp) / "r.json", Path(tmp) / "r.npz"
        path.write_text(config.dumps(sc))
        cmd = [*ETC_COSIM, "run", "--scenario", str(path), "--clock", clock, "--quiet",
               "--json", str(js), "--trace", str(tr)]
        limit = timeout_s or DEFAULTS.run_timeout_s(sc.run.duration_s)
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=limit + 30)
        if res.returncode not in (0, 5) or not js.exists():   # 5: diverged, still a result
            raise RuntimeError(f"etc-cosim run exited {res.returncode}: {res.stderr.strip()}")
        with np.load(tr) as data:
            trace = {k: data[k] for k in data.files}
        return Result(json.loads(js.read_text()), trace, sc)


def sweep(scenario: str | Path | None = None, overrides: Overrides = (),
          vary: Iterable[str] = (), *, loss: list[float] | None = None,
          delay_ms: list[float] | None = None, seeds: int | None = None,
          links: tuple[str, ...] = ("sample", "command"), transport: str = "memory",
          out: str | Path | None = None, workers: int | None = None,
          scheduler: str | None = None, fresh: bool = False,
          progress: bool = False) -> pd.DataFrame:
    """`etc-cosim sweep`: the scenario over a grid; one row per run (its settings and figures).
    With `out`, the rows are stored there and a call again computes only what is missing."""
    from etc_cosim.shell import sweep as study

    path, base = _scenario(scenario), overrides_of(overrides)
    axes = study.grid_axes(path, base, list(vary), loss, delay_ms, seeds, links)
    with _folder(out) as folder:
        rows, _ = study.run(path, base, axes, transport, folder, workers, scheduler, fresh,
                            progress)
    return _frame(rows)


def compare(scenario: str | Path | None = None, overrides: Overrides = (),
            vary: Iterable[str] = (), *, settle_s: float | None = None,
            transport: str = "memory", out: str | Path | None = None,
            workers: int | None = None, scheduler: str | None = None, fresh: bool = False,
            progress: bool = False) -> pd.DataFrame:
    """`etc-cosim compare`: variants of a scenario side by side; one row per variant."""
    from etc_cosim.shell import compare as study

    path, base = _scenario(scenario), overrides_of(overrides)
    if settle_s is not None:
        base.append(f"compare.settle_s={settle_s!r}")
    axes = study.variant_axes(path, base, list(vary))
    with _folder(out) as folder:
        rows, _ = study.run(path, base, axes, transport, folder, workers, scheduler, fresh,
                            progress)
    return _frame(rows, index="variant")


def montecarlo(scenario: str | Path | None = None, overrides: Overrides = (),
               draw: Iterable[str] = (), *, runs: int | None = None, seed: int | None = None,
               transport: str = "memory", out: str | Path | None = None,
               workers: int | None = None, scheduler: str | None = None, fresh: bool = False,
               progress: bool = False) -> pd.DataFrame:
    """`etc-cosim montecarlo`: runs with settings drawn from distributions; one row per run."""
    from etc_cosim.shell import montecarlo as study

    path, base = _scenario(scenario), overrides_of(overrides)
    with _folder(out) as folder:
        rows, _, _ = study.run(path, base, list(draw), runs, seed, transport, folder, workers,
                               scheduler, fresh, progress)
    return _frame(rows, index="run")


def register(kind: str, name: str, cls: type) -> None:
    """Register a plugin class of this process (a notebook's) as trigger, law or observer `name`.

    It runs in memory-transport studies too (their workers receive it with each run); the Zenoh
    transport's processes cannot see it: install it as a package for those."""
    from etc_cosim.registry import REGISTRIES

    if kind not in REGISTRIES:
        raise config.ConfigError(f"kind = {kind!r}: expected one of {', '.join(REGISTRIES)}")
    REGISTRIES[kind].register(name, cls)


def _scenario(scenario: str | Path | None) -> str | None:
    return None if scenario is None else str(scenario)


@contextlib.contextmanager
def _folder(out: str | Path | None) -> Iterator[Path]:
    """The study's folder: `out`, or a temporary one that is removed afterwards."""
    if out is not None:
        yield Path(out)
        return
    with tempfile.TemporaryDirectory(prefix="etc-cosim-") as tmp:
        yield Path(tmp)


def _frame(rows: list[dict[str, Any]], index: str | None = None) -> pd.DataFrame:
    pd = _need("pandas")
    frame = pd.DataFrame([{k: v for k, v in r.items() if k != "legend"} for r in rows])
    return frame.set_index(index) if index and index in frame else frame


def _need(module: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise ImportError(f"{module} is needed for this: {DATA_EXTRA}") from None
