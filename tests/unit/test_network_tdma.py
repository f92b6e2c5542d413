"""TDMA: a frame waits for its node's slot, a slot carries what fits, guard times, messages
over several slots, idle slots, the default schedule."""

from __future__ import annotations

import pytest

from etc_cosim import network as net

US = 10**6
FRAME = 48 * US       # 4 data bytes + 2 of overhead at 1 Mbit/s


def tdma(schedule=("a", "b", "c"), **kw):
    flows = [net.Flow(n, "sink", "x", arm=i) for i, n in enumerate("abc")]
    kw = {"bit_rate": 1e6, "slot_s": 100e-6, "overhead_bytes": 2, "schedule": schedule, **kw}
    return net.build(net.TdmaParams(**kw), flows), flows


def one(b, t, flow, size=4, within=400 * US):
    b.submit(t, flow, size)
    return b.deliveries_until(t + within)[-1]


def test_a_frame_waits_for_its_nodes_slot():
    b, (fa, fb, _) = tdma()
    d = one(b, 150 * US, fa)              # during b's slot: a's next one starts at 300 us
    assert (d.t, d.queueing, d.transmission) == (348 * US, 150 * US, FRAME)
    d = one(b, 1050 * US, fb)             # in b's slot [1000, 1100) with room: at once
    assert (d.t, d.queueing) == (1098 * US, 0)
    d = one(b, 1960 * US, fb)             # b's slot, but 1960 + 48 > 2000: the next cycle
    assert (d.t, d.queueing) == (2248 * US, 240 * US)


def test_a_slot_carries_what_fits():
    b, (fa, _, _) = tdma()
    for _ in range(3):
        b.submit(0, fa, 4)
    assert [d.t for d in b.deliveries_until(10**13)] == [48 * US, 96 * US, 348 * US]


def test_the_guard_time_is_left_empty():
    b, (fa, _, _) = tdma(guard_s=10e-6)
    for _ in range(2):
        b.submit(0, fa, 4)
    assert [d.t for d in b.deliveries_until(10**13)] == [48 * US, 348 * US]


def test_a_message_longer_than_a_slot_goes_over_several():
    b, (fa, _, _) = tdma()
    assert b.max_data == 10           # 100 bits: 12 bytes, 2 of them overhead
    d = one(b, 0, fa, 25, 10**9)           # 10 + 10 + 5 bytes: three frames, three cycles
    assert b.frame_bytes(25) == [12, 12, 7]
    assert d.t == 600 * US + 56 * US and d.transmission == (96 + 96 + 56) * US


def test_idle_slots_and_several_slots_per_node():
    b, (fa, _, _) = tdma(schedule=("a", "-", "b", "a", "c"))
    d = one(b, 110 * US, fa)          # slot 1 is nobody's, slot 3 is a's again
    assert d.t == 348 * US


def test_the_default_schedule_gives_each_sender_one_slot_in_rank_order():
    b, (_, _, fc) = tdma(schedule=())
    assert b.schedule == ("a", "b", "c")
    assert one(b, 0, fc).t == 248 * US


def test_a_schedule_must_give_every_sender_a_slot():
    flows = [net.Flow(n, "sink", "x", arm=i) for i, n in enumerate("abc")]
    with pytest.raises(net.ParamError, match=r"schedule = \('a', 'b'\): leaves node 'c'"):
        net.build(net.TdmaParams(schedule=("a", "b")), flows)
    with pytest.raises(net.ParamError, match="names 'd'"):
        net.build(net.TdmaParams(schedule=("a", "b", "c", "d")), flows)


def test_utilisation_counts_the_frames_only():
    b, (fa, fb, fc) = tdma()
    for f in (fa, fb, fc):
        b.submit(0, f, 4)
    b.deliveries_until(10**13)
    assert b.utilisation(0, 300 * US) == {"bus": pytest.approx(0.48)}
