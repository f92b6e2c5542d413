"""The ideal network: every message is delivered the instant it is sent, nothing is lost (the
behaviour of a run without a network model)."""

from __future__ import annotations

from dataclasses import dataclass

from etc_cosim.network.model import Common, Network
from etc_cosim.network.queues import Msg


@dataclass(frozen=True, kw_only=True)
class IdealParams(Common):
    model = "ideal"


class IdealNetwork(Network):
    def _submit(self, msg: Msg, payload: bytes | int) -> None:
        self._deliver(msg, msg.t, 0, 0)
