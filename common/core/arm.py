"""Nominal rigid-body models of a planar arm: M(q), C(q, q'), G(q) and J(q) of eq. (1).

Two models share one interface: the closed-form two-link arm of the paper's Section 4 (fast,
plain floats) and a general planar n-link chain (numpy). Vectors are tuples of floats so that
the two-link hot path never touches numpy.

States   q [rad], qd = q' [rad/s]            (n joints, relative angles, planar, revolute)
Outputs  M [kg m^2], C qd and G [N m], J [m] (2 x n, end-effector position Jacobian)
Params   m_i [kg], l_i [m], r_i [m] (joint to centre of mass), I_i [kg m^2] (about the
         centre of mass), g [m/s^2]; gravity acts along -y, q = 0 points along +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

Vec = tuple[float, ...]
Mat = tuple[Vec, ...]


@dataclass(frozen=True)
class LinkParams:
    """Inertial parameters of the links, one entry per link."""

    m: Vec
    l: Vec
    r: Vec
    I: Vec
    g: float


class ArmModel(Protocol):
    n: int

    def terms(self, q: Vec, qd: Vec) -> tuple[Mat, Vec, Vec]:
        """Return (M(q), C(q, qd) qd, G(q))."""
        ...

    def coriolis(self, q: Vec, qd: Vec) -> Mat:
        """Return the matrix C(q, qd)."""
        ...

    def jacobian(self, q: Vec) -> Mat:
        """Return the 2 x n end-effector Jacobian J(q)."""
        ...

    def tip(self, q: Vec) -> tuple[float, float]:
        """Return the end-effector position."""
        ...

    def potential(self, q: Vec) -> float:
        """Return the potential energy P(q), with G = dP/dq."""
        ...


class TwoLinkArm:
    """The two-link planar arm of Section 4, in closed form."""

    n = 2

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

    def coriolis(self, q: Vec, qd: Vec) -> Mat:
        qd1, qd2 = qd
        h = self._b * math.sin(q[1])
        return ((-h * qd2, -h * (qd1 + qd2)), (h * qd1, 0.0))

    def jacobian(self, q: Vec) -> Mat:
        l1, l2 = self.p.l
        q1, q2 = q
        s1, c1 = math.sin(q1), math.cos(q1)
        s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
        return ((-(l1 * s1 + l2 * s12), -l2 * s12), (l1 * c1 + l2 * c12, l2 * c12))

    def tip(self, q: Vec) -> tuple[float, float]:
        l1, l2 = self.p.l
        q1, q2 = q
        return (l1 * math.cos(q1) + l2 * math.cos(q1 + q2),
                l1 * math.sin(q1) + l2 * math.sin(q1 + q2))

    def potential(self, q: Vec) -> float:
        q1, q2 = q
        return self._g1 * math.sin(q1) + self._g2 * math.sin(q1 + q2)


class PlanarChain:
    """A planar chain of n revolute links; M from the link Jacobians, C from Christoffel symbols."""

    def __init__(self, p: LinkParams):
        self.p = p
        self.n = len(p.m)
        self._m = np.asarray(p.m, dtype=float)
        self._l = np.asarray(p.l, dtype=float)
        self._r = np.asarray(p.r, dtype=float)
        self._I = np.asarray(p.I, dtype=float)
        # Jw_i^T Jw_i: link i turns with every joint up to and including i.
        self._rot = sum(self._I[i] * np.outer(self._upto(i), self._upto(i)) for i in range(self.n))

    def _upto(self, i: int) -> np.ndarray:
        return (np.arange(self.n) <= i).astype(float)

    def _com_jacobians(self, q: Vec) -> tuple[np.ndarray, np.ndarray]:
        """Centre-of-mass Jacobians Jv[i] (2 x n) and their derivatives dJv[i, j] = dJv_i/dq_j."""
        n = self.n
        th = np.cumsum(q)
        u = np.stack([np.cos(th), np.sin(th)])         # unit vector of link j
        up = np.stack([-np.sin(th), np.cos(th)])       # its derivative in theta_j
        Jv = np.zeros((n, 2, n))
        dJv = np.zeros((n, n, 2, n))
        for i in range(n):
            lever = np.where(np.arange(n) < i, self._l, 0.0)
            lever[i] = self._r[i]
            for k in range(i + 1):
                # dCOM_i/dq_k = sum_{j=k..i} lever_j u'(theta_j)
                Jv[i, :, k] = up[:, k:i + 1] @ lever[k:i + 1]
                for j in range(i + 1):
                    # d/dq_j of u'(theta_s) is -u(theta_s) for every s >= j
                    s0 = max(k, j)
                    dJv[i, j, :, k] = -(u[:, s0:i + 1] @ lever[s0:i + 1])
        return Jv, dJv

    def _mass_and_derivative(self, q: Vec) -> tuple[np.ndarray, np.ndarray]:
        Jv, dJv = self._com_jacobians(q)
        M = self._rot + np.einsum("i,iak,ial->kl", self._m, Jv, Jv)
        dJ = np.einsum("i,ijak,ial->jkl", self._m, dJv, Jv)
        dM = dJ + np.transpose(dJ, (0, 2, 1))  # dM[j] = dM/dq_j
        return M, dM

    def _coriolis(self, q: Vec, qd: Vec) -> np.ndarray:
        _, dM = self._mass_and_derivative(q)
        v = np.asarray(qd, dtype=float)
        # C_kj = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) qd_i
        a = np.einsum("ikj,i->kj", dM, v)
        b = np.einsum("jki,i->kj", dM, v)
        c = np.einsum("kij,i->kj", dM, v)
        return 0.5 * (a + b - c)

    def _gravity(self, q: Vec) -> np.ndarray:
        Jv, _ = self._com_jacobians(q)
        return self.p.g * np.einsum("i,ik->k", self._m, Jv[:, 1, :])

    def terms(self, q: Vec, qd: Vec) -> tuple[Mat, Vec, Vec]:
        M, _ = self._mass_and_derivative(q)
        Cqd = self._coriolis(q, qd) @ np.asarray(qd, dtype=float)
        return _mat(M), tuple(Cqd.tolist()), tuple(self._gravity(q).tolist())

    def coriolis(self, q: Vec, qd: Vec) -> Mat:
        return _mat(self._coriolis(q, qd))

    def jacobian(self, q: Vec) -> Mat:
        th = np.cumsum(q)
        # column k: sum_{j >= k} l_j u'(theta_j)
        sx = np.cumsum((-self._l * np.sin(th))[::-1])[::-1]
        sy = np.cumsum((self._l * np.cos(th))[::-1])[::-1]
        return (tuple(sx.tolist()), tuple(sy.tolist()))

    def tip(self, q: Vec) -> tuple[float, float]:
        th = np.cumsum(q)
        return float(self._l @ np.cos(th)), float(self._l @ np.sin(th))

    def joints(self, q: Vec) -> list[tuple[float, float]]:
        """Positions of the base, every joint and the tip."""
        th = np.cumsum(q)
        xs = np.concatenate([[0.0], np.cumsum(self._l * np.cos(th))])
        ys = np.concatenate([[0.0], np.cumsum(self._l * np.sin(th))])
        return list(zip(xs.tolist(), ys.tolist(), strict=True))

    def potential(self, q: Vec) -> float:
        th = np.cumsum(q)
        base = np.concatenate([[0.0], np.cumsum(self._l * np.sin(th))[:-1]])
        return float(self.p.g * self._m @ (base + self._r * np.sin(th)))


def _mat(a: np.ndarray) -> Mat:
    return tuple(tuple(row) for row in a.tolist())


def make_arm(kind: str, p: LinkParams) -> ArmModel:
    """The model named by the scenario's `arm.model`."""
    if kind == "two_link":
        return TwoLinkArm(p)
    if kind == "chain":
        return PlanarChain(p)
    raise ValueError(f"arm.model: unknown model {kind!r} (expected 'two_link' or 'chain')")


def matvec(A: Mat, x: Vec) -> Vec:
    """A x."""
    if len(x) == 2 and len(A) == 2:
        (a, b), (c, d) = A
        return (a * x[0] + b * x[1], c * x[0] + d * x[1])
    return tuple(sum(a * b for a, b in zip(row, x, strict=True)) for row in A)


def tmatvec(A: Mat, x: Vec) -> Vec:
    """A^T x."""
    if len(A) == 2 and len(x) == 2:
        r0, r1 = A
        x0, x1 = x
        return tuple([a * x0 + b * x1 for a, b in zip(r0, r1, strict=True)])
    return tuple(sum(A[i][j] * x[i] for i in range(len(A))) for j in range(len(A[0])))


def solve(A: Mat, b: Vec) -> Vec:
    """A^-1 b, explicit for 2 x 2 (the hot path), LU otherwise."""
    if len(b) == 2:
        (a11, a12), (a21, a22) = A
        det = a11 * a22 - a12 * a21
        return ((a22 * b[0] - a12 * b[1]) / det, (a11 * b[1] - a21 * b[0]) / det)
    return tuple(np.linalg.solve(np.asarray(A), np.asarray(b)).tolist())
