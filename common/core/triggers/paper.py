"""The paper's static triggers (28)/(38), fired by (29)/(39):

    Y = |z| - rho (k_a |e|^a + k_b |e|^b + k_lin |e|) - k_0,    fire when Y >= 0

rho is rho_p or rho_nu of the joint, k_0 the law's own (k4 or k8): a relative threshold on the
law's output with an absolute floor k_0.
"""

from __future__ import annotations

from dataclasses import dataclass

from etc_cosim.core.params import Gain, check, entries
from etc_cosim.core.plugins import FrontAxis, TriggerContext


@dataclass(frozen=True)
class PaperParams:
    """rho_p of (28) and rho_nu of (38): a number for every joint, or one per joint."""

    rho_p: Gain = (0.1, 0.4)
    rho_nu: Gain = (0.1, 0.4)

    def __post_init__(self) -> None:
        for name in ("rho_p", "rho_nu"):
            value = getattr(self, name)
            check(all(0 < v < 1 for v in entries(value)), name, value, "entries must be in (0, 1)")


def excess(z: float, part: float, rho: float, k_0: float) -> float:
    """Y of (28) and (38): |z| - rho part - k_0, part = k_a |e|^a + k_b |e|^b + k_lin |e|."""
    return abs(z) - rho * part - k_0


class Paper:
    Params = PaperParams
    # rho_p and rho_nu together, each entry x s: s = 1 is the scenario's (the paper's) rho
    front = (FrontAxis("rho_scale", (0.05, 0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 2.4),
                       ("rho_p", "rho_nu"), scale=True),)

    def __init__(self, rho: float, k_0: float):
        self.rho, self.k_0 = rho, k_0

    @classmethod
    def build(cls, params: PaperParams, ctx: TriggerContext) -> Paper:
        return cls(ctx.of_loop(params.rho_p, params.rho_nu), ctx.law.k_0)

    def fire(self, e: float, y: float, z: float, part: float, force: bool) -> bool:
        return force or excess(z, part, self.rho, self.k_0) >= 0.0   # (29), (39)
