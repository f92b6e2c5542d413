"""Per-node transmit queues of finite depth, with a policy.

A queue holds messages that still have a frame to start; a message leaves once its last frame
is on the wire, so `depth` counts what waits, not what is being sent. An arrival that finds
`depth` messages waiting is dropped ("overflow"), the arrival, not a waiting one.

- "fifo": in order of arrival (arrivals of one instant in rank order, see model.py);
- "priority": by the flow's rank, then the message's sequence number;
- "newest": as "priority", and a message that has not started is dropped ("superseded") when
  a newer one of its flow arrives: a CAN mailbox keeps the latest value of its identifier.
  A message already partly on the wire is not superseded; the newer one waits behind it.
"""

from __future__ import annotations

from collections import deque
from heapq import heappop, heappush
from typing import Any

POLICIES = ("fifo", "priority", "newest")


class Msg:
    """One message in flight. frames: the transmission time of each of its frames (ps)."""

    __slots__ = ("data", "dead", "flow", "frames", "lost", "next", "rank", "seq", "t", "tries",
                 "tx")

    def __init__(self, flow: int, rank: int, seq: int, t: int, data: Any):
        self.flow, self.rank, self.seq, self.t, self.data = flow, rank, seq, t, data
        self.frames: tuple[int, ...] = ()
        self.tx = 0              # sum of frames
        self.next = 0            # the next frame to start
        self.dead = False        # removed from its queue unsent (superseded)
        self.lost = False        # dropped on the way (a switch port overflowed, a bit error)
        self.tries = 0           # failed attempts (CAN sends a corrupted frame again)


class FifoQueue:
    __slots__ = ("depth", "q")

    def __init__(self, depth: int):
        self.depth = depth
        self.q: deque[Msg] = deque()

    def __len__(self) -> int:
        return len(self.q)

    def admit(self, msg: Msg) -> tuple[bool, Msg | None]:
        """(admitted, the message it superseded)."""
        if len(self.q) >= self.depth:
            return False, None
        self.q.append(msg)
        return True, None

    def head(self) -> Msg | None:
        return self.q[0] if self.q else None

    def take(self) -> tuple[Msg, int]:
        """The head's next frame: (message, frame index); the message leaves with its last."""
        msg = self.q[0]
        k = msg.next
        msg.next = k + 1
        if k + 1 == len(msg.frames):
            self.q.popleft()
        return msg, k


class PriorityQueue:
    __slots__ = ("depth", "heap", "n")

    def __init__(self, depth: int):
        self.depth = depth
        self.heap: list[tuple[int, int, Msg]] = []
        self.n = 0               # live messages (the heap may hold dead ones)

    def __len__(self) -> int:
        return self.n

    def admit(self, msg: Msg) -> tuple[bool, Msg | None]:
        if self.n >= self.depth:
            return False, None
        heappush(self.heap, (msg.rank, msg.seq, msg))
        self.n += 1
        return True, None

    def head(self) -> Msg | None:
        heap = self.heap
        while heap and heap[0][2].dead:
            heappop(heap)
        return heap[0][2] if heap else None

    def take(self) -> tuple[Msg, int]:
        msg = self.head()
        assert msg is not None
        k = msg.next
        msg.next = k + 1
        if k + 1 == len(msg.frames):
            heappop(self.heap)
            self.n -= 1
        return msg, k


class NewestQueue(PriorityQueue):
    __slots__ = ("latest",)

    def __init__(self, depth: int):
        super().__init__(depth)
        self.latest: dict[int, Msg] = {}    # flow -> its newest message here

    def admit(self, msg: Msg) -> tuple[bool, Msg | None]:
        old = self.latest.get(msg.flow)
        gone = None
        if old is not None and old.next == 0 and not old.dead:
            old.dead = True
            self.n -= 1
            gone = old
        ok, _ = super().admit(msg)
        if ok:
            self.latest[msg.flow] = msg
        return ok, gone


def make_queue(policy: str, depth: int) -> FifoQueue | PriorityQueue:
    if policy == "fifo":
        return FifoQueue(depth)
    return NewestQueue(depth) if policy == "newest" else PriorityQueue(depth)
