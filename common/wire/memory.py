"""The in-memory transport: every node in one process, payloads carried as real bytes.

A FIFO of (key, payload) delivered to each subscribed endpoint, so the run is deterministic and
the byte counts are those of the wire. This is the reference run the Zenoh run must equal.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

from etc_cosim.wire.endpoint import Endpoint, Wire

TICK_EVERY = 4096   # deliveries between calls of `tick` (progress on a terminal)


def run(endpoints: list[Endpoint], tick: Callable[[], None] | None = None) -> None:
    """Run the nodes until no message is in flight."""
    subscribers: dict[str, list[Endpoint]] = {}
    for ep in endpoints:
        for link in ep.node.subscriptions:
            subscribers.setdefault(link, []).append(ep)
    route = endpoints[0].keys.route
    queue: deque[Wire] = deque()
    for ep in endpoints:
        queue.extend(ep.start())
    delivered = 0
    while queue:
        key, payload = queue.popleft()
        r = route(key)
        for ep in subscribers.get(r[0], ()) if r is not None else ():
            queue.extend(ep.deliver(key, payload))
        delivered += 1
        if tick is not None and delivered % TICK_EVERY == 0:
            tick()
