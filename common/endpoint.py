"""Where a node meets a transport: decode and count what arrives, encode and count what leaves.

Both transports (the in-memory bus and Zenoh) run every node through an Endpoint, so the
node code, the wire bytes and the counters are the same whichever carries them.
"""

from __future__ import annotations

import contextlib
import logging
from typing import Protocol

from common.impair import LinkModel
from common.keys import Keys
from common.ledger import Ledger
from common.messages import Message, Rejected
from common.schema import Codec, SchemaError

log = logging.getLogger(__name__)

Out = tuple[str, int | None, Message]      # (link, joint or None, message)
Wire = tuple[str, bytes]                   # (key, payload)


class Node(Protocol):
    name: str
    subscriptions: tuple[str, ...]
    publications: tuple[str, ...]

    def start(self) -> list[Out]: ...

    def handle(self, link: str, msg: Message) -> list[Out]: ...

    def lost(self, link: str, msg: Message) -> list[Out]:
        """An impairment dropped `msg` on its way here."""
        ...


class Endpoint:
    def __init__(self, node: Node, codec: Codec, keys: Keys,
                 impair: dict[str, LinkModel] | None = None):
        self.node, self.codec, self.keys = node, codec, keys
        self.impair = impair or {}    # the receiving end of these links applies their fate
        self.ledger = Ledger()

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
            model = self.impair.get(link)
            if model is not None:
                return self._impaired(model, link, msg, len(payload))
            outs = self.node.handle(link, msg)
        except (SchemaError, Rejected) as exc:
            self.ledger.count_rejected(link, exc.reason)
            log.debug("%s rejected a payload on %s: %s", self.node.name, key, exc)
            return []
        except ArithmeticError as exc:  # last line of defence: no payload may crash a node
            self.ledger.count_rejected(link, "arithmetic")
            log.warning("%s could not compute with a payload on %s: %s", self.node.name, key, exc)
            return []
        self.ledger.count_received(link, joint, len(payload))
        return self.outgoing(outs)

    def _impaired(self, model: LinkModel, link: str, msg: Message, nbytes: int) -> list[Wire]:
        j, seq = msg.joint, msg.seq  # type: ignore[union-attr]  # gated links only
        if model.lost(j, seq):
            self.ledger.lost[(link, j)] += 1
            return self.outgoing(self.node.lost(link, msg))
        outs = self.node.handle(link, msg)
        self.ledger.count_received(link, j, nbytes)
        if model.copies(j, seq) == 2:
            self.ledger.duplicated[(link, j)] += 1
            with contextlib.suppress(Rejected):   # refusing the copy is what should happen
                outs = outs + self.node.handle(link, msg)
        return self.outgoing(outs)

    def outgoing(self, outs: list[Out]) -> list[Wire]:
        """Encode and count what the node sends."""
        wires = []
        for link, joint, msg in outs:
            payload = self.codec.encode(msg)
            self.ledger.count_sent(link, joint, len(payload))
            wires.append((self.keys.key(link, joint), payload))
        return wires
