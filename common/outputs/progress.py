"""Progress of a run on a terminal: samples done, simulated time, speed against real time.

One line, rewritten in place at most every `every_s` seconds of wall time; silent unless the
stream is a terminal, so logs and pipes never see it.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    def __init__(self, total: int, period_s: float, enabled: bool = True,
                 stream: TextIO | None = None, every_s: float = 0.25):
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and self.stream.isatty()
        self.total, self.h, self.every_s = total, period_s, every_s
        self._t0 = time.monotonic()
        self._next = self._t0 + every_s
        self._shown = False

    def update(self, done: int) -> None:
        """`done` samples are complete."""
        if not self.enabled:
            return
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.every_s
        sim = done * self.h
        speed = sim / (now - self._t0)
        self.stream.write(f"\r{done:>9,}/{self.total:,} samples  {sim:8.2f} s simulated  "
                          f"{speed:6.2f}x real time ")
        self.stream.flush()
        self._shown = True

    def close(self) -> None:
        """Clear the line, so that what follows starts clean."""
        if self._shown:
            self.stream.write("\r\033[K")
            self.stream.flush()
            self._shown = False
