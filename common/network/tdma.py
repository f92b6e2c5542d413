"""TDMA: a cycle of slots, each owned by one node; a node sends only in its own slots.

The cycle starts at t = 0 and repeats; slot i of a cycle is [i, i + 1) slot_s, and its last
guard_s is left empty. In its slot a node sends frames back to back from its queue while the
next one still ends before the guard; a frame that no longer fits waits for the node's next
slot (as does one released while another node's slot runs). A frame is overhead_bytes of
header and trailer plus at most what an empty slot carries, so a message too long for one
slot goes as several frames over several slots. A frame hit by a bit error (`loss`) uses its
slot and loses its message ("loss"). No two nodes ever contend: the wait is for the slot and
behind the node's own queue. schedule names the owner of each slot ("-" for a slot nobody
owns); empty: one slot per sending node, in the order of their flows' ranks.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from fractions import Fraction

from etc_cosim.network.errors import ParamError, check, check_int, is_number
from etc_cosim.network.frames import chunks
from etc_cosim.network.model import (
    ADMIT,
    PS,
    START,
    Busy,
    Flow,
    Network,
    Queued,
    Rate,
    to_ps,
)
from etc_cosim.network.queues import FifoQueue, Msg, PriorityQueue, make_queue

IDLE = "-"


def slot_payload(bit_rate: float, slot_s: float, guard_s: float, overhead: int) -> int:
    """The most data bytes one frame can carry so that it fits in an empty slot."""
    rate = Rate(bit_rate)
    room = to_ps(slot_s) - to_ps(guard_s)
    wire = math.floor(Fraction(room) * Fraction(bit_rate) / (8 * PS))
    while wire > 0 and rate.ps(8 * wire) > room:     # rounding at the last picosecond
        wire -= 1
    return wire - overhead


@dataclass(frozen=True, kw_only=True)
class TdmaParams(Queued):
    """bit_rate; slot_s; schedule (owner per slot); guard_s at each slot's end; overhead_bytes
    of every frame (FlexRay: a 5-byte header and a 3-byte trailer)."""

    model = "tdma"
    bit_rate: float = 10e6
    slot_s: float = 50e-6
    schedule: tuple[str, ...] = ()
    guard_s: float = 0.0
    overhead_bytes: int = 8

    def __post_init__(self) -> None:
        super().__post_init__()
        check(is_number(self.slot_s) and self.slot_s > 0, "slot_s", self.slot_s, "must be > 0")
        check(to_ps(self.slot_s) >= 1, "slot_s", self.slot_s, "shorter than a picosecond")
        check(is_number(self.guard_s) and 0 <= self.guard_s < self.slot_s, "guard_s",
              self.guard_s, f"must be >= 0 and less than slot_s ({self.slot_s})")
        check_int("overhead_bytes", self.overhead_bytes, 0)
        check(isinstance(self.schedule, tuple)
              and all(isinstance(x, str) and x for x in self.schedule),
              "schedule", self.schedule, "expected a list of node names ('-': an idle slot)")
        room = slot_payload(self.bit_rate, self.slot_s, self.guard_s, self.overhead_bytes)
        check(room >= 1, "slot_s", self.slot_s,
              f"a slot of this length at {self.bit_rate:g} bit/s cannot carry "
              f"overhead_bytes ({self.overhead_bytes}) and one byte of data")


class _Node:
    __slots__ = ("free", "name", "no", "q", "scheduled", "slots")

    def __init__(self, name: str, no: int, q: FifoQueue | PriorityQueue, slots: list[int]):
        self.name, self.no, self.q, self.slots = name, no, q, slots
        self.free = 0
        self.scheduled = False


class TdmaNetwork(Network):
    def __init__(self, params: TdmaParams, flows: list[Flow] | tuple[Flow, ...],
                 identifiers: dict[Flow, int] | None = None):
        super().__init__(params, flows, identifiers)
        self.p = params
        self.rate = Rate(params.bit_rate)
        senders = self._nodes("src")
        schedule = params.schedule or tuple(senders)
        known = set(self._nodes("all"))
        for name in schedule:
            if name != IDLE and name not in known:
                raise ParamError("schedule", schedule, f"names {name!r}, not a node of the flows")
        for name in senders:
            if name not in schedule:
                raise ParamError("schedule", schedule, f"leaves node {name!r} without a slot")
        self.schedule = schedule
        self.slot = to_ps(params.slot_s)
        self.room = self.slot - to_ps(params.guard_s)
        self.cycle = self.slot * len(schedule)
        self.max_data = slot_payload(params.bit_rate, params.slot_s, params.guard_s,
                                     params.overhead_bytes)
        self.nodes = {n: _Node(n, k, make_queue(params.queue_policy, params.queue_depth),
                               [i for i, o in enumerate(schedule) if o == n])
                      for k, n in enumerate(senders)}
        self._of = [self.nodes[f.src] for f in self.flows]
        self._prop = to_ps(params.propagation_s)
        self.bus = Busy()
        self.media = {"bus": self.bus}
        self._frames: dict[int, tuple[int, ...]] = {}

    def frame_bytes(self, size: int) -> list[int]:
        """Bytes of each frame of a message of `size` bytes (overhead included)."""
        return [max(1, self.p.overhead_bytes + c) for c in chunks(size, self.max_data)]

    def _submit(self, msg: Msg, payload: bytes | int) -> None:
        n = payload if isinstance(payload, int) else len(payload)
        fr = self._frames.get(n)
        if fr is None:
            fr = self._frames[n] = tuple(self.rate.ps(8 * b) for b in self.frame_bytes(n))
        msg.frames = fr
        msg.tx = sum(fr)
        self._at(msg.t, ADMIT, 0, msg.rank, msg.seq, 0, self._admit, msg)

    def fit(self, node: _Node, t: int, tx: int) -> int:
        """The earliest time at or after t that `node` can start a frame of tx ps."""
        base, r = divmod(t, self.cycle)
        base *= self.cycle
        i = r // self.slot
        if self.schedule[i] == node.name and r + tx <= i * self.slot + self.room:
            return t
        j = bisect_right(node.slots, i)
        if j < len(node.slots):
            return base + node.slots[j] * self.slot
        return base + self.cycle + node.slots[0] * self.slot

    def _admit(self, t: int, msg: Msg) -> None:
        node = self._of[msg.flow]
        ok, gone = node.q.admit(msg)
        if gone is not None:
            self._drop(t, gone, "superseded", node.name)
        if not ok:
            self._drop(t, msg, "overflow", node.name)
            return
        if not node.scheduled:
            node.scheduled = True
            self._at(max(t, node.free), START, 0, node.no, 0, 0, self._send, node)

    def _send(self, t: int, node: _Node) -> None:
        node.scheduled = False
        head = node.q.head()
        if head is None:
            return
        at = self.fit(node, t, head.frames[head.next])
        if at > t:                   # wait for the slot; the head is chosen again then
            node.scheduled = True
            self._at(at, START, 0, node.no, 0, 0, self._send, node)
            return
        msg, k = node.q.take()
        end = t + msg.frames[k]
        self.bus.add(t, end)
        node.free = end
        if self._loss and self._corrupted(msg, k, 0) and not msg.lost:
            msg.lost = True
            self._drop(end, msg, "loss", node.name)
        if k + 1 == len(msg.frames) and not msg.lost:
            self._deliver(msg, end + self._prop, msg.tx, self._prop)
        if len(node.q):
            node.scheduled = True
            self._at(end, START, 0, node.no, 0, 0, self._send, node)
