"""The two eta-driven triggers by number: `dynamic` (Girard's rule on the Lyapunov slack
s = |e| (Theta - |z|)) and `slack_budget` (the same on s = Theta - |z|): each rule at its boundary,
theta's place in it, and eta after every kind of step, on exact binary values.

lambda = 0.5 and h = 2 ln 2 give exp(-lambda h) = 0.5 and (1 - exp(-lambda h)) / lambda = 1.0
exactly in floating point, so eta(k + 1) = eta(k) / 2 + s, with |z| = 0 in s right after an event
and Theta - |z| = rho part + k_0 - |z|; every comparison below is exact.
"""

from __future__ import annotations

import math

import pytest

from etc_cosim import config
from etc_cosim.core.triggers import Dynamic, SlackBudget
from etc_cosim.shell import wiring

H = 2 * math.log(2)


def _trigger(kind: type[Dynamic], theta: float, k_0: float = 0.0) -> Dynamic:
    t = kind(0.5, k_0, 0.5, theta, H)
    assert (t.decay, t.gain) == (0.5, 1.0)          # the exact hold the sums below rely on
    return t


# --- dynamic: s = |e| (Theta - |z|) -------------------------------------------------------------

def test_dynamic_eta_plus_theta_slack_exactly_zero_does_not_fire_and_just_below_does():
    # rho 0.5, part 2, k_0 0: Theta = 1. eta = 1 after the forced event at |e| = 1 (0/2 + 1 x 1);
    # then e = 0.5, |z| = 2: s = 0.5 (1 - 2) = -0.5, eta + 2 s = 0: not below zero, no event
    t = _trigger(Dynamic, theta=2.0)
    assert t.fire(1.0, 0.0, 0.0, 2.0, True) is True and t.eta == 1.0
    assert t.fire(0.5, 0.0, 2.0, 2.0, False) is False
    assert t.eta == 0.0                        # 1/2 - 0.5
    # |z| one step above 2: below zero, an event
    t = _trigger(Dynamic, theta=2.0)
    t.fire(1.0, 0.0, 0.0, 2.0, True)
    assert t.fire(0.5, 0.0, math.nextafter(2.0, 3.0), 2.0, False) is True
    # the same |z| with |e| one step below 0.5: the factor |e| keeps it from firing
    t = _trigger(Dynamic, theta=2.0)
    t.fire(1.0, 0.0, 0.0, 2.0, True)
    assert t.fire(math.nextafter(0.5, 0.0), 0.0, 2.0, 2.0, False) is False


def test_dynamic_theta_scales_the_slack_and_nothing_else():
    # eta = 1, e = 0.5, |z| = 1.8: s = 0.5 (1 - 1.8) = -0.4; 1 + theta s is 0.6, 0.2, -0.2
    got = {}
    for theta in (1.0, 2.0, 3.0):
        t = _trigger(Dynamic, theta)
        t.fire(1.0, 0.0, 0.0, 2.0, True)
        got[theta] = (t.fire(-0.5, 0.0, 1.8, 2.0, False), t.eta)
    # no event: eta = 1/2 - 0.4; the event: s at z = 0 is 0.5 x 1, eta = 1/2 + 0.5
    assert got == {1.0: (False, pytest.approx(0.1, abs=1e-15)),
                   2.0: (False, pytest.approx(0.1, abs=1e-15)),
                   3.0: (True, 1.0)}


def test_dynamic_eta_by_number_after_events_forced_and_not_and_between_them():
    # rho 0.5, part 2, k_0 0.25: Theta = 1.25; theta = 2
    t = _trigger(Dynamic, theta=2.0, k_0=0.25)
    # k  e     |z|    s = |e|(1.25 - |z|)   eta + 2 s   fires   eta after (s at z = 0 if fired)
    # 0  2     9      forced                            yes     0/2 + 2.5          = 2.5
    # 1  2     1.0    0.5                   3.5         no      1.25 + 0.5         = 1.75
    # 2  0.5   3.0    -0.875                0           no      0.875 - 0.875      = 0
    # 3  0.5   1.5    -0.125                -0.25       yes     0 + 0.625          = 0.625
    # 4  0     5.0    -0                    0.625       no      0.3125             (static fires)
    # 5  4     1.5    -1                    -1.6875     yes     0.15625 + 5        = 5.15625
    # 6  4     0      forced                            yes     2.578125 + 5       = 7.578125
    # 7  1     4.0    -2.75                 2.078125    no      3.7890625 - 2.75   = 1.0390625
    # 8  1     1.75   -0.5                  0.0390625   no      0.51953125 - 0.5   = 0.01953125
    # 9  -1    -1.5   -0.25                 -0.48046875 yes     0.009765625 + 1.25 = 1.259765625
    steps = [(2.0, 9.0, True), (2.0, 1.0, False), (0.5, 3.0, False), (0.5, 1.5, False),
             (0.0, 5.0, False), (4.0, 1.5, False), (4.0, 0.0, True), (1.0, 4.0, False),
             (1.0, 1.75, False), (-1.0, -1.5, False)]
    want = [(True, 2.5), (False, 1.75), (False, 0.0), (True, 0.625), (False, 0.3125),
            (True, 5.15625), (True, 7.578125), (False, 1.0390625), (False, 0.01953125),
            (True, 1.259765625)]
    assert [(t.fire(e, 0.0, z, 2.0, force), t.eta) for e, z, force in steps] == want


