"""`etc-cosim sweep` runs the grid, writes the table and a heat map per figure."""

from __future__ import annotations

import csv
import json

import pytest

from etc_cosim import config
from etc_cosim.outputs.metrics import FIGURES, study
from etc_cosim.shell.reference import run_memory
from tests.helpers import cli


def test_sweep_writes_csv_json_and_heat_maps_and_the_clean_cell_is_the_clean_run(tmp_path):
    res = cli("sweep", "--loss", "0,0.3", "--delay-ms", "0,3", "--seeds", "2",
              "--set", "run.duration_s=2", "--out", str(tmp_path), "--jobs", "2")
    assert "8 runs" in res.stdout
    rows = list(csv.DictReader((tmp_path / "sweep.csv").read_text().splitlines()))
    assert len(rows) == 8 == len(json.loads((tmp_path / "sweep.json").read_text()))
    for key in FIGURES:
        png = (tmp_path / f"{key}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    clean = run_memory(config.load(None, ["run.duration_s=2"]))
    expected = study(clean.report, clean.trace)
    for r in rows:
        if float(r["loss"]) == 0 and float(r["delay_ms"]) == 0:
            for key, value in expected.items():
                got = json.loads(r[key].replace("nan", "NaN")) if key != "converged" else \
                    r[key] == "True"
                assert got == value or (value != value and got != got), key
    lossy = [r for r in rows if float(r["loss"]) == 0.3]
    assert all(int(r["commands_lost"]) > 0 for r in lossy)


def test_sweep_refuses_a_bad_grid_naming_it():
    res = cli("sweep", "--loss", "0,1.5", "--set", "run.duration_s=1", check=False, timeout=60)
    assert res.returncode == 2 and "loss" in res.stderr and "1.5" in res.stderr


@pytest.mark.slow
def test_plot_writes_the_paper_figures_from_a_trace(tmp_path):
    cli("run", "--transport", "memory", "--set", "run.duration_s=1", "--quiet",
        "--trace", str(tmp_path / "t.npz"))
    res = cli("plot", str(tmp_path / "t.npz"), "--out", str(tmp_path / "fig"))
    names = {line.rsplit("/", 1)[-1] for line in res.stdout.split()}
    assert names == {"tracking.png", "torque.png", "observer.png", "events.png", "messages.png"}
    for name in names:
        assert (tmp_path / "fig" / name).read_bytes()[:4] == b"\x89PNG"
