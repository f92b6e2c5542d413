"""What every model shares: the same outputs whatever order a sample's senders submit in and
however time is sliced into calls, the latency split, the horizon, the ideal model."""

from __future__ import annotations

import random

import pytest

from etc_cosim import network as net

H = net.to_ps(1e-3)
ARMS = 3

MODELS = {
    "ideal": net.IdealParams(),
    "can-newest": net.CanParams(bit_rate=250e3, stuffing="exact", queue_policy="newest",
                                queue_depth=2),
    "can-fifo": net.CanParams(bit_rate=250e3, queue_policy="fifo", queue_depth=3),
    "ethernet": net.EthernetParams(bit_rate=2e6, queue_depth=3, port_depth=2,
                                   propagation_s=1e-6),
    "tdma": net.TdmaParams(bit_rate=2e6, slot_s=40e-6, queue_policy="priority", queue_depth=3),
    # bit errors: draws keyed by flow, message and frame, never by the order of events
    "can-loss": net.CanParams(bit_rate=250e3, queue_depth=3, loss=0.2, seed=3),
    "ethernet-loss": net.EthernetParams(bit_rate=2e6, queue_depth=3, port_depth=2, loss=0.1),
    "tdma-loss": net.TdmaParams(bit_rate=2e6, slot_s=40e-6, queue_depth=3, loss=0.1),
}


def flows():
    out = []
    for a in range(ARMS):
        p, o, c = f"arm{a}/plant", f"arm{a}/observer", f"arm{a}/controller"
        out += [net.Flow(p, o, "measurement", arm=a, period_s=1e-3),
                net.Flow(o, p, "estimate", arm=a, period_s=1e-3)]
        out += [net.Flow(p, c, "sample", arm=a, joint=j) for j in range(2)]
        out += [net.Flow(c, p, "command", arm=a, joint=j) for j in range(2)]
    return out


def traffic(seed=0, samples=25):
    """Per sample: (flow index, payload) in a fixed order, some flows twice."""
    rng = random.Random(seed)
    n = len(flows())
    out = []
    for _ in range(samples):
        sends = [(i, bytes(rng.randrange(256) for _ in range(rng.randrange(2, 21))))
                 for i in range(n) for _ in range(rng.choice((0, 0, 1, 1, 2)))]
        out.append(sends)
    return out


def outputs(model, shuffle_seed=None, step="sample"):
    fl = flows()
    b = net.build(MODELS[model], fl)
    rng = random.Random(shuffle_seed)
    got, drops = [], []
    plan = traffic()
    for k, sends in enumerate(plan):
        sends = list(sends)
        if shuffle_seed is not None:
            # any order across flows; a flow's own messages keep theirs
            keyed = [(rng.random(), i, pos) for pos, (i, _) in enumerate(sends)]
            order = [pos for _, _, pos in sorted(keyed)]
            by_flow: dict[int, list] = {}
            for pos, (i, payload) in enumerate(sends):
                by_flow.setdefault(i, []).append((pos, payload))
            sends = [(sends[p][0], by_flow[sends[p][0]].pop(0)[1]) for p in order]
        if step == "all":
            for i, payload in sends:
                b.submit(k * H, fl[i], payload, data=(k, i))
            continue
        for i, payload in sends:
            b.submit(k * H, fl[i], payload, data=(k, i))
        if step == "sample":
            got += b.deliveries_until((k + 1) * H)
            drops += b.drops_until((k + 1) * H)
        elif step == "event":
            while (t := b.next_delivery((k + 1) * H)) is not None:
                got += b.deliveries_until(t)
            drops += b.drops_until((k + 1) * H)
    end = (len(plan) + 50) * H
    got += b.deliveries_until(end)
    drops += b.drops_until(end)
    return ([(d.flow.name, d.seq, d.t_submit, d.t, d.queueing, d.transmission, d.propagation,
              d.data) for d in got],
            [(d.flow.name, d.seq, d.t, d.reason, d.where, d.data) for d in drops])


