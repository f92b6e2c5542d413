"""Desired joint trajectories x_d(t) as sums of sinusoids, with analytic derivatives.

x_d,i(t) = offset_i + sum_j A_ij sin(w_ij t + phase_ij)      [rad], t [s], w [rad/s]
"""

from __future__ import annotations

import math

from etc_cosim.core.arm import Vec


class SumOfSines:
    def __init__(self, offset: Vec, amplitude: tuple[Vec, ...], omega: tuple[Vec, ...],
                 phase: tuple[Vec, ...]):
        self.offset = offset
        self._terms = [list(zip(a, w, p, strict=True))
                       for a, w, p in zip(amplitude, omega, phase, strict=True)]
        self._last: tuple[float, tuple[Vec, Vec, Vec]] | None = None

    def at(self, t: float) -> tuple[Vec, Vec, Vec]:
        """Return (x_d, x_d', x_d'') at time t (the sensor and the servo ask twice per sample)."""
        if self._last is not None and self._last[0] == t:
            return self._last[1]
        x, v, a = [], [], []
        for off, terms in zip(self.offset, self._terms, strict=True):
            xi, vi, ai = off, 0.0, 0.0
            for amp, w, ph in terms:
                s, c = math.sin(w * t + ph), math.cos(w * t + ph)
                xi += amp * s
                vi += amp * w * c
                ai -= amp * w * w * s
            x.append(xi)
            v.append(vi)
            a.append(ai)
        out = (tuple(x), tuple(v), tuple(a))
        self._last = (t, out)
        return out
