"""Girard's dynamic trigger (IEEE TAC 2015) on the Lyapunov slack of the paper's loop, and an
earlier rule on the threshold's slack, kept under its own name.

`dynamic`: per joint and loop, with V = e^2 / 2 the loop's share of the paper's V1 (32) (of V2
for the velocity loop), the event-sampled law gives V' <= -|e| (|phi(e)| - |z|), and the static
trigger keeps |z| <= Theta(e) = rho (k_a |e|^a + k_b |e|^b + k_lin |e|) + k_0, so that the slack
of the decrease it guarantees is

    s = |e| (Theta(e) - |z|)          (>= 0 exactly where the static trigger holds: -|e| Y)

Girard's internal variable eta >= 0 is driven by that slack, and the loop is sampled when the
sum would go negative:

    eta' = -lambda eta + s,           fire when eta + theta s < 0

`slack_budget`: the same with s = Theta - |z| (= -Y of (28)/(38)) itself, without the factor |e|.
That is not the slack of any Lyapunov decrease, so Girard's argument does not apply to it; it is
a budget that the time spent below the threshold fills and the time above it drains
(docs/compare.md says what carries over and what does not).

Both fire only where the static trigger would (while eta >= 0: s < 0 needs Y > 0), and a larger
theta brings them closer to it. At the sample rate the rule is checked at t_k with eta(t_k); then
eta is carried to t_k + h exactly for s held over the period (a zero-order hold), with |z| taken
after the check (0 if it fired, as z restarts at an event):

    eta(t_k + h) = exp(-lambda h) eta(t_k) + (1 - exp(-lambda h)) / lambda * s

and kept >= 0 (held over h it could go negative only if lambda theta < exp(lambda h) - 1).
eta(0) = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from etc_cosim.core.params import Gain, check, entries
from etc_cosim.core.plugins import FrontAxis, TriggerContext
from etc_cosim.core.triggers.paper import excess


@dataclass(frozen=True)
class DynamicParams:
    """The parameters of `dynamic` and of `slack_budget` (each reads its own table)."""

    rho_p: Gain = (0.1, 0.4)    # the paper's threshold it is built on
    rho_nu: Gain = (0.1, 0.4)
    lambda_: Gain = 1.0         # [1/s] (the scenario's key is `lambda`)
    theta: Gain = 10.0          # [s]

    def __post_init__(self) -> None:
        for name in ("rho_p", "rho_nu"):
            value = getattr(self, name)
            check(all(0 < v < 1 for v in entries(value)), name, value, "entries must be in (0, 1)")
        for name, value in (("lambda", self.lambda_), ("theta", self.theta)):
            check(all(v > 0 for v in entries(value)), name, value, "entries must be > 0")


class Dynamic:
    Params = DynamicParams
    # theta multiplies |e| (Theta - |z|), small where the loop has converged: from 0.1 s (events
    # delayed far) to 1e5 s (the static trigger, nearly); lambda over two decades around 1 /s
    front = (FrontAxis("lambda", (0.1, 1.0, 10.0)),
             FrontAxis("theta", (0.1, 1.0, 10.0, 100.0, 1e3, 1e4, 1e5)))

    @classmethod
    def build(cls, params: DynamicParams, ctx: TriggerContext) -> Dynamic:
        return cls(ctx.of_loop(params.rho_p, params.rho_nu), ctx.law.k_0,
                   ctx.pick(params.lambda_), ctx.pick(params.theta), ctx.period_s)

    def __init__(self, rho: float, k_0: float, lambda_: float, theta: float, period_s: float):
        if not (lambda_ > 0.0 and theta > 0.0 and period_s > 0.0):
            raise ValueError(f"lambda = {lambda_}, theta = {theta}, h = {period_s}: "
                             "must be > 0")
        self.rho, self.k_0, self.theta = rho, k_0, theta
        self.decay = math.exp(-lambda_ * period_s)            # exp(-lambda h)
        self.gain = -math.expm1(-lambda_ * period_s) / lambda_  # (1 - exp(-lambda h)) / lambda
        self.eta = 0.0

    def slack(self, e: float, z: float, part: float) -> float:
        """|e| (Theta - |z|), Theta - |z| computed as -Y of (28)/(38) with the operations of the
        static trigger, so that this one fires only where that one does, to the last bit."""
        return abs(e) * -excess(z, part, self.rho, self.k_0)

    def fire(self, e: float, y: float, z: float, part: float, force: bool) -> bool:
        s = self.slack(e, z, part)
        fired = force or self.eta + self.theta * s < 0.0
        if fired:
            s = self.slack(e, 0.0, part)            # z = 0 right after the event
        self.eta = max(0.0, self.decay * self.eta + self.gain * s)
        return fired


class SlackBudget(Dynamic):
    """`slack_budget`: eta driven by the threshold's slack Theta - |z| (= -Y), not the Lyapunov
    slack; the rule that was called `dynamic` before Girard's was."""

    # its own, not Dynamic's: theta multiplies Theta - |z| here, without the factor |e|
    front = (FrontAxis("lambda", (0.1, 1.0, 10.0)), FrontAxis("theta", (1.0, 10.0, 100.0)))

    def slack(self, e: float, z: float, part: float) -> float:
        return -excess(z, part, self.rho, self.k_0)
