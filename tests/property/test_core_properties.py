"""Cross-cutting properties of the core: trajectory derivatives, and the sensor's two triggers
(29)/(39) on random smooth signals and on the first seconds of the paper's scenario."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from etc_cosim import config
from etc_cosim.core.laws import JointLaws, LawGains
from etc_cosim.core.trajectory import SumOfSines
from etc_cosim.shell import wiring
from etc_cosim.shell.reference import run_memory
from tests.paper import paper_sensor, phi, trigger

SC = config.load()
H = SC.run.period_s
LAWS = wiring.joint_laws(SC)
GP, GV = LAWS[0].p, LAWS[0].nu


@st.composite
def sine_params(draw, n=2, max_terms=3, amplitude=(-1.0, 1.0), omega=(0.0, 5.0)):
    """(offset, amplitude, omega, phase) of a SumOfSines with n joints."""
    terms = draw(st.integers(1, max_terms))

    def rows(el):
        return tuple(tuple(draw(el) for _ in range(terms)) for _ in range(n))

    return (tuple(draw(st.floats(-1.0, 1.0)) for _ in range(n)),
            rows(st.floats(*amplitude)), rows(st.floats(*omega)),
            rows(st.floats(-math.pi, math.pi)))


def sums_of_sines(**kw):
    return sine_params(**kw).map(lambda p: SumOfSines(*p))


# --- trajectory --------------------------------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(sums_of_sines(n=3), st.floats(0.0, 100.0))
def test_trajectory_derivatives_match_central_differences(traj, t):
    s = 1e-5
    xp, vp, _ = traj.at(t + s)
    xm, vm, _ = traj.at(t - s)
    _, v, a = traj.at(t)
    # truncation s^2/6 |x'''| <= 2e-9, rounding ~1e-16 * 4 / s <= 4e-11
    assert np.allclose(v, (np.subtract(xp, xm)) / (2 * s), rtol=0, atol=1e-8)
    assert np.allclose(a, (np.subtract(vp, vm)) / (2 * s), rtol=0, atol=1e-7)


def test_default_trajectory_is_half_sin_t():
    traj = wiring.trajectory(SC)
    for t in (0.0, 0.7, 12.3):
        x, v, a = traj.at(t)
        assert x == pytest.approx((0.5 * math.sin(t),) * 2, abs=1e-15)
        assert v == pytest.approx((0.5 * math.cos(t),) * 2, abs=1e-15)
        assert a == pytest.approx((-0.5 * math.sin(t),) * 2, abs=1e-15)


# --- the sensor on random smooth motions -------------------------------------------------------

def make_sensor(traj, etc=True, rho=(0.1, 0.4)):
    return paper_sensor(traj, tuple(JointLaws(GP, GV) for _ in rho), rho, rho, etc)


def drive(sensor, motion, samples, twice=False):
    """Check every sample (optionally twice); return fired flags (samples, joints, 2)."""
    out = np.zeros((samples, 2, 2), dtype=bool)
    for k in range(samples):
        t = k * H
        q, qd, _ = motion.at(t)
        fired, *_ = sensor.check(t, q, qd)
        out[k] = fired
        if twice:
            again, *_ = sensor.check(t, q, qd)
            assert again == [(False, False)] * 2, (k, fired, again)
    return out


@st.composite
def trajectory_and_motion(draw):
    """A desired trajectory and a motion that wanders about it: x = x_d + e(t) with e a sum of
    fast (5-35 rad/s), small (<= 0.2 rad) sinusoids, so e_p and e_nu cross zero within the run
    and the triggers fire many times."""
    off, amp, om, ph = draw(sine_params())
    _, e_amp, e_om, e_ph = draw(sine_params(max_terms=2, amplitude=(-0.2, 0.2),
                                            omega=(5.0, 35.0)))
    e_amp = tuple(tuple(a if abs(a) >= 1e-3 else 1e-3 for a in row) for row in e_amp)
    traj = SumOfSines(off, amp, om, ph)
    motion = SumOfSines(off, *(tuple(r + e for r, e in zip(base, err, strict=True))
                               for base, err in ((amp, e_amp), (om, e_om), (ph, e_ph))))
    return traj, motion


SENSOR_CASES = settings(max_examples=25, deadline=None)
SAMPLES = 1000
rhos = st.tuples(st.floats(0.01, 0.9), st.floats(0.01, 0.9))


@SENSOR_CASES
@given(trajectory_and_motion(), rhos)
def test_a_sensor_checked_twice_on_a_sample_never_fires_the_second_time(case, rho):
    """Right after an event z = 0, so Y = -rho(...) - k_0 < 0 (and without an event the state is
    unchanged, so the verdict is unchanged)."""
    traj, motion = case
    fired = drive(make_sensor(traj, rho=rho), motion, SAMPLES, twice=True)
    assert fired[0].all()                                      # both triggers fire at t = 0
    assert fired[1:].any(axis=0).all()                         # and every one fires again later


@SENSOR_CASES
@given(trajectory_and_motion(), rhos)
def test_inter_event_times_are_at_least_one_sample(case, rho):
    traj, motion = case
    fired = drive(make_sensor(traj, rho=rho), motion, SAMPLES)
    assert fired[1:].any(axis=0).all()
    for j in range(2):
        for m in range(2):
            times = np.flatnonzero(fired[:, j, m]) * H
            assert times[0] == 0.0
            assert (np.diff(times) >= H * (1 - 1e-9)).all()


@SENSOR_CASES
@given(trajectory_and_motion(), rhos)
def test_sensor_events_follow_the_trigger_rule(case, rho):
    """Replay (27)-(29) and (37)-(39) by hand: a joint's trigger fires exactly when Y >= 0
    against the phi held since its own last event, and e_nu uses the latest phi_p (26)."""
    traj, motion = case
    sensor = make_sensor(traj, rho=rho)
    held_p, held_nu = [0.0, 0.0], [0.0, 0.0]
    for k in range(SAMPLES):
        t = k * H
        q, qd, _ = motion.at(t)
        fired, xd, e_p, e_nu = sensor.check(t, q, qd)
        _, vd, _ = traj.at(t)
        for j in range(2):
            assert e_p[j] == q[j] - xd[j]
            want_p = k == 0 or trigger(phi(e_p[j], GP) - held_p[j], e_p[j], rho[j], GP) >= 0
            assert fired[j][0] == want_p, (k, j)
            if want_p:
                held_p[j] = phi(e_p[j], GP)
            assert e_nu[j] == pytest.approx(qd[j] - (vd[j] + held_p[j]), rel=1e-15, abs=1e-15)
            want_nu = k == 0 or trigger(phi(e_nu[j], GV) - held_nu[j], e_nu[j], rho[j], GV) >= 0
            assert fired[j][1] == want_nu, (k, j)
            if want_nu:
                held_nu[j] = phi(e_nu[j], GV)


@settings(max_examples=10, deadline=None)
@given(sums_of_sines(), sums_of_sines())
def test_without_etc_both_triggers_fire_at_every_check(traj, motion):
    fired = drive(make_sensor(traj, etc=False), motion, 50)
    assert fired.all()


# --- the sensor in the paper's scenario ---------------------------------------------------------

pytestmark = pytest.mark.xdist_group("core_properties")   # its module fixture: once, on one worker


@pytest.fixture(scope="module")
def first_2_s():
    return run_memory(config.load(None, ["run.duration_s=2"])).trace


def test_scenario_trace_has_one_row_per_sample(first_2_s):
    assert first_2_s["etm_p"].shape == first_2_s["etm_nu"].shape == (2000, 2)
    assert first_2_s["etm_p"].dtype == bool


def test_scenario_events_start_at_0_are_spaced_by_at_least_one_sample_and_are_sparse(first_2_s):
    """Measured: 28/10 ETM-p and 46/14 ETM-nu events (joint 1/2) in 2000 samples."""
    t = first_2_s["t"]
    for name in ("etm_p", "etm_nu"):
        ev = first_2_s[name]
        assert ev[0].all()
        for j in range(2):
            times = t[ev[:, j]]
            assert (np.diff(times) >= H * (1 - 1e-9)).all()
        assert (ev.sum(axis=0) < 0.1 * len(t)).all(), ev.sum(axis=0)


def test_scenario_events_follow_the_trigger_rule_with_the_default_rho(first_2_s):
    tr = first_2_s
    rho_p, rho_nu = SC.trigger.tables["paper"].rho_p, SC.trigger.tables["paper"].rho_nu
    traj = wiring.trajectory(SC)
    vd = np.array([traj.at(t)[1] for t in tr["t"]])
    for j in range(2):
        held_p = held_nu = 0.0
        for k in range(len(tr["t"])):
            ep, env = tr["e_p"][k, j], tr["e_nu"][k, j]
            want_p = k == 0 or trigger(phi(ep, GP) - held_p, ep, rho_p[j], GP) >= 0
            assert tr["etm_p"][k, j] == want_p, (k, j)
            if want_p:
                held_p = phi(ep, GP)
            # (26): e_nu = nu - (nu_d + phi_p(e_p(t_k)))
            assert env == pytest.approx(tr["qd"][k, j] - (vd[k, j] + held_p), rel=1e-12, abs=1e-15)
            want_nu = k == 0 or trigger(phi(env, GV) - held_nu, env, rho_nu[j], GV) >= 0
            assert tr["etm_nu"][k, j] == want_nu, (k, j)
            if want_nu:
                held_nu = phi(env, GV)


@settings(max_examples=30, deadline=None)
@given(trajectory_and_motion(), st.floats(0.2, 5.0), st.floats(0.01, 0.9))
def test_each_joint_triggers_on_its_own_gains_and_rho(case, scale, r):
    """A sensor with different laws per joint fires, joint by joint, as a sensor whose every
    joint has that joint's law: the triggers are per joint ("distributed")."""
    traj, motion = case
    other = JointLaws(LawGains(GP.k_a * scale, GP.k_b, GP.k_lin * scale, GP.k_0, GP.a, GP.b),
                      LawGains(GV.k_a, GV.k_b * scale, GV.k_lin, GV.k_0, GV.a, GV.b))
    first = JointLaws(GP, GV)
    mixed = drive_laws(paper_sensor(traj, (first, other), (0.1, r), (0.1, r)), motion, 400)
    firsts = drive_laws(paper_sensor(traj, (first, first), (0.1, 0.1), (0.1, 0.1)), motion, 400)
    others = drive_laws(paper_sensor(traj, (other, other), (r, r), (r, r)), motion, 400)
    assert (mixed[:, 0] == firsts[:, 0]).all() and (mixed[:, 1] == others[:, 1]).all()


def drive_laws(sensor, motion, samples):
    out = np.zeros((samples, 2, 2), dtype=bool)
    for k in range(samples):
        q, qd, _ = motion.at(k * H)
        out[k] = sensor.check(k * H, q, qd)[0]
    return out
