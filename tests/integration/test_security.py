"""Secure mode: mutual TLS, and a router ACL that lets no one but the controller command the arm."""

from __future__ import annotations

import datetime as dt
import subprocess
import time
from pathlib import Path

import pytest

from etc_cosim import config
from etc_cosim.protocol import Command, Estimate, Sample
from etc_cosim.security import certs
from etc_cosim.shell.launch import free_port
from etc_cosim.shell.reference import run_memory
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.schema import Codec
from etc_cosim.wire.transport import NetConfig, TransportError, open_session
from tests.helpers import CLI, assert_bitwise_equal, cli, counters, load_run


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("pki")
    certs.make_all(d / "good")
    other = d / "other"                      # a valid-looking certificate from another CA
    other.mkdir()
    key, ca = certs.make_ca(other, cn="intruder CA")
    certs.make_role(other, "monitor", key, ca)
    (other / "ca.pem").write_bytes((d / "good" / "ca.pem").read_bytes())  # trusts our CA
    expired = d / "expired"                  # our CA, but a certificate that has run out
    expired.mkdir()
    for f in ("ca.pem",):
        (expired / f).write_bytes((d / "good" / f).read_bytes())
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization
    ca_key = serialization.load_pem_private_key((d / "good" / "ca.key").read_bytes(), None)
    ca_cert = x509.load_pem_x509_certificate((d / "good" / "ca.pem").read_bytes())
    certs.make_role(expired, "monitor", ca_key, ca_cert, days=1,
                    now=dt.datetime.now(dt.UTC) - dt.timedelta(days=30))
    return d


@pytest.fixture
def secure_router(pki):
    endpoint = f"tls/127.0.0.1:{free_port()}"
    p = subprocess.Popen([*CLI, "router", "--listen", endpoint, "--secure", str(pki / "good")],
                         stdout=subprocess.PIPE, text=True)
    assert p.stdout is not None and p.stdout.readline().startswith("router ready")
    yield endpoint
    p.terminate()
    p.wait(timeout=10)


def _client(endpoint: str, folder: Path | None, identity: str = "monitor"):
    return open_session(NetConfig("client", (), (endpoint,),
                                  secure=str(folder) if folder else None, identity=identity))


def test_the_secure_run_equals_the_insecure_one_bit_for_bit(tmp_path, pki):
    cli("run", "--secure", str(pki / "good"), "--set", "run.duration_s=2", "--quiet",
        "--json", str(tmp_path / "s.json"), "--trace", str(tmp_path / "s.npz"))
    rep, trace = load_run(tmp_path, "s")
    mem = run_memory(config.load(None, ["run.duration_s=2"]))
    assert_bitwise_equal(mem.trace, trace)
    assert counters(rep) == counters(mem.report)


@pytest.mark.parametrize("who", ["no certificate", "another CA", "expired"])
def test_intruders_cannot_open_a_session(pki, secure_router, who):
    folder = {"no certificate": None, "another CA": pki / "other",
              "expired": pki / "expired"}[who]
    with pytest.raises(TransportError):
        s = _client(secure_router, folder)
        s.close()


def test_a_valid_monitor_certificate_cannot_command_the_arm_but_still_sees_the_run(
        tmp_path, pki, secure_router):
    run_id, n = "guarded", 2
    keys, codec = Keys(run_id, n), Codec(run_id, n)
    intruder = _client(secure_router, pki / "good", "monitor")
    heard: list[str] = []
    sub = intruder.declare_subscriber(f"{keys.root}/**", lambda s: heard.append(str(s.key_expr)))
    run = subprocess.Popen([*CLI, "run", "--secure", str(pki / "good"), "--connect",
                            secure_router, "--run-id", run_id, "--set", "run.duration_s=8",
                            "--quiet", "--json", str(tmp_path / "g.json"),
                            "--trace", str(tmp_path / "g.npz")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not any(k == keys.measurement for k in heard) and time.monotonic() < deadline:
            time.sleep(0.01)
        forged = 0
        for i in range(300):       # well-formed, current-looking forgeries on every control key
            for j in range(n):
                intruder.put(keys.command[j], codec.encode(Command(i, i, j, 1.0, 1.0)))
                intruder.put(keys.sample[j], codec.encode(
                    Sample(i, 10_000 + i, j, i * 1e-3, 1.0, 1.0, True, True)))
                forged += 2
            intruder.put(keys.estimate, codec.encode(Estimate(i, (5.0, 5.0))))
            forged += 1
        _, err = run.communicate(timeout=300)
        assert run.returncode == 0, err
    finally:
        sub.undeclare()
        intruder.close()
        if run.poll() is None:
            run.kill()
    rep, trace = load_run(tmp_path, "g")
    assert rep["rejections"] == {}, "nothing forged even reached a node"
    for link in ("sample", "command", "estimate"):
        assert rep["links"][link]["received_messages"] == rep["links"][link]["sent_messages"]
    assert_bitwise_equal(run_memory(config.load(None, ["run.duration_s=8"])).trace, trace)
    assert heard.count(keys.measurement) > 1000, "the monitor still sees the run"
    assert forged == 1500
