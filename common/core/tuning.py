"""Tuned baselines: numbers computed from the scenario, never typed in.

- `matched_gain`: the gain k of a linear law phi(e) = -k e matched to another law's stiffness over
  an error range: the least-squares fit of log(k |e|) to log(part(|e|)) with log |e| uniform over
  [lo, hi], part the law's state part (its output without the floor k_0). The fit's k is the
  geometric mean of the secant stiffness part(e) / e over the range:

      log k = (1 / (log hi - log lo)) * integral of log(part(e) / e) d(log e)   over [lo, hi],

  evaluated with the trapezoid rule on `points` log-spaced errors.
- `periodic_at_budget`: the smallest sampling period N (in samples) at which periodic sampling of
  every joint sends no more messages than a measured run: n ceil(K / N) <= budget.
"""

from __future__ import annotations

import math

from etc_cosim.core.plugins import LoopLaw


def secant(law: LoopLaw, e: float) -> float:
    """part(e) / e: the law's secant stiffness at the error e > 0 (without its floor)."""
    return law.phi_and_part(e)[1] / e


def matched_gain(law: LoopLaw, lo: float, hi: float, points: int = 1001) -> float:
    """The linear gain matched to `law` over errors in [lo, hi] (see the module)."""
    if not (0.0 < lo < hi and math.isfinite(hi)):
        raise ValueError(f"range = [{lo!r}, {hi!r}]: needs 0 < lo < hi")
    if points < 2:
        raise ValueError(f"points = {points}: needs at least 2")
    a, b = math.log(lo), math.log(hi)
    step = (b - a) / (points - 1)
    logs = [math.log(secant(law, math.exp(a + i * step))) for i in range(points)]
    integral = step * (sum(logs) - 0.5 * (logs[0] + logs[-1]))
    return math.exp(integral / (b - a))


def periodic_at_budget(samples: int, joints: int, budget: int) -> int:
    """The smallest N >= 1 with joints * ceil(samples / N) <= budget (periodic sampling of every
    joint every N samples, from sample 0, sends ceil(samples / N) messages per joint)."""
    if budget < joints:
        raise ValueError(f"budget = {budget}: below one message per joint ({joints})")
    n = max(1, -(-samples * joints // budget))   # a lower bound: K n / N <= budget
    while joints * -(-samples // n) > budget:
        n += 1
    return n
