"""The true arm (3)-(4) and its fixed-step RK4 integrator, against physics and a reference
solver."""

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from etc_cosim import config
from etc_cosim.core.arm import LinkParams
from etc_cosim.plant.disturbance import Disturbance
from etc_cosim.plant.dynamics import TrueArm
from etc_cosim.shell import wiring

SC = config.load()
H = SC.run.period_s                       # 1 ms
TWO = wiring.arm_model(SC)
try:
    from etc_cosim.core import pinocchio_arm as pa
except ImportError:   # the robots extra is not installed: only the closed form is tested
    pa = None
CHAIN3 = (pa.planar_chain(LinkParams(m=(1.0, 0.7, 0.4), l=(0.4, 0.3, 0.25),
                                     r=(0.2, 0.12, 0.1), I=(0.02, 0.01, 0.005), g=9.81))
          if pa else None)
needs_pinocchio = pytest.mark.skipif(pa is None, reason="needs the robots extra")


def paper_disturbance():
    return wiring.disturbance(SC)


def test_default_scenario_disturbance_is_the_papers():
    assert paper_disturbance().__dict__ == Disturbance(0.2, 0.2, "products", (0.5, 0.8),
                                                       1.0).__dict__
    assert paper_disturbance().wrench(1.3) == (*paper_disturbance().f(1.3), 0.0, 0.0, 0.0, 0.0)


# --- the disturbance of (4) ------------------------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 100.0))
def test_force_readings_products_differences_and_none(t):
    p = Disturbance(0.2, 0.2, "products", (0.5, 0.8), 1.0).f(t)
    assert p == pytest.approx((math.sin(0.5 * t) * math.cos(0.8 * t),
                               math.cos(0.8 * t) * math.cos(0.5 * t)), abs=1e-15)
    d = Disturbance(0.2, 0.2, "differences", (0.5, 0.8), 2.0).f(t)
    assert d == pytest.approx((2.0 * (math.sin(0.5 * t) - math.cos(0.8 * t)),
                               2.0 * (math.cos(0.8 * t) - math.cos(0.5 * t))), abs=1e-14)
    assert Disturbance(0.2, 0.2, "none", (0.5, 0.8), 1.0).f(t) == (0.0, 0.0)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 100.0), st.floats(-5.0, 5.0))
def test_a_phase_shifts_each_wave_of_the_force(t, s):
    """force_phase = (0.5 s, 0.8 s) is the force of time t + s, for both readings."""
    for form in ("products", "differences"):
        phase = f"disturbance.force_phase=[{0.5 * s!r}, {0.8 * s!r}]"
        d = wiring.disturbance(config.load(None, [f"disturbance.force={form}", phase]))
        assert d.f(t) == pytest.approx(Disturbance(0.2, 0.2, form, (0.5, 0.8), 1.0).f(t + s),
                                       abs=1e-12)


def test_unknown_force_form_raises_value_error():
    with pytest.raises(ValueError, match=r"disturbance\.force"):
        Disturbance(0.2, 0.2, "sums", (0.5, 0.8), 1.0)


angle = st.floats(-math.pi, math.pi)
rate = st.floats(-3.0, 3.0)
torque = st.floats(-20.0, 20.0)


@settings(max_examples=50, deadline=None)
@given(st.tuples(angle, angle), st.tuples(rate, rate), st.tuples(torque, torque),
       st.floats(0.0, 50.0))
def test_accel_solves_the_true_plant_of_eq_1(q, qd, tau, t):
    """M q'' + (C + dC) q' + (G + dG) + J^T f = tau with dC = 0.2 C, dG = 0.2 G; w is (4)."""
    dist = paper_disturbance()
    qdd, w = TrueArm(TWO, dist).accel(t, q, qd, tau)
    M, Cqd, G = (np.asarray(a) for a in TWO.terms(q, qd))
    JTf = np.asarray(TWO.jacobian(q))[:2].T @ np.asarray(dist.f(t))   # the paper's J: x, y
    lhs = M @ np.asarray(qdd) + 1.2 * Cqd + 1.2 * G + JTf
    assert np.allclose(lhs, tau, rtol=1e-11, atol=1e-11)
    assert np.allclose(w, -0.2 * Cqd - 0.2 * G - JTf, rtol=1e-12, atol=1e-12)


