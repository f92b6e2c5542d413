"""The brake's gains from the scenario (control.brake_kp, brake_kd, a number or one per joint)
reach the servo: during a scripted controller outage every recorded torque is the brake's
computed-torque PD hold with exactly those gains, worked from the recorded state."""

from __future__ import annotations

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.shell import wiring
from etc_cosim.shell.reference import run_memory

AWAY = (10, 30)     # samples: the controller is away from 10 ms to 30 ms


@pytest.mark.parametrize(("kp", "kd"), [((50.0, 70.0), (5.0, 9.0)), (30.0, 4.0)],
                         ids=["per joint", "one for every joint"])
def test_the_recorded_torque_during_an_outage_is_the_brake_with_the_scenarios_gains(kp, kd):
    def shown(v):
        return f"[{v[0]}, {v[1]}]" if isinstance(v, tuple) else str(v)

    sc = config.load(None, ["run.duration_s=0.04", "faults.controller_away_s=[0.01, 0.03]",
                            'control.on_controller_loss="brake"',
                            f"control.brake_kp={shown(kp)}", f"control.brake_kd={shown(kd)}"])
    kp_j = np.array(kp if isinstance(kp, tuple) else (kp, kp))
    kd_j = np.array(kd if isinstance(kd, tuple) else (kd, kd))
    out = run_memory(sc)
    assert [e["sample"] for e in out.report["faults"]["events"]] == list(AWAY)
    tr, model = out.trace, wiring.arm_model(sc)
    q_hold = tr["q"][AWAY[0]]                  # where the fault found the arm
    moved = np.abs(tr["q"][AWAY[0]:AWAY[1]] - q_hold).max(axis=0)
    assert out.report["plant"]["brake_max_abs_hold_error"] == pytest.approx(moved, rel=1e-12)
    for k in range(*AWAY):
        q, qd = tuple(tr["q"][k]), tuple(tr["qd"][k])
        M, Cqd, G = model.terms(q, qd)
        acc = -kp_j * (tr["q"][k] - q_hold) - kd_j * tr["qd"][k]
        want = np.asarray(M) @ acc + np.asarray(Cqd) + np.asarray(G) - tr["w_hat"][k]
        assert tr["tau"][k] == pytest.approx(want, rel=1e-12, abs=1e-12), k


def test_the_plants_servo_holds_each_joints_gain():
    sc = config.load(None, ["control.brake_kp=[50.0, 70.0]", "control.brake_kd=[5.0, 9.0]"])
    actuator = wiring.plant(sc).actuator
    assert (actuator.kp, actuator.kd) == ((50.0, 70.0), (5.0, 9.0))
    actuator = wiring.plant(config.load(None, ["control.brake_kp=30", "control.brake_kd=4"])
                            ).actuator
    assert (actuator.kp, actuator.kd) == ((30.0, 30.0), (4.0, 4.0))
