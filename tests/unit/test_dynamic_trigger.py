"""The dynamic trigger (Girard) by number: its rule at the boundary, theta's place in it, and eta
after every kind of step, on exact binary values.

lambda = 0.5 and h = 2 ln 2 give exp(-lambda h) = 0.5 and (1 - exp(-lambda h)) / lambda = 1.0
exactly in floating point, so eta(k + 1) = eta(k) / 2 + margin, with margin = Theta - |z| =
rho part + k_0 - |z| (|z| = 0 right after an event), and every comparison below is exact.
"""

from __future__ import annotations

import math

import pytest

from etc_cosim import config
from etc_cosim.core.triggers import Dynamic
from etc_cosim.shell import wiring

H = 2 * math.log(2)


def _trigger(theta: float, k_0: float = 0.0) -> Dynamic:
    t = Dynamic(0.5, k_0, 0.5, theta, H)
    assert (t.decay, t.gain) == (0.5, 1.0)          # the exact hold the sums below rely on
    return t


def test_eta_plus_theta_margin_exactly_zero_does_not_fire_and_just_below_does():
    # eta = 1 after the forced event (0/2 + margin 1); then |z| = 1.5: margin = 1 - 1.5 = -0.5,
    # eta + theta margin = 1 + 2 (-0.5) = 0: not below zero, no event (the rule is strict)
    t = _trigger(theta=2.0)
    assert t.fire(0.0, 0.0, 0.0, 2.0, True) is True and t.eta == 1.0
    assert t.fire(0.0, 0.0, 1.5, 2.0, False) is False
    assert t.eta == 0.0                        # 1/2 - 0.5
    # the same from eta = 1 with |z| one step above 1.5: below zero, an event
    t = _trigger(theta=2.0)
    t.fire(0.0, 0.0, 0.0, 2.0, True)
    assert t.fire(0.0, 0.0, math.nextafter(1.5, 2.0), 2.0, False) is True


def test_theta_scales_the_margin_and_nothing_else():
    # eta = 1, margin -0.4: 1 + theta (-0.4) is 0.6 (theta 1), 0.2 (theta 2), -0.2 (theta 3)
    got = {}
    for theta in (1.0, 2.0, 3.0):
        t = _trigger(theta)
        t.fire(0.0, 0.0, 0.0, 2.0, True)
        got[theta] = (t.fire(0.0, 0.0, -1.4, 2.0, False), t.eta)
    # no event: eta carries the margin with |z| = 1.4 (1/2 - 0.4); the event: z restarts, so
    # eta carries the margin at z = 0 (1/2 + 1). theta enters neither.
    assert got == {1.0: (False, pytest.approx(0.1, abs=1e-15)),
                   2.0: (False, pytest.approx(0.1, abs=1e-15)),
                   3.0: (True, 1.5)}


def test_eta_by_number_after_events_forced_and_not_and_between_them():
    # rho = 0.5, part = 2, k_0 = 0.25: Theta = 1.25, margin = 1.25 - |z|; theta = 2
    t = _trigger(theta=2.0, k_0=0.25)
    # k  |z|    margin   eta + 2 margin   fires   eta after
    # 0  9      -        forced            yes     0/2 + 1.25           = 1.25
    # 1  1.0    0.25     1.75              no      1.25/2 + 0.25        = 0.875
    # 2  2.0    -0.75    -0.625            yes     0.875/2 + 1.25       = 1.6875
    # 3  3.0    -1.75    -1.8125           yes     1.6875/2 + 1.25      = 2.09375
    # 4  2.25   -1.0     0.09375           no      2.09375/2 - 1.0      = 0.046875
    # 5  5.0    -3.75    -7.453125         yes     0.046875/2 + 1.25    = 1.2734375
    # 6  0      1.25     forced            yes     1.2734375/2 + 1.25   = 1.88671875
    # 7  9.0    -7.75    -13.6133          yes     1.88671875/2 + 1.25  = 2.193359375
    steps = [(9.0, True), (1.0, False), (2.0, False), (3.0, False), (2.25, False), (5.0, False),
             (0.0, True), (9.0, False)]
    want = [(True, 1.25), (False, 0.875), (True, 1.6875), (True, 2.09375), (False, 0.046875),
            (True, 1.2734375), (True, 1.88671875), (True, 2.193359375)]
    got = []
    for z, force in steps:
        got.append((t.fire(0.0, 0.0, z, 2.0, force), t.eta))
    assert got == want


def test_eta_is_clamped_at_zero_and_a_clamped_eta_fires_on_the_static_rule():
    t = _trigger(theta=0.25)
    t.fire(0.0, 0.0, 0.0, 2.0, True)                    # eta = 1
    assert t.fire(0.0, 0.0, 4.0, 2.0, False) is False    # 1 + 0.25 (-3) = 0.25 >= 0
    assert t.eta == 0.0                                  # 1/2 - 3 < 0: clamped
    # eta = 0: it fires exactly where the static trigger does, |z| > Theta = 1
    assert t.fire(0.0, 0.0, 1.0, 2.0, False) is False and t.eta == 0.0   # 0 + 0.25 * 0
    assert t.fire(0.0, 0.0, 1.0000001, 2.0, False) is True


def test_the_scenario_gives_each_joint_and_loop_its_rho_lambda_and_theta():
    sc = config.load(None, ["trigger.kind=dynamic", "trigger.dynamic.rho_p=[0.2, 0.3]",
                            "trigger.dynamic.rho_nu=[0.6, 0.7]",
                            "trigger.dynamic.lambda=[0.5, 4.0]",
                            "trigger.dynamic.theta=[2.0, 8.0]", "run.period_s=0.002"])
    laws = wiring.joint_laws(sc)
    pairs = wiring.triggers(sc, laws)
    got = [(p.rho, p.theta, p.decay, p.k_0, v.rho, v.theta, v.decay, v.k_0) for p, v in pairs]
    assert got == [(0.2, 2.0, math.exp(-0.001), 1e-7, 0.6, 2.0, math.exp(-0.001), 1e-9),
                   (0.3, 8.0, math.exp(-0.008), 1e-7, 0.7, 8.0, math.exp(-0.008), 1e-9)]
    assert [p.gain for p, _ in pairs] == [-math.expm1(-0.001) / 0.5, -math.expm1(-0.008) / 4.0]
