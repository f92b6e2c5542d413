"""Secure mode: mutual TLS, and a router ACL that lets each role put only on its own keys."""

from __future__ import annotations

import datetime as dt
import subprocess
import threading
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import zenoh

from etc_cosim import config
from etc_cosim.protocol import (
    CONTROLLER,
    MONITOR,
    OBSERVER,
    PLANT,
    Command,
    Estimate,
    Measurement,
    NoCommand,
    Sample,
    Truth,
)
from etc_cosim.security import certs
from etc_cosim.shell.launch import free_port
from etc_cosim.shell.reference import run_memory
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.schema import Codec, encode_report
from etc_cosim.wire.transport import NetConfig, TransportError, open_session
from tests.helpers import CLI, assert_bitwise_equal, cli, counters, load_run

pytestmark = pytest.mark.xdist_group("security")   # its module fixtures: once, on one worker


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
    (expired / "ca.pem").write_bytes((d / "good" / "ca.pem").read_bytes())
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization
    ca_key = serialization.load_pem_private_key((d / "good" / "ca.key").read_bytes(), None)
    ca_cert = x509.load_pem_x509_certificate((d / "good" / "ca.pem").read_bytes())
    certs.make_role(expired, "monitor", ca_key, ca_cert, days=1,
                    now=dt.datetime.now(dt.UTC) - dt.timedelta(days=30))
    return d


def _router_proc(pki: Path) -> tuple[str, subprocess.Popen]:
    endpoint = f"tls/127.0.0.1:{free_port()}"
    p = subprocess.Popen([*CLI, "router", "--listen", endpoint, "--secure", str(pki / "good")],
                         stdout=subprocess.PIPE, text=True)
    assert p.stdout is not None and p.stdout.readline().startswith("router ready")
    return endpoint, p


@pytest.fixture
def secure_router(pki):
    endpoint, p = _router_proc(pki)
    yield endpoint
    p.terminate()
    p.wait(timeout=10)


def _client(endpoint: str, folder: Path, identity: str = MONITOR) -> zenoh.Session:
    return open_session(NetConfig("client", (), (endpoint,), secure=str(folder),
                                  identity=identity))


def _no_certificate(endpoint: str, ca: Path) -> zenoh.Session:
    """A TLS client that trusts our CA and has no certificate of its own to show."""
    return open_session(NetConfig("client", (), (endpoint,), extra={
        "transport/link/tls/root_ca_certificate": str(ca)}))


def test_the_secure_run_equals_the_memory_run_bit_for_bit(tmp_path, pki):
    cli("run", "--secure", str(pki / "good"), "--set", "run.duration_s=2", "--quiet",
        "--json", str(tmp_path / "s.json"), "--trace", str(tmp_path / "s.npz"))
    rep, trace = load_run(tmp_path, "s")
    mem = run_memory(config.load(None, ["run.duration_s=2"]))
    assert_bitwise_equal(mem.trace, trace)
    assert counters(rep) == counters(mem.report)


@pytest.mark.parametrize("who", ["no certificate", "another CA", "expired"])
def test_intruders_cannot_open_a_session(pki, secure_router, who):
    with pytest.raises(TransportError):
        s = (_no_certificate(secure_router, pki / "good" / "ca.pem") if who == "no certificate"
             else _client(secure_router, pki / {"another CA": "other", "expired": "expired"}[who]))
        s.close()


def test_the_intruders_client_settings_work_where_nothing_more_is_asked(pki, secure_router):
    """Positive controls: our certificate opens a session on the secure router, and the client
    with no certificate opens one on a TLS router that does not ask for one; so it is the
    router's demand for a client certificate that shuts that one out."""
    _client(secure_router, pki / "good").close()
    good = pki / "good"
    endpoint = f"tls/127.0.0.1:{free_port()}"
    with open_session(NetConfig("router", (endpoint,), extra={
            "transport/link/tls/listen_private_key": str(good / "router.key"),
            "transport/link/tls/listen_certificate": str(good / "router.pem"),
            "transport/link/tls/root_ca_certificate": str(good / "ca.pem")})):
        _no_certificate(endpoint, good / "ca.pem").close()


# -- the access-control list -------------------------------------------------------------

RUN, CONTROL, N = "guarded", "control", 2
ROLES = (PLANT, OBSERVER, CONTROLLER, MONITOR)
# docs/security.md: who may put on what (the monitor on nothing)
MAY_PUT = {PLANT: {"measurement", "sample", "truth", "report", "end"}, OBSERVER: {"estimate"},
           CONTROLLER: {"command", "nocommand"}, MONITOR: set()}
KINDS = ("measurement", "estimate", "sample", "command", "nocommand", "truth", "report", "end")
COPIES = 40      # forgeries per identity and key


