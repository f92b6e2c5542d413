"""The observer node: one estimate w_hat (19) for every measurement, in sample order."""

from __future__ import annotations

from common import build
from common.config import Scenario
from common.endpoint import Out
from common.keys import ESTIMATE, MEASUREMENT
from common.messages import Estimate, Measurement, Message, Rejected
from observer.fxo import FixedTimeObserver, ObserverGains


class ObserverNode:
    name: str = "observer"
    subscriptions: tuple[str, ...] = (MEASUREMENT,)
    publications: tuple[str, ...] = (ESTIMATE,)

    def __init__(self, sc: Scenario):
        o = sc.observer
        gains = ObserverGains(o.lambda1, o.lambda2, o.eps1, o.eps1p, o.eps1pp, o.eps2, o.eps2p,
                              o.eps2pp, o.gamma)
        self.fxo = FixedTimeObserver(build.arm_model(sc), gains, sc.run.period_s, o.chi1_update)
        self._next_k: int | None = None   # the first measurement sets it: one may join mid-run

    def start(self) -> list[Out]:
        return []

    def lost(self, link: str, msg: Message) -> list[Out]:
        return []   # the plant-side bus is not impaired: never called

    def handle(self, link: str, msg: Message) -> list[Out]:
        assert type(msg) is Measurement
        if self._next_k is not None and msg.k != self._next_k:
            raise Rejected("stale", f"measurement k = {msg.k}, expected {self._next_k}")
        self._next_k = msg.k + 1
        w_hat = self.fxo.update(msg.q, msg.qd, msg.qdd, msg.tau)
        return [(ESTIMATE, None, Estimate(msg.k, w_hat))]
