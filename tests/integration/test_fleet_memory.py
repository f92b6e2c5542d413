"""A networked run in memory: one arm on the ideal network is the plain run, bit for bit; a
fleet on a finite network counts every drop with its reason in three places that must agree;
the report's latency, utilisation and drops are the ones the frame timing predicts."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.shell.fleet import run_fleet
from etc_cosim.shell.reference import run_memory
from tests.helpers import assert_bitwise_equal

pytestmark = pytest.mark.xdist_group("fleet_memory")   # its module fixtures: once, on one worker

CAN_125K = ['network.model="can"', "network.bit_rate=125e3"]
# One configuration per reason a network drops a message.
DROPPING = {
    "overflow": [*CAN_125K, "network.queue_depth=1", 'network.queue_policy="fifo"'],
    "superseded": [*CAN_125K, 'network.queue_policy="newest"'],
    "loss": ['network.model="ethernet"', "network.loss=0.2", "network.seed=3"],
}


def without_network(rep: dict[str, Any]) -> dict[str, Any]:
    """The report of a networked run with exactly what the network adds taken out (and the
    wall time); what is taken out must say that the ideal network did nothing."""
    rep = copy.deepcopy(rep)
    del rep["wall_time_s"]
    net = rep.pop("network")
    assert net["model"] == "ideal" and net["counts"]["delivered"] == net["counts"]["submitted"]
    assert net["in_flight_at_end"] == 0 and net["utilisation"] == {}
    for link in net["links"].values():
        assert link["dropped"] == {} and link["latency_us"]["max"] in (0.0, None)
    assert rep.pop("fleet") == {"arm": 0, "arms": 1}
    assert rep["plant"].pop("network_dropped") == 0
    for link in rep["links"].values():
        assert link.pop("dropped") == {}
    return rep


@pytest.mark.parametrize("duration_s", [pytest.param(40.0, marks=pytest.mark.slow), 3.0])
def test_one_arm_on_the_ideal_network_is_the_plain_run_bit_for_bit(duration_s):
    sets = [f"run.duration_s={duration_s}"]
    plain = run_memory(config.load(None, sets))
    one = run_memory(config.load(None, [*sets, "fleet.arms=1"]))
    assert "network" not in plain.report
    assert_bitwise_equal(plain.trace, one.trace)
    rep = copy.deepcopy(plain.report)
    del rep["wall_time_s"]
    assert without_network(one.report) == rep


def test_a_fleet_of_one_arm_is_run_fleet_s_first_arm():
    sc = config.load(None, ["run.duration_s=1", *CAN_125K])
    assert sc.networked and sc.n_arms == 1          # a model other than ideal: a network
    a, b = run_memory(sc), run_fleet(sc).arms[0]
    assert_bitwise_equal(a.trace, b.trace)


@pytest.fixture(scope="module")
def dropping():
    return {reason: run_fleet(config.load(None, ["run.duration_s=2", "fleet.arms=3", *sets]))
            for reason, sets in DROPPING.items()}


@pytest.mark.parametrize("reason", list(DROPPING))
def test_every_drop_is_counted_with_its_reason_alike_by_network_plant_and_report(dropping,
                                                                                 reason):
    out = dropping[reason]
    counts = out.network["counts"]
    assert counts[reason] > 0
    assert all(counts[r] == 0 for r in DROPPING if r != reason)
    # the model's conservation: everything submitted is delivered, dropped or still in flight
    assert counts["submitted"] == (counts["delivered"] + sum(counts[r] for r in DROPPING)
                                   + out.network["in_flight_at_end"])
    by_arm, in_flight = [], 0
    for a, arm in enumerate(out.arms):
        rep = arm.report
        assert rep["fleet"] == {"arm": a, "arms": 3}
        net = rep["network"]["links"]
        total = 0
        for link in ("sample", "command"):
            dropped = rep["links"][link]["dropped"]
            assert set(dropped) <= {reason}
            assert dropped == net[link]["dropped"]            # the ledger's and the switch's
            n = sum(dropped.values())
            total += n
            # what the sender sent is delivered to the receiver, dropped, or still in flight
            flying = rep["links"][link]["sent_messages"] - net[link]["delivered"] - n
            assert flying >= 0
            in_flight += flying
            assert rep["links"][link]["received_messages"] == net[link]["delivered"]
            assert rep["links"][link]["lost_messages"] == n
        assert rep["plant"]["network_dropped"] == total      # told to the plant in its ticks
        by_arm.append(total)
    assert sum(by_arm) == counts[reason]
    assert in_flight == out.network["in_flight_at_end"]
    assert len(set(by_arm)) > 1           # the arms are not copies of each other


def test_the_arms_phases_are_drawn_so_that_they_are_not_synchronised(dropping):
    traces = [arm.trace for arm in dropping["loss"].arms]
    for a in range(3):
        for b in range(a + 1, 3):
            assert not np.array_equal(traces[a]["x_d"], traces[b]["x_d"])
    sc = config.load(None, ["fleet.arms=3", "fleet.seed=7"])
    from etc_cosim.shell.wiring import arm_scenarios

    again = arm_scenarios(sc)
    assert arm_scenarios(sc) == again                       # seeded: the same draw
    assert arm_scenarios(config.load(None, ["fleet.arms=3"]))[1] != again[1]
    assert again[0] == sc                                   # arm 0 runs the scenario as it is


def test_a_fleet_staggers_its_periodic_arms_and_starts_each_as_far_from_its_trajectory():
    """Periodic every 6 samples, 3 arms: arm i fires at 0 and then at 2i, 2i + 6, ...; every
    arm's initial tracking error is arm 0's."""
    out = run_fleet(config.load(None, ["run.duration_s=0.05", "fleet.arms=3",
                                       'trigger.kind="periodic"',
                                       "trigger.periodic.period_samples=6"]))
    for a, arm in enumerate(out.arms):
        fired = np.flatnonzero(arm.trace["etm_p"][:, 0])
        assert fired[0] == 0 and (fired[1:] % 6 == 2 * a).all() and len(fired) > 5, fired
        assert np.allclose(arm.trace["e_p"][0], out.arms[0].trace["e_p"][0], rtol=0, atol=1e-15)
        assert not np.array_equal(arm.trace["x_d"][0], out.arms[0].trace["x_d"][0]) or a == 0
    same = run_fleet(config.load(None, ["run.duration_s=0.05", "fleet.arms=3",
                                        'trigger.kind="periodic"', "fleet.stagger=false",
                                        "trigger.periodic.period_samples=6"]))
    for arm in same.arms:
        assert (np.flatnonzero(arm.trace["etm_p"][:, 0]) % 6 == 0).all()


def test_the_report_s_latency_and_utilisation_are_the_frame_timing_s(tmp_path):
    """No ETC on CAN at 1 Mbit/s, every message one worst-case 8-byte frame of 135 bits: at
    every sample the plant queues joint 0's and joint 1's samples; joint 0's arrives after
    135 us, its command wins the next arbitration ("command" ranks before "sample"), then
    joint 1's sample (270 us in the queue), then its command. The bus is busy 540 us a
    period, and a sample's latency is 135 or 405 us, half each."""
    samples = 500
    out = run_fleet(config.load(None, [f"run.duration_s={samples / 1000}", "fleet.arms=1",
                                       "trigger.etc=false", 'network.model="can"',
                                       "network.bit_rate=1e6", "network.payload_bytes=8"]))
    net = out.arms[0].report["network"]
    smp, cmd = net["links"]["sample"], net["links"]["command"]
    # the last sample's two messages are still on the bus when the run ends at t = 499 ms
    assert smp["delivered"] == cmd["delivered"] == 2 * (samples - 1)
    assert net["in_flight_at_end"] == 2
    assert smp["latency_us"] == {"count": 998, "mean": 270.0, "p50": 135.0, "p90": 405.0,
                                 "p99": 405.0, "max": 405.0}
    assert smp["queueing_us"]["p50"] == 0.0 and smp["queueing_us"]["max"] == 270.0
    assert smp["transmission_us"]["max"] == smp["transmission_us"]["p50"] == 135.0
    assert cmd["latency_us"]["max"] == cmd["latency_us"]["p50"] == 135.0
    assert smp["propagation_us"]["max"] == 0.0
    # 499 full periods and the first frame of the last, over 500 ms
    assert net["utilisation"] == {"bus": pytest.approx((499 * 540 + 135) / 500_000, abs=1e-12)}
    assert net["busiest"] == "bus" and net["counts"]["overflow"] == 0
    # network.measure_from_s: the percentiles count what was sent from 250 ms on
    later = run_fleet(config.load(None, [f"run.duration_s={samples / 1000}", "fleet.arms=1",
                                         "trigger.etc=false", 'network.model="can"',
                                         "network.bit_rate=1e6", "network.payload_bytes=8",
                                         "network.measure_from_s=0.25"]))
    smp = later.arms[0].report["network"]["links"]["sample"]
    assert smp["delivered"] == 998 and smp["latency_us"]["count"] == 2 * (samples - 250) - 2
    assert smp["latency_us"]["p50"] == 135.0 and smp["latency_us"]["max"] == 405.0


