"""Batch studies on Dask: a real scheduler and real workers on loopback give exactly the rows of
the embedded cluster; a worker killed mid-sweep costs only its cells; an interrupted sweep
started again computes only what is missing; bad input is refused naming it."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from etc_cosim.outputs.store import value
from etc_cosim.shell.launch import free_port
from tests.helpers import CLI, cli

GRID = ["--loss", "0,0.3", "--delay-ms", "0,4", "--seeds", "2", "--set", "run.duration_s=1.5"]
TIMING = {"wall_s", "worker"}   # where and how fast: not figures
ON_LOCAL = pytest.mark.xdist_group("batch-local")   # the tests of `local`: it runs once


def rows(folder: Path) -> dict[str, dict]:
    """The stored rows by key, every figure as it was written (exact floats)."""
    with open(folder / "runs.csv", newline="") as fh:
        return {r["key"]: {k: value(v) for k, v in r.items() if k not in TIMING}
                for r in csv.DictReader(fh)}


def workers(folder: Path) -> set[str]:
    with open(folder / "runs.csv", newline="") as fh:
        return {value(r["worker"]) for r in csv.DictReader(fh)}


def _same(a: dict[str, dict], b: dict[str, dict]) -> None:
    assert a.keys() == b.keys()
    for key in a:
        ra, rb = a[key], b[key]
        assert ra.keys() == rb.keys()
        for col in ra:   # NaN is a figure too ("never converged"): equal when both are NaN
            assert ra[col] == rb[col] or (ra[col] != ra[col] and rb[col] != rb[col]), (key, col)


class DaskCluster:
    """`dask scheduler` and two `dask worker` processes, no nanny: a killed worker stays dead."""

    def __init__(self, workers: int = 2):
        self.address = f"tcp://127.0.0.1:{free_port()}"
        port = self.address.rsplit(":", 1)[1]
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.scheduler = subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host",
                                           "127.0.0.1", "--port", port, "--no-dashboard"],
                                          **quiet)
        self.workers = [subprocess.Popen([sys.executable, "-m", "dask", "worker", self.address,
                                          "--nthreads", "1", "--no-nanny", "--no-dashboard",
                                          "--name", f"w{i}"], **quiet)
                        for i in range(workers)]
        from distributed import Client

        with Client(self.address, timeout="30s") as c:
            c.wait_for_workers(workers, timeout=60)

    def stop(self) -> None:
        # the workers first: a worker whose scheduler is gone retries it for its full timeout
        for group in (self.workers, [self.scheduler]):
            for p in group:
                if p.poll() is None:
                    p.terminate()
            for p in group:
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()


@pytest.fixture
def dask_cluster() -> Iterator[DaskCluster]:
    c = DaskCluster()
    try:
        yield c
    finally:
        c.stop()


@pytest.fixture(scope="module")
def local(tmp_path_factory) -> dict[str, dict]:
    """The grid on the embedded cluster: the reference every other way of running must equal."""
    out = tmp_path_factory.mktemp("local")
    cli("sweep", *GRID, "--out", str(out), "--jobs", "2")
    return rows(out)


@pytest.mark.slow
@ON_LOCAL
def test_a_sweep_on_a_dask_cluster_gives_exactly_the_rows_of_the_local_run(tmp_path, local,
                                                                           dask_cluster):
    res = cli("sweep", *GRID, "--out", str(tmp_path), "--scheduler", dask_cluster.address)
    assert "8 runs (8 computed now" in res.stdout
    _same(rows(tmp_path), local)
    assert workers(tmp_path) == {"w0", "w1"}          # both of that cluster's workers ran cells


@pytest.mark.slow
@ON_LOCAL
def test_the_scheduler_address_may_come_from_the_environment(tmp_path, local, dask_cluster):
    env = {**os.environ, "DASK_SCHEDULER_ADDRESS": dask_cluster.address}
    res = subprocess.run([*CLI, "sweep", *GRID, "--out", str(tmp_path)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert f"on the Dask cluster at {dask_cluster.address}" in res.stderr
    _same(rows(tmp_path), local)
    assert workers(tmp_path) <= {"w0", "w1"}


def _wait_rows(folder: Path, n: int, proc: subprocess.Popen, timeout_s: float = 120) -> None:
    deadline = time.monotonic() + timeout_s
    while not ((folder / "runs.csv").exists() and len(rows(folder)) >= n):
        assert proc.poll() is None, "the sweep ended before it could be disturbed"
        assert time.monotonic() < deadline, f"fewer than {n} rows after {timeout_s} s"
        time.sleep(0.05)


@pytest.mark.slow
@ON_LOCAL
def test_a_worker_killed_mid_sweep_costs_only_its_cells(tmp_path, local, dask_cluster):
    grid = [*GRID[:-1], "run.duration_s=3"]          # long enough to be caught mid-run
    proc = subprocess.Popen([*CLI, "sweep", *grid, "--out", str(tmp_path), "--scheduler",
                             dask_cluster.address], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        _wait_rows(tmp_path, 2, proc)
        os.kill(dask_cluster.workers[0].pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert dask_cluster.workers[0].poll() == -signal.SIGKILL
    assert workers(tmp_path) == {"w0", "w1"}          # w0 did some before it died
    reference = tmp_path / "reference"
    cli("sweep", *grid, "--out", str(reference), "--jobs", "2")
    _same(rows(tmp_path), rows(reference))


@pytest.mark.slow
@ON_LOCAL
def test_an_interrupted_sweep_started_again_computes_only_the_missing_runs(tmp_path, local):
    # a test run in the background (`cmd &`) starts with SIGINT ignored, and so would the
    # sweep, which must then (like any command) not react to it: give it a terminal's default
    proc = subprocess.Popen([*CLI, "sweep", *GRID, "--out", str(tmp_path), "--jobs", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _wait_rows(tmp_path, 3, proc)
        os.killpg(proc.pid, signal.SIGINT)            # Ctrl-C reaches the whole group
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    assert "the same command computes only the rest" in err and "Traceback" not in err
    stored = len(rows(tmp_path))
    assert 3 <= stored < 8
    res = cli("sweep", *GRID, "--out", str(tmp_path), "--jobs", "2")
    assert f"({8 - stored} computed now, {stored} from" in res.stdout
    _same(rows(tmp_path), local)
    again = cli("sweep", *GRID, "--out", str(tmp_path))
    assert "(0 computed now, 8 from" in again.stdout


@pytest.mark.slow
def test_an_unreachable_scheduler_fails_fast_naming_its_address(tmp_path):
    address = f"tcp://127.0.0.1:{free_port()}"
    t0 = time.monotonic()
    res = cli("sweep", *GRID, "--out", str(tmp_path), "--scheduler", address, check=False,
              timeout=60)
    assert res.returncode == 2 and address in res.stderr and "Traceback" not in res.stderr
    assert time.monotonic() - t0 < 15


@pytest.mark.slow
def test_a_folder_of_another_study_is_refused_not_mixed_in(tmp_path):
    cli("sweep", "--loss", "0", "--delay-ms", "0", "--set", "run.duration_s=0.5", "--out",
        str(tmp_path))
    res = cli("sweep", "--loss", "0", "--delay-ms", "0", "--set", "run.duration_s=0.6",
              "--out", str(tmp_path), check=False)
    assert res.returncode == 2 and "holds the results of another study" in res.stderr
    assert len(rows(tmp_path)) == 3                   # untouched
    cli("sweep", "--loss", "0", "--delay-ms", "0", "--set", "run.duration_s=0.6", "--out",
        str(tmp_path), "--fresh")
    assert len(rows(tmp_path)) == 3


@pytest.mark.parametrize(("args", "named"), [
    (["sweep", "--vary", "initial.q[0]=-0.5:0.5"], "initial.q[0]"),
    (["sweep", "--vary", "initial.q[0]=a:b:3"], "initial.q[0]"),
    (["sweep", "--vary", "arm.wings=1,2"], "arm.wings"),
    (["sweep", "--vary", "trigger.paper.rho_p=[2,0.4]"], "trigger.paper.rho_p"),
    (["montecarlo", "--draw", "initial.q[0]=gauss(0, 1)"], "initial.q[0]"),
    (["montecarlo", "--draw", "initial.q[0]=uniform(0.5, -0.5)"], "initial.q[0]"),
    (["montecarlo", "--draw", "impair.seed=integers(0.5, 3)"], "impair.seed"),
    (["montecarlo", "--draw", "initial.q[7]=uniform(0, 1)"], "initial.q[7]"),
])
def test_bad_axes_and_distributions_are_refused_naming_the_setting(tmp_path, args, named):
    res = cli(*args, "--set", "run.duration_s=0.5", "--out", str(tmp_path), check=False,
              timeout=60)
    assert res.returncode == 2 and named in res.stderr and "Traceback" not in res.stderr


@pytest.mark.slow
def test_montecarlo_draws_the_same_runs_for_the_same_command_and_summarises_them(tmp_path):
    args = ["montecarlo", "--runs", "4", "--seed", "7", "--set", "run.duration_s=2",
            "--draw", "initial.q[0]=uniform(-0.2, 0.2)", "--draw", "impair.seed=integers(0, 99)",
            "--set", "impair.sample.loss=0.1"]
    cli(*args, "--out", str(tmp_path / "a"))
    res = cli(*args, "--out", str(tmp_path / "b"), "--jobs", "1")
    _same(rows(tmp_path / "a"), rows(tmp_path / "b"))
    drawn = [r["initial.q[0]"] for r in rows(tmp_path / "a").values()]
    assert len(set(drawn)) == 4 and all(-0.2 <= q <= 0.2 for q in drawn)
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    finals = sorted(r["final_abs_e_p"] for r in rows(tmp_path / "a").values())
    assert summary["figures"]["final_abs_e_p"]["max"] == finals[-1]
    assert summary["figures"]["final_abs_e_p"]["min"] == finals[0]
    assert "converged within the 2 s horizon" in res.stdout
    more = cli(*[a if a != "4" else "6" for a in args], "--out", str(tmp_path / "a"))
    assert "(2 computed now)" in more.stdout         # the first four runs are the same runs
