"""The trigger policies: at each sample, per joint and per loop, whether the loop is sampled now.

Every policy is one small class with one method, called by the sensor (`plant/sensor.py`) once
per sample for ETM-p and once for ETM-nu of each joint:

    fire(e, y, z, part, force) -> bool

e      the loop's error now: e_p = x - x_d (24), or e_nu = nu - alpha_nu (34)
y      the value the loop measures: q for ETM-p, q' for ETM-nu
z      the paper's measurement error (27)/(37): phi(e(t)) - phi(e(t_k)), t_k the last event
part   the state part of the paper's threshold: k_a |e|^a + k_b |e|^b + k_lin |e| (28)/(38)
force  fire whatever the rule says (t = 0, ETC off, a re-sample, a resynchronisation)

A policy keeps its own memory (the value at its last event, a counter, eta) and updates it
whenever it fires, forced or not. The sensor keeps phi(e(t_k)), which the law needs anyway.
"""

from __future__ import annotations

from typing import Protocol

from etc_cosim.core.triggers.deadband import Deadband
from etc_cosim.core.triggers.dynamic import Dynamic
from etc_cosim.core.triggers.paper import Paper
from etc_cosim.core.triggers.periodic import Periodic
from etc_cosim.core.triggers.relative import Relative


class Trigger(Protocol):
    def fire(self, e: float, y: float, z: float, part: float, force: bool) -> bool: ...


KINDS: dict[str, type] = {"paper": Paper, "periodic": Periodic, "relative": Relative,
                          "dynamic": Dynamic, "deadband": Deadband}

__all__ = ["KINDS", "Deadband", "Dynamic", "Paper", "Periodic", "Relative", "Trigger"]
