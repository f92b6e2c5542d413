"""Bad input changes nothing: 10,000 hostile payloads on every control key of a live run."""

from __future__ import annotations

import json
import math
import random
import subprocess
import time

import msgpack

from etc_cosim import config
from etc_cosim.shell.reference import run_memory
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.schema import Codec
from etc_cosim.wire.transport import NetConfig, open_session
from tests.helpers import CLI, assert_bitwise_equal, load_run

RUN = "fuzzed"
N_PAYLOADS = 10_000


def _hostile(rng: random.Random, key: str, captured: list[bytes], other: Codec) -> bytes:
    """One payload from a mix of garbage, broken structures, bad numbers and replays."""
    kind = rng.randrange(7)
    if kind == 0:
        return rng.randbytes(rng.randrange(0, 300))
    if kind == 1:   # wrong structure
        return msgpack.packb(rng.choice([[1, 2, 3], "text", 42, None, {"v": 1},
                                         {"v": 2, "kind": "meas"}, {"x": [1.0] * 9}]))
    if kind == 6 and captured:   # an old message of this very run, replayed late
        return rng.choice(captured)
    base = msgpack.unpackb(rng.choice(captured)) if captured else {"v": 1}
    if kind == 2:
        for name in ("q", "qd", "w_hat", "t", "phi_p", "u_nu"):
            if name in base:
                base[name] = ([math.nan] * len(base[name]) if isinstance(base[name], list)
                              else rng.choice([math.inf, -math.inf, math.nan]))
    elif kind == 3:
        base["j"] = rng.choice([7, 2**40, -1])
        if "q" in base and isinstance(base["q"], list):
            base["q"] = base["q"] + [0.0]
    elif kind == 4:
        base["run"] = other.run
    else:
        base["v"] = rng.choice([0, 2, 99, True, 1.0])
    return msgpack.packb(base)


def test_ten_thousand_hostile_payloads_are_all_rejected_and_change_nothing(tmp_path, router):
    keys = Keys(RUN, 2)
    targets = [keys.measurement, keys.estimate, *keys.sample, *keys.command, *keys.nocommand]
    session = open_session(NetConfig("client", (), (router.endpoint,)))
    captured: dict[str, list[bytes]] = {k: [] for k in targets}
    recording = [True]

    def record(s, k: str) -> None:
        if recording[0] and len(captured[k]) < 50:
            captured[k].append(s.payload.to_bytes())

    subs = [session.declare_subscriber(k, lambda s, k=k: record(s, k)) for k in targets]
    run = subprocess.Popen([*CLI, "run", "--connect", router.endpoint, "--run-id", RUN,
                            "--set", "run.duration_s=15", "--quiet",
                            "--json", str(tmp_path / "f.json"), "--trace", str(tmp_path / "f.npz")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while len(captured[keys.measurement]) < 50 and time.monotonic() < deadline:
            time.sleep(0.01)
        recording[0] = False       # from here on we would hear our own payloads
        rng = random.Random(1234)
        other = Codec("another-run", 2)
        pubs = {k: session.declare_publisher(k) for k in targets}
        sent = 0
        for i in range(N_PAYLOADS):
            key = targets[i % len(targets)]
            pubs[key].put(_hostile(rng, key, captured[key], other))
            sent += 1
        _, err = run.communicate(timeout=300)
        assert run.returncode == 0, err
    finally:
        for s in subs:
            s.undeclare()
        session.close()
        if run.poll() is None:
            run.kill()
    rep, trace = load_run(tmp_path, "f")
    assert rep["samples"] == [15_000, 15_000], "the run finished; no node crashed"
    rejected = sum(sum(r.values()) for r in rep["rejections"].values())
    assert rejected == sent, json.dumps(rep["rejections"], indent=1)
    clean = run_memory(config.load(None, ["run.duration_s=15"]))
    assert_bitwise_equal(clean.trace, trace)
