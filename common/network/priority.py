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
            if not is_int(v) or v < 0:
                raise ParamError("identifiers", v, f"flow {f.name} needs an integer id >= 0")
            ids.append(v)
        if len(set(ids)) != len(ids):
            raise ParamError("identifiers", sorted(ids), "two flows share an identifier")
        return sorted(range(len(flows)), key=ids.__getitem__)

    def link_rank(link: str) -> tuple[int, str]:
        return (link_order.index(link), "") if link in link_order else (len(link_order), link)

    def arm_key(f: Any) -> tuple:
        return (f.arm, link_rank(f.link), f.joint)

    if rule == "arm":
        key = arm_key
    elif rule == "link":
        def key(f: Any) -> tuple:
            return (link_rank(f.link), f.arm, f.joint)
    elif rule == "rate_monotonic":
        def key(f: Any) -> tuple:
            return (f.period_s is None, f.period_s or 0.0, *arm_key(f))
    else:
        raise ParamError("priority", rule, f"expected one of {', '.join(map(repr, RULES))}")
    return sorted(range(len(flows)), key=lambda i: key(flows[i]))
