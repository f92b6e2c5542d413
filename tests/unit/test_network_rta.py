"""The CAN response-time analysis against the CAN model: strictly periodic frames never take
longer than the bound, and take exactly the bound in the critical-instant configuration."""

from __future__ import annotations

import random

import pytest

from etc_cosim import network as net
from etc_cosim.network import rta

US = 10**6
MS = 10**9


def _bus(n, nodes=None, **kw):
    flows = [net.Flow(f"n{i if nodes is None else nodes[i]}", "sink", "x", arm=i)
             for i in range(n)]
    return net.build(net.CanParams(queue_depth=512, **kw), flows), flows


def test_the_example_that_refuted_the_original_analysis():
    """Davis et al. 2007, section 4: three frames of 125 bits at 125 kbit/s (1 ms each),
    periods 2.5, 3.5 and 3.5 ms. The original analysis looked at the first instance of the
    lowest-priority frame only: 3 ms. Its second instance, in the same busy period, takes
    3.5 ms; the revised analysis finds it (q = 1), and so does the bus."""
    b, flows = _bus(3, bit_rate=125e3)
    C = b.worst_frame_ps(7)
    assert C == MS
    periods = [2500 * US, 3500 * US, 3500 * US]
    streams = [rta.Stream(b.ident[i], C, T) for i, T in enumerate(periods)]
    res = rta.response_times(streams, b.tau_bit)
    assert [r.R for r in res] == [2 * MS, 3 * MS, 3500 * US]
    assert (res[2].busy, res[2].Q, res[2].q) == (7 * MS, 2, 1)
    for i, T in enumerate(periods):
        for k in range(40):
            b.submit(k * T, flows[i], 7)
    worst = [0, 0, 0]
    for d in b.deliveries_until(10**15):
        worst[d.flow.arm] = max(worst[d.flow.arm], d.latency)
    assert worst[2] == res[2].R             # no blocking for the lowest priority: exact


def _random_set(rng, n, rate, umax=0.9):
    while True:
        sizes = [rng.randrange(9) for _ in range(n)]
        periods = [rng.randrange(1000, 10000) * US for _ in range(n)]
        b, _ = _bus(n, bit_rate=rate)
        C = [b.worst_frame_ps(s) for s in sizes]
        if sum(c / t for c, t in zip(C, periods, strict=True)) < umax:
            return sizes, periods, C


def _critical_instant(sizes, periods, C, m, rate, J=None):
    """m's critical instant: the longest lower-priority frame starts at 0 on an idle bus; m
    and every higher-priority frame are released right after it (1 ps, the time resolution),
    each at the end of its jitter, then again as early as it may (T - J later) and strictly
    periodically. Returns (m's worst response from its nominal release, the analysis)."""
    n = len(sizes)
    J = J or [0] * n
    b, flows = _bus(n, bit_rate=rate)
    res = rta.response_times([rta.Stream(b.ident[i], C[i], periods[i], J[i])
                              for i in range(n)], b.tau_bit)[m]
    lower = [i for i in range(n) if b.ident[i] > b.ident[m]]
    s = 0
    if lower:
        blocker = max(lower, key=lambda i: (C[i], -i))
        assert C[blocker] == res.B
        b.submit(0, flows[blocker], sizes[blocker])
        s = 1
    nominal = {}
    for i in range(n):
        if b.ident[i] <= b.ident[m]:
            nominal[i, b.submit(s, flows[i], sizes[i])] = s - J[i]
            for t in range(s + periods[i] - J[i], s + res.busy + 1, periods[i]):
                nominal[i, b.submit(t, flows[i], sizes[i])] = t
    worst = max(d.t - nominal[m, d.seq] for d in b.deliveries_until(10**15)
                if d.flow is flows[m])
    return worst, res


