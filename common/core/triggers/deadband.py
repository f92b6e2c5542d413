"""Send-on-delta (a deadband on the measured value), the rule most deployed systems use:

    fire when |y(t) - y(t_k)| >= delta

y is what the loop measures, q for ETM-p (delta in rad) and q' for ETM-nu (delta in rad/s).
It knows nothing of the reference: a joint that tracks a moving x_d perfectly still fires about
every delta / |q'| seconds.
"""

from __future__ import annotations


class Deadband:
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
