"""Each of the plant's bounds taken alone: safety.max_abs_q, max_abs_qd and max_abs_tau from the
scenario, and the wire's bound on q'' and w. A value exactly at its bound is kept; one a step
beyond it ends the run, naming that quantity, the joint and the value, while every other bound
holds; and a value within its own bound is kept even where it is beyond every other bound."""

from __future__ import annotations

import math

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.shell import wiring
from etc_cosim.wire.schema import MAX_ABS

Q_MAX, QD_MAX = 0.5, 2.0        # distinct bounds: a check against the wrong one shows
SETTINGS = ["run.duration_s=0.01", f"safety.max_abs_q={Q_MAX}", f"safety.max_abs_qd={QD_MAX}"]


def _plant(*extra: str, q=(0.1, 0.1), qd=(0.0, 0.0), tau_prev=None):
    node = wiring.plant(config.load(None, [*SETTINGS, *extra]))
    node.q, node.qd = tuple(q), tuple(qd)
    if tau_prev is not None:
        node.tau_prev = tuple(tau_prev)
    return node


def _measured(node) -> str | None:
    """Sample 0 measured: why the plant stopped there, or None (it then sent its messages)."""
    outs = node.start()
    assert bool(outs) == (node.stopped is None)
    return node.stopped


def test_the_scenarios_bounds_and_the_wires_reach_the_plant():
    sc = config.load(None, ["safety.max_abs_q=1.5", "safety.max_abs_qd=25",
                            "safety.max_abs_tau=300"])
    lim = wiring.plant(sc).limits
    assert (lim.q, lim.qd, lim.tau, lim.wire) == (1.5, 25.0, 300.0, MAX_ABS) == \
        (1.5, 25.0, 300.0, 1e9)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_q_alone(sign):
    assert _measured(_plant(q=(0.1, sign * Q_MAX))) is None
    why = _measured(_plant(q=(0.1, sign * math.nextafter(Q_MAX, 1.0))))
    assert why == "the arm diverged at t = 0.000 s: |q2| = 0.5 rad > 0.5"
    # beyond the bound of q but within its own: q' = 1.9 rad/s is kept
    assert _measured(_plant(qd=(0.0, sign * 1.9))) is None


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_qd_alone(sign):
    assert _measured(_plant(qd=(sign * QD_MAX, 0.0))) is None
    why = _measured(_plant(qd=(sign * 2.0001, 0.0)))
    assert why == "the arm diverged at t = 0.000 s: |q'1| = 2 rad/s > 2"
    assert _measured(_plant(q=(0.45, -0.45))) is None


def test_a_nan_breaks_every_bound():
    assert _measured(_plant(q=(0.1, math.nan))).endswith("|q2| = nan rad > 0.5")
    assert _measured(_plant(qd=(math.nan, 0.0))).endswith("|q'1| = nan rad/s > 2")


def test_q_double_dot_alone_beyond_the_wire():
    # tau held over the last period, 1e11 N m on joint 1: q'' far beyond 1e9, q, q', w as ever
    why = _measured(_plant(tau_prev=(1e11, 0.0)))
    assert why.startswith("the arm diverged at t = 0.000 s: |q''1| = ")
    assert why.endswith(" rad/s^2 > 1e+09")
    assert float(why.split("= ")[2].split()[0]) > 1e9
    assert _measured(_plant(tau_prev=(1e5, 0.0))) is None     # large, but within the wire


def test_w_alone_beyond_the_wire():
    # a disturbance force of 1e10 times the usual: w beyond 1e9, and tau held over the last
    # period cancels it, so that q'' = M^-1 (tau - C q' - G + w) stays near 0
    node = _plant("disturbance.force_gain=1e10", "disturbance.c_ratio=0", "disturbance.g_ratio=0")
    qdd0, w = node.arm.accel(0.0, node.q, node.qd, (0.0, 0.0))
    assert max(map(abs, w)) > 1e9
    M, _, _ = node.arm.model.terms(node.q, node.qd)
    node.tau_prev = tuple(-np.asarray(M) @ np.asarray(qdd0))
    qdd, _ = node.arm.accel(0.0, node.q, node.qd, node.tau_prev)
    assert max(map(abs, qdd)) < 1.0
    why = _measured(node)
    j = int(np.argmax(np.abs(w)))
    assert why == (f"the arm diverged at t = 0.000 s: |w{j + 1}| = {abs(w[j]):.4g} N m "
                   "> 1e+09")


def _torque_at_sample_0(*extra: str) -> np.ndarray:
    node = _plant(*extra)
    node.start()
    node.tick()                 # no command, no estimate: (36) with u_nu = 0, w_hat = 0
    assert node.stopped is None
    return node.trace.arrays()["tau"][0]


def test_tau_alone():
    tau = _torque_at_sample_0()
    j = int(np.argmax(np.abs(tau)))
    top = float(abs(tau[j]))
    assert top > max(Q_MAX, QD_MAX)        # beyond both other bounds, within its own
    node = _plant(f"safety.max_abs_tau={top!r}")
    node.start()
    node.tick()
    assert node.stopped is None and node.k == 1
    below = math.nextafter(top, 0.0)
    node = _plant(f"safety.max_abs_tau={below!r}")
    node.start()
    assert node.tick() == []
    assert node.stopped == (f"the arm diverged at t = 0.000 s: |tau{j + 1}| = {top:.4g} N m "
                            f"> {below:g}")
    assert node.k == 0 and len(node.trace.arrays()["t"]) == 0   # the sample is not recorded