def _keys_of(keys: Keys, kind: str) -> list[str]:
    return {"measurement": [keys.measurement], "estimate": [keys.estimate],
            "sample": keys.sample, "command": keys.command, "nocommand": keys.nocommand,
            "truth": [keys.truth], "report": [keys.report], "end": [keys.sync("end")]}[kind]


def _forgery(codec: Codec, kind: str, j: int, k: int, seq: int, who: int) -> bytes:
    """A well-formed, current-looking message, its values marking the identity `who`."""
    x = 5.0 + who
    v = (x, -x)
    if kind == "measurement":
        return codec.encode(Measurement(k + 1, (k + 1) * 1e-3, v, v, v, v))
    if kind == "estimate":
        return codec.encode(Estimate(k, v))
    if kind == "sample":
        return codec.encode(Sample(k, seq + 1, j, k * 1e-3, x, x, True, True))
    if kind == "command":
        return codec.encode(Command(k, seq, j, x, x))
    if kind == "nocommand":
        return codec.encode(NoCommand(k, seq + who, j))
    if kind == "truth":
        return codec.encode(Truth(k, v, v, v, v, v))
    if kind == "report":
        return encode_report({"links": {}, "forged_by": who})
    return f"end, forged by {who}".encode()


class Listener:
    """A session holding the monitor's certificate, which the ACL lets hear every key: it
    counts per key what the router delivers, forged payloads (known by their bytes) apart.

    On the control run it subscribes to each key by name: a publisher learns only of the
    subscribers its role may publish to (or it would not send at all), and the ACL names keys
    and per-joint patterns, not the whole of a run.
    """

    def __init__(self, endpoint: str, pki: Path):
        self.session = _client(endpoint, pki / "good")
        self.forged: dict[bytes, str] = {}         # payload -> the identity that forged it
        self.real: Counter[str] = Counter()
        self.leaked: dict[str, Counter[str]] = {r: Counter() for r in ROLES}
        self.newest: dict[str, bytes] = {}
        self._lock = threading.Lock()
        control = Keys(CONTROL, N)
        self.subs = [self.session.declare_subscriber(ke, self._on) for ke in (
            f"etc/{RUN}/**", *(k for kind in KINDS for k in _keys_of(control, kind)))]

    def _on(self, s: zenoh.Sample) -> None:
        key, payload = str(s.key_expr), s.payload.to_bytes()
        with self._lock:
            who = self.forged.get(payload)
            if who is None:
                self.real[key] += 1
                self.newest[key] = payload
            else:
                self.leaked[who][key] += 1

    def count(self, key: str) -> int:
        with self._lock:
            return self.real[key]

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()
        self.session.close()


@dataclass
class Attack:
    code: int | None                           # the run's exit code, and what it printed
    err: str
    report: dict[str, Any] | None
    trace: dict[str, Any] | None
    listener: Listener
    tried: dict[str, dict[str, int]]           # identity -> key -> forgeries put
    controls: dict[str, dict[str, int]]        # identity -> control-run key -> puts
    live: tuple[int, int, int]                 # measurements heard: at the start, end, after


