"""Bit errors (`loss`): a seeded draw per frame and link. CAN sends a corrupted frame again,
Ethernet and TDMA lose its message; the medium carries the bad frame either way."""

from __future__ import annotations

import pytest

from etc_cosim import network as net

US = 10**6
H = 10**9


def lone(params, n=400):
    """n single-frame messages of one flow, 1 ms apart: (deliveries, drops, the model)."""
    f = net.Flow("a", "b", "x")
    m = net.build(params, [f])
    for k in range(n):
        m.submit(k * H, f, 8)
    end = (n + 10) * H
    return m.deliveries_until(end), m.drops_until(end), m


def test_can_sends_a_corrupted_frame_again():
    got, drops, m = lone(net.CanParams(loss=0.3, seed=4))
    assert drops == [] and len(got) == 400
    c, again = 135 * US, 135 * US + 31 * US
    tries = [(d.transmission - c) // again for d in got]
    assert all(d.transmission == c + n * again and d.latency == d.transmission
               for d, n in zip(got, tries, strict=True))
    assert sum(tries) == m.counts["retransmitted"] > 80
    assert max(tries) >= 2                       # a frame can fail twice in a row
    busy = m.utilisation(0, 400 * H)["bus"] * 400 * H
    assert busy == pytest.approx(400 * c + sum(tries) * again)


@pytest.mark.parametrize("params", [net.EthernetParams(loss=0.2, seed=1),
                                    net.TdmaParams(loss=0.2, seed=1)],
                         ids=["ethernet", "tdma"])
def test_ethernet_and_tdma_lose_the_message(params):
    got, drops, m = lone(params, 2000)
    assert len(got) + len(drops) == 2000
    assert {d.reason for d in drops} == {"loss"} and m.counts["loss"] == len(drops)
    # per link: 1 - 0.8^2 on Ethernet's two links, 0.2 on TDMA's bus
    expected = 0.36 if params.model == "ethernet" else 0.2
    assert abs(len(drops) / 2000 - expected) < 0.04
    wheres = {d.where for d in drops}
    assert wheres == ({"up:a", "down:b"} if params.model == "ethernet" else {"a"})
    for d in drops:
        assert d.t > d.t_submit


def test_a_lost_frame_still_uses_its_link():
    *_, m = lone(net.EthernetParams(loss=0.2, seed=1), 200)
    tx = 84 * 8 * 10 * 1000
    assert m.utilisation(0, 200 * H)["up:a"] * 200 * H == pytest.approx(200 * tx)


def test_the_draws_follow_the_seed_only():
    a = [d.t for d in lone(net.CanParams(loss=0.3, seed=4))[0]]
    assert a == [d.t for d in lone(net.CanParams(loss=0.3, seed=4))[0]]
    assert a != [d.t for d in lone(net.CanParams(loss=0.3, seed=5))[0]]
    assert [d.t for d in lone(net.CanParams(loss=0.0, seed=5))[0]] == [
        k * H + 135 * US for k in range(400)]


@pytest.mark.parametrize(("values", "message"), [
    ({"loss": 1.0}, r"loss = 1\.0: a probability in \[0, 1\)"),
    ({"loss": -0.1}, r"loss = -0\.1: a probability"),
    ({"seed": "x"}, "seed = 'x': expected an integer"),
])
def test_bad_loss_settings(values, message):
    with pytest.raises(net.ParamError, match=message):
        net.make_params("can", values)


def test_a_frames_fate_does_not_depend_on_other_traffic():
    """Which of a's messages are lost is the same with or without b's traffic on the bus."""
    fa, fb = net.Flow("a", "sink", "x", arm=0), net.Flow("b", "sink", "x", arm=1)

    def lost_of_a(with_b):
        m = net.build(net.TdmaParams(loss=0.3, seed=2), [fa, fb])
        for k in range(300):
            m.submit(k * H, fa, 8)
            if with_b and k % 3:
                m.submit(k * H, fb, 8)
        return [d.seq for d in m.drops_until(400 * H) if d.flow is fa]

    assert lost_of_a(False) == lost_of_a(True) != []
