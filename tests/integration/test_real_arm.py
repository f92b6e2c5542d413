"""A real arm's actuators and sensors, on short memory runs: the torque limits hold at the servo
and the observer reads the torque applied; the noisy readings are what the triggers, the
controller and the observer get, while the trace keeps the truth; a controller coming back after
an outage is resynchronised within the limits with the ramp, and not without it; a URDF arm's
own limits apply (effort at the servo, range and speed as safety bounds)."""

from __future__ import annotations

import importlib.util
from typing import ClassVar

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.core.laws import FixedTimeParams, LawGains
from etc_cosim.core.triggers.paper import Paper, PaperParams
from etc_cosim.observer.fxo import FixedTimeObserver, ObserverGains
from etc_cosim.registry import REGISTRIES
from etc_cosim.shell.reference import run_memory


class RecordingObserver(FixedTimeObserver):
    """The paper's observer, keeping every input it is given."""

    Params = ObserverGains
    made: ClassVar[list[RecordingObserver]] = []

    @classmethod
    def build(cls, params, ctx):
        obs = cls(ctx.model, params, ctx.period_s)
        obs.seen = []
        cls.made.append(obs)
        return obs

    def update(self, x, nu, qdd, tau_prev):
        self.seen.append((x, nu, qdd, tau_prev))
        return super().update(x, nu, qdd, tau_prev)


class RecordingTrigger(Paper):
    """The paper's trigger, keeping (e, y) of every call, by (joint, loop)."""

    Params = PaperParams
    seen: ClassVar[dict[tuple[int, str], list[tuple[float, float]]]] = {}

    @classmethod
    def build(cls, params, ctx):
        trig = cls(ctx.of_loop(params.rho_p, params.rho_nu), ctx.law.k_0)
        trig.log = cls.seen.setdefault((ctx.joint, ctx.loop), [])
        return trig

    def fire(self, e, y, z, part, force):
        self.log.append((e, y))
        return super().fire(e, y, z, part, force)


class RecordingLaw:
    """The paper's law, keeping the argument of every phi (only the controller calls phi)."""

    Params = FixedTimeParams
    seen: ClassVar[dict[tuple[int, str], list[float]]] = {}

    @classmethod
    def build(cls, params, ctx):
        law = cls()
        law.inner = LawGains.build(params, ctx)
        law.k_0 = law.inner.k_0
        law.log = cls.seen.setdefault((ctx.joint, ctx.loop), [])
        return law

    def phi(self, e):
        self.log.append(e)
        return self.inner.phi(e)

    def phi_and_part(self, e):
        return self.inner.phi_and_part(e)


pytestmark = pytest.mark.xdist_group("real_arm")   # its module fixture: once, on one worker


@pytest.fixture(scope="module")
def recorders():
    plugins = (("observer", "rec_observer", RecordingObserver),
               ("trigger", "rec_trigger", RecordingTrigger),
               ("law", "rec_law", RecordingLaw))
    for kind, name, cls in plugins:
        REGISTRIES[kind].register(name, cls)
    RecordingObserver.made.clear()
    RecordingTrigger.seen.clear()
    RecordingLaw.seen.clear()
    yield RecordingObserver, RecordingTrigger, RecordingLaw
    for kind, name, _ in plugins:       # the worker's next tests see only what is installed
        REGISTRIES[kind].unregister(name)


NOISE = ["sensor.q_noise=1e-4", "sensor.qd_noise=1e-3", "sensor.qdd_noise=0.05",
         "sensor.q_resolution=2e-5", "sensor.seed=3"]


@pytest.fixture(scope="module")
def noisy(recorders):
    sets = ["run.duration_s=1.5", *NOISE, "actuator.tau_max=[20.0, 6.0]",
            "observer.kind=rec_observer", "trigger.kind=rec_trigger", "control.law=rec_law"]
    return run_memory(config.load(None, sets))


def test_the_servo_applies_at_most_the_limit_and_counts_each_clipped_sample(noisy):
    rep, tau = noisy.report, noisy.trace["tau"]
    tq = rep["torque"]
    assert tq["limit"] == [20.0, 6.0]
    assert (np.abs(tau) <= np.array([20.0, 6.0])).all()
    at_limit = (np.abs(tau) == np.array([20.0, 6.0])).sum(axis=0).tolist()
    assert tq["saturated_samples"] == at_limit and sum(at_limit) > 0
    assert max(tq["max_abs_commanded"][j] - tq["max_abs"][j] for j in range(2)) > 1.0


