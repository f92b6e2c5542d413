"""The common interface of the network models: time, flows, records, parameters, the engine.

Time is integer picoseconds (`PS` per second). Integers make ties exact: a frame released at
the instant the bus goes idle is either in the arbitration or not, never by an ulp; and the
picosecond resolves every bit time of the rates in use (10 Gbit/s: 100 ps a bit) while 2**63 ps
is still 106 days. `to_ps` and `seconds` convert.

A model is driven by `submit` (a message of a declared flow enters its sender's queue at t) and
`deliveries_until` / `drops_until` / `next_delivery` (what has happened by t). Events are kept in
one heap ordered by (time, phase, a key that names the message or server); within one instant
every admission comes before any transmission starts, and admissions are taken in the order
(stage, priority rank of the flow, sequence number): never by the order of `submit` calls across
flows, dict order or set order. So the same traffic gives the same outputs whatever order a
sample's senders were submitted in, and however the caller slices time into calls.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from fractions import Fraction
from hashlib import blake2b
from heapq import heappop, heappush
from typing import Any, ClassVar, NamedTuple

from etc_cosim.network import priority as _priority
from etc_cosim.network.errors import (
    ParamError,
    check,
    check_int,
    check_rate,
    check_seconds,
    is_int,
    is_number,
)
from etc_cosim.network.queues import POLICIES, Msg

PS = 10**12                 # picoseconds per second
ADMIT, START = 0, 1         # phases of one instant: every admission before any start


def to_ps(seconds: float) -> int:
    """Seconds as integer picoseconds (rounded to the nearest)."""
    return round(seconds * PS)


def seconds(ps: int) -> float:
    return ps / PS


@dataclass(frozen=True, kw_only=True)
class Common:
    """Settings every model has: how flows are ranked (tie-breaks, priorities, CAN ids).

    priority: "arm" ranks by (arm, link, joint), "link" by (link, arm, joint),
    "rate_monotonic" by period (shortest first), then as "arm". link_order ranks the links
    (those not named come after, by name).
    """

    model: ClassVar[str] = ""
    priority: str = "arm"
    link_order: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        check(self.priority in _priority.RULES, "priority", self.priority,
              f"expected one of {', '.join(map(repr, _priority.RULES))}")
        check(isinstance(self.link_order, tuple)
              and all(isinstance(x, str) for x in self.link_order),
              "link_order", self.link_order, "expected a list of link names")
        check(len(set(self.link_order)) == len(self.link_order), "link_order",
              self.link_order, "names a link twice")


@dataclass(frozen=True, kw_only=True)
class Queued(Common):
    """Settings of a model with per-node transmit queues and a medium.

    queue_depth: messages a node's queue holds that have a frame not yet started (the frame
    on the wire has left it). queue_policy: "fifo"; "priority" (by the flow's rank, a CAN
    controller's mailboxes); "newest" (priority order, and a message not yet started is
    superseded by a newer one of its flow, as a CAN mailbox is overwritten). loss: the
    probability that a frame is hit by a bit error on a link (a draw keyed by seed, the flow,
    the message and the frame): CAN sends it again, Ethernet and TDMA lose the message.
    """

    bit_rate: float = 1e6
    queue_depth: int = 16
    queue_policy: str = "fifo"
    propagation_s: float = 0.0
    loss: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_rate("bit_rate", self.bit_rate)
        check_int("queue_depth", self.queue_depth, 1)
        check(self.queue_policy in POLICIES, "queue_policy", self.queue_policy,
              f"expected one of {', '.join(map(repr, POLICIES))}")
        check_seconds("propagation_s", self.propagation_s)
        check(is_number(self.loss) and 0 <= self.loss < 1, "loss", self.loss,
              "a probability in [0, 1)")
        check(is_int(self.seed), "seed", self.seed, "expected an integer")


@dataclass(frozen=True)
class Flow:
    """One stream of messages: a link of one arm (and joint), from one node to another.

    joint = -1: a message for the whole arm. period_s: the stream's period or minimum
    inter-arrival time, if it has one (rate-monotonic priorities, the response-time analysis).
    """

    src: str
    dst: str
    link: str
    arm: int = 0
    joint: int = -1
    period_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("src", "dst", "link"):
            v = getattr(self, name)
            check(isinstance(v, str) and bool(v), f"flow.{name}", v, "expected a non-empty name")
        check(self.src != self.dst, "flow.dst", self.dst, "a flow needs two different nodes")
        check(is_int(self.arm) and self.arm >= 0, "flow.arm", self.arm, "expected an integer >= 0")
        check(is_int(self.joint) and self.joint >= -1, "flow.joint", self.joint,
              "expected an integer >= -1")
        if self.period_s is not None:
            check(is_number(self.period_s) and self.period_s > 0, "flow.period_s",
                  self.period_s, "must be > 0")

    @property
    def name(self) -> str:
        return f"arm{self.arm}/{self.link}" + (f"/{self.joint}" if self.joint >= 0 else "")


class Delivery(NamedTuple):
    """A message that crossed: latency t - t_submit = queueing + transmission + propagation.

    transmission: the message's own frames on the wire (every frame on the first hop, the last
    one on each later hop); propagation: fixed delays of the path; queueing: the rest (waiting
    in queues, for arbitration, for a slot). All in picoseconds.
    """

    flow: Flow
    seq: int
    t_submit: int
    t: int
    queueing: int
    transmission: int
    propagation: int
    data: Any

    @property
    def latency(self) -> int:
        return self.t - self.t_submit


class Drop(NamedTuple):
    """A message that will never be delivered, why ("overflow", "superseded") and where."""

    flow: Flow
    seq: int
    t_submit: int
    t: int
    reason: str
    where: str
    data: Any


class Busy:
    """The busy intervals of one medium, merged when back to back, for utilisation windows."""

    __slots__ = ("cum", "ends", "starts")

    def __init__(self) -> None:
        self.starts: list[int] = []
        self.ends: list[int] = []
        self.cum: list[int] = []     # busy time up to the end of each interval

    def add(self, s: int, e: int) -> None:
        if self.ends and self.ends[-1] == s:
            self.ends[-1] = e
            self.cum[-1] += e - s
        else:
            self.starts.append(s)
            self.ends.append(e)
            self.cum.append((self.cum[-1] if self.cum else 0) + e - s)

    def before(self, t: int) -> int:
        """Busy time in [0, t)."""
        i = bisect_right(self.starts, t) - 1
        if i < 0:
            return 0
        return (self.cum[i - 1] if i else 0) + min(t, self.ends[i]) - self.starts[i]

    def between(self, t0: int, t1: int) -> int:
        return self.before(t1) - self.before(t0)


class Network:
    """The base of every model: flows, ranks, the event heap and the outputs."""

    def __init__(self, params: Common, flows: list[Flow] | tuple[Flow, ...],
                 identifiers: dict[Flow, int] | None = None):
        self.params = params
        self.flows: tuple[Flow, ...] = tuple(flows)
        for f in self.flows:
            check(isinstance(f, Flow), "flows", f, "expected Flow records")
        seen: dict[tuple[int, str, int], Flow] = {}
        for f in self.flows:
            key = (f.arm, f.link, f.joint)
            check(key not in seen, "flows", f, f"declares arm {f.arm}, link {f.link!r}, "
                  f"joint {f.joint} twice")
            seen[key] = f
        order = _priority.ranking(self.flows, params.priority, params.link_order, identifiers)
        self.order: tuple[int, ...] = tuple(order)       # flow indices, highest priority first
        self.rank = [0] * len(self.flows)
        for r, i in enumerate(order):
            self.rank[i] = r
        self._index = {f: i for i, f in enumerate(self.flows)}
        self._by_id = {id(f): i for i, f in enumerate(self.flows)}
        self._seq = [0] * len(self.flows)
        self._events: list[tuple] = []
        self._out: list[tuple[int, int, int, Delivery]] = []
        self._drops: list[tuple[int, int, int, Drop]] = []
        self._horizon = 0
        self.media: dict[str, Busy] = {}
        self._loss: float = getattr(params, "loss", 0.0)
        self._seed: int = getattr(params, "seed", 0)
        self.counts = {"submitted": 0, "delivered": 0, "overflow": 0, "superseded": 0,
                       "loss": 0, "retransmitted": 0}

    # -- the interface -------------------------------------------------------------------

    def flow_index(self, flow: Flow) -> int:
        i = self._index.get(flow)
        if i is None:
            raise ParamError("flow", flow, "not one of the flows this network was built with")
        return i

    def submit(self, t: int, flow: Flow | int, payload: bytes | int, data: Any = None) -> int:
        """Queue a message of `flow` at its sender at t (picoseconds); its sequence number.

        flow: one of the declared flows (or an equal one), or its index. payload: the
        message's bytes (needed for CAN's exact stuffing) or just its length. data: anything,
        handed back in the message's Delivery or Drop.
        """
        i = self._by_id.get(id(flow))       # the declared objects themselves: no hashing
        if i is None:
            i = self._flow_arg(flow)
        if type(t) is not int or t < self._horizon:
            self._bad_time(t)
        if type(payload) is int:
            if payload < 0:
                raise ParamError("payload", payload, "a length must be >= 0")
        elif not isinstance(payload, bytes | bytearray | memoryview):
            raise ParamError("payload", type(payload).__name__, "expected bytes or a length")
        seq = self._seq[i]
        self._submit(Msg(i, self.rank[i], seq, t, data), payload)
        self._seq[i] = seq + 1
        self.counts["submitted"] += 1
        return seq

    def _flow_arg(self, flow: Flow | int) -> int:
        i = self.flow_index(flow) if isinstance(flow, Flow) else flow
        if not is_int(i) or not 0 <= i < len(self.flows):
            raise ParamError("flow", flow, f"no flow with this index ({len(self.flows)} flows)")
        return i

    def _bad_time(self, t: Any) -> None:
        if not is_int(t):
            raise ParamError("t", t, "expected integer picoseconds (network.to_ps(seconds))")
        raise ParamError("t", t, f"before the time already reached ({self._horizon} ps): "
                         "every message must be submitted before its outcome is asked for")

    def deliveries_until(self, t: int) -> list[Delivery]:
        """Every delivery at or before t not yet returned, in (time, rank, seq) order.

        Afterwards submissions must be at t or later.
        """
        self._run(t)
        out = self._out
        got = []
        while out and out[0][0] <= t:
            got.append(heappop(out)[3])
        self.counts["delivered"] += len(got)
        return got

    def drops_until(self, t: int) -> list[Drop]:
        """Every drop before t not yet returned (a drop at t is final only once every message
        of t is in), in (time, rank, seq) order."""
        self._run(t)
        drops = self._drops
        got = []
        while drops and drops[0][0] < t:
            got.append(heappop(drops)[3])
        return got

    def next_delivery(self, until: int) -> int | None:
        """The time of the earliest delivery at or before `until` given what was submitted, or
        None. Moves the time reached to it (or to `until`): a caller that reacts to each
        delivery submits its answers at that time or later."""
        ev, out = self._events, self._out
        while ev:
            limit = out[0][0] if out and out[0][0] <= until else until
            if ev[0][0] >= limit:
                break
            _run_one(ev)
        d = out[0][0] if out and out[0][0] <= until else None
        self._horizon = max(self._horizon, until if d is None else d)
        return d

    def utilisation(self, t0: int, t1: int) -> dict[str, float]:
        """The fraction of [t0, t1) each medium was busy (frames already scheduled)."""
        check(t1 > t0, "t1", t1, f"the window must end after it starts ({t0})")
        return {name: b.between(t0, t1) / (t1 - t0) for name, b in self.media.items()}

    # -- for the models ------------------------------------------------------------------

    def _submit(self, msg: Msg, payload: bytes | int) -> None:
        raise NotImplementedError

    def _run(self, t: int) -> None:
        ev = self._events
        while ev and ev[0][0] < t:
            _run_one(ev)
        if t > self._horizon:
            self._horizon = t

    def _at(self, t: int, phase: int, a: int, b: int, c: int, d: int, fn: Any, arg: Any) -> None:
        # (t, phase, a, b, c, d) is unique per event, so fn and arg are never compared
        heappush(self._events, (t, phase, a, b, c, d, fn, arg))

    def _deliver(self, msg: Msg, t: int, transmission: int, propagation: int) -> None:
        d = Delivery(self.flows[msg.flow], msg.seq, msg.t, t,
                     t - msg.t - transmission - propagation, transmission, propagation, msg.data)
        heappush(self._out, (t, msg.rank, msg.seq, d))

    def _corrupted(self, msg: Msg, frame: int, hop: int, attempt: int = 0) -> bool:
        """Whether this frame is hit by a bit error on this hop: a draw keyed by the seed, the
        flow's name, the message and the frame, never by the order of events."""
        if not self._loss:
            return False
        key = f"{self._seed}/{self.flows[msg.flow].name}/{msg.seq}/{frame}/{hop}/{attempt}"
        u = int.from_bytes(blake2b(key.encode(), digest_size=8).digest(), "little") / 2.0**64
        return u < self._loss

    def _drop(self, t: int, msg: Msg, reason: str, where: str) -> None:
        self.counts[reason] += 1
        d = Drop(self.flows[msg.flow], msg.seq, msg.t, t, reason, where, msg.data)
        heappush(self._drops, (t, msg.rank, msg.seq, d))

    def _nodes(self, which: str = "src") -> list[str]:
        """Node names in the order of their highest-priority flow (a defined order)."""
        names: list[str] = []
        for i in self.order:
            f = self.flows[i]
            for n in ((f.src,) if which == "src" else (f.src, f.dst) if which == "all"
                      else (f.dst,)):
                if n not in names:
                    names.append(n)
        return names


def _run_one(ev: list[tuple]) -> None:
    item = heappop(ev)
    item[6](item[0], item[7])


class Rate:
    """Transmission times at a bit rate, exact: ceil(bits / rate) in picoseconds, cached."""

    __slots__ = ("_cache", "_rate")

    def __init__(self, bit_rate: float):
        self._rate = Fraction(bit_rate)
        self._cache: dict[int, int] = {}

    def ps(self, bits: int) -> int:
        v = self._cache.get(bits)
        if v is None:
            v = self._cache[bits] = math.ceil(bits * PS / self._rate)
        return v
