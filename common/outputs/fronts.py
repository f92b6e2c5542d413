"""What a front is made of: Pareto-optimal points, the fewest messages that reach a tracking
level, and one front read at another's point. Pure functions of measured (cost, cost) pairs,
every cost minimised; `etc-cosim front` (`etc_cosim.shell.front`) applies them per trigger kind.

- A point is Pareto-optimal when no other point is at least as good on both costs and better on
  one. Points equal on both costs do not dominate each other: all of them are on the front. A
  point with a NaN cost (a failed run) is never on it.
- The fewest messages to reach a level are those of the cheapest *measured* point whose IAE is at
  most the level: nothing is interpolated, and a kind none of whose points reaches the level has
  no answer (None).
- Reading a front at a value (another kind's messages, or its IAE) interpolates between the two
  front points that bracket it, linearly in (log x, log y); outside the front's measured range
  there is no value (None): nothing is extrapolated.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

Point = tuple[float, float]


def _finite(p: Point) -> bool:
    return all(isinstance(v, int | float) and math.isfinite(v) for v in p)


def pareto(points: Sequence[Point]) -> list[bool]:
    """For each point (x, y), whether it is Pareto-optimal (both minimised; see the module)."""
    ok = [_finite(p) for p in points]
    out = []
    for i, (x, y) in enumerate(points):
        out.append(ok[i] and not any(
            ok[j] and x2 <= x and y2 <= y and (x2 < x or y2 < y)
            for j, (x2, y2) in enumerate(points)))
    return out


def front(points: Sequence[Point]) -> list[int]:
    """The indices of the Pareto-optimal points, by x ascending (y is then descending; equal
    points in their given order)."""
    on = pareto(points)
    return sorted((i for i, o in enumerate(on) if o), key=lambda i: (points[i][0], points[i][1]))


def fewest_to_reach(points: Sequence[Point], level: float) -> float | None:
    """The smallest x among the measured points whose y is at most `level`; None if none is."""
    xs = [x for x, y in points if _finite((x, y)) and y <= level]
    return min(xs) if xs else None


def read(points: Sequence[Point], x0: float) -> float | None:
    """The y of the front of `points` at x = x0, interpolated linearly in (log x, log y) between
    the front points that bracket x0; None outside the front's x range (or with a cost <= 0)."""
    line = [points[i] for i in front(points)]
    if not line or not x0 > 0 or any(x <= 0 or y <= 0 for x, y in line):
        return None
    for (xa, ya), (xb, yb) in itertools.pairwise(line):
        if xa <= x0 <= xb:
            if xa == x0:
                return ya
            if xb == x0:
                return yb
            w = (math.log(x0) - math.log(xa)) / (math.log(xb) - math.log(xa))
            return math.exp(math.log(ya) + w * (math.log(yb) - math.log(ya)))
    return line[0][1] if line[0][0] == x0 else None


def read_inverse(points: Sequence[Point], y0: float) -> float | None:
    """The x of the front of `points` at y = y0 (the front's y falls as x grows), interpolated as
    `read` does; None outside the front's y range."""
    swapped = [(y, x) for x, y in points]
    # the front of the swapped points is the same set of points (dominance is symmetric in the
    # two costs), so reading it at y0 reads the same front the other way round
    return read(swapped, y0)
