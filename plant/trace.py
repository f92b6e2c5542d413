"""The plant's record of a run, one row per sample: what `--trace` writes as .npz.

Rows are appended to lists (cheap in the loop) and packed into arrays every `CHUNK` samples, so
a long run holds 8 bytes per value instead of a Python object per value. Packing runs inside a
sample, so it is spread thin: a full chunk of 256 rows is packed one column per sample, some
25 us each, well within the realtime clock's slack (all columns of 8192 rows at once took
28 ms, a stall of 28 samples at 1 kHz).
"""

from __future__ import annotations

from itertools import chain

import numpy as np

from etc_cosim.core.arm import Vec

COLUMNS = ("q", "qd", "qdd", "tau", "x_d", "e_p", "e_nu", "w", "w_hat", "etm_p", "etm_nu")
FLAGS = ("etm_p", "etm_nu")
MEASURED = ("q_meas", "qd_meas", "qdd_meas")   # what the sensors read, when they are not exact
CHUNK = 256


def bytes_per_sample(n_joints: int, measured: bool = False) -> int:
    """What one packed row of the trace holds: float64 columns and boolean flags."""
    floats = len(COLUMNS) - len(FLAGS) + (len(MEASURED) if measured else 0)
    return n_joints * (8 * floats + len(FLAGS))


class Trace:
    """q, q', q'' are the arm's true state, e_p and e_nu the true errors; with `measured`, the
    sensors' readings too (q_meas, qd_meas, qdd_meas: what the triggers, the controller, the
    servo and the observer got)."""

    def __init__(self, period_s: float, measured: bool = False):
        self.period_s = period_s
        self.columns = COLUMNS + MEASURED if measured else COLUMNS
        self._n = 0                                    # rows recorded
        self._packed: dict[str, list[np.ndarray]] = {c: [] for c in self.columns}
        self._full: list[tuple[str, list]] = []        # full chunks of a column, to be packed
        self._fresh()

    def _fresh(self) -> None:
        self.rows: dict[str, list] = {c: [] for c in self.columns}
        self._append = [self.rows[c].append for c in self.columns]

    def record(self, q: Vec, qd: Vec, qdd: Vec, tau: Vec, x_d: Vec, e_p: Vec, e_nu: Vec,
               w: Vec, w_hat: Vec, etm_p: tuple[bool, ...], etm_nu: tuple[bool, ...],
               *measured: Vec) -> None:
        for append, value in zip(self._append,
                                 (q, qd, qdd, tau, x_d, e_p, e_nu, w, w_hat, etm_p, etm_nu,
                                  *measured), strict=True):
            append(value)
        self._n += 1
        if self._full:               # one column per sample: no sample pays for a whole chunk
            self._pack(*self._full.pop(0))
        if len(self.rows["q"]) >= CHUNK:
            self._full += self.rows.items()
            self._fresh()

    def _pack(self, c: str, rows: list) -> None:
        if rows:   # fromiter over the flat values: twice as fast as asarray over tuples
            n, width = len(rows), len(rows[0])
            flat = np.fromiter(chain.from_iterable(rows), bool if c in FLAGS else float,
                               count=n * width)
            self._packed[c].append(flat.reshape(n, width))

    def __len__(self) -> int:
        return self._n

    def arrays(self) -> dict[str, np.ndarray]:
        """Every column as an array of shape (samples, joints), plus t (samples,)."""
        for c, rows in [*self._full, *self.rows.items()]:
            self._pack(c, rows)
        self._full.clear()
        self._fresh()
        out = {"t": np.arange(len(self)) * self.period_s}
        for c in self.columns:
            blocks = self._packed[c]
            out[c] = (np.concatenate(blocks) if blocks
                      else np.asarray([], dtype=bool if c in FLAGS else float))
            if len(blocks) > 1:
                self._packed[c] = [out[c]]
        return out
