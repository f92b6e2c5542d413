"""No single router: a secure run over two linked routers survives the SIGKILL of either one.

Every role is given both routers' endpoints (the controller in the other order, so it is
attached to the other router); the roles on the killed router move to the other one, what died
with it is published again under the same sequence numbers, and repeats are dropped by their
receivers. The trace equals the undisturbed run's bit for bit, and the ledger shows the re-sends.
"""

from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.security import certs
from etc_cosim.shell.launch import free_port
from etc_cosim.shell.reference import run_memory
from tests.helpers import CLI, assert_bitwise_equal, counters, wait_for_samples

pytestmark = pytest.mark.xdist_group("failover")   # its module fixtures: once, on one worker

DURATION = "6"


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("pki")
    certs.make_all(d)
    return d


@pytest.fixture(scope="module")
def memory():
    return run_memory(config.load(None, [f"run.duration_s={DURATION}"]))


class Routers:
    """Two secure routers, the second linked to the first."""

    def __init__(self, pki: Path):
        self.endpoints: list[str] = []
        self.procs: list[subprocess.Popen] = []
        for _ in range(2):
            ep = f"tls/127.0.0.1:{free_port()}"
            p = subprocess.Popen([*CLI, "router", "--listen", ep, "--secure", str(pki),
                                  *(a for e in self.endpoints for a in ("--connect", e))],
                                 stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            assert p.stdout is not None and p.stdout.readline().startswith("router ready")
            self.endpoints.append(ep)
            self.procs.append(p)

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
            p.wait(timeout=10)


@pytest.fixture
def routers(pki):
    r = Routers(pki)
    try:
        yield r
    finally:
        r.stop()


@pytest.mark.parametrize("killed", [pytest.param(0, marks=pytest.mark.slow), 1],
                         ids=["the plant's router", "the controller's router"])
def test_a_secure_run_survives_the_kill_of_a_router_bit_for_bit(tmp_path, pki, routers, memory,
                                                              killed):
    run_id = f"failover-{killed}"
    run = subprocess.Popen([*CLI, "run", "--secure", str(pki), "--run-id", run_id,
                            *(a for ep in routers.endpoints for a in ("--connect", ep)),
                            "--set", f"run.duration_s={DURATION}", "--quiet",
                            "--json", str(tmp_path / "r.json"), "--trace", str(tmp_path / "r.npz")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for_samples(_Endpoint(routers.endpoints[1 - killed]), run_id, 1500,
                         secure=str(pki))
        routers.procs[killed].send_signal(signal.SIGKILL)
        routers.procs[killed].wait(timeout=10)
        out, err = run.communicate(timeout=300)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode == 0, out + err
    rep = json.loads((tmp_path / "r.json").read_text())
    with np.load(tmp_path / "r.npz") as data:
        trace = {k: data[k] for k in data.files}
    assert_bitwise_equal(memory.trace, trace)
    assert rep["faults"]["events"] == [], "a role that moved did not leave"
    resent = {name: lk["resent_messages"] for name, lk in rep["links"].items()}
    print(f"router {killed} killed: re-sent {resent}")
    if killed == 0:   # every sample crosses the plant's router: something is always in flight
        assert sum(resent.values()) > 0, "what died with the router was published again"
    assert counters(rep) == counters(memory.report)   # the re-sends are counted apart


class _Endpoint:
    def __init__(self, endpoint: str):
        self.endpoint = endpoint