@pytest.mark.parametrize("model", MODELS)
def test_the_same_traffic_gives_the_same_outputs_in_any_submission_order(model):
    base = outputs(model)
    assert base[0]
    for seed in range(3):
        assert outputs(model, shuffle_seed=seed) == base


@pytest.mark.parametrize("model", MODELS)
def test_slicing_time_into_calls_changes_nothing(model):
    base = outputs(model, step="sample")
    assert outputs(model, step="all") == base
    assert outputs(model, step="event") == base


@pytest.mark.parametrize("model", [m for m in MODELS if m != "ideal"])
def test_the_traffic_is_heavy_enough_to_queue_and_drop(model):
    got, drops = outputs(model)
    assert max(g[4] for g in got) > 0          # some message queued
    assert drops, "no drop: the determinism tests would not cover them"


@pytest.mark.parametrize("model", MODELS)
def test_latency_splits_into_its_three_parts(model):
    got, _ = outputs(model)
    for _, _, t0, t, queueing, transmission, propagation, _ in got:
        assert queueing >= 0 and transmission >= 0 and propagation >= 0
        assert t - t0 == queueing + transmission + propagation
        assert (transmission > 0) == (model != "ideal")


def test_ideal_delivers_everything_at_once_in_rank_order():
    fl = flows()
    b = net.build(net.IdealParams(), fl)
    for i in (3, 0, 5):
        b.submit(7, fl[i], 100)
    got = b.deliveries_until(7)
    # rank: arm, then links by name (command, estimate, measurement, sample), then joint
    assert [(d.flow, d.t, d.latency, d.queueing, d.transmission) for d in got] == [
        (fl[i], 7, 0, 0, 0) for i in (5, 0, 3)]
    b.submit(7, fl[1], 1)              # at the time reached: still allowed, returned next
    assert [d.flow for d in b.deliveries_until(7)] == [fl[1]]
    assert b.utilisation(0, 10) == {}


def test_a_submission_before_the_time_reached_is_refused():
    fl = flows()
    b = net.build(net.CanParams(), fl)
    b.deliveries_until(5 * H)
    with pytest.raises(net.ParamError, match=r"t = 4999999999: before the time already"):
        b.submit(5 * H - 1, fl[0], 8)
    b.submit(5 * H, fl[0], 8)
    with pytest.raises(net.ParamError, match=r"t = 0.005: expected integer picoseconds"):
        b.submit(0.005, fl[0], 8)     # type: ignore[arg-type]
    with pytest.raises(net.ParamError, match="not one of the flows"):
        b.submit(5 * H, net.Flow("x", "y", "z"), 8)
    with pytest.raises(net.ParamError, match="payload = 'str'"):
        b.submit(5 * H, fl[0], "abc")  # type: ignore[arg-type]


def test_a_caller_can_answer_each_delivery_at_its_time():
    """Ping-pong over a CAN bus: each answer is submitted when its question arrives, and takes
    part in the arbitration of that instant against a lower-priority frame waiting since 1 ps."""
    ping, pong = net.Flow("a", "b", "ping", arm=0), net.Flow("b", "a", "pong", arm=0)
    noise = net.Flow("c", "d", "noise", arm=1)
    b = net.build(net.CanParams(), [ping, pong, noise])
    b.submit(0, ping, 8)
    b.submit(1, noise, 8)
    seen = []
    while (t := b.next_delivery(10 * H)) is not None:
        for d in b.deliveries_until(t):
            seen.append((d.flow.link, d.t))
            if d.flow is not noise and len(seen) < 4:
                b.submit(d.t, pong if d.flow is ping else ping, 8)
    c = 135 * 10**6
    # every answer wins the instant it is submitted at; the noise goes last
    assert seen == [("ping", c), ("pong", 2 * c), ("ping", 3 * c), ("pong", 4 * c),
                    ("noise", 5 * c)]


def test_seconds_and_picoseconds():
    assert net.to_ps(1e-3) == 10**9 and net.seconds(10**9) == 1e-3
    assert net.to_ps(3 * 1e-3) == 3 * net.to_ps(1e-3)
