"""The plant's record of a run, one row per sample: what `--trace` writes as .npz.

Rows are appended to lists (cheap in the loop) and packed into arrays every `CHUNK` samples, so
a long run holds 8 bytes per value instead of a Python object per value.
"""

from __future__ import annotations

import numpy as np

from etc_cosim.core.arm import Vec

COLUMNS = ("q", "qd", "qdd", "tau", "x_d", "e_p", "e_nu", "w", "w_hat", "etm_p", "etm_nu")
FLAGS = ("etm_p", "etm_nu")
CHUNK = 8192


def bytes_per_sample(n_joints: int) -> int:
    """What one packed row of the trace holds: float64 columns and boolean flags."""
    return n_joints * (8 * (len(COLUMNS) - len(FLAGS)) + len(FLAGS))


class Trace:
    def __init__(self, period_s: float):
        self.period_s = period_s
        self.rows: dict[str, list] = {c: [] for c in COLUMNS}
        self._append = [self.rows[c].append for c in COLUMNS]
        self._packed: dict[str, list[np.ndarray]] = {c: [] for c in COLUMNS}
        self._n_packed = 0

    def record(self, q: Vec, qd: Vec, qdd: Vec, tau: Vec, x_d: Vec, e_p: Vec, e_nu: Vec,
               w: Vec, w_hat: Vec, etm_p: tuple[bool, ...], etm_nu: tuple[bool, ...]) -> None:
        for append, value in zip(self._append,
                                 (q, qd, qdd, tau, x_d, e_p, e_nu, w, w_hat, etm_p, etm_nu),
                                 strict=True):
            append(value)
        if len(self.rows["q"]) >= CHUNK:
            self._pack()

    def _pack(self) -> None:
        for c in COLUMNS:
            rows = self.rows[c]
            if rows:
                self._packed[c].append(np.asarray(rows, dtype=bool if c in FLAGS else float))
                rows.clear()
        self._n_packed = sum(len(b) for b in self._packed["q"])

    def __len__(self) -> int:
        return self._n_packed + len(self.rows["q"])

    def arrays(self) -> dict[str, np.ndarray]:
        """Every column as an array of shape (samples, joints), plus t (samples,)."""
        self._pack()
        out = {"t": np.arange(len(self)) * self.period_s}
        for c in COLUMNS:
            blocks = self._packed[c]
            out[c] = (np.concatenate(blocks) if blocks
                      else np.asarray([], dtype=bool if c in FLAGS else float))
            if len(blocks) > 1:
                self._packed[c] = [out[c]]
        return out