def test_the_observer_reads_the_measured_state_and_the_torque_actually_applied(noisy):
    (obs,) = RecordingObserver.made
    tr = noisy.trace
    seen = obs.seen
    assert len(seen) == len(tr["t"])
    for col, i in (("q_meas", 0), ("qd_meas", 1), ("qdd_meas", 2)):
        assert np.array([s[i] for s in seen]).tobytes() == tr[col].tobytes(), col
    applied = np.array([s[3] for s in seen])
    assert (applied[0] == 0.0).all()                        # no torque before t = 0
    assert applied[1:].tobytes() == tr["tau"][:-1].tobytes()


def test_the_triggers_and_the_controller_get_the_readings_and_the_trace_keeps_the_truth(noisy):
    tr = noisy.trace
    e_meas = tr["q_meas"] - tr["x_d"]
    assert tr["e_p"].tobytes() == (tr["q"] - tr["x_d"]).tobytes()       # the true error
    assert np.abs(tr["q_meas"] - tr["q"]).max() > 1e-5                     # and it is not read
    for j in range(2):
        p = np.array(RecordingTrigger.seen[j, "p"])
        nu = np.array(RecordingTrigger.seen[j, "nu"])
        assert p[:, 0].tobytes() == e_meas[:, j].tobytes()
        assert p[:, 1].tobytes() == tr["q_meas"][:, j].tobytes()
        assert nu[:, 1].tobytes() == tr["qd_meas"][:, j].tobytes()
        events = np.flatnonzero(tr["etm_p"][:, j])
        ctrl = np.array(RecordingLaw.seen[j, "p"])
        assert ctrl.tobytes() == e_meas[events, j].tobytes()      # the controller's e_p


def _outage(ramp_s: float):
    return run_memory(config.load(None, [
        "run.duration_s=4", "faults.controller_away_s=[0.5, 1.5]", "actuator.tau_max=[40, 15]",
        f"actuator.resync_ramp_s={ramp_s}"]))


def test_with_the_ramp_the_resync_stays_within_the_limits_and_the_arm_converges_again():
    """A 1 s outage: without limits the one-sample resync asks 529 / 150 N m; within 40 / 15 N m
    the impulse is clipped and the arm is still 0.2 rad off 2.5 s later. Ramped over 0.2 s the
    resync asks at most 34 / 14 N m and the arm is within 1e-3 rad 1 s after the return."""
    ramped, impulse = _outage(0.2), _outage(0.0)
    back = ramped.trace["t"] >= 1.5
    r = ramped.report
    assert r["torque"]["saturated_samples"] == [0, 0]
    assert (np.abs(ramped.trace["tau"][back]) < np.array([40.0, 15.0])).all()
    after_1_s = ramped.trace["t"] >= 2.5
    assert np.abs(ramped.trace["e_p"][after_1_s]).max() < 1e-3
    assert sum(impulse.report["torque"]["saturated_samples"]) > 0
    assert np.abs(impulse.trace["e_p"][-1]).max() > 0.05


def test_with_noisy_readings_the_brake_holds_the_arm_where_the_fault_found_it():
    """A fault at 1 s: with exact readings the brake holds the arm within 0.0099 / 0.0103 rad
    (its overshoot from the arm's speed then); with noisy ones within 0.0099 / 0.0092 rad, and
    the hold error it reports, on its readings, is the true one to within the noise."""
    sets = ["run.duration_s=2.5", "faults.controller_away_s=[1, 2.5]"]
    drift = {}
    for name, extra in (("exact", []), ("noisy", NOISE)):
        out = run_memory(config.load(None, [*sets, *extra]))
        tr = out.trace
        away = tr["t"] >= 1.0
        drift[name] = np.abs(tr["q"][away] - tr["q"][away][0]).max(axis=0)
    assert (drift["noisy"] <= drift["exact"] + 1e-3).all() and drift["noisy"].max() < 0.0125
    held = np.array(out.report["plant"]["brake_max_abs_hold_error"])
    assert (np.abs(held - drift["noisy"]) <= 5e-4).all()


