"""Switched Ethernet: one full-duplex link per node to a store-and-forward switch.

A node's queue feeds its uplink (the queue's policy picks the next frame); a frame reaches the
switch once its last bit has (transmission + the link's propagation), waits switch_latency_s,
and joins the FIFO of the destination's output port, which holds at most port_depth frames
besides the one being sent: a frame that finds it full is dropped ("overflow" at
"switch:<node>") and so is its message (its other frames still take their links). A frame hit
by a bit error (`loss`, per link) is discarded where it arrives and its message lost ("loss" at
the link). Both directions of a link are independent. A frame is on the wire for
38 + max(payload, 46) bytes (preamble and SFD, header, FCS, the inter-frame gap, padding); a
message longer than mtu - header_bytes goes as several frames, each with header_bytes of
protocol headers (e.g. 28 for IPv4 and UDP) inside its payload.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from etc_cosim.network import frames
from etc_cosim.network.errors import ParamError, check, check_int, check_seconds
from etc_cosim.network.model import ADMIT, START, Busy, Flow, Network, Queued, Rate, to_ps
from etc_cosim.network.queues import FifoQueue, Msg, PriorityQueue, make_queue


@dataclass(frozen=True, kw_only=True)
class EthernetParams(Queued):
    """bit_rate of every link; port_depth frames per output port; propagation_s per link
    (link_propagation_s overrides it for the links of the nodes it names)."""

    model = "ethernet"
    bit_rate: float = 100e6
    mtu: int = 1500
    header_bytes: int = 0
    port_depth: int = 64
    switch_latency_s: float = 0.0
    link_propagation_s: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        check_int("mtu", self.mtu, frames.ETH_MIN_PAYLOAD)
        check_int("header_bytes", self.header_bytes, 0)
        check(self.header_bytes < self.mtu, "header_bytes", self.header_bytes,
              f"leaves no room for data in an mtu of {self.mtu}")
        check_int("port_depth", self.port_depth, 1)
        check_seconds("switch_latency_s", self.switch_latency_s)
        for item in self.link_propagation_s:
            check(isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str),
                  "link_propagation_s", item, "expected (node, seconds) pairs")
            check_seconds(f"link_propagation_s[{item[0]!r}]", item[1])


class _Link:
    """One direction of a link: what waits for it and the time it is free."""

    __slots__ = ("busy", "free", "name", "no", "prop", "q", "scheduled")

    def __init__(self, name: str, no: int, q: FifoQueue | PriorityQueue, prop: int):
        self.name, self.no, self.q, self.prop = name, no, q, prop
        self.free = 0
        self.scheduled = False
        self.busy = Busy()


class _Port(_Link):
    """A switch output port: a FIFO of frames, (message, frame index)."""

    __slots__ = ("depth", "fifo")

    def __init__(self, name: str, no: int, depth: int, prop: int):
        super().__init__(name, no, FifoQueue(1), prop)
        self.depth = depth
        self.fifo: deque[tuple[Msg, int]] = deque()


class EthernetNetwork(Network):
    def __init__(self, params: EthernetParams, flows: list[Flow] | tuple[Flow, ...],
                 identifiers: dict[Flow, int] | None = None):
        super().__init__(params, flows, identifiers)
        self.p = params
        self.rate = Rate(params.bit_rate)
        nodes = self._nodes("all")
        props = dict(params.link_propagation_s)
        for name in props:
            if name not in nodes:
                raise ParamError("link_propagation_s", name, "names no node of the flows")
        prop = {n: to_ps(props.get(n, params.propagation_s)) for n in nodes}
        self._sw = to_ps(params.switch_latency_s)
        senders, receivers = self._nodes("src"), self._nodes("dst")
        self.up = {n: _Link(f"up:{n}", k, make_queue(params.queue_policy, params.queue_depth),
                            prop[n]) for k, n in enumerate(senders)}
        self.down = {n: _Port(f"down:{n}", k, params.port_depth, prop[n])
                     for k, n in enumerate(receivers)}
        self._up = [self.up[f.src] for f in self.flows]
        self._down = [self.down[f.dst] for f in self.flows]
        self.media = {ln.name: ln.busy for ln in (*self.up.values(), *self.down.values())}
        self._frames: dict[int, tuple[int, ...]] = {}

    def wire_bytes(self, size: int) -> list[int]:
        """Bytes on the wire of each frame of a message of `size` bytes."""
        h = self.p.header_bytes
        return [frames.ethernet_wire_bytes(h + c) for c in frames.chunks(size, self.p.mtu - h)]

    def _submit(self, msg: Msg, payload: bytes | int) -> None:
        n = payload if isinstance(payload, int) else len(payload)
        fr = self._frames.get(n)
        if fr is None:
            fr = self._frames[n] = tuple(self.rate.ps(8 * b) for b in self.wire_bytes(n))
        msg.frames = fr
        msg.tx = sum(fr)
        self._at(msg.t, ADMIT, 0, msg.rank, msg.seq, 0, self._admit, msg)

    def _admit(self, t: int, msg: Msg) -> None:
        link = self._up[msg.flow]
        ok, gone = link.q.admit(msg)
        if gone is not None:
            self._drop(t, gone, "superseded", link.name)
        if not ok:
            self._drop(t, msg, "overflow", link.name)
            return
        if not link.scheduled:
            link.scheduled = True
            self._at(max(t, link.free), START, 0, link.no, 0, 0, self._send_up, link)

    def _send_up(self, t: int, link: _Link) -> None:
        link.scheduled = False
        msg, k = link.q.take()
        end = t + msg.frames[k]
        link.busy.add(t, end)
        link.free = end
        if self._loss and self._corrupted(msg, k, 0):
            self._lose(end, msg, link.name)      # the switch discards a bad FCS
        else:
            self._at(end + link.prop + self._sw, ADMIT, 1, msg.rank, msg.seq, k, self._arrive,
                     (msg, k))
        if len(link.q):
            link.scheduled = True
            self._at(end, START, 0, link.no, 0, 0, self._send_up, link)

    def _lose(self, t: int, msg: Msg, where: str) -> None:
        if not msg.lost:
            msg.lost = True
            self._drop(t, msg, "loss", where)

    def _arrive(self, t: int, item: tuple[Msg, int]) -> None:
        msg = item[0]
        port = self._down[msg.flow]
        q = port.fifo
        if len(q) >= port.depth:
            if not msg.lost:
                msg.lost = True
                self._drop(t, msg, "overflow", f"switch:{port.name[5:]}")
            return
        q.append(item)
        if not port.scheduled:
            port.scheduled = True
            self._at(max(t, port.free), START, 1, port.no, 0, 0, self._send_down, port)

    def _send_down(self, t: int, port: _Port) -> None:
        port.scheduled = False
        q = port.fifo
        msg, k = q.popleft()
        tx = msg.frames[k]
        end = t + tx
        port.busy.add(t, end)
        port.free = end
        if self._loss and self._corrupted(msg, k, 1):
            self._lose(end, msg, port.name)
        if k + 1 == len(msg.frames) and not msg.lost:
            up = self._up[msg.flow]
            self._deliver(msg, end + port.prop, msg.tx + tx, up.prop + self._sw + port.prop)
        if q:
            port.scheduled = True
            self._at(end, START, 1, port.no, 0, 0, self._send_down, port)
