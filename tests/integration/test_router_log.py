"""A normal end of run leaves nothing in the router's log, and in secure mode the router's access
control lets the monitor hear everything, the ground truth included.

Zenoh logs to the router's standard output; the router here writes it to a file we read after
the run. An error there at the end of a run ("Unknown subscriber", "Unknown id") meant that a
role undeclared what the access control had refused to let it declare.
"""

from __future__ import annotations

import subprocess
from collections import Counter
from pathlib import Path

import pytest

from etc_cosim.security import certs
from etc_cosim.shell.launch import free_port
from tests.helpers import CLI, cli, load_run, log_problems

pytestmark = pytest.mark.xdist_group("router_log")   # its module fixtures: once, on one worker


def _run_with_router(tmp: Path, secure: Path | None, extra: list[str]) -> str:
    """`etc-cosim run` against a router of our own; the router's whole log."""
    endpoint = f"{'tls' if secure else 'tcp'}/127.0.0.1:{free_port()}"
    log = tmp / "router.log"
    with log.open("w") as out:
        router = subprocess.Popen([*CLI, "router", "--listen", endpoint,
                                   *(["--secure", str(secure)] if secure else [])],
                                  stdout=out, stderr=subprocess.STDOUT)
    try:
        cli("run", "--connect", endpoint, "--set", "run.duration_s=2", "--quiet",
            "--json", str(tmp / "r.json"), "--trace", str(tmp / "r.npz"),
            *(["--secure", str(secure)] if secure else []), *extra)
    finally:
        router.terminate()
        router.wait(timeout=10)
    text = log.read_text()
    assert text.startswith("router ready"), text[:500]
    return text


@pytest.fixture(scope="module")
def secure_monitored(tmp_path_factory) -> tuple[Path, str]:
    tmp = tmp_path_factory.mktemp("secure-log")
    certs.make_all(tmp / "certs")
    log = _run_with_router(tmp, tmp / "certs", ["--rerun-save", str(tmp / "run.rrd")])
    return tmp, log


@pytest.mark.slow
def test_a_secure_run_with_a_monitor_ends_without_a_word_from_the_router(secure_monitored):
    _, log = secure_monitored
    assert log_problems(log) == []


def test_a_plain_run_ends_without_a_word_from_the_router(tmp_path):
    assert log_problems(_run_with_router(tmp_path, None, [])) == []


@pytest.mark.slow
def test_the_access_control_lets_the_monitor_hear_the_ground_truth(secure_monitored):
    rr_chunk = pytest.importorskip("rerun.chunk")
    tmp, _ = secure_monitored
    rep, _ = load_run(tmp, "r")
    rows: Counter = Counter()
    for chunk in rr_chunk.RrdReader(str(tmp / "run.rrd")).stream():
        if not chunk.is_static:
            rows[chunk.entity_path] += chunk.num_rows
    samples = rep["samples"][0]
    for j in (1, 2):   # x_d, e_p, tau and w travel on the truth key, which only the monitor hears
        for name in ("q", "x_d", "e_p", "tau", "w", "w_err"):
            assert rows[f"/joint/{j}/{name}"] == samples, name
    assert rows["/arm/desired_tip"] == samples
