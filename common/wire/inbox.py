"""A node thread's inbox: what Zenoh's threads hand over, taken with a timeout that holds.

`queue.SimpleQueue.get(timeout=t)` can wait until the next put instead of t (CPython 3.11 to
3.13): when its wait ends with the queue still empty (a signal, or a lock it found free), it
recomputes the time left, and a time already past by a microsecond or more becomes a negative
timeout, which its lock takes as "wait forever". A thread preempted at that moment is enough.
A realtime plant waiting for its next deadline then waits for a message that nobody sends: the
run stalled for minutes, once every few dozen runs on a loaded machine. Here the wait is a
lock's `acquire(timeout=...)`, whose deadline survives signals and preemption.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections import deque
from typing import Generic, TypeVar

T = TypeVar("T")


class Inbox(Generic[T]):
    """Many producers, one consumer, in order; `get` returns None once its time is up."""

    def __init__(self) -> None:
        self._items: deque[T] = deque()
        self._bell = threading.Lock()   # released: something may have arrived since the last look
        self._bell.acquire()

    def put(self, item: T) -> None:
        self._items.append(item)
        if self._bell.locked():
            with contextlib.suppress(RuntimeError):   # another producer rang it just before
                self._bell.release()

    def poll(self) -> T | None:
        """The next item if there is one, at once."""
        return self._items.popleft() if self._items else None

    def get(self, timeout_s: float | None) -> T | None:
        items, bell = self._items, self._bell
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            if items:
                return items.popleft()
            if deadline is None:
                bell.acquire()
                continue
            left = deadline - time.monotonic()
            if left <= 0 or not bell.acquire(timeout=left):
                return self.poll()
