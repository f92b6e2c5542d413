"""The built-in trigger policies: at each sample, per joint and per loop, whether the loop is
sampled now. Each is one small class implementing `etc_cosim.core.plugins.Trigger`, registered by
name through this distribution's entry points (`etc_cosim.triggers`), exactly as a plugin's.

A policy keeps its own memory (the value at its last event, a counter, eta) and updates it
whenever it fires, forced or not. The sensor keeps phi(e(t_k)), which the law needs anyway.
"""

from __future__ import annotations

from etc_cosim.core.triggers.deadband import Deadband
from etc_cosim.core.triggers.dynamic import Dynamic, SlackBudget
from etc_cosim.core.triggers.paper import Paper
from etc_cosim.core.triggers.periodic import Periodic
from etc_cosim.core.triggers.relative import Relative

__all__ = ["Deadband", "Dynamic", "Paper", "Periodic", "Relative", "SlackBudget"]
