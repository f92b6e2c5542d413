"""Send-on-delta (a deadband on the measured value), the rule most deployed systems use:

    fire when |y(t) - y(t_k)| >= delta

y is what the loop measures, q for ETM-p (delta in rad) and q' for ETM-nu (delta in rad/s).
It knows nothing of the reference: a joint that tracks a moving x_d perfectly still fires about
every delta / |q'| seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

from etc_cosim.core.params import Gain, check, entries
from etc_cosim.core.plugins import FrontAxis, TriggerContext


@dataclass(frozen=True)
class DeadbandParams:
    delta_p: Gain = 0.01        # on q [rad]
    delta_nu: Gain = 0.1        # on q' [rad/s]

    def __post_init__(self) -> None:
        for name in ("delta_p", "delta_nu"):
            value = getattr(self, name)
            check(all(v > 0 for v in entries(value)), name, value, "entries must be > 0")


class Deadband:
    Params = DeadbandParams
    # delta_p and delta_nu together, each x s: their ratio stays the scenario's
    front = (FrontAxis("delta_scale", (0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0),
                       ("delta_p", "delta_nu"), scale=True),)

    @classmethod
    def build(cls, params: DeadbandParams, ctx: TriggerContext) -> Deadband:
        return cls(ctx.of_loop(params.delta_p, params.delta_nu))

    def __init__(self, delta: float):
        if not delta > 0.0:
            raise ValueError(f"delta = {delta}: must be > 0")
        self.delta = delta
        self._y_k = 0.0

    def fire(self, e: float, y: float, z: float, part: float, force: bool) -> bool:
        if force or abs(y - self._y_k) >= self.delta:
            self._y_k = y
            return True
        return False
