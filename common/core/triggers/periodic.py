"""Periodic sampling: every N samples (N = 1 is the no-ETC baseline: every sample).

The count restarts at every event, forced ones included, so without forcing a run of K samples
fires at samples 0, N, 2N, ...: ceil(K / N) times.
"""

from __future__ import annotations

from dataclasses import dataclass

from etc_cosim.core.params import check
from etc_cosim.core.plugins import FrontAxis, TriggerContext


@dataclass(frozen=True)
class PeriodicParams:
    period_samples: int = 1     # N: every N samples (1: every sample, the no-ETC baseline)

    def __post_init__(self) -> None:
        check(self.period_samples >= 1, "period_samples", self.period_samples, "must be >= 1")


class Periodic:
    Params = PeriodicParams
    front = (FrontAxis("period_samples", (5, 10, 20, 50, 100, 200, 500)),)

    @classmethod
    def build(cls, params: PeriodicParams, ctx: TriggerContext) -> Periodic:
        return cls(params.period_samples)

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
