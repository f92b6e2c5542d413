"""Run a scenario on a transport and gather what the report needs."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from common import build, memory, report
from common.config import Scenario
from common.endpoint import Endpoint
from common.keys import Keys
from common.schema import Codec
from controller.node import ControllerNode
from observer.node import ObserverNode
from plant.node import PlantNode


@dataclass
class Outcome:
    report: dict[str, Any]
    trace: dict[str, np.ndarray]


def run_memory(sc: Scenario) -> Outcome:
    """The reference run: all three nodes in this process on the in-memory bus."""
    n = sc.arm.n_joints
    codec, keys = Codec(sc.run.run_id, n), Keys(sc.run.run_id, n)
    plant = PlantNode(sc)
    endpoints = [Endpoint(node, codec, keys, build.impairments(sc, node.subscriptions))
                 for node in (plant, ObserverNode(sc), ControllerNode(sc))]
    t0 = time.perf_counter()
    memory.run(endpoints)
    wall = time.perf_counter() - t0
    if not plant.done:
        raise RuntimeError(f"the run stalled at sample {plant.k} of {plant.samples}")
    trace = plant.trace.arrays()
    ledgers = {ep.node.name: ep.ledger.to_dict() for ep in endpoints}
    extra = {"plant": plant.counters()}
    return Outcome(report.build(sc, trace, ledgers, wall, "memory", extra), trace)
