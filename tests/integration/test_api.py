"""The Python API on real runs: `etc_cosim.run` as the docs type it gives the figures of
`etc-cosim run --json`, on either transport; the studies return pandas DataFrames from a real
Dask scheduler and workers."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import etc_cosim
from tests.helpers import assert_bitwise_equal, cli, load_run

FIGURES = ("samples", "triggers", "links", "rejections", "tracking", "observer", "torque",
           "plant", "arm")


@pytest.mark.slow
def test_run_from_python_gives_the_figures_of_the_command_line_on_both_transports(tmp_path):
    cli("run", "--quiet", "--set", "run.duration_s=1", "--json", str(tmp_path / "z.json"),
        "--trace", str(tmp_path / "z.npz"))
    code = ("import json, numpy, etc_cosim; "
            "r = etc_cosim.run(overrides={'run.duration_s': 1.0}, transport='zenoh'); "
            "m = etc_cosim.run(overrides={'run.duration_s': 1.0}); "
            f"json.dump([r.report, m.report], open({str(tmp_path / 'api.json')!r}, 'w')); "
            f"numpy.savez({str(tmp_path / 'api.npz')!r}, **r.trace)")
    subprocess.run([sys.executable, "-P", "-c", code], check=True, timeout=300)
    rep, trace = load_run(tmp_path, "z")
    zenoh, memory = json.loads((tmp_path / "api.json").read_text())
    for key in FIGURES:
        assert zenoh[key] == rep[key], key
        assert memory[key] == rep[key], key
    assert (zenoh["scenario"]["transport"], memory["scenario"]["transport"]) == ("zenoh", "memory")
    _, api_trace = load_run(tmp_path, "api")
    assert_bitwise_equal(api_trace, trace)


@pytest.fixture(scope="module")
def scheduler():
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def test_the_studies_return_a_row_per_run_as_a_dataframe(scheduler, tmp_path):
    short = {"run.duration_s": 0.05}
    rows = etc_cosim.compare(overrides=short, vary=["trigger.kind=paper,periodic"],
                             scheduler=scheduler)
    assert list(rows.index) == ["trigger.kind=paper", "trigger.kind=periodic"]
    assert (rows.loc["trigger.kind=periodic", "sample_messages_per_joint"] == [50, 50])
    swept = etc_cosim.sweep(overrides=short, vary=["trigger.paper.rho_p=0.1,0.2"],
                            scheduler=scheduler, out=tmp_path / "sweep")
    assert list(swept["trigger.paper.rho_p"]) == [0.1, 0.2] and not swept["error"].any()
    import pandas as pd

    stored = pd.read_parquet(tmp_path / "sweep" / "rows.parquet")
    assert list(stored["setting.trigger.paper.rho_p"]) == [0.1, 0.2]
    assert list(stored["setting.run.duration_s"]) == [0.05, 0.05]
    drawn = etc_cosim.montecarlo(overrides=short, draw=["initial.q[0]=uniform(0.0, 0.2)"],
                                 runs=3, seed=7, scheduler=scheduler)
    assert list(drawn.index) == [0, 1, 2] and drawn["initial.q[0]"].between(0.0, 0.2).all()
