"""Seeded network impairments of one link: what happens to message (joint, seq).

Every decision is a pure function of (seed, link, joint, seq) drawn through a keyed hash, never
of arrival order or of a process's random state, so every process that asks gets the same
answer and a run repeats exactly on any transport. Loss follows a Gilbert-Elliott chain over the
messages of a joint (the bad state loses everything) with Bernoulli loss in the good state.
"""

from __future__ import annotations

import hashlib
import math

from etc_cosim.config import LinkImpairment


class LinkModel:
    def __init__(self, seed: int, link: str, cfg: LinkImpairment, period_s: float):
        self.seed, self.link, self.cfg, self.h = seed, link, cfg, period_s
        self._bad: dict[int, list[bool]] = {}     # per joint: the chain's state, seq by seq

    def _u(self, joint: int, seq: int, what: str) -> float:
        """A uniform draw in [0, 1) keyed by this message and purpose."""
        key = f"{self.seed}/{self.link}/{joint}/{seq}/{what}".encode()
        return int.from_bytes(hashlib.blake2b(key, digest_size=8).digest(), "little") / 2.0**64

    def _burst(self, joint: int, seq: int) -> bool:
        chain = self._bad.setdefault(joint, [])
        while len(chain) <= seq:
            s, bad = len(chain), chain[-1] if chain else False
            u = self._u(joint, s, "ge")
            chain.append(u >= self.cfg.burst_r if bad else u < self.cfg.burst_p)
        return chain[seq]

    def lost(self, joint: int, seq: int) -> bool:
        c = self.cfg
        if c.burst_p > 0 and self._burst(joint, seq):
            return True
        return c.loss > 0 and self._u(joint, seq, "loss") < c.loss

    def copies(self, joint: int, seq: int) -> int:
        dup = self.cfg.duplicate
        return 2 if dup > 0 and self._u(joint, seq, "dup") < dup else 1

    def delay_s(self, joint: int, seq: int) -> float:
        c = self.cfg
        ms = c.delay_ms + (c.jitter_ms * self._u(joint, seq, "jitter") if c.jitter_ms else 0.0)
        return ms * 1e-3

    def delay_ticks(self, joint: int, seq: int) -> int:
        """Whole sample periods the message is late: it can only act from the next tick on."""
        return max(0, math.ceil(self.delay_s(joint, seq) / self.h - 1e-9))
