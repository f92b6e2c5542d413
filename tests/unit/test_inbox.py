"""The node thread's inbox: order, timeouts that hold, and no lost wake-up."""

from __future__ import annotations

import signal
import sys
import threading
import time

from etc_cosim.wire.inbox import Inbox


def test_items_come_out_in_order_and_an_empty_get_times_out():
    box: Inbox[int] = Inbox()
    for i in range(3):
        box.put(i)
    assert [box.get(0.0), box.get(None), box.get(1.0)] == [0, 1, 2]
    for timeout in (0.0, -1.0):
        t = time.perf_counter()
        assert box.get(timeout) is None
        assert time.perf_counter() - t < 0.05
    t = time.perf_counter()
    assert box.get(0.05) is None
    assert 0.05 <= time.perf_counter() - t < 0.5


def test_a_waiting_get_wakes_for_a_put_from_another_thread():
    for timeout in (None, 5.0):
        box: Inbox[str] = Inbox()
        got: list[str | None] = []
        waiter = threading.Thread(target=lambda b=box, g=got, t=timeout: g.append(b.get(t)),
                                  daemon=True)
        waiter.start()
        time.sleep(0.05)            # the waiter is asleep by now
        t = time.perf_counter()
        box.put("news")
        waiter.join(2.0)
        assert got == ["news"], f"timeout {timeout}: the waiter was not woken"
        assert time.perf_counter() - t < 1.0


def test_a_signal_during_the_wait_does_not_turn_the_timeout_into_forever():
    """queue.SimpleQueue.get(timeout=0.01) waits here until the put 3 s later: a signal
    handler that runs past the deadline makes its recomputed timeout negative, i.e. infinite."""
    box: Inbox[None] = Inbox()
    box.put(None)
    box.get(0.0)            # the state a running node is in: something came and was taken

    def slow_handler(_signum: int, _frame: object) -> None:
        t = time.perf_counter()
        while time.perf_counter() - t < 0.03:
            pass

    rescue = threading.Timer(3.0, box.put, (None,))
    old = signal.signal(signal.SIGALRM, slow_handler)
    try:
        rescue.start()
        signal.setitimer(signal.ITIMER_REAL, 0.005)
        t = time.perf_counter()
        assert box.get(0.01) is None
        waited = time.perf_counter() - t
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        rescue.cancel()
    assert waited < 1.0, f"a 10 ms wait took {waited:.2f} s"


def test_many_producers_lose_no_item_and_no_wake_up():
    box: Inbox[tuple[int, int]] = Inbox()
    producers, each = 4, 5000

    def produce(p: int) -> None:
        for i in range(each):
            box.put((p, i))

    threads = [threading.Thread(target=produce, args=(p,)) for p in range(producers)]
    switch = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)     # threads interleave between any two steps of a put
    try:
        for th in threads:
            th.start()
        got: list[tuple[int, int]] = []
        deadline = time.monotonic() + 30
        while len(got) < producers * each and time.monotonic() < deadline:
            item = box.get(1.0)   # a lost wake-up shows as a 1 s gap, many as the deadline
            if item is not None:
                got.append(item)
        for th in threads:
            th.join()
    finally:
        sys.setswitchinterval(switch)
    assert len(got) == producers * each
    for p in range(producers):
        assert [i for q, i in got if q == p] == list(range(each)), "each producer's order kept"
    assert box.get(0.0) is None
