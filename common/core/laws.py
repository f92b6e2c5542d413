"""The fixed-time feedback laws and their event triggers, one joint at a time.

phi(e) = -sign(e) (k1 |e|^(2-m/n) + k2 |e|^(m/n) + k3 |e| + k4) is the position law inside
alpha_nu (26) with gains k1..k4 and the velocity law inside tau (36) with gains k5..k8; the
trigger functions (28) and (38) share its shape too. The sensor and the controller both call
these, so a trigger and the law it guards can never disagree.

The linear ablation (`LawGains.linear`) is the same shape with only the linear term:
phi(e) = -k e, so it runs through the very same functions, servo and triggers.

The paper's gains are diagonal matrices (one value per joint), and so are rho_p and rho_nu:
`JointLaws` holds one joint's share of them, and a run has one per joint.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LawGains:
    """k_a |e|^a + k_b |e|^b + k_lin |e| + k_0, with a = 2 - m/n and b = m/n."""

    k_a: float
    k_b: float
    k_lin: float
    k_0: float
    a: float
    b: float

    @classmethod
    def from_paper(cls, k: tuple[float, float, float, float], m: int, n: int) -> LawGains:
        return cls(k[0], k[1], k[2], k[3], 2.0 - m / n, m / n)

    @classmethod
    def linear(cls, k: float) -> LawGains:
        """phi(e) = -k e: the fixed-time law without its power terms and its floor k_0."""
        return cls(0.0, 0.0, k, 0.0, 1.0, 1.0)


@dataclass(frozen=True)
class JointLaws:
    """One joint's laws and triggers: phi_p (k1..k4), phi_nu (k5..k8), rho_p of (28), rho_nu
    of (38)."""

    p: LawGains
    nu: LawGains
    rho_p: float
    rho_nu: float


def sig(a: float, v: float) -> float:
    """sig^a(v) = sign(v) |v|^a."""
    if v > 0.0:
        return v ** a
    if v < 0.0:
        return -((-v) ** a)
    return 0.0


def sig2(v: float, a: float, b: float) -> tuple[float, float]:
    """(sig^a(v), sig^b(v)) at once: |v| is taken once (the observer's N needs both)."""
    s = abs(v)
    if v < 0.0:
        return -(s ** a), -(s ** b)
    return s ** a, s ** b


def phi(e: float, g: LawGains) -> float:
    """The law of (26) and (36): phi(e) = -sign(e) (k_a |e|^a + k_b |e|^b + k_lin |e| + k_0)."""
    if e == 0.0:
        return 0.0
    s = abs(e)
    mag = g.k_a * s ** g.a + g.k_b * s ** g.b + g.k_lin * s + g.k_0
    return -mag if e > 0.0 else mag


def trigger(z: float, e: float, rho: float, g: LawGains) -> float:
    """Y of (28) and (38): |z| - rho (k_a |e|^a + k_b |e|^b + k_lin |e|) - k_0; fire when >= 0."""
    s = abs(e)
    return abs(z) - rho * (g.k_a * s ** g.a + g.k_b * s ** g.b + g.k_lin * s) - g.k_0


def phi_and_part(e: float, g: LawGains) -> tuple[float, float]:
    """phi(e) and the state part of its triggers' threshold, k_a |e|^a + k_b |e|^b + k_lin |e|,
    sharing one evaluation of the powers. phi equals `phi(e, g)` operation for operation."""
    s = abs(e)
    part = g.k_a * s ** g.a + g.k_b * s ** g.b + g.k_lin * s
    return (0.0 if e == 0.0 else (-(part + g.k_0) if e > 0.0 else part + g.k_0)), part


def phi_and_trigger(e: float, held: float, rho: float, g: LawGains) -> tuple[float, float]:
    """phi(e) and the trigger Y for z = phi(e) - held (27), sharing one evaluation of the powers.

    Equal, operation for operation, to `phi(e, g)` and `trigger(phi(e, g) - held, e, rho, g)`."""
    p, part = phi_and_part(e, g)
    return p, abs(p - held) - rho * part - g.k_0
