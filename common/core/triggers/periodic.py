"""Periodic sampling: every N samples (N = 1 is the no-ETC baseline: every sample).

The count restarts at every event, forced ones included, so without forcing a run of K samples
fires at samples 0, N, 2N, ...: ceil(K / N) times.
"""

from __future__ import annotations


class Periodic:
    def __init__(self, period_samples: int):
        if period_samples < 1:
            raise ValueError(f"period_samples = {period_samples}: must be >= 1")
        self.n = period_samples
        self._age = 0           # samples since the last event

    def fire(self, e: float, y: float, z: float, part: float, force: bool) -> bool:
        self._age += 1
        if force or self._age >= self.n:
            self._age = 0
            return True
        return False
