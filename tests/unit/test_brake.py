"""The servo's safe policies while the controller is away, on the paper's closed-form arm."""

from __future__ import annotations

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.plant.actuator import Actuator
from etc_cosim.shell import wiring

SC = config.load()
MODEL = wiring.arm_model(SC)
Q, QD, W_HAT = (0.3, -0.2), (0.4, 0.1), (0.05, -0.02)


def _actuator() -> Actuator:
    a = Actuator(MODEL, wiring.trajectory(SC), 1e-3, "none", (100.0, 50.0), (20.0, 10.0))
    a.apply(0, 0.3, 0.2)
    a.apply(1, -0.1, 0.05)
    a.torque(0.0, Q, QD, W_HAT)          # the first jump is consumed
    return a


def test_the_brake_is_a_computed_torque_pd_hold_of_the_configuration_at_the_fault():
    a = _actuator()
    q_hold = (0.25, -0.1)
    a.engage("brake", q_hold)
    M, Cqd, G = MODEL.terms(Q, QD)
    acc = np.array([-100.0 * (0.3 - 0.25) - 20.0 * 0.4, -50.0 * (-0.2 + 0.1) - 10.0 * 0.1])
    expected = np.asarray(M) @ acc + np.asarray(Cqd) + np.asarray(G) - np.asarray(W_HAT)
    assert np.allclose(a.torque(0.1, Q, QD, W_HAT), expected, rtol=1e-13, atol=1e-13)
    assert a.hold_error == pytest.approx([0.05, 0.1])


def test_gravity_and_hold_policies():
    a = _actuator()
    normal = a.torque(0.1, Q, QD, W_HAT)
    a.engage("hold", Q)
    assert a.torque(0.1, Q, QD, W_HAT) == normal      # the last commands, every term fresh
    a.engage("gravity", Q)          # gravity compensation with the brake's damping
    damped = MODEL.inverse(Q, QD, (-20.0 * QD[0], -10.0 * QD[1]))
    assert a.torque(0.1, Q, QD, W_HAT) == tuple(f - w for f, w in zip(damped, W_HAT,
                                                                       strict=True))
    _, G = MODEL.bias(Q, (0.0, 0.0))   # at rest: G - w_hat
    assert a.torque(0.1, Q, (0.0, 0.0), W_HAT) == pytest.approx(
        [g - w for g, w in zip(G, W_HAT, strict=True)], rel=1e-14)


def test_after_release_the_first_new_phi_p_jumps_from_the_arms_velocity():
    """alpha_nu' = x_d'' + (alpha_nu,new - nu) / h: nu did not follow alpha_nu meanwhile."""
    a = _actuator()
    a.engage("brake", Q)
    a.torque(0.1, Q, QD, W_HAT)
    a.release()
    a.apply(0, 0.5, 0.0)
    a.apply(1, -0.4, 0.0)
    t = 0.2
    _, vd, xdd = wiring.trajectory(SC).at(t)
    acc = [xdd[j] + (vd[j] + phi - QD[j]) / 1e-3 for j, phi in enumerate((0.5, -0.4))]
    expected = MODEL.inverse(Q, QD, tuple(acc))
    got = a.torque(t, Q, QD, (0.0, 0.0))
    assert got == pytest.approx(expected, rel=1e-12)
    a.apply(0, 0.6, None)                              # later: the plain jump again
    assert a._jump[0] == pytest.approx(0.1)


def test_an_unknown_policy_is_refused():
    with pytest.raises(ValueError, match="on_controller_loss"):
        _actuator().engage("pray", Q)
