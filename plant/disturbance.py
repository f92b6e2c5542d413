"""The lumped disturbance of eq. (4): w = -dC(x, nu) nu - dG(x) - J^T(x) f(t).

Section 4 takes dC = 0.2 C, dG = 0.2 G and an end-effector force
f(t) = [sin(0.5 t) cos(0.8 t), cos(0.8 t) cos(0.5 t)]^T [N]. The print loses operators, so the
products reading (default) and the differences reading are both offered.
"""

from __future__ import annotations

import math

from etc_cosim.core.arm import Mat, Vec, tmatvec


class Disturbance:
    def __init__(self, c_ratio: float, g_ratio: float, force: str, omega: tuple[float, ...],
                 gain: float):
        if force not in ("products", "differences", "none"):
            raise ValueError(f"disturbance.force: unknown form {force!r}")
        self.c_ratio, self.g_ratio = c_ratio, g_ratio
        self.force, self.omega, self.gain = force, omega, gain

    def f(self, t: float) -> tuple[float, float]:
        """The end-effector force f(t) [N]."""
        if self.force == "none":
            return (0.0, 0.0)
        wa, wb = self.omega
        sa, ca, cb = math.sin(wa * t), math.cos(wa * t), math.cos(wb * t)
        if self.force == "products":
            return (self.gain * sa * cb, self.gain * cb * ca)
        return (self.gain * (sa - cb), self.gain * (cb - ca))

    def w(self, t: float, Cqd: Vec, G: Vec, J: Mat) -> Vec:
        """w of (4), from this state's C(x, nu) nu, G(x) and J(x)."""
        JTf = tmatvec(J, self.f(t))
        cr, gr = self.c_ratio, self.g_ratio
        return tuple([-cr * c - gr * g - jf for c, g, jf in zip(Cqd, G, JTf, strict=True)])
