"""The CAN bus: arbitration by identifier, non-preemption, the instant the bus goes idle,
queue policies, fragmentation, drops with their reason, priorities, exact stuffing."""

from __future__ import annotations

import pytest

from etc_cosim import network as net
from etc_cosim.network import frames as fr

US = 10**6            # picoseconds in a microsecond
C8 = 135 * US         # an 8-byte frame at 1 Mbit/s, worst-case stuffing


def bus(n=4, **kw):
    flows = [net.Flow(f"n{i}", "sink", "x", arm=i) for i in range(n)]
    return net.build(net.CanParams(**kw), flows), flows


def times(b, until=10**12):
    return [(d.flow.arm, d.t) for d in b.deliveries_until(until)]


def test_simultaneous_frames_go_in_identifier_order_back_to_back():
    b, flows = bus(5)
    for i in (3, 0, 4, 1, 2):
        b.submit(0, flows[i], 8)
    assert times(b) == [(i, (i + 1) * C8) for i in range(5)]
    assert b.ident == [0, 1, 2, 3, 4]


def test_a_frame_that_started_is_not_interrupted():
    b, flows = bus(2)
    b.submit(1, flows[0], 8)          # the higher priority, one picosecond late
    b.submit(0, flows[1], 8)
    got = b.deliveries_until(10**12)
    assert [(d.flow.arm, d.t) for d in got] == [(1, C8), (0, 2 * C8)]
    assert got[1].queueing == C8 - 1 and got[1].transmission == C8


def test_a_frame_released_as_the_bus_goes_idle_takes_part_in_that_arbitration():
    b, flows = bus(3)
    b.submit(0, flows[2], 8)          # on the bus over [0, C8)
    b.submit(10 * US, flows[1], 8)    # waits during it
    b.submit(C8, flows[0], 8)         # released the instant the bus is free: wins
    assert times(b) == [(2, C8), (0, 2 * C8), (1, 3 * C8)]


def test_fifo_queues_block_behind_their_head_and_priority_queues_do_not():
    flows = [net.Flow("a", "sink", "x", arm=0), net.Flow("a", "sink", "y", arm=1),
             net.Flow("b", "sink", "x", arm=2)]
    for policy, order in (("fifo", [2, 1, 0]), ("priority", [2, 0, 1])):
        b = net.build(net.CanParams(queue_policy=policy), flows)
        b.submit(0, flows[2], 8)      # node b holds the bus
        b.submit(1, flows[1], 8)      # node a: the low-priority one first
        b.submit(2, flows[0], 8)
        assert [d.flow.arm for d in b.deliveries_until(10**12)] == order, policy


def test_a_long_message_goes_as_fragments_and_others_interleave():
    b, flows = bus(2)
    b.submit(0, flows[1], 20)         # 3 frames: 135, 135, 95 bits
    b.submit(10 * US, flows[0], 1)    # wins the arbitration after the first fragment
    got = b.deliveries_until(10**12)
    c1 = 65 * US
    assert [(d.flow.arm, d.t) for d in got] == [(0, C8 + c1), (1, C8 + c1 + C8 + 95 * US)]
    assert got[1].transmission == (135 + 135 + 95) * US
    assert got[1].queueing == c1
    assert got[1].latency == got[1].queueing + got[1].transmission + got[1].propagation


def test_an_overflow_is_counted_with_its_reason_and_place():
    b, flows = bus(2, queue_depth=2)
    b.submit(0, flows[1], 8)          # another node: no part in n0's queue
    for _ in range(4):
        b.submit(0, flows[0], 8)      # four at once at node n0, which holds two
    drops = b.drops_until(1)
    assert [(d.flow.arm, d.seq, d.t, d.reason, d.where) for d in drops] == [
        (0, 2, 0, "overflow", "n0"), (0, 3, 0, "overflow", "n0")]
    assert [(d.flow.arm, d.seq) for d in b.deliveries_until(10**12)] == [(0, 0), (0, 1), (1, 0)]
    assert b.counts["overflow"] == 2


def test_the_frame_on_the_wire_has_left_its_queue():
    b, flows = bus(1, queue_depth=1)
    b.submit(0, flows[0], 8)
    b.submit(1, flows[0], 8)          # the first is on the wire: one waits
    b.submit(2, flows[0], 8)          # the queue is full
    assert [(d.seq, d.reason) for d in b.drops_until(10**12)] == [(2, "overflow")]


