"""Periodic event-triggered control (PETC) as an etc-cosim trigger plugin.

Heemels, Donkers and Teel, "Periodic event-triggered control for linear systems", IEEE
Transactions on Automatic Control 58(4), 847-861, 2013: the event condition is checked only at
the instants of a slower periodic clock, every N samples, so that the inter-event time is at
least N h by construction, while the decision still depends on the state. Here the condition is
the paper's own threshold (28)/(38): at a check instant the loop fires when

    |z| >= rho (k_a |e|^a + k_b |e|^b + k_lin |e|) + k_0

and between check instants it never fires (unless forced: t = 0, ETC off, a re-sample).

Parameters, in the scenario's table [trigger.pet]:

    check_every   N, the checking period in samples (default 10)
    rho_p, rho_nu the thresholds of ETM-p and ETM-nu, a number or one per joint

Its front (`etc-cosim front`) is swept over N, the thresholds as the scenario sets them.
"""

from __future__ import annotations

from dataclasses import dataclass

from etc_cosim.core.params import Gain, check, entries
from etc_cosim.core.plugins import FrontAxis, TriggerContext


@dataclass(frozen=True)
class Params:
    check_every: int = 10
    rho_p: Gain = 0.1
    rho_nu: Gain = 0.1

    def __post_init__(self) -> None:
        check(self.check_every >= 1, "check_every", self.check_every, "must be >= 1")
        for name in ("rho_p", "rho_nu"):
            value = getattr(self, name)
            check(all(0 < v < 1 for v in entries(value)), name, value, "entries must be in (0, 1)")


class PeriodicEventTriggered:
    Params = Params
    front = (FrontAxis("check_every", (1, 2, 5, 10, 20, 50, 100)),)

    @classmethod
    def build(cls, params: Params, ctx: TriggerContext) -> PeriodicEventTriggered:
        return cls(params.check_every, ctx.of_loop(params.rho_p, params.rho_nu), ctx.law.k_0)

    def __init__(self, check_every: int, rho: float, k_0: float):
        self.n, self.rho, self.k_0 = check_every, rho, k_0
        self._k = 0                     # samples seen; a check instant when k % n == 0

    def fire(self, e: float, y: float, z: float, part: float, force: bool) -> bool:
        at_check = self._k % self.n == 0
        self._k += 1
        return force or (at_check and abs(z) - self.rho * part - self.k_0 >= 0.0)
