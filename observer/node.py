"""The observer node: one estimate w_hat (19) for every measurement, in sample order (w_hat = 0
with the observer switched off)."""

from __future__ import annotations

from etc_cosim.observer.fxo import FixedTimeObserver, NoObserver
from etc_cosim.protocol import (
    ESTIMATE,
    MEASUREMENT,
    OBSERVER,
    Estimate,
    Measurement,
    Message,
    Out,
    Rejected,
)


class ObserverNode:
    name: str = OBSERVER
    subscriptions: tuple[str, ...] = (MEASUREMENT,)
    publications: tuple[str, ...] = (ESTIMATE,)
    answers_repeats = True      # a measurement sent again gets the same estimate again

    def __init__(self, fxo: FixedTimeObserver | NoObserver):
        self.fxo = fxo
        self._next_k: int | None = None   # the first measurement sets it: one may join mid-run

    def start(self) -> list[Out]:
        return []

    def lost(self, link: str, msg: Message) -> list[Out]:
        return []   # the plant-side bus is not impaired: never called

    def handle(self, link: str, msg: Message) -> list[Out]:
        if type(msg) is not Measurement:
            raise Rejected("kind", f"{type(msg).__name__} on the {link} link")
        if self._next_k is not None and msg.k != self._next_k:
            raise Rejected("stale" if msg.k < self._next_k else "future",
                           f"measurement k = {msg.k}, expected {self._next_k}")
        self._next_k = msg.k + 1
        w_hat = self.fxo.update(msg.q, msg.qd, msg.qdd, msg.tau)
        return [(ESTIMATE, None, Estimate(msg.k, w_hat))]
