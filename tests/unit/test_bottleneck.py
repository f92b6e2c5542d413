"""The bottleneck run's pure parts: the plan taken from a run's trace, the token-bucket replay
and the ethernet model against hand-computed times, and the bench's refusals (exit 2)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from etc_cosim.protocol import COMMAND, SAMPLE
from etc_cosim.shell import bottleneck as bn
from etc_cosim.shell import netns
from etc_cosim.wire.schema import Codec

ROOT = Path(__file__).parents[2]
BENCH = ROOT / "bench" / "bottleneck.py"


def _trace(n: int = 1000) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(3)
    return {"q": rng.normal(size=(n, 2)), "qd": rng.normal(size=(n, 2)),
            "e_p": rng.normal(size=(n, 2)), "e_nu": rng.normal(size=(n, 2)),
            "etm_p": rng.random((n, 2)) < 0.02, "etm_nu": rng.random((n, 2)) < 0.01}


def test_the_plan_sends_what_the_triggers_sent_each_arm_shifted_within_the_run():
    tr = _trace()
    fired = int((tr["etm_p"] | tr["etm_nu"]).sum())
    plan = bn.plan_from_trace(tr, arms=3, policy="triggers", seed=5)
    assert [len(a) for a in plan.arms] == [fired] * 3 and len(plan.answers) == 3 * fired
    assert [t for t, *_ in plan.arms[0]] == sorted(
        k * 1_000_000 for k, j in zip(*np.nonzero(tr["etm_p"] | tr["etm_nu"]), strict=True))
    assert plan.arms[1] != plan.arms[0]                      # out of phase
    assert all(0 <= t < 1_000_000_000 for a in plan.arms for t, *_ in a)
    codec = Codec(bn.RUN_ID, 2)
    for a, msgs in enumerate(plan.arms):
        for _, j, k, payload in msgs:
            s = codec.decode(SAMPLE, payload, j)
            assert (s.k, s.joint, s.q) == (k, j, tr["q"][k, j])
            c = codec.decode(COMMAND, plan.answers[(a, j, k)], j)
            assert (c.phi_p is not None) == bool(tr["etm_p"][k, j]) == s.etm_p
    periodic = bn.plan_from_trace(tr, arms=1, policy="periodic", duration_s=0.5)
    assert len(periodic.arms[0]) == 500 * 2
    with pytest.raises(ValueError, match="policy = 'lifo'"):
        bn.plan_from_trace(tr, arms=1, policy="lifo")


def test_the_plan_survives_its_file(tmp_path):
    plan = bn.plan_from_trace(_trace(200), arms=2, seed=1)
    plan.dump(tmp_path / "p")
    back = bn.Plan.load(tmp_path / "p")
    assert (back.arms, back.answers, back.n_joints) == (plan.arms, plan.answers, 2)


def _sent(times_ns: list[int]) -> dict[bn.Key, int]:
    return {(0, SAMPLE, 0, k): t for k, t in enumerate(times_ns)}


def test_token_bucket_replay_lets_the_bucket_through_then_the_rate():
    shaping = netns.Shaping(1e6, burst_bytes=2000)
    size = 100        # charged 14 + 0 + 100 + 24 = 138 bytes: 1.104 ms at 1 Mbit/s
    sent = _sent([0] * 30)
    lat = bn.bucket_latency(sent, {m: size for m in sent}, shaping, "shared", header_bytes=0)
    # the first floor(2000 / 138) = 14 leave at once; then one every 1.104 ms
    expected = [max(0, (k + 1) * 138 - 2000) * 8000 for k in range(30)]
    assert [lat[(0, SAMPLE, 0, k)] for k in range(30)] == pytest.approx(expected, abs=1)
    # "all": the arm's uplink is shaped too; its bucket was full, so the same again
    lat2 = bn.bucket_latency(sent, {m: size for m in sent}, shaping, "all", header_bytes=0)
    assert lat2[(0, SAMPLE, 0, 29)] >= lat[(0, SAMPLE, 0, 29)]
    # packed, as TCP packs what it could not send yet: one TCP/IP header (52) a packet of up
    # to an MSS, 28 bytes of Zenoh's framing a message: packets of 11, 11 and 8 messages,
    # charged 90 + 128 n, leave at 0, then when the bucket (502 left) holds 1498, then 1114
    packed = bn.bucket_latency(sent, {m: size for m in sent}, shaping, "shared",
                               header_bytes=80, packed=True)
    assert [packed[(0, SAMPLE, 0, k)] for k in (0, 10, 11, 21, 22, 29)] == pytest.approx(
        [0, 0, 996 * 8000, 996 * 8000, (996 + 1114) * 8000, (996 + 1114) * 8000], abs=1)
    # a packet alone on a rested link: no delay at all (the difference from a link model)
    assert bn.bucket_latency(_sent([0]), {(0, SAMPLE, 0, 0): size}, shaping, "all", 0) == {
        (0, SAMPLE, 0, 0): 0}


def test_ethernet_model_is_store_and_forward_with_the_calibrated_headers():
    size = 75
    lat, util = bn.ethernet_latency(_sent([0]), {(0, SAMPLE, 0, 0): size}, arms=1, n_joints=1,
                                    rate_bps=1e6, header_bytes=bn.HEADER_BYTES)
    frame_ns = (38 + bn.HEADER_BYTES + size) * 8 * 1000
    assert lat == {(0, SAMPLE, 0, 0): 2 * frame_ns}
    assert util["up:arm0"] == util["down:ctrl"] == 0.5


def _bench():
    spec = importlib.util.spec_from_file_location("bench_bottleneck", BENCH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("args, says", [
    (["--rate", "0"], "--rate = 0.0: out of range"),
    (["--arms", "0"], "--arms = 0: out of range"),
    (["--burst", "100"], "burst_bytes = 100: must hold a full frame"),
])
def test_bench_refuses_bad_values_naming_them(args, says, capsys):
    assert _bench().main(args) == 2
    assert says in capsys.readouterr().err


def test_bench_says_it_needs_root(monkeypatch, capsys):
    monkeypatch.setattr("os.geteuid", lambda: 1000)
    assert _bench().main(["--arms", "1"]) == 2
    assert "need root" in capsys.readouterr().err


def test_bench_says_iproute2_is_missing(tmp_path):
    if netns.os.geteuid() != 0:
        pytest.skip("the root check comes first")
    res = subprocess.run([sys.executable, str(BENCH), "--arms", "1"], capture_output=True,
                         text=True, env={"PATH": str(tmp_path)}, timeout=60)
    assert res.returncode == 2 and "`ip` not found: install iproute2" in res.stderr