@needs_pinocchio
def test_accel_without_disturbance_has_zero_w():
    qdd, w = TrueArm(CHAIN3, None).accel(0.0, (0.1, 0.2, 0.3), (0.5, -0.5, 1.0), (1.0, 2.0, 3.0))
    assert w == (0.0, 0.0, 0.0)
    assert len(qdd) == 3


# --- energy of the unforced, undisturbed arm -------------------------------------------------

def energy(model, q, qd):
    M = model.terms(q, qd)[0]
    return 0.5 * float(np.dot(qd, np.asarray(M) @ np.asarray(qd))), model.potential(q)


@pytest.mark.parametrize(("model", "q0", "qd0"), [
    (TWO, (0.3, -0.4), (2.0, -1.5)),
    pytest.param(CHAIN3, (0.3, -0.4, 0.5), (1.5, -1.0, 2.0), marks=needs_pinocchio),
], ids=["two_link", "chain3"])
def test_unforced_undisturbed_arm_conserves_energy_to_1e_6_over_5_s(model, q0, qd0):
    """E = 1/2 qd^T M qd + P(q) stays within 1e-6 of the initial kinetic energy (RK4, h = 1 ms)."""
    arm = TrueArm(model, None)
    zero = (0.0,) * model.n
    K0, P0 = energy(model, q0, qd0)
    assert K0 > 0.4                            # a real swing, not a rest state
    E0 = K0 + P0
    q, qd = q0, qd0
    worst, K_min, K_max = 0.0, K0, K0
    for k in range(round(5.0 / H)):
        q, qd = arm.step(k * H, q, qd, zero, H, 1)
        if k % 10 == 9:
            K, P = energy(model, q, qd)
            worst = max(worst, abs(K + P - E0))
            K_min, K_max = min(K_min, K), max(K_max, K)
    assert K_max - K_min > 0.1 * K0           # energy really moved between K and P
    assert worst <= 1e-6 * K0, worst / K0


def test_energy_is_not_conserved_with_the_disturbance():
    """Control for the test above: the same start under the paper's disturbance drifts."""
    arm = TrueArm(TWO, paper_disturbance())
    q, qd = (0.3, -0.4), (2.0, -1.5)
    E0 = sum(energy(TWO, q, qd))
    for k in range(1000):
        q, qd = arm.step(k * H, q, qd, (0.0, 0.0), H, 1)
    assert abs(sum(energy(TWO, q, qd)) - E0) > 1e-3


# --- fixed-step RK4 against a tight reference solver -----------------------------------------

def held_torque(t):
    """A smooth torque profile, sampled and held: tau_k = tau(t_k) over [t_k, t_k + h)."""
    return (2.0 + 3.0 * math.sin(2.0 * t), -1.5 * math.cos(3.0 * t))


Q0, QD0 = (0.1, 0.1), (0.0, 0.0)
SAMPLES = round(1.0 / H)


@functools.cache
def reference_q():
    """q at every sample by DOP853 (rtol = atol = 1e-12), restarted at every sample.

    The plant holds tau constant over each sample period (zero-order hold), so the ODE it solves
    has a right-hand side that jumps at every t_k. Integrating solve_ivp one interval at a time
    with the same held torque makes both solvers integrate exactly the same, piecewise smooth
    ODE; a single solve_ivp call over a continuous tau(t) would be a different ODE, and its
    O(h) difference would swamp the integration error we want to measure.
    """
    arm = TrueArm(TWO, paper_disturbance())
    y = np.array(Q0 + QD0)
    out = [y[:2].copy()]
    for k in range(SAMPLES):
        t, tau = k * H, held_torque(k * H)

        def f(t, y, tau=tau):
            qdd, _ = arm.accel(t, (y[0], y[1]), (y[2], y[3]), tau)
            return [y[2], y[3], qdd[0], qdd[1]]

        sol = solve_ivp(f, (t, t + H), y, method="DOP853", rtol=1e-12, atol=1e-12)
        assert sol.success
        y = sol.y[:, -1]
        out.append(y[:2].copy())
    return np.array(out)


