"""The reference run: all three nodes in one process on the in-memory bus."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from etc_cosim.config import Scenario
from etc_cosim.outputs import report
from etc_cosim.outputs.progress import Progress
from etc_cosim.plant.node import PlantNode
from etc_cosim.shell import wiring
from etc_cosim.wire import memory
from etc_cosim.wire.endpoint import Endpoint
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.schema import Codec


class StalledError(RuntimeError):
    """The in-memory run stopped before its last sample (nothing left in flight)."""


@dataclass
class Outcome:
    report: report.Report
    trace: dict[str, np.ndarray]
    ledgers: dict[str, dict[str, Any]]      # every node's counters, by node


def run_memory(sc: Scenario, progress: bool = False) -> Outcome:
    """Run the scenario in this process and return its report and trace (of its one arm: a
    fleet of several runs with `etc_cosim.shell.fleet.run_fleet`)."""
    if sc.networked:
        if sc.n_arms > 1:
            raise ValueError(f"fleet.arms = {sc.fleet.arms}: a fleet's runs come from "
                             "run_fleet, one outcome per arm")
        from etc_cosim.shell.fleet import run_fleet

        return run_fleet(sc, progress).arms[0]
    n = sc.n_joints
    codec, keys = Codec(sc.run.run_id, n), Keys(sc.run.run_id, n)
    plant = wiring.plant(sc)
    endpoints = [Endpoint(node, codec, keys, wiring.impairments(sc, node.subscriptions))
                 for node in (plant, wiring.observer(sc), wiring.controller(sc))]
    bar = Progress(plant.samples, sc.run.period_s, enabled=progress)
    t0 = time.perf_counter()
    try:
        memory.run(endpoints, tick=lambda: bar.update(plant.k))
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    if not plant.done:
        raise StalledError(f"the run stalled at sample {plant.k} of {plant.samples}")
    trace = plant.trace.arrays()
    ledgers = {ep.node.name: ep.ledger.to_dict() for ep in endpoints}
    return Outcome(report.build(sc, trace, ledgers, wall, "memory", plant_extra(sc, plant)),
                   trace, ledgers)


def plant_extra(sc: Scenario, plant: PlantNode) -> dict[str, Any]:
    """What a memory run's report says beyond its figures: the plant's counters, the arm and its
    limits, where it stopped and the faults it saw."""
    extra: dict[str, Any] = {"plant": plant.counters(),
                             **wiring.report_extra(sc, plant.arm.model)}
    if plant.stopped:
        extra["stopped"] = plant.stopped
    if plant.faults:
        extra["faults"] = {"events": plant.faults,
                           "on_controller_loss": sc.control.on_controller_loss}
    return extra
