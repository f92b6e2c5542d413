"""A dynamic trigger on the paper's threshold (Girard, IEEE TAC 2015): an internal variable
eta >= 0 with

    eta' = -lambda eta + (Theta(e) - |z|),     fire when eta + theta (Theta(e) - |z|) < 0

Theta(e) = rho (k_a |e|^a + k_b |e|^b + k_lin |e|) + k_0 is the paper's threshold, so
Theta - |z| = -Y of (28)/(38). While eta >= 0 it can fire only where the static trigger would
(Y > 0): eta is a budget that the time spent below the threshold fills and the time above it
drains, and a larger theta brings it closer to the static trigger.

At the sample rate: the rule is checked at t_k with eta(t_k); then eta is carried to t_k + h
exactly for the input held over the period (a zero-order hold), with |z| taken after the check
(0 if it fired, as z restarts at an event):

    eta(t_k + h) = exp(-lambda h) eta(t_k) + (1 - exp(-lambda h)) / lambda (Theta - |z|)

and kept >= 0. In continuous time eta never goes negative; held over h it could only if
lambda theta < exp(lambda h) - 1 (theta below about h), and the clamp keeps the guarantee then.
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
    front = (FrontAxis("lambda", (0.1, 1.0, 10.0)), FrontAxis("theta", (1.0, 10.0, 100.0)))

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

    def fire(self, e: float, y: float, z: float, part: float, force: bool) -> bool:
        # Theta - |z| is -Y of (28)/(38), computed as the static trigger computes Y, so this one
        # fires only where that one does (while eta >= 0), to the last bit
        margin = -excess(z, part, self.rho, self.k_0)
        fired = force or self.eta + self.theta * margin < 0.0
        if fired:
            margin = -excess(0.0, part, self.rho, self.k_0)   # z = 0 right after the event
        self.eta = max(0.0, self.decay * self.eta + self.gain * margin)
        return fired