def test_newest_keeps_only_the_latest_value_of_a_flow():
    b, flows = bus(2, queue_policy="newest")
    b.submit(0, flows[1], 8)          # holds the bus for C8
    for k in range(3):
        b.submit(10 * US * (k + 1), flows[0], 8, data=k)
    drops = b.drops_until(10**12)
    assert [(d.seq, d.t, d.reason, d.data) for d in drops] == [
        (0, 20 * US, "superseded", 0), (1, 30 * US, "superseded", 1)]
    got = b.deliveries_until(10**12)
    assert [(d.flow.arm, d.seq, d.data) for d in got] == [(1, 0, None), (0, 2, 2)]
    assert b.counts["superseded"] == 2


def test_newest_does_not_supersede_a_message_already_on_the_wire():
    b, flows = bus(1, queue_policy="newest")
    b.submit(0, flows[0], 20)         # three fragments, the first starts at once
    b.submit(1, flows[0], 8)
    assert b.drops_until(10**12) == []
    assert [d.seq for d in b.deliveries_until(10**12)] == [0, 1]


def test_priorities_by_arm_by_link_and_rate_monotonic():
    flows = [net.Flow(f"arm{a}/p", f"arm{a}/c", link, arm=a, joint=j,
                      period_s=1e-3 if link == "sample" else 2e-3)
             for a in range(2) for link in ("sample", "command") for j in range(2)]
    names = {f: (f.arm, f.link, f.joint) for f in flows}

    def order(**kw):
        b = net.build(net.CanParams(**kw), flows)
        return [names[flows[i]] for i in sorted(range(len(flows)), key=b.ident.__getitem__)]

    assert order(priority="arm", link_order=("command",))[:4] == [
        (0, "command", 0), (0, "command", 1), (0, "sample", 0), (0, "sample", 1)]
    assert order(priority="link", link_order=("command", "sample"))[:4] == [
        (0, "command", 0), (0, "command", 1), (1, "command", 0), (1, "command", 1)]
    assert order(priority="rate_monotonic")[:4] == [
        (0, "sample", 0), (0, "sample", 1), (1, "sample", 0), (1, "sample", 1)]
    b = net.build(net.CanParams(id_base=0x100), flows)
    assert sorted(b.ident) == list(range(0x100, 0x108))
    explicit = {f: 7 - i for i, f in enumerate(flows)}
    assert net.build(net.CanParams(), flows, explicit).ident == [7 - i for i in range(8)]


def test_exact_stuffing_times_the_frame_by_its_bits():
    b, flows = bus(1, stuffing="exact")
    b.submit(0, flows[0], bytes(8))
    b.submit(10**9, flows[0], b"\x55" * 8)
    got = b.deliveries_until(10**12)
    assert got[0].transmission == fr.can_frame_bits(0, bytes(8)) * US
    assert got[1].transmission == fr.can_frame_bits(0, b"\x55" * 8) * US
    assert got[0].transmission > got[1].transmission
    with pytest.raises(net.ParamError, match="payload = 8"):
        b.submit(2 * 10**12, flows[0], 8)


def test_extended_identifiers_make_longer_frames():
    b, flows = bus(1, id_bits=29)
    b.submit(0, flows[0], 8)
    assert b.deliveries_until(10**12)[0].transmission == 160 * US


def test_propagation_is_added_and_reported():
    b, flows = bus(1, propagation_s=1e-6)
    b.submit(0, flows[0], 8)
    d = b.deliveries_until(10**12)[0]
    assert (d.t, d.propagation, d.queueing) == (C8 + US, US, 0)


def test_utilisation_over_a_window():
    b, flows = bus(1)
    for k in range(4):
        b.submit(k * 1000 * US, flows[0], 8)      # one frame per millisecond
    b.deliveries_until(10**13)
    assert b.utilisation(0, 4000 * US) == {"bus": pytest.approx(0.135)}
    assert b.utilisation(0, 1000 * US) == {"bus": pytest.approx(0.135)}
    assert b.utilisation(100 * US, 200 * US) == {"bus": pytest.approx(0.35)}
    b, flows = bus(2)
    b.submit(0, flows[0], 8)
    b.submit(0, flows[1], 8)                      # back to back: one busy interval
    b.submit(1000 * US, flows[0], 8)
    b.deliveries_until(10**13)
    assert b.utilisation(0, 2000 * US) == {"bus": pytest.approx(3 * 0.135 / 2)}
    assert b.utilisation(200 * US, 1100 * US) == {"bus": pytest.approx((70 + 100) / 900)}
