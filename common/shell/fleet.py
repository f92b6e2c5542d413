"""A networked run in one process: every arm's plant, observer and controller and the network
component on one in-memory bus, routed by key (the reference the Zenoh fleet must equal)."""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from etc_cosim.config import Scenario
from etc_cosim.outputs import report
from etc_cosim.outputs.progress import Progress
from etc_cosim.plant.node import PlantNode
from etc_cosim.protocol import NETWORK, PER_JOINT, Node
from etc_cosim.shell import wiring
from etc_cosim.shell.reference import Outcome, StalledError, plant_extra
from etc_cosim.wire.endpoint import Endpoint, Wire
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.schema import Codec
from etc_cosim.wire.switch import Switch

TICK_EVERY = 4096


class Receiver(Protocol):
    def deliver(self, key: str, payload: bytes) -> list[Wire]: ...


@dataclass
class FleetOutcome:
    arms: list[Outcome]                  # each arm's report, trace and ledgers
    network: dict[str, Any]              # the whole network's figures (Switch.summary)
    wall_time_s: float


def heard(keys: Keys, node: Node) -> list[str]:
    """The exact keys a node hears (its subscriptions, as delivered)."""
    out = []
    for link in node.subscriptions:
        if link in PER_JOINT:
            out += [keys.delivered(link, j) for j in range(len(keys.sample))]
        else:
            out.append(keys.subscription(link))
    return out


def run_fleet(sc: Scenario, progress: bool = False) -> FleetOutcome:
    """Run every arm of a networked scenario in this process."""
    arms = wiring.arm_scenarios(sc)
    codec = Codec(sc.run.run_id, sc.n_joints)
    sw = wiring.switch(sc)
    per_arm: list[tuple[Scenario, list[Endpoint]]] = []
    subs: dict[str, list[Receiver]] = {}
    plants: list[PlantNode] = []
    for a, asc in enumerate(arms):
        keys = sw.keys[a]
        plants.append(wiring.plant(asc))
        nodes: list[Node] = [plants[-1], wiring.observer(asc), wiring.controller(asc)]
        eps = [Endpoint(node, codec, keys) for node in nodes]
        for ep in eps:
            for key in heard(keys, ep.node):
                subs.setdefault(key, []).append(ep)
        per_arm.append((asc, eps))
    for key in sw.subscriptions:
        subs.setdefault(key, []).append(sw)
    bar = Progress(plants[0].samples, sc.run.period_s, enabled=progress)
    t0 = time.perf_counter()
    queue: deque[Wire] = deque()
    try:
        for _, eps in per_arm:
            for ep in eps:
                queue.extend(ep.start())
        delivered = 0
        while queue:
            key, payload = queue.popleft()
            for r in subs.get(key, ()):
                queue.extend(r.deliver(key, payload))
            delivered += 1
            if progress and delivered % TICK_EVERY == 0:
                bar.update(plants[0].k)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    for a, p in enumerate(plants):
        if not p.done:
            raise StalledError(f"arm {a}: the run stalled at sample {p.k} of {p.samples}; "
                               f"the network waits for {sw.awaiting()}")
    outs = [arm_outcome(asc, plants[a], {ep.node.name: ep.ledger.to_dict() for ep in eps}, sw,
                        a, wall, "memory")
            for a, (asc, eps) in enumerate(per_arm)]
    return FleetOutcome(outs, sw.summary(), wall)


def arm_outcome(sc: Scenario, plant: PlantNode, ledgers: dict[str, dict[str, Any]],
                sw: Switch | None, arm: int, wall: float, transport: str,
                net_report: dict[str, Any] | None = None) -> Outcome:
    """One arm's report and trace (`net_report`: the network's, when it ran elsewhere)."""
    ledgers = {**ledgers, NETWORK: sw.ledgers[arm].to_dict()} if sw is not None else ledgers
    extra = plant_extra(sc, plant)
    extra["network"] = sw.report(arm) if sw is not None else net_report
    if sc.fleet.arms >= 1:
        extra["fleet"] = {"arm": arm, "arms": sc.fleet.arms}
    trace: dict[str, np.ndarray] = plant.trace.arrays()
    return Outcome(report.build(sc, trace, ledgers, wall, transport, extra), trace, ledgers)
