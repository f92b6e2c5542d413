"""Bad input changes nothing: thousands of hostile payloads (2,500; 10,000 under slow) on every
control key of a live run, each refused by the node it reaches and counted under its key and the
reason it was built to have."""

from __future__ import annotations

import json
import math
import random
import subprocess
import threading
import time
from collections import Counter
from typing import Any

import msgpack
import pytest
import zenoh

from etc_cosim import config
from etc_cosim.protocol import (
    COMMAND,
    ESTIMATE,
    MEASUREMENT,
    NOCOMMAND,
    SAMPLE,
    Command,
    Estimate,
    Measurement,
    NoCommand,
    Sample,
    ident,
)
from etc_cosim.shell.reference import run_memory
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.schema import Codec, SchemaError, run_tag
from etc_cosim.wire.transport import NetConfig, open_session
from tests.helpers import CLI, assert_bitwise_equal, load_run

RUN = "fuzzed"
N = 2
FAR = 10**7            # a sample index or sequence number far beyond any of this run's
H = 1e-3

# The wire format as the schema documents it, written out here, not read from the code.
RECEIVER = {MEASUREMENT: "observer", ESTIMATE: "plant", SAMPLE: "controller", COMMAND: "plant",
            NOCOMMAND: "plant"}
KINDS = {MEASUREMENT: "meas", ESTIMATE: "est", SAMPLE: "smp", COMMAND: "cmd",
         NOCOMMAND: "nocmd"}
REQUIRED = {MEASUREMENT: ["k", "t", "q", "qd", "qdd", "tau"], ESTIMATE: ["k", "w_hat"],
            SAMPLE: ["k", "seq", "j", "t", "q", "qd", "p", "nu"], COMMAND: ["k", "seq", "j"],
            NOCOMMAND: ["k", "seq", "j"]}
INTS = {MEASUREMENT: ["k"], ESTIMATE: ["k"], SAMPLE: ["k", "seq", "j"],
        COMMAND: ["k", "seq", "j"], NOCOMMAND: ["k", "seq", "j"]}
FLOATS = {MEASUREMENT: ["t"], ESTIMATE: [], SAMPLE: ["t", "q", "qd"],
          COMMAND: ["phi_p", "u_nu"], NOCOMMAND: []}
VECTORS = {MEASUREMENT: ["q", "qd", "qdd", "tau"], ESTIMATE: ["w_hat"], SAMPLE: [],
           COMMAND: [], NOCOMMAND: []}
BOOLS = {SAMPLE: ["p", "nu"]}


def _message(link: str, j: int | None, k: int, seq: int) -> Any:
    """A well-formed message of `link` at sample k (seq on the per-joint links)."""
    v = (0.25, -0.5)
    return {MEASUREMENT: lambda: Measurement(k, k * H, v, v, v, v),
            ESTIMATE: lambda: Estimate(k, v),
            SAMPLE: lambda: Sample(k, seq, j, k * H, 0.25, -0.5, True, False),
            COMMAND: lambda: Command(k, seq, j, -0.25, 0.5),
            NOCOMMAND: lambda: NoCommand(k, seq, j)}[link]()


