"""Per-node message accounting: what was sent, received and rejected, per link and joint."""

from __future__ import annotations

from collections import Counter
from typing import Any


class Ledger:
    def __init__(self) -> None:
        self.sent: dict[tuple[str, int | None], list[int]] = {}
        self.received: dict[tuple[str, int | None], list[int]] = {}
        self.rejected: Counter[tuple[str, int | None, str]] = Counter()   # link, joint, reason
        self.lost: Counter[tuple[str, int | None]] = Counter()        # dropped by an impairment
        self.duplicated: Counter[tuple[str, int | None]] = Counter()  # extra copies delivered
        self.resent: Counter[tuple[str, int | None]] = Counter()      # sent again, same seq
        self.deduplicated: Counter[tuple[str, int | None]] = Counter()  # repeats dropped here
        # the network's drops (a networked run's network component): link, joint, reason
        self.dropped: Counter[tuple[str, int | None, str]] = Counter()

    def count_sent(self, link: str, joint: int | None, nbytes: int) -> None:
        c = self.sent.get((link, joint))
        if c is None:
            c = self.sent[(link, joint)] = [0, 0]
        c[0] += 1
        c[1] += nbytes

    def count_received(self, link: str, joint: int | None, nbytes: int) -> None:
        c = self.received.get((link, joint))
        if c is None:
            c = self.received[(link, joint)] = [0, 0]
        c[0] += 1
        c[1] += nbytes

    def count_rejected(self, link: str, reason: str, joint: int | None = None) -> None:
        """One refused payload; `joint` is the joint its key names, if any."""
        self.rejected[(link, joint, reason)] += 1

    def to_dict(self) -> dict[str, Any]:
        """A plain, msgpack- and JSON-friendly form: rows of [link, joint, messages, bytes]."""
        return {
            "sent": [[lk, j, m, b] for (lk, j), (m, b) in sorted(self.sent.items(), key=_order)],
            "received": [[lk, j, m, b]
                         for (lk, j), (m, b) in sorted(self.received.items(), key=_order)],
            "rejected": [[lk, j, r, c] for (lk, j, r), c
                         in sorted(self.rejected.items(), key=_rejected_order)],
            "lost": [[lk, j, c] for (lk, j), c in sorted(self.lost.items(), key=_order)],
            "duplicated": [[lk, j, c]
                           for (lk, j), c in sorted(self.duplicated.items(), key=_order)],
            "resent": [[lk, j, c] for (lk, j), c in sorted(self.resent.items(), key=_order)],
            "deduplicated": [[lk, j, c]
                             for (lk, j), c in sorted(self.deduplicated.items(), key=_order)],
            "dropped": [[lk, j, r, c] for (lk, j, r), c
                        in sorted(self.dropped.items(), key=_rejected_order)],
        }


def _order(item: tuple[tuple[str, int | None], Any]) -> tuple[str, int]:
    (link, joint), _ = item
    return link, -1 if joint is None else joint


def _rejected_order(item: tuple[tuple[str, int | None, str], int]) -> tuple[str, int, str]:
    (link, joint, reason), _ = item
    return link, -1 if joint is None else joint, reason
