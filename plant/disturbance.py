"""The lumped disturbance of eq. (4): w = -dC(x, nu) nu - dG(x) - J^T(x) f(t).

Section 4 takes dC = 0.2 C, dG = 0.2 G and an end-effector force
f(t) = [sin(0.5 t) cos(0.8 t), cos(0.8 t) cos(0.5 t)]^T [N]. The print loses operators, so the
products reading (default) and the differences reading are both offered. Each wave may be shifted
by a phase (zero in the paper), for studies over disturbances.

In 3-D the two components f1(t), f2(t) act at the arm's tool frame along two configurable
directions, and optionally as torques: the wrench W(t) = f1 (a1; b1) + f2 (a2; b2), and J^T f of
(4) becomes J^T W with J the tool frame's 6 x n Jacobian. With a1 = x, a2 = y and no torque, on
the paper's planar arm, it is the paper's (4).
"""

from __future__ import annotations

import math

from etc_cosim.core.arm import Vec

Axes = tuple[tuple[float, ...], ...]
PLANE = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
NO_TORQUE = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


class Disturbance:
    def __init__(self, c_ratio: float, g_ratio: float, force: str, omega: tuple[float, ...],
                 gain: float, force_axes: Axes = PLANE, torque_axes: Axes = NO_TORQUE,
                 local: bool = False, phase: tuple[float, ...] = (0.0, 0.0)):
        if force not in ("products", "differences", "none"):
            raise ValueError(f"disturbance.force: unknown form {force!r}")
        self.c_ratio, self.g_ratio = c_ratio, g_ratio
        self.force, self.omega, self.gain, self.phase = force, omega, gain, phase
        # one 6-vector per component of f(t): (force; torque)
        self._a1 = (*force_axes[0], *torque_axes[0])
        self._a2 = (*force_axes[1], *torque_axes[1])
        self.local = local   # the wrench in the tool frame's axes, not world-aligned ones
        self._last: tuple[float, Vec] | None = None   # RK4's middle stages share their t

    def f(self, t: float) -> tuple[float, float]:
        """The paper's two force components f1(t), f2(t) [N]."""
        if self.force == "none":
            return (0.0, 0.0)
        (wa, wb), (pa, pb) = self.omega, self.phase
        sa, ca, cb = math.sin(wa * t + pa), math.cos(wa * t + pa), math.cos(wb * t + pb)
        if self.force == "products":
            return (self.gain * sa * cb, self.gain * cb * ca)
        return (self.gain * (sa - cb), self.gain * (cb - ca))

    def wrench(self, t: float) -> Vec:
        """W(t) at the tool frame: (f_x, f_y, f_z, t_x, t_y, t_z)."""
        if self._last is not None and self._last[0] == t:
            return self._last[1]
        f1, f2 = self.f(t)
        a, b = self._a1, self._a2
        W = (f1 * a[0] + f2 * b[0], f1 * a[1] + f2 * b[1], f1 * a[2] + f2 * b[2],
             f1 * a[3] + f2 * b[3], f1 * a[4] + f2 * b[4], f1 * a[5] + f2 * b[5])
        self._last = (t, W)
        return W

    def w(self, Cqd: Vec, G: Vec, JTf: Vec) -> Vec:
        """w of (4), from this state's C(x, nu) nu, G(x) and J^T(x) W(t)."""
        cr, gr = self.c_ratio, self.g_ratio
        return tuple([-cr * c - gr * g - jf for c, g, jf in zip(Cqd, G, JTf, strict=True)])
