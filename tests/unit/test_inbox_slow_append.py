"""The inbox when a producer is slow inside `put`: what it appends keeps its place after its own
earlier items, nothing is lost, and a consumer waiting meanwhile wakes for it as soon as it is
in. The delay is real and placed exactly: the inbox's deque is one whose `append` of chosen
items waits (on an event, or a sleep) before it appends."""

from __future__ import annotations

import threading
import time
from collections import deque

from etc_cosim.wire.inbox import Inbox


class _SlowDeque(deque):
    """A deque whose `append` of an item in `hold` waits for `hold[item]` (an Event) or sleeps
    `hold[item]` seconds first; `entered` is set once a held append has started."""

    def __init__(self, hold: dict):
        super().__init__()
        self.hold, self.entered = hold, threading.Event()

    def append(self, item) -> None:
        delay = self.hold.get(item)
        if delay is not None:
            self.entered.set()
            if isinstance(delay, threading.Event):
                assert delay.wait(5.0), "never released"
            else:
                time.sleep(delay)
        super().append(item)


def _slow_inbox(hold: dict) -> tuple[Inbox, _SlowDeque]:
    box: Inbox = Inbox()
    box._items = items = _SlowDeque(hold)
    return box, items


def test_a_producer_held_inside_put_keeps_its_order_and_loses_nothing():
    release = threading.Event()
    box, items = _slow_inbox({("a", 1): release})
    got: list = []

    def a() -> None:
        for i in range(4):
            box.put(("a", i))          # ("a", 1) waits inside put until B is done

    def b() -> None:
        items.entered.wait(5.0)
        for i in range(10):
            box.put(("b", i))
        while len(got) < 11:           # a0 and b0..b9 taken while a1 is still held
            time.sleep(0.001)
        release.set()

    threads = [threading.Thread(target=f, daemon=True) for f in (a, b)]
    for th in threads:
        th.start()
    deadline = time.monotonic() + 10
    while len(got) < 14 and time.monotonic() < deadline:
        item = box.get(1.0)
        if item is not None:
            got.append(item)
    for th in threads:
        th.join(5.0)
    assert [i for p, i in got if p == "a"] == [0, 1, 2, 3]
    assert [i for p, i in got if p == "b"] == list(range(10))
    assert got[0] == ("a", 0) and got[1:11] == [("b", i) for i in range(10)]
    assert box.get(0.0) is None


def test_a_consumer_waiting_wakes_once_a_slow_append_is_in():
    for timeout in (None, 5.0):
        box, _ = _slow_inbox({"late": 0.05})
        got: list = []
        waiter = threading.Thread(target=lambda b=box, t=timeout, g=got: g.append(b.get(t)),
                                  daemon=True)
        waiter.start()
        time.sleep(0.05)                      # the consumer is asleep in get by now
        t = time.perf_counter()
        box.put("late")                       # 50 ms inside the append
        waiter.join(2.0)
        assert got == ["late"], f"timeout {timeout}: the consumer was not woken"
        assert time.perf_counter() - t < 1.0, f"timeout {timeout}: woken only at its deadline"


def test_poll_and_get_take_the_oldest_first():
    box: Inbox[int] = Inbox()
    for i in range(4):
        box.put(i)
    assert [box.poll(), box.get(0.0), box.poll(), box.get(None), box.poll()] == [0, 1, 2, 3,
                                                                                 None]
