"""Nominal rigid-body models: M(q), C(q, q'), G(q) and J(q) of eq. (1), and the interface.

The closed-form two-link arm of the paper's Section 4 lives here (plain floats: it is the fast
reference). Every other arm, the planar chain included, is a Pinocchio model
(`etc_cosim.core.pinocchio_arm`, behind the `robots` extra). Vectors are tuples of floats so
that the two-link hot path never touches numpy.

States   q [rad], qd = q' [rad/s]            (n joints, relative angles, planar, revolute)
Outputs  M [kg m^2], C qd and G [N m], J (6 x n, the tool frame's Jacobian)
Params   m_i [kg], l_i [m], r_i [m] (joint to centre of mass), I_i [kg m^2] (about the
         centre of mass), g [m/s^2]; gravity acts along -y, q = 0 points along +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

Vec = tuple[float, ...]
Mat = tuple[Vec, ...]


@dataclass(frozen=True)
class JointLimits:
    """A model's own limits per controlled joint (a URDF's <limit>); None where it gives none."""

    effort: tuple[float | None, ...]      # N m (N for a prismatic joint)
    velocity: tuple[float | None, ...]    # rad/s
    lower: tuple[float | None, ...]       # rad
    upper: tuple[float | None, ...]


@dataclass(frozen=True)
class LinkParams:
    """Inertial parameters of the links, one entry per link."""

    m: Vec
    l: Vec
    r: Vec
    I: Vec
    g: float


class ArmModel(Protocol):
    """What the plant, the servo, the observer and the disturbance need of an arm.

    Vectors are tuples of floats, one entry per controlled joint. The tool frame is where the
    disturbance force of (4) acts; a wrench is (f_x, f_y, f_z, t_x, t_y, t_z) at its origin, in
    world-aligned axes or (`local`) in the tool frame's own axes.
    """

    n: int
    joint_names: tuple[str, ...]

    def terms(self, q: Vec, qd: Vec) -> tuple[Mat, Vec, Vec]:
        """Return (M(q), C(q, qd) qd, G(q))."""
        ...

    def bias(self, q: Vec, qd: Vec) -> tuple[Vec, Vec]:
        """Return (C(q, qd) qd, G(q))."""
        ...

    def loads(self, q: Vec, qd: Vec, wrench: Vec, local: bool) -> tuple[Vec, Vec, Vec]:
        """Return (C(q, qd) qd, G(q), J(q)^T wrench): `bias` and `tool_torques` at once."""
        ...

    def solve(self, q: Vec, b: Vec) -> Vec:
        """Return M(q)^-1 b."""
        ...

    def inverse(self, q: Vec, qd: Vec, a: Vec) -> Vec:
        """Return M(q) a + C(q, qd) qd + G(q) (inverse dynamics)."""
        ...

    def coriolis(self, q: Vec, qd: Vec) -> Mat:
        """Return the matrix C(q, qd)."""
        ...

    def jacobian(self, q: Vec) -> Mat:
        """Return the 6 x n Jacobian of the tool frame (linear rows, then angular), world axes."""
        ...

    def tool_torques(self, q: Vec, wrench: Vec, local: bool) -> Vec:
        """Return J(q)^T wrench: the joint torques of a wrench at the tool frame."""
        ...

    def tip(self, q: Vec) -> tuple[float, float, float]:
        """Return the position of the tool frame."""
        ...

    def potential(self, q: Vec) -> float:
        """Return the potential energy P(q), with G = dP/dq."""
        ...


class TwoLinkArm:
    """The two-link planar arm of Section 4, in closed form (the x-y plane, gravity along -y).

    The tool frame is the tip of link 2, its x axis along the link."""

    n = 2
    joint_names: tuple[str, ...] = ("joint1", "joint2")
    tool_frame = "tip"

    def __init__(self, p: LinkParams):
        if len(p.m) != 2:
            raise ValueError(f"TwoLinkArm needs 2 links, got {len(p.m)}")
        self.p = p
        m1, m2 = p.m
        l1, _ = p.l
        r1, r2 = p.r
        I1, I2 = p.I
        self._a = m1 * r1 * r1 + m2 * (l1 * l1 + r2 * r2) + I1 + I2
        self._b = m2 * l1 * r2
        self._d = m2 * r2 * r2 + I2
        self._g1 = (m1 * r1 + m2 * l1) * p.g  # m1 r1, not the printed m1 r2: G = dP/dq
        self._g2 = m2 * r2 * p.g

    def terms(self, q: Vec, qd: Vec) -> tuple[Mat, Vec, Vec]:
        q1, q2 = q
        qd1, qd2 = qd
        c2 = math.cos(q2)
        h = self._b * math.sin(q2)
        m12 = self._d + self._b * c2
        M = ((self._a + 2.0 * self._b * c2, m12), (m12, self._d))
        Cqd = (-h * (2.0 * qd1 * qd2 + qd2 * qd2), h * qd1 * qd1)
        g12 = self._g2 * math.cos(q1 + q2)
        G = (self._g1 * math.cos(q1) + g12, g12)
        return M, Cqd, G

    def bias(self, q: Vec, qd: Vec) -> tuple[Vec, Vec]:
        q1, q2 = q
        qd1, qd2 = qd
        h = self._b * math.sin(q2)
        g12 = self._g2 * math.cos(q1 + q2)
        return (-h * (2.0 * qd1 * qd2 + qd2 * qd2), h * qd1 * qd1), (self._g1 * math.cos(q1) + g12,
                                                                     g12)

    def loads(self, q: Vec, qd: Vec, wrench: Vec, local: bool) -> tuple[Vec, Vec, Vec]:
        Cqd, G = self.bias(q, qd)
        return Cqd, G, self.tool_torques(q, wrench, local)

    def solve(self, q: Vec, b: Vec) -> Vec:
        c2 = math.cos(q[1])
        m12 = self._d + self._b * c2
        m11 = self._a + 2.0 * self._b * c2
        det = m11 * self._d - m12 * m12
        return ((self._d * b[0] - m12 * b[1]) / det, (m11 * b[1] - m12 * b[0]) / det)

    def inverse(self, q: Vec, qd: Vec, a: Vec) -> Vec:
        M, Cqd, G = self.terms(q, qd)
        (m11, m12), (m21, m22) = M
        return (m11 * a[0] + m12 * a[1] + Cqd[0] + G[0], m21 * a[0] + m22 * a[1] + Cqd[1] + G[1])

    def coriolis(self, q: Vec, qd: Vec) -> Mat:
        qd1, qd2 = qd
        h = self._b * math.sin(q[1])
        return ((-h * qd2, -h * (qd1 + qd2)), (h * qd1, 0.0))

    def jacobian(self, q: Vec) -> Mat:
        (jx1, jx2), (jy1, jy2) = self._position_jacobian(q)
        return ((jx1, jx2), (jy1, jy2), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (1.0, 1.0))

    def _position_jacobian(self, q: Vec) -> Mat:
        l1, l2 = self.p.l
        q1, q2 = q
        s1, c1 = math.sin(q1), math.cos(q1)
        s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
        return ((-(l1 * s1 + l2 * s12), -l2 * s12), (l1 * c1 + l2 * c12, l2 * c12))

    def tool_torques(self, q: Vec, wrench: Vec, local: bool) -> Vec:
        fx, fy, _, _, _, tz = wrench
        if local:   # the tool frame turns with q1 + q2 about z
            c, s = math.cos(q[0] + q[1]), math.sin(q[0] + q[1])
            fx, fy = c * fx - s * fy, s * fx + c * fy
        (a, b), (c_, d) = self._position_jacobian(q)
        return (a * fx + c_ * fy + tz, b * fx + d * fy + tz)   # J^T f of (4), plus the torque

    def tip(self, q: Vec) -> tuple[float, float, float]:
        x, y = planar_points(self.p.l, q)[-1]
        return x, y, 0.0

    def potential(self, q: Vec) -> float:
        q1, q2 = q
        return self._g1 * math.sin(q1) + self._g2 * math.sin(q1 + q2)


def planar_points(l: Vec, q: Vec) -> list[tuple[float, float]]:
    """Positions of the base, every joint and the tip of a planar chain (for drawing)."""
    x = y = th = 0.0
    out = [(0.0, 0.0)]
    for li, qi in zip(l, q, strict=True):
        th += qi
        x += li * math.cos(th)
        y += li * math.sin(th)
        out.append((x, y))
    return out
