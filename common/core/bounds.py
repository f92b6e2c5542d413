"""The paper's guarantees as numbers: its fixed-time settling bounds and its inter-event bound.

Equation numbers are the paper's, counted in the published text: Lemma 1's T_e is (9) (restated
for the observer as (21)), Lemma 2's settling time (11), the position loop's Lyapunov inequality
(33), the velocity loop's (44), Theorem 2's combined inequality with alpha3 and beta3 (47) and
the total bound T_s on the display after it (48), and the Zeno argument (49)-(55).

Notation: m/n is the exponent ratio of the laws (9/13) and N the number of joints; the paper
writes n for both, and its N^((m-n)/(2n)) comes from Lemma 3 over the N joints.
"""

from __future__ import annotations

import math

import numpy as np

from etc_cosim.core.laws import LawGains


def lemma2_time(alpha: float, beta: float, p: float, q: float) -> float:
    """Lemma 2 (11): V' <= -alpha V^p - beta V^q with 0 < p < 1 < q settles within
    1 / (alpha (1 - p)) + 1 / (beta (q - 1))."""
    if not (0.0 < p < 1.0 < q):
        raise ValueError(f"Lemma 2 needs 0 < p < 1 < q, got p = {p}, q = {q}")
    return 1.0 / (alpha * (1.0 - p)) + 1.0 / (beta * (q - 1.0))


def observer_time_coefficient(gamma: float) -> float:
    """c of Lemma 1 (9)/(21), T_e = c / k_nu, with nu1 = (d0 + ks0) / d0, nu2 = (dinf + ksinf) /
    dinf, ks0 = -1, ksinf = 1 and the degrees d0 = max((2 - gamma) / (1 - gamma),
    1 / (1 - gamma)), dinf = max((2 - gamma) / (1 - gamma), (3 - 2 gamma) / (1 - gamma)).
    T_e = 2 / (k_nu (1 - nu1)) + 2 / (k_nu (nu2 - 1)); c = 14 at gamma = 0.5."""
    d0 = max((2 - gamma) / (1 - gamma), 1 / (1 - gamma))
    dinf = max((2 - gamma) / (1 - gamma), (3 - 2 * gamma) / (1 - gamma))
    nu1, nu2 = (d0 - 1) / d0, (dinf + 1) / dinf
    return 2 / (1 - nu1) + 2 / (nu2 - 1)


def exponents(m: int, n: int) -> tuple[float, float]:
    """(p, q) of (33), (44) and (47): p = (n + m) / (2n) < 1 < q = (3n - m) / (2n)."""
    return (n + m) / (2 * n), (3 * n - m) / (2 * n)


def loop_coefficients(rho: tuple[float, ...], k_a: tuple[float, ...], k_b: tuple[float, ...],
                      m: int, n: int) -> tuple[float, float]:
    """(alpha, beta) of (33) (rho_p, k1, k2) or (44) (rho_nu, k5, k6), over the N joints:

        alpha = min_d((1 - rho_d) k_a,d 2^((3n - m)/(2n))) N^((m - n)/(2n))
        beta  = min_d((1 - rho_d) k_b,d 2^((n + m)/(2n)))
    """
    p, q = exponents(m, n)
    joints = len(rho)
    alpha = min((1 - r) * k * 2 ** q for r, k in zip(rho, k_a, strict=True)) \
        * joints ** ((m - n) / (2 * n))
    beta = min((1 - r) * k * 2 ** p for r, k in zip(rho, k_b, strict=True))
    return alpha, beta


def loop_time(alpha: float, beta: float, m: int, n: int) -> float:
    """Lemma 2 (11) on (33) or (44): (2n / (n - m)) (1 / alpha + 1 / beta)."""
    p, q = exponents(m, n)
    return lemma2_time(beta, alpha, p, q)    # beta multiplies V^p, alpha V^q


def theorem2(alpha1: float, beta1: float, alpha2: float, beta2: float, m: int,
             n: int) -> tuple[float, float, float]:
    """(alpha3, beta3, T_s) of (47)-(48): alpha3 = min(alpha1, alpha2) 2^((m - n)/(2n)),
    beta3 = min(beta1, beta2), T_s <= (2n / (n - m)) (1 / alpha3 + 1 / beta3)."""
    alpha3 = min(alpha1, alpha2) * 2 ** ((m - n) / (2 * n))
    beta3 = min(beta1, beta2)
    return alpha3, beta3, loop_time(alpha3, beta3, m, n)


def inter_event_bound(g: LawGains, e: np.ndarray, fired: np.ndarray) -> tuple[float, float, float]:
    """(psi1, psi2, bound) of (51), (52) and (55) for one joint's trigger, evaluated on a run:

        psi1 >= a k_a |e|^(a-1) + b k_b |e|^(b-1) + k_lin   over every sample        (51)
        psi2 >= k_a |e(t_k)|^a + k_b |e(t_k)|^b + k_lin |e(t_k)| + k_0   over events  (52)
        t_(k+1) - t_k >= k_0 / (psi1 psi2)                                           (55)

    with a = 2 - m/n, b = m/n. As b - 1 < 0, the term of (51) grows without bound as e -> 0:
    the constant exists only on a run that never crosses zero, so here it is the largest value
    at the samples (zero errors left out). NaN when the trigger never fired."""
    s = np.abs(e)
    nz = s[s > 0]
    if not nz.size or not fired.any():
        return math.nan, math.nan, math.nan
    psi1 = float(np.max(g.k_a * g.a * nz ** (g.a - 1) + g.k_b * g.b * nz ** (g.b - 1)
                        + g.k_lin))
    ek = s[fired]
    psi2 = float(np.max(g.k_a * ek ** g.a + g.k_b * ek ** g.b + g.k_lin * ek + g.k_0))
    return psi1, psi2, g.k_0 / (psi1 * psi2)
