"""Where a node meets a transport: decode and count what arrives, encode and count what leaves.

Both transports (the in-memory bus and Zenoh) run every node through an Endpoint, so the
node code, the wire bytes and the counters are the same whichever carries them.

Delivery is at least once, handling idempotent: a message can die with a router, so the plant
publishes again what is unanswered, under the same sample index or sequence number. An endpoint
that receives again the last message it handled on a key drops the repeat (counted as
deduplicated) and, for a node that answers (`answers_repeats`: observer, controller), sends again
the answer it gave (counted as re-sent): a repeat never reaches the node, so it cannot change the
run.
"""

from __future__ import annotations

import contextlib
import heapq
import logging
from collections.abc import Callable

from etc_cosim.protocol import Message, Node, Out, Rejected, ident
from etc_cosim.wire.impair import LinkModel
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.ledger import Ledger
from etc_cosim.wire.schema import Codec, SchemaError

log = logging.getLogger(__name__)

Wire = tuple[str, bytes]                   # (key, payload)


class Endpoint:
    def __init__(self, node: Node, codec: Codec, keys: Keys,
                 impair: dict[str, LinkModel] | None = None,
                 wall_clock: Callable[[], float] | None = None):
        self.node, self.codec, self.keys = node, codec, keys
        self.impair = impair or {}    # the receiving end of these links applies their fate
        self.ledger = Ledger()
        # On a wall clock, delayed messages wait here (due time, order, link, message, bytes,
        # copies); in lockstep the plant applies delays in virtual time instead.
        self.wall_clock = wall_clock
        self._held: list[tuple[float, int, str, Message, int, int]] = []
        self._order = 0
        # told of every message handed to the node (link, joint, lost on the way)
        self.observe: Callable[[str, int | None, bool], None] | None = None
        # per key: the identity (k or seq) of the last message handled, and what answered it
        self._last: dict[tuple[str, int | None], int] = {}
        self._answer: dict[tuple[str, int | None], list[Wire]] = {}
        self._answers = bool(getattr(node, "answers_repeats", False))

    def start(self) -> list[Wire]:
        return self.outgoing(self.node.start())

    def deliver(self, key: str, payload: bytes) -> list[Wire]:
        """Hand one payload that arrived on `key` to the node; return what it sends back."""
        route = self.keys.route(key)
        if route is None:
            self.ledger.count_rejected("unknown", "key")
            return []
        link, joint = route
        try:
            msg = self.codec.decode(link, payload, joint)
            key_ident = ident(msg)
            if self._last.get((link, joint)) == key_ident:
                return self._repeat(link, joint)
            if self.impair and (model := self.impair.get(link)) is not None:
                wires = self._impaired(model, link, msg, len(payload))
                self._handled(link, joint, key_ident, wires)
                return wires
            outs = self.node.handle(link, msg)
            if self.observe is not None:
                self.observe(link, joint, False)
        except (SchemaError, Rejected) as exc:
            self.ledger.count_rejected(link, exc.reason, joint)
            log.debug("%s rejected a payload on %s: %s", self.node.name, key, exc)
            return []
        except ArithmeticError as exc:  # last line of defence: no payload may crash a node
            self.ledger.count_rejected(link, "arithmetic", joint)
            log.warning("%s could not compute with a payload on %s: %s", self.node.name, key, exc)
            return []
        self.ledger.count_received(link, joint, len(payload))
        wires = self.outgoing(outs)
        self._handled(link, joint, key_ident, wires)
        return wires

    def _handled(self, link: str, joint: int | None, ident: int, wires: list[Wire]) -> None:
        self._last[(link, joint)] = ident
        if self._answers:
            self._answer[(link, joint)] = wires

    def _repeat(self, link: str, joint: int | None) -> list[Wire]:
        """The last message of this key, again: drop it; a node that answers answers again."""
        self.ledger.deduplicated[(link, joint)] += 1
        wires = self._answer.get((link, joint), [])
        for key, _ in wires:
            self.ledger.resent[self.keys.route(key) or ("unknown", None)] += 1
        return wires

    def resend(self, outs: list[Out]) -> list[Wire]:
        """Encode again what the node sent before (same k, same seq), counted as re-sent."""
        wires = []
        for link, joint, msg in outs:
            self.ledger.resent[(link, joint)] += 1
            wires.append((self.keys.key(link, joint), self.codec.encode(msg)))
        return wires

    def _impaired(self, model: LinkModel, link: str, msg: Message, nbytes: int) -> list[Wire]:
        j, seq = msg.joint, msg.seq  # type: ignore[union-attr]  # gated links only
        if model.lost(j, seq):
            self.ledger.lost[(link, j)] += 1
            if self.observe is not None:
                self.observe(link, j, True)
            return self.outgoing(self.node.lost(link, msg))
        copies = model.copies(j, seq)
        if self.wall_clock is not None and (delay := model.delay_s(j, seq)) > 0:
            heapq.heappush(self._held, (self.wall_clock() + delay, self._order, link, msg,
                                        nbytes, copies))
            self._order += 1
            return []
        return self.outgoing(self._handle_copies(link, msg, nbytes, copies))

    def _handle_copies(self, link: str, msg: Message, nbytes: int, copies: int) -> list[Out]:
        outs = self.node.handle(link, msg)
        if self.observe is not None:
            self.observe(link, msg.joint, False)  # type: ignore[union-attr]
        self.ledger.count_received(link, msg.joint, nbytes)  # type: ignore[union-attr]
        if copies == 2:
            self.ledger.duplicated[(link, msg.joint)] += 1   # type: ignore[union-attr]
            with contextlib.suppress(Rejected):   # refusing the copy is what should happen
                outs = outs + self.node.handle(link, msg)
        return outs

    def next_due(self) -> float | None:
        """When the next held message is due (wall clock), if any."""
        return self._held[0][0] if self._held else None

    def release(self) -> list[Wire]:
        """Hand the node every held message whose time has come."""
        outs: list[Out] = []
        while self._held and self.wall_clock is not None and self._held[0][0] <= self.wall_clock():
            _, _, link, msg, nbytes, copies = heapq.heappop(self._held)
            try:
                outs += self._handle_copies(link, msg, nbytes, copies)
            except (Rejected, ArithmeticError) as exc:
                self.ledger.count_rejected(link, getattr(exc, "reason", "arithmetic"),
                                           msg.joint)  # type: ignore[union-attr]
        return self.outgoing(outs)

    def outgoing(self, outs: list[Out]) -> list[Wire]:
        """Encode and count what the node sends."""
        wires = []
        for link, joint, msg in outs:
            payload = self.codec.encode(msg)
            self.ledger.count_sent(link, joint, len(payload))
            wires.append((self.keys.key(link, joint), payload))
        return wires
