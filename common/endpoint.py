"""Where a node meets a transport: decode and count what arrives, encode and count what leaves.

Both transports (the in-memory bus and Zenoh) run every node through an Endpoint, so the
node code, the wire bytes and the counters are the same whichever carries them.
"""

from __future__ import annotations

import logging
from typing import Protocol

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


class Endpoint:
    def __init__(self, node: Node, codec: Codec, keys: Keys):
        self.node, self.codec, self.keys = node, codec, keys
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

    def outgoing(self, outs: list[Out]) -> list[Wire]:
        """Encode and count what the node sends."""
        wires = []
        for link, joint, msg in outs:
            payload = self.codec.encode(msg)
            self.ledger.count_sent(link, joint, len(payload))
            wires.append((self.keys.key(link, joint), payload))
        return wires
