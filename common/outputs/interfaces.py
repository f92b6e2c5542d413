"""Bytes and packets on the wire: Linux interface counters, read before and after a run.

Counters come from /sys/class/net/<if>/statistics, in the interface's own network namespace
(`ip netns exec NS cat ...` when one is named), so they include Zenoh's framing, TCP/IP headers,
acknowledgements, keep-alives and declarations: everything a network engineer would see.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

FIELDS = ("rx_bytes", "tx_bytes", "rx_packets", "tx_packets")


@dataclass(frozen=True)
class Interface:
    name: str
    netns: str | None = None

    @classmethod
    def parse(cls, text: str) -> Interface:
        """`eth0` or `veth0@namespace`."""
        name, _, ns = text.partition("@")
        return cls(name, ns or None)

    def __str__(self) -> str:
        return f"{self.name}@{self.netns}" if self.netns else self.name


def read(iface: Interface) -> dict[str, int]:
    paths = [f"/sys/class/net/{iface.name}/statistics/{f}" for f in FIELDS]
    if iface.netns is None:
        values = [Path(p).read_text() for p in paths]
    else:
        out = subprocess.run(["ip", "netns", "exec", iface.netns, "cat", *paths],
                             capture_output=True, text=True, check=True, timeout=10).stdout
        values = out.split()
    return {f: int(v) for f, v in zip(FIELDS, values, strict=True)}


def delta(before: dict[str, int], after: dict[str, int]) -> dict[str, int]:
    d = {f: after[f] - before[f] for f in FIELDS}
    d["bytes"] = d["rx_bytes"] + d["tx_bytes"]
    d["packets"] = d["rx_packets"] + d["tx_packets"]
    return d


def format_table(rows: list[tuple[str, str, dict[str, int]]]) -> str:
    """rows: (label, interface, delta)."""
    lines = [f"{'run':22}{'interface':26}{'wire bytes':>14}{'packets':>10}"]
    for label, iface, d in rows:
        lines.append(f"{label:22}{iface:26}{d['bytes']:>14d}{d['packets']:>10d}")
    return "\n".join(lines)
