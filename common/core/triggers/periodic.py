"""Periodic sampling: every N samples (N = 1 is the no-ETC baseline: every sample).

The count restarts at every event, forced ones included, so without forcing a run of K samples
fires at samples 0, N, 2N, ...: ceil(K / N) times. With an offset O (0 < O < N) the period
after the first event is O samples long: samples 0, O, O + N, ... (a fleet staggers its arms'
periodic traffic this way, `fleet.stagger`).
"""

from __future__ import annotations

from dataclasses import dataclass

from etc_cosim.core.params import check
from etc_cosim.core.plugins import FrontAxis, TriggerContext


@dataclass(frozen=True)
class PeriodicParams:
    period_samples: int = 1     # N: every N samples (1: every sample, the no-ETC baseline)
    offset_samples: int = 0     # O: the first event after sample 0 at sample O (0: at N)

    def __post_init__(self) -> None:
        check(self.period_samples >= 1, "period_samples", self.period_samples, "must be >= 1")
        check(0 <= self.offset_samples < self.period_samples, "offset_samples",
              self.offset_samples, "must be in 0 .. period_samples - 1")


class Periodic:
    Params = PeriodicParams
    front = (FrontAxis("period_samples", (5, 10, 20, 50, 100, 200, 500)),)

    @classmethod
    def build(cls, params: PeriodicParams, ctx: TriggerContext) -> Periodic:
        return cls(params.period_samples, params.offset_samples)

    def __init__(self, period_samples: int, offset_samples: int = 0):
        if period_samples < 1:
            raise ValueError(f"period_samples = {period_samples}: must be >= 1")
        self.n = period_samples
        self._age = 0           # samples since the last event
        self._next = period_samples     # the length of the current period
        self._offset = offset_samples   # that of the first period, after the first event
        self._first = True

    def fire(self, e: float, y: float, z: float, part: float, force: bool) -> bool:
        self._age += 1
        if force or self._age >= self._next:
            self._age = 0
            self._next = (self._offset or self.n) if self._first else self.n
            self._first = False
            return True
        return False
