"""The hot link (transport.py): the node's thread reads the link it hears every sample itself,
and everything else rings it. Real sessions on a real router."""

from __future__ import annotations

import signal
import threading
import time

import zenoh

from etc_cosim.wire.keys import Keys
from etc_cosim.wire.transport import DATA, HEARTBEAT_S, WAKE, Fabric, NetConfig, open_session

KEYS = Keys("hot", 2)


def _plant_fabric(session: zenoh.Session, heartbeat_s: float = HEARTBEAT_S) -> Fabric:
    fabric = Fabric(session, KEYS, "plant", heartbeat_s=heartbeat_s)
    fabric.subscribe([KEYS.estimate, KEYS.subscription("command")], hot=KEYS.estimate)
    return fabric


def _next_data(fabric: Fabric, timeout_s: float) -> tuple[int, str, bytes] | None:
    """The next control-link item, past the liveliness news of the sessions."""
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        item = fabric.next(left)
        if item is None or item[0] in (DATA, WAKE):
            return item
    return None


def _settle(pub: zenoh.Publisher) -> None:
    deadline = time.monotonic() + 10
    while not pub.matching_status.matching:  # type: ignore[attr-defined]
        assert time.monotonic() < deadline
        time.sleep(0.01)


def test_every_payload_from_the_network_reaches_the_node_even_an_empty_one(router):
    """Only this process's own rings (empty, with its secret) are swallowed: an empty payload
    from outside, with or without an attachment, goes to the node to be refused and counted."""
    net = NetConfig("client", (), (router.endpoint,))
    with open_session(net) as a, open_session(net) as b:
        fabric = _plant_fabric(a)
        pub = b.declare_publisher(KEYS.estimate)
        _settle(pub)
        pub.put(b"")
        pub.put(b"", attachment=b"\0" * 16)
        pub.put(b"abc")
        got = [_next_data(fabric, 5.0) for _ in range(3)]
        fabric.close()
    assert got == [(DATA, KEYS.estimate, b""), (DATA, KEYS.estimate, b""),
                   (DATA, KEYS.estimate, b"abc")]


def test_what_arrives_on_another_link_wakes_a_hot_wait_at_once(router):
    net = NetConfig("client", (), (router.endpoint,))
    with open_session(net) as a, open_session(net) as b:
        fabric = _plant_fabric(a, heartbeat_s=30.0)     # only a ring can wake it in time
        key = KEYS.key("command", 1)
        pub = b.declare_publisher(key)
        _settle(pub)
        while fabric.next(0.0) is not None:   # the liveliness news so far
            pass
        threading.Timer(0.2, pub.put, (b"cmd",)).start()
        t = time.monotonic()
        item = _next_data(fabric, 60.0)
        waited = time.monotonic() - t
        fabric.close()
    assert item == (DATA, key, b"cmd")
    assert waited < 2.0, f"a command waited {waited:.1f} s for the node"


def test_a_hot_wait_times_out_and_a_signal_handler_ends_it(router):
    net = NetConfig("client", (), (router.endpoint,))
    with open_session(net) as a, open_session(net) as b:
        fabric = _plant_fabric(a)
        rescue = threading.Timer(10.0, b.put, (KEYS.estimate, b"rescue"))
        rescue.start()                        # so that a broken heartbeat fails, not hangs
        try:
            while fabric.next(0.0) is not None:
                pass
            t = time.monotonic()
            assert fabric.next(0.1) is None
            timed_out = time.monotonic() - t
            old = signal.signal(signal.SIGALRM, lambda *_: fabric.wake())
            try:
                signal.setitimer(signal.ITIMER_REAL, 0.2)
                t = time.monotonic()
                woken = _next_data(fabric, 60.0)
                signalled = time.monotonic() - t
            finally:
                signal.signal(signal.SIGALRM, old)
        finally:
            rescue.cancel()
            fabric.close()
    assert 0.1 <= timed_out < 1.0, f"next(0.1) returned after {timed_out:.2f} s"
    assert woken is not None and woken[0] == WAKE
    assert signalled < 1.0, f"the signal's wake-up took {signalled:.2f} s"