class Fuzzer:
    """Hostile payloads for one key, each with the reason its receiver must give."""

    def __init__(self, rng: random.Random, codec: Codec, link: str, joint: int | None,
                 now: tuple[int, int], captured: list[bytes]):
        self.rng, self.codec, self.link, self.j = rng, codec, link, joint
        self.k_now, self.seq_now = now
        # This key's first messages of the run, old by now. The last one or two may still be the
        # message its receiver handled last: a repeat of that is deduplicated, not stale.
        newest = self.k_now if joint is None else self.seq_now
        self.captured = [p for p in captured
                         if ident(codec.decode(link, p, joint)) <= newest - 2]
        kinds = ["garbage", "not_a_map", "truncated", "trailing", "oversize", "version", "kind",
                 "wrong_link", "run", "missing", "unknown", "int_type", "stale", "future"]
        if FLOATS[link] or VECTORS[link]:
            kinds += ["float_type", "non_finite", "range"]
        if VECTORS[link]:
            kinds += ["joint_count"]
        if joint is not None:
            kinds += ["joint"]
        if link in BOOLS:
            kinds += ["bool_type"]
        self.kinds = kinds

    def valid(self, k: int | None = None, seq: int | None = None) -> bytes:
        return self.codec.encode(_message(self.link, self.j, self.k_now if k is None else k,
                                          self.seq_now if seq is None else seq))

    def _map(self) -> dict[str, Any]:
        return msgpack.unpackb(self.valid(), raw=False)

    def _number_field(self) -> tuple[str, int | None]:
        """A float field, or an entry of a vector field."""
        d = self._map()
        name = self.rng.choice(FLOATS[self.link] + VECTORS[self.link])
        return name, (self.rng.randrange(N) if isinstance(d[name], list) else None)

    def _set(self, name: str, pos: int | None, value: Any) -> bytes:
        d = self._map()
        if pos is None:
            d[name] = value
        else:
            d[name][pos] = value
        return msgpack.packb(d)

    def payload(self) -> tuple[bytes, str]:
        rng, link = self.rng, self.link
        kind = rng.choice(self.kinds)
        if kind == "garbage":    # 0xc1 is never used by msgpack
            return b"\xc1" + rng.randbytes(rng.randrange(0, 200)), "malformed"
        if kind == "not_a_map":
            return msgpack.packb(rng.choice([[1, 2, 3], "text", 42, None, 1.5, True])), "malformed"
        if kind == "truncated":
            p = self.valid()
            return p[:rng.randrange(1, len(p))], "malformed"
        if kind == "trailing":
            return self.valid() + rng.randbytes(rng.randrange(1, 8)), "malformed"
        if kind == "oversize":
            return self.valid() + b"\xc0" * rng.randrange(1000, 3000), "oversize"
        if kind == "version":
            return self._set("v", None, rng.choice([0, 2, 99, True, 1.0, "1", None])), "version"
        if kind == "kind":
            others = [k for k in KINDS.values() if k != KINDS[link]] + ["MEAS", "", None, 3]
            return self._set("kind", None, rng.choice(others)), "kind"
        if kind == "wrong_link":   # a well-formed message of another link on this key
            other = rng.choice([lk for lk in KINDS if lk != link])
            return self.codec.encode(_message(other, self.j or 0, self.k_now, self.seq_now)), \
                "kind"
        if kind == "run":
            return self._set("run", None, rng.choice([run_tag("another-run"),
                                                      run_tag(RUN) + 1, -1, "x"])), "run"
        if kind == "missing":
            d = self._map()
            del d[rng.choice(REQUIRED[link])]
            return msgpack.packb(d), "fields"
        if kind == "unknown":
            d = self._map()
            d[rng.choice(["x", "K", "joint", "w"])] = 0.5
            return msgpack.packb(d), "fields"
        if kind == "int_type":
            return self._set(rng.choice(INTS[link]), None,
                             rng.choice([1.5, "1", None, -1, True, [1]])), "type"
        if kind == "float_type":
            return self._set(*self._number_field(), rng.choice([1, "0.5", None, True])), "type"
        if kind == "bool_type":
            return self._set(rng.choice(BOOLS[link]), None, rng.choice([1, 0, "true", None])), \
                "type"
        if kind == "non_finite":
            return self._set(*self._number_field(),
                             rng.choice([math.nan, math.inf, -math.inf])), "non_finite"
        if kind == "range":
            return self._set(*self._number_field(), rng.choice([1e10, -1e300, 2e9])), "range"
        if kind == "joint_count":
            d = self._map()
            name = rng.choice(VECTORS[link])
            d[name] = rng.choice([d[name] + [0.5], d[name][:1], []])
            return msgpack.packb(d), "joint_count"
        if kind == "joint":
            return self._set("j", None, rng.choice([N, 7, 2**40, 1 - self.j])), "joint"
        if kind == "stale":   # an old message of this run: replayed, or as it would have been
            if self.captured and rng.random() < 0.5:
                return rng.choice(self.captured), "stale"
            return self.valid(k=rng.randrange(0, 10), seq=0), "stale"
        # kind == "future": well-formed, current-looking, but beyond what the receiver expects
        if self.j is None:
            return self.valid(k=FAR + rng.randrange(1000)), "future"
        return self.valid(seq=FAR + rng.randrange(1000)), "future"


def _key_of(link: str, joint: int | None) -> str:
    return link if joint is None else f"{link}/{joint}"


@pytest.mark.parametrize(("n_payloads", "duration_s"), [
    (2_500, 6), pytest.param(10_000, 15, marks=pytest.mark.slow)])
