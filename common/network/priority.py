"""Priority ranks of the flows: a total order, used for CAN identifiers, priority queues and
every tie-break between messages of one instant.

- "arm": by (arm, link, joint): arm 0's traffic before arm 1's;
- "link": by (link, arm, joint): every arm's commands (say) before any arm's samples;
- "rate_monotonic": by period, shortest first (flows without one last), then as "arm".

Links rank by `link_order` (links not named come after, by name); joint -1 (a whole-arm
message) before joint 0. An explicit identifier per flow overrides the rule: ranks follow it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from etc_cosim.network.errors import ParamError, is_int

RULES = ("arm", "link", "rate_monotonic")


def ranking(flows: Sequence[Any], rule: str, link_order: Sequence[str] = (),
            identifiers: Mapping[Any, int] | None = None) -> list[int]:
    """Flow indices from the highest priority to the lowest."""
    if identifiers is not None:
        ids = []
        for f in flows:
            v = identifiers.get(f)
            if v is None or not is_int(v) or v < 0:
                raise ParamError("identifiers", v, f"flow {f.name} needs an integer id >= 0")
            ids.append(v)
        if len(set(ids)) != len(ids):
            raise ParamError("identifiers", sorted(ids), "two flows share an identifier")
        return sorted(range(len(flows)), key=lambda i: ids[i])

    def link_rank(link: str) -> tuple[int, str]:
        return (link_order.index(link), "") if link in link_order else (len(link_order), link)

    if rule not in RULES:
        raise ParamError("priority", rule, f"expected one of {', '.join(map(repr, RULES))}")

    def key(f: Any) -> tuple:
        by_arm = (f.arm, link_rank(f.link), f.joint)
        if rule == "link":
            return (link_rank(f.link), f.arm, f.joint)
        if rule == "rate_monotonic":
            return (f.period_s is None, f.period_s or 0.0, *by_arm)
        return by_arm

    return sorted(range(len(flows)), key=lambda i: key(flows[i]))
