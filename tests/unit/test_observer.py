"""The fixed-time disturbance observer (13)-(19): the error identity (23), convergence from a wrong
start, and the discretisation claim of docs/equations.md (Euler stalls, trapezoid does not).

The observer is fed what the plant node feeds it: at sample k, q, q' and the acceleration q''
measured under the torque held over the last period, plus that torque.
"""

import dataclasses
import functools
import math

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.observer.fxo import FixedTimeObserver, ObserverGains
from etc_cosim.plant.disturbance import Disturbance
from etc_cosim.plant.dynamics import TrueArm
from etc_cosim.shell import wiring
from etc_cosim.shell.reference import run_memory

SC = config.load()
H = SC.run.period_s
MODEL = wiring.arm_model(SC)
GAINS = SC.observer.params
D = SC.disturbance
DIST = Disturbance(D.c_ratio, D.g_ratio, D.force, D.force_omega, D.force_gain)


def servo(t, q, qd):
    """Some torque: gravity compensation, damping and a sinusoid, so the arm keeps moving."""
    _, _, G = MODEL.terms(q, qd)
    return tuple(g - 2.0 * v + 0.5 * math.sin(t + i) for i, (g, v) in enumerate(zip(G, qd,
                                                                                    strict=True)))


def simulate(obs, seconds, check_identity=False):
    """Run the disturbed arm with `servo` and return |w - w_hat|_inf at every sample."""
    arm = TrueArm(MODEL, DIST)
    q, qd = SC.initial.q, SC.initial.qd
    tau_prev = (0.0,) * MODEL.n
    errs = []
    for k in range(round(seconds / H)):
        t = k * H
        qdd, w = arm.accel(t, q, qd, tau_prev)
        chi2_hat_before = obs.chi2_hat
        w_hat = obs.update(q, qd, qdd, tau_prev)
        if check_identity:
            # (23): w - w_hat = M(x) lambda1 e2, e2 = chi2 - chi2_hat with chi2 = nu - xa'
            e2 = np.subtract(np.subtract(qd, obs.xad), chi2_hat_before)
            M = np.asarray(MODEL.terms(q, qd)[0])
            assert np.allclose(np.subtract(w, w_hat), GAINS.lambda1 * M @ e2,
                               rtol=1e-9, atol=1e-11), k
        errs.append(max(abs(a - b) for a, b in zip(w, w_hat, strict=True)))
        tau = servo(t, q, qd)
        q, qd = arm.step(t, q, qd, tau, H, SC.run.substeps)
        tau_prev = tau
    return np.array(errs)


def wrong_start(chi1_update, chi_hat):
    obs = FixedTimeObserver(MODEL, dataclasses.replace(GAINS, chi1_update=chi1_update), H)
    obs.chi1_hat = (chi_hat,) * MODEL.n
    obs.chi2_hat = (chi_hat,) * MODEL.n
    return obs


@functools.cache
def errors(chi1_update, chi_hat, seconds=8.0):
    return simulate(wrong_start(chi1_update, chi_hat), seconds)


def window(err, t0, t1):
    return err[round(t0 / H):round(t1 / H)]


def test_estimation_error_equals_m_lambda1_e2_at_every_sample_eq_23():
    simulate(wrong_start("trapezoid", 0.5), 1.0, check_identity=True)


@pytest.mark.parametrize("chi_hat", [0.5, -0.5])
def test_observer_converges_below_1e_6_from_a_wrong_initial_state(chi_hat):
    err = errors("trapezoid", chi_hat)
    assert err[:100].max() > 1e-3            # the start really is wrong
    assert window(err, 5.0, 8.0).max() < 1e-6, window(err, 5.0, 8.0).max()


def test_trapezoid_chi1_update_reaches_the_papers_2e_8_level():
    assert window(errors("trapezoid", 0.5), 5.0, 8.0).max() < 2e-8


def test_euler_chi1_update_stalls_near_1e_5_and_trapezoid_is_100x_better():
    """docs/equations.md: explicit Euler at 1 ms stalls near 1e-5 N m (a bias of ~h/2 chi2'),
    the trapezoid update of chi1_hat does not. Measured here: Euler ~3e-6..1e-5, trapezoid ~5e-9.
    """
    euler = window(errors("euler", 0.5), 5.0, 8.0).max()
    trap = window(errors("trapezoid", 0.5), 5.0, 8.0).max()
    assert 1e-6 < euler < 1e-4, euler
    assert trap * 100.0 <= euler, (trap, euler)


def test_unknown_chi1_update_raises_value_error():
    with pytest.raises(ValueError, match="chi1_update"):
        ObserverGains(chi1_update="midpoint")


def test_exponents_for_gamma_one_half_are_the_sheets():
    """g1 = 1/3, g1' = 5/3, g2 = 1/2, g2' = 5/4 for gamma = 0.5."""
    assert GAINS.exponents == pytest.approx((1 / 3, 5 / 3, 1 / 2, 5 / 4), rel=1e-15)


pytestmark = pytest.mark.xdist_group("observer")   # its module fixture: once, on one worker


@pytest.fixture(scope="module")
def default_run():
    return run_memory(config.load(None, ["run.duration_s=6"]))


def test_default_scenario_observer_starts_wrong_and_converges_to_2e_8_within_4_s(default_run):
    """The observer starts at rest (chi_hat = 0) while chi1(0) = q(0) = 0.1: a wrong start.
    Measured: the error is ~5e-4 for the first 1.5 s, ~1e-6 at 2.5 s and ~1e-8 from 3 s on."""
    tr = default_run.trace
    err = np.abs(tr["w"] - tr["w_hat"]).max(axis=1)
    assert err[:500].max() > 1e-4
    assert window(err, 4.0, 6.0).max() < 2e-8, window(err, 4.0, 6.0).max()
