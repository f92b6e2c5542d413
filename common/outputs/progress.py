"""Progress on a terminal: of a run (samples done, simulated time, speed against real time) and
of a batch study (runs done, failed, time left).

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


class Bar:
    """[#####.....] 12/90 runs (3 stored before, 1 failed), about 1m20s left."""

    def __init__(self, total: int, enabled: bool = True, already: int = 0,
                 stream: TextIO | None = None, width: int = 30):
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and self.stream.isatty() and total > 0
        self.total, self.done, self.already, self.failed = total, already, already, 0
        self.width = width
        self._t0 = time.monotonic()
        self._draw()

    def advance(self, failed: bool = False) -> None:
        self.done += 1
        self.failed += failed
        self._draw()

    def _draw(self) -> None:
        if not self.enabled:
            return
        filled = round(self.width * self.done / self.total)
        notes = [f"{self.already} stored before"] if self.already else []
        notes += [f"{self.failed} failed"] if self.failed else []
        computed, elapsed = self.done - self.already, time.monotonic() - self._t0
        left = ""
        if computed and self.done < self.total:
            secs = round(elapsed / computed * (self.total - self.done))
            left = f", about {secs // 60}m{secs % 60:02d}s left"
        self.stream.write(f"\r[{'#' * filled}{'.' * (self.width - filled)}] {self.done}/"
                          f"{self.total} runs{' (' + ', '.join(notes) + ')' if notes else ''}"
                          f"{left} \033[K")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
