"""Properties of the trigger policies on random signals: the dynamic triggers (Girard's on the
Lyapunov slack, and the slack budget) never fire before the static one with the same threshold;
periodic N fires exactly ceil(samples / N) times per joint; the default sensor is, decision for
decision, the paper's (28)/(38) as first written."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from etc_cosim import config
from etc_cosim.core.laws import JointLaws
from etc_cosim.core.triggers import Dynamic, Paper, Periodic, SlackBudget
from etc_cosim.plant.sensor import Sensor
from etc_cosim.shell import wiring
from tests.paper import paper_sensor, phi, phi_and_trigger, trigger
from tests.property.test_core_properties import SENSOR_CASES, trajectory_and_motion

SC = config.load()
H = SC.run.period_s
LAWS = wiring.joint_laws(SC)
GP, GV = LAWS[0].p, LAWS[0].nu

CASES = settings(max_examples=60, deadline=None)


@st.composite
def error_signals(draw, samples=600):
    """A smooth error e(t) (a few sinusoids, crossing zero) sampled every h."""
    terms = draw(st.integers(1, 3))
    t = np.arange(samples) * H
    e = np.full(samples, draw(st.floats(-0.05, 0.05)))
    for _ in range(terms):
        e += draw(st.floats(1e-3, 0.3)) * np.sin(draw(st.floats(0.5, 40.0)) * t
                                                  + draw(st.floats(-math.pi, math.pi)))
    return e.tolist()


def _events(trigger, es, g, start):
    """Run `trigger` on e[start:] of the law g, with an event at `start`; the event samples."""
    held, out = 0.0, []
    for k in range(start, len(es)):
        p = phi(es[k], g)
        s = abs(es[k])
        part = g.k_a * s ** g.a + g.k_b * s ** g.b + g.k_lin * s
        if trigger.fire(es[k], 0.0, p - held, part, k == start):
            held = p
            out.append(k)
    return out


def _first_static_event(es, g, rho, start):
    """The static trigger started at an event at `start`: its next event (None if none)."""
    later = _events(Paper(rho, g.k_0), es, g, start)[1:]
    return later[0] if later else None


DYNAMIC = st.sampled_from([Dynamic, SlackBudget])


@CASES
@given(error_signals(), st.sampled_from([GP, GV]), st.floats(0.01, 0.9),
       st.floats(0.01, 100.0), st.floats(1e-3, 100.0), DYNAMIC)
def test_the_dynamic_trigger_never_fires_before_the_static_one_with_the_same_threshold(
        es, g, rho, lam, theta, kind):
    """From each of its events t_k, the dynamic trigger's next event comes no earlier than the
    next event of the static trigger (28) started afresh at t_k on the same signal."""
    dyn = _events(kind(rho, g.k_0, lam, theta, H), es, g, 0)
    for k, nxt in zip(dyn, [*dyn[1:], None], strict=True):
        static = _first_static_event(es, g, rho, k)
        if static is None:
            assert nxt is None, (k, nxt)
        else:
            assert nxt is None or nxt >= static, (k, nxt, static)


def test_the_random_signals_make_both_triggers_fire_many_times():
    """The properties above are not vacuous: on such a signal both fire again and again."""
    es = (0.2 * np.sin(25.0 * np.arange(600) * H) + 0.01).tolist()
    static = _events(Paper(0.3, GP.k_0), es, GP, 0)
    for kind in (Dynamic, SlackBudget):
        dyn = _events(kind(0.3, GP.k_0, 1.0, 0.01, H), es, GP, 0)
        assert len(static) > len(dyn) > 10, kind


@CASES
@given(error_signals(), st.sampled_from([GP, GV]), st.floats(0.01, 0.9),
       st.floats(0.01, 100.0), st.floats(1e-3, 100.0), DYNAMIC)
def test_at_every_sample_the_dynamic_trigger_fires_only_where_the_static_one_would(
        es, g, rho, lam, theta, kind):
    """The pointwise form: with the same z and part, a dynamic event is a static event."""
    dyn, static = kind(rho, g.k_0, lam, theta, H), Paper(rho, g.k_0)
    held = 0.0
    for k, e in enumerate(es):
        p = phi(e, g)
        s = abs(e)
        part = g.k_a * s ** g.a + g.k_b * s ** g.b + g.k_lin * s
        would = static.fire(e, 0.0, p - held, part, k == 0)
        fired = dyn.fire(e, 0.0, p - held, part, k == 0)
        assert not fired or would, k
        assert dyn.eta >= 0.0
        if fired:
            held = p


@st.composite
def at_the_threshold(draw):
    """(g, e, rho, z, part) with |z| within a few ulps of the threshold rho part + k_0, where the
    order of the floating-point operations decides."""
    g = draw(st.sampled_from([GP, GV]))
    e = draw(st.floats(-1.0, 1.0, allow_subnormal=False))
    rho = draw(st.floats(0.01, 0.9))
    s = abs(e)
    part = g.k_a * s ** g.a + g.k_b * s ** g.b + g.k_lin * s
    z = rho * part + g.k_0
    for _ in range(draw(st.integers(-3, 3)) % 7):
        z = math.nextafter(z, math.inf if draw(st.booleans()) else 0.0)
    return g, e, rho, z * draw(st.sampled_from([1.0, -1.0])), part


@settings(max_examples=400, deadline=None)
@given(at_the_threshold())
def test_at_the_threshold_the_paper_policy_is_28_to_the_last_bit(case):
    g, e, rho, z, part = case
    assert Paper(rho, g.k_0).fire(e, 0.0, z, part, False) == (trigger(z, e, rho, g) >= 0.0)


@settings(max_examples=400, deadline=None)
@given(at_the_threshold(), st.floats(0.01, 100.0), st.floats(1e-3, 100.0), DYNAMIC)
def test_at_the_threshold_the_dynamic_trigger_fires_only_where_28_does(case, lam, theta, kind):
    g, e, rho, z, part = case
    fired = kind(rho, g.k_0, lam, theta, H).fire(e, 0.0, z, part, False)   # eta = 0
    assert not fired or trigger(z, e, rho, g) >= 0.0


@SENSOR_CASES
@given(trajectory_and_motion(), st.integers(1, 60), st.integers(1, 700))
def test_periodic_n_fires_exactly_ceil_samples_over_n_times_per_joint(case, n, samples):
    traj, motion = case
    sensor = Sensor(traj, LAWS, True, tuple((Periodic(n), Periodic(n)) for _ in LAWS))
    count = np.zeros((2, 2), dtype=int)
    for k in range(samples):
        q, qd, _ = motion.at(k * H)
        fired, *_ = sensor.check(k * H, q, qd)
        count += np.array(fired, dtype=int)
    assert (count == math.ceil(samples / n)).all(), count


class _FirstWritten:
    """The sensor's decisions as first written, before the policies: phi_and_trigger, Y >= 0."""

    def __init__(self, traj, laws, rho_p, rho_nu):
        self.traj, self.laws, self.rho_p, self.rho_nu = traj, laws, rho_p, rho_nu
        self.held_p = [0.0] * len(laws)
        self.held_nu = [0.0] * len(laws)
        self.k = 0

    def check(self, t, q, qd):
        xd, vd, _ = self.traj.at(t)
        out = []
        for j, law in enumerate(self.laws):
            force = self.k == 0
            ep = q[j] - xd[j]
            phi_p, y_p = phi_and_trigger(ep, self.held_p[j], self.rho_p[j], law.p)
            p = force or y_p >= 0.0
            if p:
                self.held_p[j] = phi_p
            env = qd[j] - (vd[j] + self.held_p[j])
            phi_nu, y_nu = phi_and_trigger(env, self.held_nu[j], self.rho_nu[j], law.nu)
            v = force or y_nu >= 0.0
            if v:
                self.held_nu[j] = phi_nu
            out.append((p, v))
        self.k += 1
        return out


@SENSOR_CASES
@given(trajectory_and_motion(), st.tuples(*(st.floats(0.01, 0.9),) * 4))
def test_the_default_sensor_decides_exactly_as_the_papers_triggers_first_written(case, rho):
    traj, motion = case
    laws = (JointLaws(GP, GV), JointLaws(GP, GV))
    rho_p, rho_nu = (rho[0], rho[2]), (rho[1], rho[3])
    new = paper_sensor(traj, laws, rho_p, rho_nu)
    old = _FirstWritten(traj, laws, rho_p, rho_nu)
    for k in range(800):
        q, qd, _ = motion.at(k * H)
        assert new.check(k * H, q, qd)[0] == old.check(k * H, q, qd), k
