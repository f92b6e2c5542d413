"""The true arm, nominal model plus disturbance, and its fixed-step integrator.

    nu' = M^-1(x) [tau - C(x, nu) nu - G(x) + w]          (3)

States q [rad], qd [rad/s]; input tau [N m], held constant over each sample period (zero-order
hold, as a real actuator between two servo updates); output qdd [rad/s^2], what an
accelerometer at the joints would read.
"""

from __future__ import annotations

from etc_cosim.core.arm import ArmModel, Vec
from etc_cosim.plant.disturbance import Disturbance


class TrueArm:
    def __init__(self, model: ArmModel, disturbance: Disturbance | None):
        self.model = model
        self.disturbance = disturbance
        # The accelerometer's reading at a sample and the first RK4 stage after it share t, q
        # and qd (the same objects): the terms that do not depend on tau are kept for that one.
        self._last: tuple[float, Vec, Vec, Vec, Vec, Vec] | None = None

    def accel(self, t: float, q: Vec, qd: Vec, tau: Vec) -> tuple[Vec, Vec]:
        """Return (q'', w) at this state under torque tau."""
        last = self._last
        if last is not None and last[0] == t and last[1] is q and last[2] is qd:
            Cqd, G, w = last[3], last[4], last[5]
        else:
            model, dist = self.model, self.disturbance
            if dist is None:
                Cqd, G = model.bias(q, qd)
                w = (0.0,) * len(q)
            else:
                Cqd, G, JtW = model.loads(q, qd, dist.wrench(t), dist.local)
                w = dist.w(Cqd, G, JtW)
            self._last = (t, q, qd, Cqd, G, w)
        rhs = tuple([ta - c - g + wi for ta, c, g, wi in zip(tau, Cqd, G, w, strict=True)])
        return self.model.solve(q, rhs), w  # (3)

    def step(self, t: float, q: Vec, qd: Vec, tau: Vec, h: float, substeps: int) -> tuple[Vec, Vec]:
        """Classical RK4 over [t, t + h] in `substeps` equal steps, tau held."""
        dt = h / substeps
        for i in range(substeps):
            ti = t + i * dt
            a1, _ = self.accel(ti, q, qd, tau)
            q2 = _axpy(q, 0.5 * dt, qd)
            v2 = _axpy(qd, 0.5 * dt, a1)
            a2, _ = self.accel(ti + 0.5 * dt, q2, v2, tau)
            q3 = _axpy(q, 0.5 * dt, v2)
            v3 = _axpy(qd, 0.5 * dt, a2)
            a3, _ = self.accel(ti + 0.5 * dt, q3, v3, tau)
            q4 = _axpy(q, dt, v3)
            v4 = _axpy(qd, dt, a3)
            a4, _ = self.accel(ti + dt, q4, v4, tau)
            s = dt / 6.0
            q = tuple([x + s * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
                       for x, k1, k2, k3, k4 in zip(q, qd, v2, v3, v4, strict=True)])
            qd = tuple([x + s * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
                        for x, k1, k2, k3, k4 in zip(qd, a1, a2, a3, a4, strict=True)])
        return q, qd


def _axpy(y: Vec, a: float, x: Vec) -> Vec:
    return tuple([yi + a * xi for yi, xi in zip(y, x, strict=True)])