def test_thousands_of_hostile_payloads_are_each_refused_for_their_reason_and_change_nothing(
        tmp_path, router, n_payloads, duration_s):
    keys, codec = Keys(RUN, N), Codec(RUN, N)
    targets = [(MEASUREMENT, None), (ESTIMATE, None),
               *((link, j) for link in (SAMPLE, COMMAND, NOCOMMAND) for j in range(N))]
    session = open_session(NetConfig("client", (), (router.endpoint,)))
    captured: dict[str, list[bytes]] = {keys.key(lk, j): [] for lk, j in targets}
    heard: Counter[str] = Counter()
    newest = {"k": -1, "seq": [-1] * N}
    ours: set[bytes] = set()          # what we publish comes back to our own subscriber
    lock = threading.Lock()
    recording = [True]

    def listen(s: zenoh.Sample) -> None:
        key, payload = str(s.key_expr), s.payload.to_bytes()
        if payload in ours:
            return
        route = keys.route(key)
        assert route is not None
        with lock:
            if recording[0] and len(captured[key]) < 50:
                captured[key].append(payload)
            if route[0] == MEASUREMENT:
                newest["k"] = codec.decode(MEASUREMENT, payload).k
                heard["measurement"] += 1
            elif route[0] == SAMPLE:
                newest["seq"][route[1]] = codec.decode(SAMPLE, payload, route[1]).seq

    subs = [session.declare_subscriber(k, listen) for k in captured]
    run = subprocess.Popen([*CLI, "run", "--connect", router.endpoint, "--run-id", RUN,
                            "--set", f"run.duration_s={duration_s}", "--quiet",
                            "--json", str(tmp_path / "f.json"), "--trace", str(tmp_path / "f.npz")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    expected: dict[str, Counter[str]] = {}
    try:
        deadline = time.monotonic() + 60
        while min(newest["seq"]) < 2 or heard["measurement"] < 50:   # seq 0 is old by then
            assert run.poll() is None and time.monotonic() < deadline, "the run never got going"
            time.sleep(0.01)
        with lock:
            recording[0] = False        # what was captured is old from here on
            before = heard["measurement"]
            k_now, seq_now = newest["k"], list(newest["seq"])
        rng = random.Random(1234)
        fuzzers = [Fuzzer(rng, codec, lk, j, (k_now, seq_now[j] if j is not None else 0),
                          captured[keys.key(lk, j)]) for lk, j in targets]
        pubs = [session.declare_publisher(keys.key(lk, j),
                                          congestion_control=zenoh.CongestionControl.BLOCK,
                                          reliability=zenoh.Reliability.RELIABLE)
                for lk, j in targets]
        for i in range(n_payloads):
            t = i % len(targets)
            payload, reason = fuzzers[t].payload()
            _expect_refusal(codec, *targets[t], payload, reason)
            ours.add(payload)
            pubs[t].put(payload)
            link, j = targets[t]
            expected.setdefault(RECEIVER[link], Counter())[f"{_key_of(link, j)}/{reason}"] += 1
        assert before >= 50, "the run was live before the first payload"
        after = heard["measurement"]
        while heard["measurement"] < after + 100:   # and it still is after the last one
            assert run.poll() is None and time.monotonic() < deadline, \
                "the run stopped advancing during the fuzzing"
            time.sleep(0.01)
        _, err = run.communicate(timeout=300)
        assert run.returncode == 0, err
    finally:
        for s in subs:
            s.undeclare()
        session.close()
        if run.poll() is None:
            run.kill()
            run.wait()
    rep, trace = load_run(tmp_path, "f")
    assert rep["samples"] == [duration_s * 1000] * 2, "the run finished; no node crashed"
    got = {node: Counter(r) for node, r in rep["rejections"].items()}
    assert got == expected, json.dumps({"got": rep["rejections"], "expected": expected},
                                       indent=1, sort_keys=True)
    assert sum(sum(c.values()) for c in expected.values()) == n_payloads
    for name in ("measurement", "estimate", "sample", "command"):
        link = rep["links"][name]
        assert link["received_messages"] == link["sent_messages"], name
    clean = run_memory(config.load(None, [f"run.duration_s={duration_s}"]))
    assert_bitwise_equal(clean.trace, trace)


def _expect_refusal(codec: Codec, link: str, joint: int | None, payload: bytes,
                    reason: str) -> None:
    """The schema refuses what is built to be malformed; the rest is for the node to refuse."""
    try:
        codec.decode(link, payload, joint)
    except SchemaError:
        assert reason not in ("stale", "future"), "a replay or future message is well-formed"
        return
    assert reason in ("stale", "future"), f"{reason} payload decoded: {payload!r}"