def test_dynamic_eta_is_clamped_at_zero_and_then_fires_wherever_the_slack_is_negative():
    t = _trigger(Dynamic, theta=0.25)
    t.fire(2.0, 0.0, 0.0, 2.0, True)                     # eta = 2 (|e| 2 x Theta 1)
    assert t.fire(2.0, 0.0, 4.0, 2.0, False) is False    # s = -6: 2 + 0.25 (-6) = 0.5 >= 0
    assert t.eta == 0.0                                  # 1 - 6 < 0: clamped
    # eta = 0: it fires exactly where the static trigger does (|z| > Theta), if e != 0
    assert t.fire(2.0, 0.0, 1.0, 2.0, False) is False and t.eta == 0.0
    assert t.fire(2.0, 0.0, 1.0000001, 2.0, False) is True


# --- slack_budget: s = Theta - |z| --------------------------------------------------------------

def test_slack_budget_eta_plus_theta_margin_exactly_zero_does_not_fire_and_just_below_does():
    # eta = 1 after the forced event; then |z| = 1.5: margin = 1 - 1.5 = -0.5,
    # eta + theta margin = 1 + 2 (-0.5) = 0: not below zero, no event (the rule is strict);
    # e = 7 plays no part
    t = _trigger(SlackBudget, theta=2.0)
    assert t.fire(7.0, 0.0, 0.0, 2.0, True) is True and t.eta == 1.0
    assert t.fire(7.0, 0.0, 1.5, 2.0, False) is False
    assert t.eta == 0.0                        # 1/2 - 0.5
    t = _trigger(SlackBudget, theta=2.0)
    t.fire(7.0, 0.0, 0.0, 2.0, True)
    assert t.fire(7.0, 0.0, math.nextafter(1.5, 2.0), 2.0, False) is True


def test_slack_budget_theta_scales_the_margin_and_nothing_else():
    # eta = 1, margin -0.4: 1 + theta (-0.4) is 0.6 (theta 1), 0.2 (theta 2), -0.2 (theta 3)
    got = {}
    for theta in (1.0, 2.0, 3.0):
        t = _trigger(SlackBudget, theta)
        t.fire(0.0, 0.0, 0.0, 2.0, True)
        got[theta] = (t.fire(0.0, 0.0, -1.4, 2.0, False), t.eta)
    # no event: eta carries the margin with |z| = 1.4 (1/2 - 0.4); the event: z restarts, so
    # eta carries the margin at z = 0 (1/2 + 1). theta enters neither.
    assert got == {1.0: (False, pytest.approx(0.1, abs=1e-15)),
                   2.0: (False, pytest.approx(0.1, abs=1e-15)),
                   3.0: (True, 1.5)}


def test_slack_budget_eta_by_number_after_events_forced_and_not_and_between_them():
    # rho = 0.5, part = 2, k_0 = 0.25: Theta = 1.25, margin = 1.25 - |z|; theta = 2
    t = _trigger(SlackBudget, theta=2.0, k_0=0.25)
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
    assert [(t.fire(0.0, 0.0, z, 2.0, force), t.eta) for z, force in steps] == want


def test_slack_budget_eta_is_clamped_at_zero_and_a_clamped_eta_fires_on_the_static_rule():
    t = _trigger(SlackBudget, theta=0.25)
    t.fire(0.0, 0.0, 0.0, 2.0, True)                    # eta = 1
    assert t.fire(0.0, 0.0, 4.0, 2.0, False) is False    # 1 + 0.25 (-3) = 0.25 >= 0
    assert t.eta == 0.0                                  # 1/2 - 3 < 0: clamped
    # eta = 0: it fires exactly where the static trigger does, |z| > Theta = 1
    assert t.fire(0.0, 0.0, 1.0, 2.0, False) is False and t.eta == 0.0   # 0 + 0.25 * 0
    assert t.fire(0.0, 0.0, 1.0000001, 2.0, False) is True


# --- the scenario's parameters reach every joint and loop ---------------------------------------

@pytest.mark.parametrize(("kind", "cls"), [("dynamic", Dynamic), ("slack_budget", SlackBudget)])
def test_the_scenario_gives_each_joint_and_loop_its_rho_lambda_and_theta(kind, cls):
    sc = config.load(None, [f"trigger.kind={kind}", f"trigger.{kind}.rho_p=[0.2, 0.3]",
                            f"trigger.{kind}.rho_nu=[0.6, 0.7]",
                            f"trigger.{kind}.lambda=[0.5, 4.0]",
                            f"trigger.{kind}.theta=[2.0, 8.0]", "run.period_s=0.002"])
    laws = wiring.joint_laws(sc)
    pairs = wiring.triggers(sc, laws)
    assert all(type(p) is cls and type(v) is cls for p, v in pairs)
    got = [(p.rho, p.theta, p.decay, p.k_0, v.rho, v.theta, v.decay, v.k_0) for p, v in pairs]
    assert got == [(0.2, 2.0, math.exp(-0.001), 1e-7, 0.6, 2.0, math.exp(-0.001), 1e-9),
                   (0.3, 8.0, math.exp(-0.008), 1e-7, 0.7, 8.0, math.exp(-0.008), 1e-9)]
    assert [p.gain for p, _ in pairs] == [-math.expm1(-0.001) / 0.5, -math.expm1(-0.008) / 4.0]
