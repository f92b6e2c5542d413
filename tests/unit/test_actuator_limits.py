"""The servo's actuator limits and its resynchronisation ramp, on the paper's closed-form arm."""

from __future__ import annotations

import math

import pytest

from etc_cosim import config
from etc_cosim.plant.actuator import Actuator, TorqueLimits
from etc_cosim.shell import wiring

SC = config.load()
MODEL = wiring.arm_model(SC)
TRAJ = wiring.trajectory(SC)
H = 1e-3
Q, QD, W_HAT = (0.3, -0.2), (0.4, 0.1), (0.05, -0.02)
INF = math.inf


def _actuator(limits: TorqueLimits | None = None, ramp_s: float = 0.0) -> Actuator:
    a = Actuator(MODEL, TRAJ, H, "none", limits=limits, resync_ramp_s=ramp_s)
    a.apply(0, 0.3, 0.2)
    a.apply(1, -0.1, 0.05)
    return a


def test_without_limits_the_torque_is_36_as_asked_and_nothing_is_counted():
    free, unlimited = _actuator(), _actuator(TorqueLimits((INF, INF), (INF, INF)))
    for t in (0.0, 0.001, 0.002):
        assert free.torque(t, Q, QD, W_HAT) == unlimited.torque(t, Q, QD, W_HAT)
    assert unlimited.limits is None and unlimited.saturated == [0, 0]


@pytest.mark.parametrize("w_hat", [W_HAT, (20.0, 10.0)], ids=["positive", "negative"])
def test_a_torque_beyond_its_joints_limit_is_clipped_and_counted_that_joint_alone(w_hat):
    asked = _actuator().torque(0.0, Q, QD, w_hat)
    assert (asked[0] > 0) == (w_hat == W_HAT)      # either side of the limit
    cap = abs(asked[0]) / 2
    a = _actuator(TorqueLimits((cap, INF), (INF, INF)))
    got = a.torque(0.0, Q, QD, w_hat)
    assert got == (math.copysign(cap, asked[0]), asked[1])
    assert a.commanded == asked and a.tau_last == got
    assert a.saturated == [1, 0] and a.commanded_max_abs[0] == abs(asked[0])


@pytest.mark.parametrize("w_hat", [W_HAT, (20.0, 10.0)], ids=["rising", "falling"])
def test_the_rate_limit_moves_the_torque_at_most_rate_h_per_sample_from_the_last_applied(w_hat):
    rate = 100.0                                 # N m/s: 0.1 N m per sample
    a = _actuator(TorqueLimits((INF, INF), (rate, rate)))
    asked = _actuator().torque(0.0, Q, QD, w_hat)
    last = (0.0, 0.0)                            # no torque before t = 0
    for k in range(3):
        got = a.torque(0.0, Q, QD, w_hat) if k == 0 else a.torque(k * H, Q, QD, w_hat)
        for j in range(2):
            assert abs(got[j] - last[j]) <= rate * H * (1 + 1e-12)
            if abs(a.commanded[j] - last[j]) > rate * H:
                assert abs(got[j] - last[j]) == pytest.approx(rate * H, rel=1e-12)
        last = got
    assert a.rate_limited == [3, 3] and abs(asked[0]) > 3 * rate * H


def test_nan_passes_the_limits_so_that_the_plant_stops_on_it():
    a = _actuator(TorqueLimits((1.0, 1.0), (INF, INF)))
    assert all(math.isnan(x) for x in a._limited((math.nan, math.nan)))


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan])
def test_torque_limits_refuse_non_positive_and_nan_entries(bad):
    with pytest.raises(ValueError, match="tau_max"):
        TorqueLimits((1.0, bad), (INF, INF))


def _resynced(ramp_s: float) -> tuple[Actuator, float]:
    """An actuator whose controller just came back, and its first new phi_p for joint 1."""
    a = _actuator(ramp_s=ramp_s)
    a.torque(0.0, Q, QD, W_HAT)
    a.engage("brake", Q)
    a.torque(0.1, Q, QD, W_HAT)
    a.release()
    a.apply(0, 0.5, 0.0)
    a.apply(1, -0.4, 0.0)
    return a, 0.2


def test_the_ramp_spreads_the_resync_jump_evenly_over_its_samples():
    """With T = ramp_s, (alpha_nu,new - nu) / T is added to alpha_nu' for T / h samples: the
    same velocity change as the one-sample jump, the acceleration T / h times smaller."""
    ramp_s = 0.01                                  # 10 samples
    a, t = _resynced(ramp_s)
    _, vd, _ = TRAJ.at(t)
    jumps = [vd[j] + phi - QD[j] for j, phi in enumerate((0.5, -0.4))]
    extra = []
    for k in range(12):
        tk = t + k * H
        _, _, xdd = TRAJ.at(tk)
        plain = MODEL.inverse(Q, QD, tuple(u + x for u, x in zip(a.u_nu, xdd, strict=True)))
        tau = a.torque(tk, Q, QD, (0.0, 0.0))
        extra.append(MODEL.solve(Q, tuple(x - y for x, y in zip(tau, plain, strict=True))))
    for j in range(2):
        ramp = [e[j] for e in extra]
        assert ramp[:10] == pytest.approx([jumps[j] / ramp_s] * 10, rel=1e-9)
        assert ramp[10:] == pytest.approx([0.0, 0.0], abs=1e-9)
        assert sum(ramp) * H == pytest.approx(jumps[j], rel=1e-9)


def test_without_a_ramp_the_resync_is_one_sample_through_m():
    a, t = _resynced(0.0)
    _, vd, xdd = TRAJ.at(t)
    acc = [xdd[j] + (vd[j] + phi - QD[j]) / H for j, phi in enumerate((0.5, -0.4))]
    assert a.torque(t, Q, QD, (0.0, 0.0)) == pytest.approx(MODEL.inverse(Q, QD, tuple(acc)),
                                                           rel=1e-12)


def test_a_controller_lost_again_during_the_ramp_ends_it():
    a, t = _resynced(0.05)
    a.torque(t, Q, QD, W_HAT)
    a.engage("brake", Q)
    assert not a._ramp