def _wait(cond, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


@pytest.fixture(scope="module")
def attack(pki, tmp_path_factory) -> Any:
    """A secure run while a session of every role's certificate forges every key its role may
    not put on; and, as a control, puts on its own keys of another run id. It records what
    happened; the tests judge it."""
    tmp = tmp_path_factory.mktemp("attack")
    endpoint, router = _router_proc(pki)
    keys, control, codec = Keys(RUN, N), Keys(CONTROL, N), Codec(RUN, N)
    ear = Listener(endpoint, pki)
    intruders = {r: _client(endpoint, pki / "good", r) for r in ROLES}
    block = {"congestion_control": zenoh.CongestionControl.BLOCK,
             "reliability": zenoh.Reliability.RELIABLE}
    run = subprocess.Popen([*CLI, "run", "--secure", str(pki / "good"), "--connect", endpoint,
                            "--run-id", RUN, "--set", "run.duration_s=8", "--quiet",
                            "--json", str(tmp / "g.json"), "--trace", str(tmp / "g.npz")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    tried: dict[str, dict[str, int]] = {r: {} for r in ROLES}
    controls: dict[str, dict[str, int]] = {r: {} for r in ROLES}
    try:
        assert _wait(lambda: ear.count(keys.measurement) >= 200 and all(
            ear.count(k) for k in keys.sample), 60), "the run never got going"
        start = ear.count(keys.measurement)
        m = codec.decode("measurement", ear.newest[keys.measurement])
        seqs = [codec.decode("sample", ear.newest[k], j).seq for j, k in enumerate(keys.sample)]
        plan = []    # (identity, key, payload): every key each role may not put on
        for who, r in enumerate(ROLES):
            for kind in KINDS:
                if kind in MAY_PUT[r]:
                    continue
                for j, key in enumerate(_keys_of(keys, kind)):
                    payload = _forgery(codec, kind, j, m.k, seqs[j], who)
                    ear.forged[payload] = r
                    plan.append((r, key, payload))
        pubs = {(r, key): intruders[r].declare_publisher(key, **block) for r, key, _ in plan}
        for _ in range(COPIES):
            for r, key, payload in plan:
                pubs[(r, key)].put(payload)
                tried[r][key] = tried[r].get(key, 0) + 1
        end = ear.count(keys.measurement)
        _wait(lambda: ear.count(keys.measurement) >= end + 200, 30)
        after = ear.count(keys.measurement)
        _, err = run.communicate(timeout=300)
        for r in ROLES:      # the control: each role's own keys, on a run nobody else uses
            for kind in sorted(MAY_PUT[r]):
                for j, key in enumerate(_keys_of(control, kind)):
                    pub = intruders[r].declare_publisher(key, **block)
                    assert _wait(lambda pub=pub: pub.matching_status.matching, 10), \
                        f"{r} never saw the listener's subscriber on {key}"
                    payload = _forgery(codec, kind, j, 0, 0, ROLES.index(r))
                    ear.forged[payload] = r
                    for _ in range(COPIES):
                        pub.put(payload)
                    controls[r][key] = COPIES
        done = run.returncode == 0
        rep, trace = load_run(tmp, "g") if done else (None, None)
        if rep is not None:    # let the listener catch up with the end of the run
            _wait(lambda: all(ear.count(k) >= c for k, c in _real_counts(keys, rep).items()), 10)
        _wait(lambda: all(ear.leaked[r][k] >= c for r in ROLES for k, c in controls[r].items()),
              10)
        yield Attack(run.returncode, err, rep, trace, ear, tried, controls, (start, end, after))
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
        for s in intruders.values():
            s.close()
        ear.close()
        router.terminate()
        router.wait(timeout=10)


def _real_counts(keys: Keys, rep: dict[str, Any]) -> dict[str, int]:
    """What the nodes of the run put on each key, from their own counters."""
    out = {keys.measurement: rep["links"]["measurement"]["sent_messages"],
           keys.estimate: rep["links"]["estimate"]["sent_messages"],
           keys.sync("end"): 1, keys.truth: 0, keys.report: 0}
    for link in ("sample", "command"):
        for j, p in enumerate(rep["links"][link]["per_joint"]):
            out[_keys_of(keys, link)[j]] = p["sent_messages"]
    for key in keys.nocommand:
        out[key] = 0
    return out


def test_the_attacked_secure_run_stays_live_and_equals_the_memory_run(attack):
    start, end, after = attack.live
    assert start >= 200, "samples flowed before the forgeries"
    assert after >= end + 200, "samples flowed after the forgeries"
    assert attack.code == 0, attack.err
    assert attack.report is not None and attack.trace is not None
    assert attack.report["rejections"] == {}, "nothing forged even reached a node"
    for name, link in attack.report["links"].items():
        assert link["received_messages"] == link["sent_messages"], name
    assert_bitwise_equal(run_memory(config.load(None, ["run.duration_s=8"])).trace, attack.trace)


def test_the_listener_heard_exactly_what_the_nodes_sent(attack):
    assert attack.report is not None, attack.err
    keys = Keys(RUN, N)
    expected = _real_counts(keys, attack.report)
    heard = {k: attack.listener.count(k) for k in expected}
    # what was published again (tests.helpers.AGAIN) is heard again: exact when none was
    links = attack.report["links"]
    by_link: dict[str, list[str]] = {}
    for k in expected:
        route = keys.route(k)
        by_link.setdefault(route[0] if route else k, []).append(k)
    for link, on in by_link.items():
        again = links[link]["resent_messages"] if link in links else 0
        assert sum(heard[k] for k in on) == sum(expected[k] for k in on) + again, (link, heard)
        assert all(heard[k] >= expected[k] for k in on), (link, heard, expected)


@pytest.mark.parametrize("who", ROLES)
def test_no_certificate_puts_on_a_key_its_role_may_not_but_each_may_put_on_its_own(attack, who):
    keys = Keys(RUN, N)
    forbidden = {k for kind in KINDS if kind not in MAY_PUT[who] for k in _keys_of(keys, kind)}
    assert attack.tried[who] == {k: COPIES for k in forbidden}
    leaked = {k: c for k, c in attack.listener.leaked[who].items() if k.startswith(keys.root)}
    assert leaked == {}, f"the router let {who}'s forgeries through"
    control = Keys(CONTROL, N)
    own = {k for kind in MAY_PUT[who] for k in _keys_of(control, kind)}
    assert attack.controls[who] == {k: COPIES for k in own}
    heard = {k: c for k, c in attack.listener.leaked[who].items() if k.startswith(control.root)}
    assert heard == attack.controls[who], f"{who}'s own flows are delivered"
    if who == MONITOR:   # it may put on nothing, but it hears the run
        assert attack.listener.count(keys.measurement) >= attack.live[2]
