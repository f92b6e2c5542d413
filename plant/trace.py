"""The plant's record of a run, one row per sample: what `--trace` writes as .npz."""

from __future__ import annotations

import numpy as np

from etc_cosim.core.arm import Vec

COLUMNS = ("q", "qd", "qdd", "tau", "x_d", "e_p", "e_nu", "w", "w_hat", "etm_p", "etm_nu")


class Trace:
    def __init__(self, period_s: float):
        self.period_s = period_s
        self.rows: dict[str, list] = {c: [] for c in COLUMNS}
        self._append = [self.rows[c].append for c in COLUMNS]

    def record(self, q: Vec, qd: Vec, qdd: Vec, tau: Vec, x_d: Vec, e_p: Vec, e_nu: Vec,
               w: Vec, w_hat: Vec, etm_p: tuple[bool, ...], etm_nu: tuple[bool, ...]) -> None:
        for append, value in zip(self._append,
                                 (q, qd, qdd, tau, x_d, e_p, e_nu, w, w_hat, etm_p, etm_nu),
                                 strict=True):
            append(value)

    def __len__(self) -> int:
        return len(self.rows["q"])

    def arrays(self) -> dict[str, np.ndarray]:
        """Every column as an array of shape (samples, joints), plus t (samples,)."""
        out = {"t": np.arange(len(self)) * self.period_s}
        for c in COLUMNS:
            dtype = bool if c.startswith("etm") else float
            out[c] = np.asarray(self.rows[c], dtype=dtype)
        return out