def test_a_queue_of_one_on_a_bus_that_cannot_keep_up_overflows():
    """No ETC at 125 kbit/s: an 8-byte frame takes 1080 us, longer than the period. Two
    samples queued at one instant into a queue of depth 1 lose one, so joint 1's sample is
    dropped at every sample; the bus, busy from t = 0, never idles: by the last round (t =
    99 ms) it has started 92 frames back to back, 99.36 ms of the run's 100."""
    samples = 100
    out = run_fleet(config.load(None, [f"run.duration_s={samples / 1000}", "fleet.arms=1",
                                       "trigger.etc=false", *CAN_125K,
                                       "network.payload_bytes=8", "network.queue_depth=1"]))
    rep, led = out.arms[0].report, out.arms[0].ledgers["network"]
    by_joint = {(lk, j, r): c for lk, j, r, c in led["dropped"]}
    assert by_joint[("sample", 1, "overflow")] == samples
    assert rep["links"]["sample"]["dropped"] == {"overflow": sum(by_joint.values())}
    # everything sent is delivered, dropped or on the bus at the end; the controller's queue
    # never holds more than the one answer it sends at a time
    net = rep["network"]["links"]
    assert 2 * samples + rep["links"]["command"]["sent_messages"] == (
        net["sample"]["delivered"] + net["command"]["delivered"] + sum(by_joint.values())
        + out.network["in_flight_at_end"])
    assert rep["links"]["command"]["dropped"] == {}
    # measure_from_s = 0 (the default): every drop counts after it, sample 0's at t = 0 too
    assert net["sample"]["dropped_after"] == net["sample"]["dropped"] == {"overflow": sum(
        by_joint.values())}
    assert out.network["utilisation"] == {"bus": pytest.approx(92 * 1080 / 100_000, abs=1e-12)}
    # from network.measure_from_s on: joint 1's samples of t >= 50 ms, dropped when they come
    later = run_fleet(config.load(None, [f"run.duration_s={samples / 1000}", "fleet.arms=1",
                                         "trigger.etc=false", *CAN_125K,
                                         "network.payload_bytes=8", "network.queue_depth=1",
                                         "network.measure_from_s=0.05"]))
    net_later = later.arms[0].report["network"]
    after = net_later["links"]["sample"]["dropped_after"]["overflow"]
    assert net_later["dropped_after"] == {"overflow": after}
    assert samples // 2 <= after < sum(by_joint.values())
    assert net_later["links"]["sample"]["dropped"] == rep["links"]["sample"]["dropped"]
