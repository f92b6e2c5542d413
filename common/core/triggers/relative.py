"""The classical relative-threshold rule of Tabuada (IEEE TAC 2007) on the loop's error:

    fire when |e(t) - e(t_k)| >= sigma |e(t)|

The measurement error is that of the sampled signal itself, e(t) - e(t_k), as in Tabuada's rule
on the state. (The paper's (28) is already a relative rule on the law's output phi(e) with a
floor k_0; this one has no floor, so at e = 0 it fires at every sample: the sample period is its
only bound on the inter-event time.)
"""

from __future__ import annotations

from dataclasses import dataclass

from etc_cosim.core.params import Gain, check, entries
from etc_cosim.core.plugins import FrontAxis, TriggerContext


@dataclass(frozen=True)
class RelativeParams:
    sigma: Gain = 0.5           # in (0, 1), a number for every joint or one per joint

    def __post_init__(self) -> None:
        check(all(0 < v < 1 for v in entries(self.sigma)), "sigma", self.sigma,
              "entries must be in (0, 1)")


class Relative:
    Params = RelativeParams
    front = (FrontAxis("sigma", (0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9)),)

    @classmethod
    def build(cls, params: RelativeParams, ctx: TriggerContext) -> Relative:
        return cls(ctx.pick(params.sigma))

    def __init__(self, sigma: float):
        if not 0.0 < sigma < 1.0:
            raise ValueError(f"sigma = {sigma}: must be in (0, 1)")
        self.sigma = sigma
        self._e_k = 0.0

    def fire(self, e: float, y: float, z: float, part: float, force: bool) -> bool:
        if force or abs(e - self._e_k) >= self.sigma * abs(e):
            self._e_k = e
            return True
        return False