def test_the_gravity_policy_is_damped_the_arm_comes_to_rest_where_the_fault_found_it():
    sets = ["run.duration_s=4", "faults.controller_away_s=[1, 4]",
            "control.on_controller_loss=gravity"]
    tr = run_memory(config.load(None, sets)).trace
    away = tr["t"] >= 1.0
    drift = np.abs(tr["q"][away] - tr["q"][away][0]).max(axis=0)
    assert (drift < 0.05).all()
    assert np.abs(tr["qd"][tr["t"] >= 1.5]).max() < 1e-2


PANDA = "scenarios/panda.toml"
robots = pytest.mark.skipif(importlib.util.find_spec("pinocchio") is None,
                            reason="needs the robots extra")


@robots
def test_a_urdf_arms_limits_are_its_own_effort_at_the_servo():
    out = run_memory(config.load(PANDA, ["run.duration_s=1", "arm.urdf_limits=true",
                                         "actuator.tau_max=[0, 0, 50, 0, 0, 0, 0]"]))
    tq = out.report["torque"]
    assert tq["limit"] == [87.0, 87.0, 50.0, 87.0, 12.0, 12.0, 12.0]   # a setting > 0 wins
    assert (np.abs(out.trace["tau"]) <= np.array(tq["limit"])).all()
    assert len(tq["saturated_samples"]) == 7
    assert out.report["limits"]["qd_max"] == [2.175] * 4 + [2.61] * 3


@robots
@pytest.mark.parametrize(("setting", "reason"), [
    ("initial.q[3]=0.0", "left its joint range at t = 0.000 s: q4 = 0 rad > -0.0698"),
    ("initial.qd[0]=3.0", "broke a joint speed limit at t = 0.000 s: |q'1| = 3 rad/s > 2.175"),
])
def test_a_urdf_arm_beyond_its_joint_range_or_speed_stops_the_run(setting, reason):
    out = run_memory(config.load(PANDA, ["run.duration_s=0.5", "arm.urdf_limits=true", setting]))
    assert reason in out.report["stopped"] and "the URDF's limit" in out.report["stopped"]
    free = run_memory(config.load(PANDA, ["run.duration_s=0.01", setting]))
    assert "stopped" not in free.report                        # off by default


@pytest.mark.slow
@robots
def test_the_panda_within_its_urdf_limits_runs_as_before_and_converges():
    """Its URDF's limits never bind on the shipped scenario: not one sample clipped, the trace
    the same bit for bit, every joint within 1e-3 rad at 40 s."""
    limited = run_memory(config.load(PANDA, ["arm.urdf_limits=true"]))
    free = run_memory(config.load(PANDA))
    tq = limited.report["torque"]
    assert (np.abs(limited.trace["tau"]) <= np.array(tq["limit"])).all()
    assert tq["saturated_samples"] == [0] * 7
    assert max(limited.report["tracking"]["abs_e_p_final"]) < 1e-3
    for k in free.trace:
        assert limited.trace[k].tobytes() == free.trace[k].tobytes(), k


@pytest.mark.slow
@robots
def test_the_panda_resynchronised_after_30_s_stays_within_its_limits_and_converges_again():
    """Without the ramp the return asks up to 406 N m of 87 and the arm is 0.085 rad off at
    40 s; ramped over 0.2 s it asks at most 76 N m and every joint ends within 1e-3 rad."""
    out = run_memory(config.load(PANDA, ["arm.urdf_limits=true", "faults.controller_away_s=[5, 35]",
                                         "actuator.resync_ramp_s=0.2"]))
    tq = out.report["torque"]
    assert tq["saturated_samples"] == [0] * 7
    assert (np.abs(out.trace["tau"]) <= np.array(tq["limit"])).all()
    assert max(out.report["tracking"]["abs_e_p_final"]) < 1e-3


@pytest.mark.slow
def test_the_paper_arm_resynchronised_after_30_s_within_40_and_15_n_m_converges_again():
    sets = ["faults.controller_away_s=[5, 35]", "actuator.tau_max=[40, 15]"]
    ramped = run_memory(config.load(None, [*sets, "actuator.resync_ramp_s=0.2"]))
    impulse = run_memory(config.load(None, sets))
    assert ramped.report["torque"]["saturated_samples"] == [0, 0]
    assert np.abs(ramped.trace["e_p"][ramped.trace["t"] >= 36.0]).max() < 1e-3
    assert sum(impulse.report["torque"]["saturated_samples"]) > 0
    assert max(impulse.report["tracking"]["abs_e_p_final"]) > 0.01