@functools.cache
def rk4_error(substeps):
    arm = TrueArm(TWO, paper_disturbance())
    q, qd = Q0, QD0
    out = [q]
    for k in range(SAMPLES):
        q, qd = arm.step(k * H, q, qd, held_torque(k * H), H, substeps)
        out.append(q)
    return np.abs(np.array(out) - reference_q()).max()


def test_reference_motion_is_a_large_forced_motion():
    """The comparison below is over a real swing, not a few microradians."""
    ref = reference_q()
    assert np.abs(ref - ref[0]).max() > 0.3


def test_rk4_plant_agrees_with_dop853_to_1e_8_rad_over_1_s_of_disturbed_motion():
    assert rk4_error(SC.run.substeps) <= 1e-8


def test_rk4_error_shrinks_like_h_to_the_fourth():
    """Halving the step (2 substeps) cuts the error by about 2^4 = 16."""
    e1, e2 = rk4_error(1), rk4_error(2)
    assert e2 < e1
    assert 10.0 < e1 / e2 < 24.0, (e1, e2)


def test_substeps_equal_repeated_single_steps_exactly():
    arm = TrueArm(TWO, paper_disturbance())
    tau = (1.0, -0.5)
    q2, qd2 = arm.step(0.3, (0.2, 0.4), (0.5, -1.0), tau, H, 2)
    qa, qda = arm.step(0.3, (0.2, 0.4), (0.5, -1.0), tau, H / 2, 1)
    qb, qdb = arm.step(0.3 + H / 2, qa, qda, tau, H / 2, 1)
    assert (q2, qd2) == (qb, qdb)


# --- the wrench of (4) at the tool frame ----------------------------------------------------

@settings(max_examples=30, deadline=None)
@given(st.floats(0.0, 100.0), st.lists(st.floats(-3, 3), min_size=12, max_size=12))
def test_the_wrench_is_f1_and_f2_along_their_force_and_torque_axes(t, axes):
    fa = (tuple(axes[0:3]), tuple(axes[3:6]))
    ta = (tuple(axes[6:9]), tuple(axes[9:12]))
    dist = Disturbance(0.2, 0.2, "products", (0.5, 0.8), 1.5, fa, ta)
    for s in (t, t, t + 0.37, t):   # one after the other, as RK4 asks
        f1, f2 = dist.f(s)
        want = [f1 * a + f2 * b for a, b in zip(fa[0] + ta[0], fa[1] + ta[1], strict=True)]
        assert dist.wrench(s) == pytest.approx(want, rel=1e-14, abs=1e-14)


def test_the_scenario_builds_the_wrench_it_states():
    sc = config.load(None, ["disturbance.force_axes=[[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]",
                            "disturbance.torque_axes=[[0.0, 0.0, 0.0], [0.0, 0.0, 0.5]]",
                            "disturbance.axes=local"])
    dist = wiring.disturbance(sc)
    assert dist.local
    f1, f2 = dist.f(2.0)
    assert dist.wrench(2.0) == (f2, 0.0, f1, 0.0, 0.0, 0.5 * f2)
    assert not wiring.disturbance(SC).local
    assert wiring.disturbance(config.load(None, ["disturbance.enabled=false"])) is None


def test_a_torque_about_z_on_the_planar_arm_acts_on_every_joint():
    """(4) with a pure torque t_z at the tip: J^T (0; t_z) = t_z on both joints."""
    dist = Disturbance(0.0, 0.0, "products", (0.5, 0.8), 1.0, ((0.0,) * 3, (0.0,) * 3),
                       ((0.0, 0.0, 1.0), (0.0, 0.0, 0.0)))
    q, qd, t = (0.4, -0.3), (0.2, 0.1), 1.7
    _, w = TrueArm(TWO, dist).accel(t, q, qd, (0.0, 0.0))
    f1, _ = dist.f(t)
    assert w == pytest.approx((-f1, -f1), rel=1e-14)