@pytest.mark.parametrize("rate", [125e3, 500e3, 1e6])
def test_the_critical_instant_reaches_the_bound(rate):
    """Exactly R for a frame nothing blocks; R - 1 ps for the others: the analysis counts the
    whole blocking frame, the bus counts it from the release 1 ps after its start. With and
    without release jitter."""
    rng = random.Random(int(rate))
    cases = 0
    for _ in range(25):
        sizes, periods, C = _random_set(rng, rng.randrange(2, 9), rate)
        J = [rng.choice((0, rng.randrange(T // 3))) for T in periods]
        for m in range(len(sizes)):
            for jitter in (None, J):
                worst, res = _critical_instant(sizes, periods, C, m, rate, jitter)
                assert worst == res.R - (1 if res.B else 0), (sizes, periods, jitter, m)
                cases += 1
    assert cases > 200


def test_a_release_inside_the_bit_after_a_start_makes_the_bound_pessimistic():
    """The analysis lets a higher-priority frame released up to a bit time after m could
    start take the bus first; on the model m starts. Periods of 1 ms put a second release of
    frames 1 and 4 exactly where frame 5 starts: the bus takes 1.27 ms, the bound says 1.63."""
    sizes = [1, 7, 3, 0, 0, 8, 6]
    periods = [5 * MS, 1 * MS, 10 * MS, 2500 * US, 1 * MS, 2 * MS, 1 * MS]
    b, _ = _bus(7, bit_rate=500e3)
    C = [b.worst_frame_ps(s) for s in sizes]
    worst, res = _critical_instant(sizes, periods, C, 5, 500e3)
    assert res.R == 1630 * US and worst == 1270 * US - 1


@pytest.mark.parametrize(("stuffing", "policy"), [("worst", "priority"), ("exact", "priority"),
                                                  ("exact", "newest")])
def test_periodic_traffic_never_exceeds_the_bound(stuffing, policy):
    """Random sets, several frames per node, random offsets, release jitter up to J: every
    response, measured from the frame's nominal release, is within the bound."""
    rng = random.Random(7)
    rate = 250e3
    for _ in range(12):
        n = rng.randrange(3, 10)
        sizes, periods, C = _random_set(rng, n, rate, umax=0.85)
        jitter = [rng.choice((0, rng.randrange(0, T // 4))) for T in periods]
        nodes = [rng.randrange(max(1, n // 2)) for _ in range(n)]
        b, flows = _bus(n, nodes, bit_rate=rate, stuffing=stuffing, queue_policy=policy)
        res = rta.response_times([rta.Stream(b.ident[i], C[i], periods[i], jitter[i])
                                  for i in range(n)], b.tau_bit)
        horizon = 60 * max(periods)
        nominal = {}
        for i in range(n):
            phase = rng.randrange(periods[i])
            for k, t in enumerate(range(phase, horizon, periods[i])):
                data = bytes(rng.choice((0, 255, rng.randrange(256))) for _ in range(sizes[i]))
                seq = b.submit(t + rng.randint(0, jitter[i]), flows[i], data)
                assert seq == k
                nominal[i, seq] = t
        worst = [0] * n
        for d in b.deliveries_until(10**16):
            i = d.flow.arm
            worst[i] = max(worst[i], d.t - nominal[i, d.seq])
        assert b.drops_until(10**16) == []
        for i in range(n):
            assert worst[i] <= res[i].R, (i, worst[i], res[i])


def test_an_overloaded_bus_has_no_bound():
    res = rta.response_times([rta.Stream(1, 600, 1000), rta.Stream(2, 500, 1000)], 1)
    assert res[0].R == 600 + 500 and res[1].R is None and not res[1].meets(10**9)


def test_bad_streams_are_refused():
    with pytest.raises(net.ParamError, match=r"stream\.T = 0"):
        rta.Stream(1, 10, 0)
    with pytest.raises(net.ParamError, match="two streams share an identifier"):
        rta.response_times([rta.Stream(1, 10, 100), rta.Stream(1, 10, 100)], 1)
