"""Switched Ethernet: store and forward, the output port's FIFO and its overflow, full duplex,
per-link propagation, fragments through the switch."""

from __future__ import annotations

import pytest

from etc_cosim import network as net

NS = 1000                      # picoseconds in a nanosecond
MIN = 84 * 8 * 10 * NS         # a minimum frame at 100 Mbit/s: 6.72 us


def eth(flows, **kw):
    return net.build(net.EthernetParams(**kw), flows)


def test_store_and_forward_takes_both_links_and_the_switch():
    f = net.Flow("a", "b", "x")
    e = eth([f], propagation_s=1e-6, switch_latency_s=2e-6)
    e.submit(0, f, 10)
    d = e.deliveries_until(10**12)[0]
    assert d.t == 2 * MIN + 2 * 10**6 + 2 * 10**6
    assert (d.transmission, d.propagation, d.queueing) == (2 * MIN, 4 * 10**6, 0)


def test_fragments_are_forwarded_one_by_one():
    f = net.Flow("a", "b", "x")
    e = eth([f])
    e.submit(0, f, 3000)       # two full frames of 1538 bytes on the wire
    tx = 1538 * 8 * 10 * NS
    d = e.deliveries_until(10**12)[0]
    # frame 2 crosses the uplink while frame 1 crosses the downlink
    assert d.t == 3 * tx and d.transmission == 3 * tx and d.queueing == 0


def test_an_output_port_serialises_its_senders_in_rank_order():
    flows = [net.Flow(f"s{i}", "sink", "x", arm=i) for i in range(3)]
    e = eth(flows)
    for i in (2, 0, 1):
        e.submit(0, flows[i], 10)
    got = e.deliveries_until(10**12)
    assert [(d.flow.arm, d.t, d.queueing) for d in got] == [
        (0, 2 * MIN, 0), (1, 3 * MIN, MIN), (2, 4 * MIN, 2 * MIN)]
    u = e.utilisation(0, 4 * MIN)
    assert u["down:sink"] == pytest.approx(0.75) and u["up:s1"] == pytest.approx(0.25)


def test_a_full_output_port_drops_with_its_reason():
    flows = [net.Flow(f"s{i}", "sink", "x", arm=i) for i in range(5)]
    e = eth(flows, port_depth=2)
    for f in flows:
        e.submit(0, f, 10)
    drops = e.drops_until(10**12)
    # all five reach the switch at once: two fit in the port's FIFO, the other three do not
    assert [(d.flow.arm, d.t, d.reason, d.where) for d in drops] == [
        (i, MIN, "overflow", "switch:sink") for i in (2, 3, 4)]
    assert [d.flow.arm for d in e.deliveries_until(10**12)] == [0, 1]
    assert e.counts["overflow"] == 3


def test_a_message_with_a_dropped_fragment_is_never_delivered():
    flows = [net.Flow("a", "sink", "x", arm=0), net.Flow("b", "sink", "x", arm=1)]
    e = eth(flows, port_depth=1)
    tx = 1538 * 8 * 10 * NS
    e.submit(0, flows[1], 3000)        # two frames: at the switch at tx and 2 tx
    e.submit(tx, flows[0], 10)         # at the switch at tx + MIN: waits behind fragment 1
    # fragment 2 arrives as fragment 1 ends and finds a's frame waiting: the port is full
    assert [(d.flow.arm, d.t, d.reason, d.where) for d in e.drops_until(10**12)] == [
        (1, 2 * tx, "overflow", "switch:sink")]
    assert [(d.flow.arm, d.t) for d in e.deliveries_until(10**12)] == [(0, 2 * tx + MIN)]
    assert e.utilisation(0, 3 * tx)["up:b"] == pytest.approx(2 / 3)   # both still crossed
    # the first fragment lost, the last one through: still not delivered
    e = eth(flows, port_depth=1)
    e.submit(0, flows[0], 1500)        # at the switch with b's first fragment, ahead of it
    e.submit(0, flows[1], 3000)
    assert [(d.flow.arm, d.t) for d in e.drops_until(10**12)] == [(1, tx)]
    assert [(d.flow.arm, d.t) for d in e.deliveries_until(10**12)] == [(0, 2 * tx)]
    assert e.utilisation(tx, 3 * tx)["down:sink"] == pytest.approx(1.0)


def test_full_duplex_directions_do_not_interfere():
    ab, ba = net.Flow("a", "b", "x", arm=0), net.Flow("b", "a", "x", arm=1)
    e = eth([ab, ba])
    e.submit(0, ab, 10)
    e.submit(0, ba, 10)
    assert [d.t for d in e.deliveries_until(10**12)] == [2 * MIN, 2 * MIN]


def test_propagation_per_link():
    f = net.Flow("a", "b", "x")
    e = eth([f], propagation_s=1e-6, link_propagation_s=(("b", 5e-6),))
    e.submit(0, f, 10)
    d = e.deliveries_until(10**12)[0]
    assert d.propagation == 6 * 10**6 and d.t == 2 * MIN + 6 * 10**6
    with pytest.raises(net.ParamError, match="link_propagation_s = 'c'"):
        eth([f], link_propagation_s=(("c", 1e-6),))


def test_the_sender_queue_keeps_its_policy():
    flows = [net.Flow("a", "sink", "x", arm=0), net.Flow("a", "sink", "y", arm=1)]
    for policy, order in (("fifo", [1, 1, 0]), ("priority", [1, 0, 1])):
        e = eth(flows, queue_policy=policy)
        e.submit(0, flows[1], 10)
        e.submit(1, flows[1], 10)
        e.submit(2, flows[0], 10)
        assert [d.flow.arm for d in e.deliveries_until(10**12)] == order, policy
