"""A CAN bus: non-preemptive priority arbitration by identifier over per-node queues.

Each node offers its queue's head (the lowest identifier with "priority"/"newest", the oldest
message with "fifo") and when the bus is free the lowest identifier on offer wins; a frame that
started is never interrupted. A frame released at the very instant the bus goes idle, or when
the first frame starts on an idle bus, takes part in that arbitration (admissions of an instant
come before its start). The bus is busy for the whole frame, stuffing and the 3 bits of
intermission included; a message is delivered when its last frame ends (plus propagation_s,
zero by default: CAN's bit timing already absorbs the bus's propagation delay).

A frame hit by a bit error (`loss`) holds the bus for its whole length and 31 bits of error
frame and recovery, then takes part in the next arbitration again (CAN's automatic
retransmission; no error counters, no bus-off): counted as "retransmitted", never dropped, and
the failed attempts count in the message's transmission time.

Messages longer than 8 bytes go as several frames of the flow's identifier, 8 bytes each and
the rest in the last; frames of one message keep their order.
"""

from __future__ import annotations

from dataclasses import dataclass
from heapq import heappop, heappush

from etc_cosim.network import frames
from etc_cosim.network.errors import ParamError, check, check_int
from etc_cosim.network.model import ADMIT, START, Busy, Flow, Network, Queued, Rate, to_ps
from etc_cosim.network.queues import Msg, make_queue

STUFFING = ("exact", "worst")
ERROR_BITS = 31   # an error frame and the recovery after it, at most (Tindell, Burns, Wellings)


@dataclass(frozen=True, kw_only=True)
class CanParams(Queued):
    """bit_rate (bit/s); id_bits 11 or 29; stuffing "exact" (from the frame's bits, needs the
    payload's bytes) or "worst" (55 + 10n bits); identifiers id_base + priority rank."""

    model = "can"
    bit_rate: float = 1e6
    queue_policy: str = "priority"
    id_bits: int = 11
    stuffing: str = "worst"
    id_base: int = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        check(self.id_bits in (11, 29), "id_bits", self.id_bits, "expected 11 or 29")
        check(self.stuffing in STUFFING, "stuffing", self.stuffing, "expected 'exact' or 'worst'")
        check_int("id_base", self.id_base, 0)
        check(self.id_base < 2**self.id_bits, "id_base", self.id_base,
              f"does not fit in {self.id_bits} bits")


class CanNetwork(Network):
    def __init__(self, params: CanParams, flows: list[Flow] | tuple[Flow, ...],
                 identifiers: dict[Flow, int] | None = None):
        super().__init__(params, flows, identifiers)
        self.p = params
        if identifiers is not None:
            self.ident = [identifiers[f] for f in self.flows]
        else:
            self.ident = [params.id_base + r for r in self.rank]
        for f, i in zip(self.flows, self.ident, strict=True):
            if i >= 2**params.id_bits:
                raise ParamError("identifiers", i, f"flow {f.name}: does not fit in "
                                 f"{params.id_bits} bits ({len(self.flows)} flows from id_base "
                                 f"{params.id_base})")
        self.rate = Rate(params.bit_rate)
        self.tau_bit = self.rate.ps(1)
        self._error = self.rate.ps(ERROR_BITS)
        self.nodes = self._nodes("src")
        node_no = {n: k for k, n in enumerate(self.nodes)}
        self._node = [node_no[f.src] for f in self.flows]
        self.queues = [make_queue(params.queue_policy, params.queue_depth) for _ in self.nodes]
        self._cand: list[tuple[int, int, int, int, Msg]] = []   # (id, seq, push no, node, msg)
        self._pushes = 0
        self._scheduled = False
        self._free = 0
        self._prop = to_ps(params.propagation_s)
        self.bus = Busy()
        self.media = {"bus": self.bus}
        self._worst: dict[int, tuple[int, ...]] = {}

    def frame_bits(self, flow: int, payload: bytes | int) -> list[int]:
        """The bits of each frame of a message of `flow` with this payload."""
        p = self.p
        if p.stuffing == "worst":
            n = payload if isinstance(payload, int) else len(payload)
            return [frames.can_frame_bits_worst(c, p.id_bits) for c in frames.chunks(n, 8)]
        if isinstance(payload, int):
            raise ParamError("payload", payload, "stuffing = 'exact' needs the payload's bytes")
        data = bytes(payload)
        ident = self.ident[flow]
        if not data:
            return [frames.can_frame_bits(ident, b"", p.id_bits)]
        return [frames.can_frame_bits(ident, data[i:i + 8], p.id_bits)
                for i in range(0, len(data), 8)]

    def worst_frame_ps(self, n: int) -> int:
        """The longest transmission time of one frame with n data bytes (for the analysis)."""
        return self.rate.ps(frames.can_frame_bits_worst(n, self.p.id_bits))

    def _submit(self, msg: Msg, payload: bytes | int) -> None:
        if self.p.stuffing == "worst":
            n = payload if isinstance(payload, int) else len(payload)
            fr = self._worst.get(n)
            if fr is None:
                fr = self._worst[n] = tuple(self.rate.ps(b) for b in self.frame_bits(0, n))
        else:
            fr = tuple(self.rate.ps(b) for b in self.frame_bits(msg.flow, payload))
        msg.frames = fr
        msg.tx = sum(fr)
        self._at(msg.t, ADMIT, 0, msg.rank, msg.seq, 0, self._admit, msg)

    def _offer(self, node: int) -> None:
        head = self.queues[node].head()
        if head is not None:
            self._pushes += 1
            heappush(self._cand, (self.ident[head.flow], head.seq, self._pushes, node, head))

    def _admit(self, t: int, msg: Msg) -> None:
        node = self._node[msg.flow]
        ok, gone = self.queues[node].admit(msg)
        if gone is not None:
            self._drop(t, gone, "superseded", self.nodes[node])
        if not ok:
            self._drop(t, msg, "overflow", self.nodes[node])
            return
        self._offer(node)
        if not self._scheduled:
            self._scheduled = True
            self._at(max(t, self._free), START, 0, 0, 0, 0, self._start, None)

    def _start(self, t: int, _: None) -> None:
        self._scheduled = False
        cand, queues = self._cand, self.queues
        while cand:
            node, msg = cand[0][3], cand[0][4]
            if queues[node].head() is msg:
                break
            heappop(cand)            # stale: that head has gone or been overtaken
        else:
            return                   # nothing on offer: the bus goes idle
        heappop(cand)
        if self._loss and self._corrupted(msg, msg.next, 0, msg.tries):
            # a bit error: the frame, the error frame and the recovery hold the bus, then the
            # frame takes part in the next arbitration again
            msg.tries += 1
            self.counts["retransmitted"] += 1
            busy = msg.frames[msg.next] + self._error
            msg.tx += busy
            self.bus.add(t, t + busy)
            self._free = t + busy
            self._offer(node)
            self._scheduled = True
            self._at(t + busy, START, 0, 0, 0, 0, self._start, None)
            return
        msg, k = queues[node].take()
        end = t + msg.frames[k]
        self.bus.add(t, end)
        self._free = end
        self._offer(node)
        if k + 1 == len(msg.frames):
            self._deliver(msg, end + self._prop, msg.tx, self._prop)
        if cand:
            self._scheduled = True
            self._at(end, START, 0, 0, 0, 0, self._start, None)
