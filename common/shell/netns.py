"""Network namespaces with a real bottleneck: N arm hosts and a controller host, each on a veth
to a switch namespace, links shaped by a Linux `tbf` qdisc.

    with netns.Topology(arms=3, shaping=netns.Shaping(1e6)) as topo:
        subprocess.run(topo.cmd(topo.ctrl, ["python", ...]))      # a process inside a namespace
        topo.stats(topo.switch, topo.port_to_ctrl)                 # what the qdisc let through

Layout (point-to-point /24 subnets; the switch namespace terminates every link, a Zenoh router
there forwards at the application level, so no IP forwarding is needed):

    arm i  eth0 10.200.i.2  <->  10.200.i.1  a<i>   switch
    ctrl   eth0 10.201.0.2  <->  10.201.0.1  ctrl   switch

As in the `ethernet` network model every node has one full-duplex link to the switch; a
`tbf` on an interface shapes what leaves it, so `up` shapes the hosts' egress (arm -> switch,
ctrl -> switch) and `down` the switch's output ports (switch -> ctrl: every arm's samples share
it; switch -> arm i). Shaping one end of a veth pair shapes what the other end receives.

Everything made is recorded as it is made and removed by `teardown`, always (on an error in the
middle of building too): deleting a namespace deletes its ends of the veth pairs, and a pair
dies with either end. Nothing outside the namespaces it creates is touched. Needs root and
iproute2 (`ip`, `tc`); `require()` says what is missing (NetnsError, a clear message for exit 2).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

SHAPES = ("all", "shared", "none")
ETH_OVERHEAD = 24       # bytes on an Ethernet wire beyond the frame the kernel sees: preamble
ETH_MPU = 84            # and SFD 8, FCS 4, gap 12; the smallest frame on the wire
MAX_ARMS = 250
ROUTER_PORT = 7447


class NetnsError(RuntimeError):
    """Namespaces cannot be made here (not root, no iproute2, no netns), or a step failed."""


@dataclass(frozen=True)
class Shaping:
    """A tbf qdisc: `rate_bps` bit/s, a bucket of `burst_bytes`, a queue of `limit_bytes`.

    `overhead`/`mpu` make tbf charge each packet as an Ethernet wire would (the kernel's
    packet has the 14-byte header but no preamble, FCS or gap), so a frame costs what the
    `ethernet` model's frame costs: 38 + max(payload, 46) bytes. The bucket must hold one
    full frame (1514 + overhead), or tbf drops such frames."""

    rate_bps: float
    burst_bytes: int = 1600
    limit_bytes: int = 1 << 20
    overhead: int = ETH_OVERHEAD
    mpu: int = ETH_MPU

    def __post_init__(self) -> None:
        if not self.rate_bps > 0:
            raise NetnsError(f"rate_bps = {self.rate_bps!r}: must be > 0")
        if self.burst_bytes < 1514 + self.overhead:
            raise NetnsError(f"burst_bytes = {self.burst_bytes!r}: must hold a full frame, "
                             f">= {1514 + self.overhead}")
        if self.limit_bytes < self.burst_bytes:
            raise NetnsError(f"limit_bytes = {self.limit_bytes!r}: must be >= burst_bytes "
                             f"({self.burst_bytes})")

    def tc_args(self) -> list[str]:
        return ["tbf", "rate", f"{self.rate_bps:.0f}bit", "burst", str(self.burst_bytes),
                "limit", str(self.limit_bytes), "overhead", str(self.overhead),
                "mpu", str(self.mpu)]


def require() -> None:
    """Raise NetnsError unless this process can make namespaces: root, `ip` and `tc`."""
    if os.geteuid() != 0:
        raise NetnsError("network namespaces need root (run as root or with sudo)")
    for tool in ("ip", "tc"):
        if shutil.which(tool) is None:
            raise NetnsError(f"`{tool}` not found: install iproute2")
    res = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True)
    if res.returncode != 0:
        raise NetnsError(f"`ip netns` does not work here: {res.stderr.strip()}")


def run(argv: Sequence[str]) -> str:
    """Run an iproute2 command; NetnsError with its message if it fails."""
    res = subprocess.run(list(argv), capture_output=True, text=True)
    if res.returncode != 0:
        raise NetnsError(f"`{' '.join(argv)}` failed: {res.stderr.strip() or res.returncode}")
    return res.stdout


def namespaces() -> list[str]:
    """The names of the namespaces `ip netns` knows."""
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    return [line.split()[0] for line in out.splitlines() if line.strip()]


@dataclass
class Topology:
    """N arm namespaces and a controller namespace, each linked to a switch namespace.

    shape: "all" (every link at the rate, both directions, as the ethernet model), "shared"
    (only the switch's port to the controller, which all the arms' traffic shares), "none".
    """

    arms: int
    shaping: Shaping | None = None
    shape: Literal["all", "shared", "none"] = "all"
    prefix: str = ""
    made: list[str] = field(default_factory=list)      # namespaces, in the order made

    def __post_init__(self) -> None:
        if not 1 <= self.arms <= MAX_ARMS:
            raise NetnsError(f"arms = {self.arms!r}: must be in 1..{MAX_ARMS}")
        if self.shape not in SHAPES:
            raise NetnsError(f"shape = {self.shape!r}: expected one of {', '.join(SHAPES)}")
        if self.shape != "none" and self.shaping is None:
            raise NetnsError(f"shape = {self.shape!r} needs a Shaping (a rate)")
        self.prefix = self.prefix or f"etcbn{os.getpid()}"
        self.switch = f"{self.prefix}-sw"
        self.ctrl = f"{self.prefix}-ctrl"
        self.arm = [f"{self.prefix}-arm{i}" for i in range(self.arms)]
        self.port_to_ctrl = "ctrl"

    # -- addresses -------------------------------------------------------------------------

    @staticmethod
    def arm_ip(i: int) -> str:
        return f"10.200.{i}.2"

    @staticmethod
    def switch_ip_for_arm(i: int) -> str:
        return f"10.200.{i}.1"

    ctrl_ip = "10.201.0.2"
    switch_ip_for_ctrl = "10.201.0.1"

    def endpoint_for_arm(self, i: int, port: int = ROUTER_PORT) -> str:
        return f"tcp/{self.switch_ip_for_arm(i)}:{port}"

    def endpoint_for_ctrl(self, port: int = ROUTER_PORT) -> str:
        return f"tcp/{self.switch_ip_for_ctrl}:{port}"

    def shaped(self) -> list[tuple[str, str, str]]:
        """(namespace, interface, the model's medium) of every shaped egress."""
        if self.shape == "none":
            return []
        ports = [(self.switch, self.port_to_ctrl, "down:ctrl")]
        if self.shape == "all":
            ports += [(self.ctrl, "eth0", "up:ctrl")]
            for i, ns in enumerate(self.arm):
                ports += [(ns, "eth0", f"up:arm{i}"), (self.switch, f"a{i}", f"down:arm{i}")]
        return ports

    # -- building and removing -------------------------------------------------------------

    def __enter__(self) -> Topology:
        try:
            self.build()
        except BaseException:
            self.teardown()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.teardown()

    def _add_ns(self, name: str) -> None:
        if name in namespaces():
            raise NetnsError(f"namespace {name!r} exists already (not made by this run)")
        run(["ip", "netns", "add", name])
        self.made.append(name)
        run(["ip", "-n", name, "link", "set", "lo", "up"])

    def _pair(self, host: str, port: str, host_ip: str, switch_ip: str) -> None:
        """A veth pair: `port` in the switch, eth0 in `host`, both up, no segmentation
        offload (so a qdisc sees frames of at most the MTU)."""
        run(["ip", "-n", self.switch, "link", "add", port, "type", "veth",
             "peer", "name", "eth0", "netns", host])
        for ns, dev, ip in ((self.switch, port, switch_ip), (host, "eth0", host_ip)):
            run(["ip", "-n", ns, "link", "set", dev, "gso_max_size", "1500"])
            run(["ip", "-n", ns, "addr", "add", f"{ip}/24", "dev", dev])
            run(["ip", "-n", ns, "link", "set", dev, "up"])

    def build(self) -> None:
        require()
        self._add_ns(self.switch)
        self._add_ns(self.ctrl)
        self._pair(self.ctrl, self.port_to_ctrl, self.ctrl_ip, self.switch_ip_for_ctrl)
        for i, ns in enumerate(self.arm):
            self._add_ns(ns)
            self._pair(ns, f"a{i}", self.arm_ip(i), self.switch_ip_for_arm(i))
        assert self.shaping is not None or not self.shaped()
        for ns, dev, _ in self.shaped():
            assert self.shaping is not None
            run(["tc", "-n", ns, "qdisc", "replace", "dev", dev, "root",
                 *self.shaping.tc_args()])

    def teardown(self) -> list[str]:
        """Delete every namespace this topology made; the problems, if any (never raises)."""
        problems = []
        while self.made:
            name = self.made.pop()
            res = subprocess.run(["ip", "netns", "del", name], capture_output=True, text=True)
            if res.returncode != 0:
                problems.append(f"{name}: {res.stderr.strip()}")
        return problems

    def leftovers(self) -> list[str]:
        """Namespaces of this topology's prefix that still exist."""
        return [n for n in namespaces() if n.startswith(self.prefix + "-")]

    # -- using it --------------------------------------------------------------------------

    @staticmethod
    def cmd(ns: str, argv: Sequence[str]) -> list[str]:
        """argv run inside namespace `ns` (ip execs it: the PID is the command's own)."""
        return ["ip", "netns", "exec", ns, *argv]

    @staticmethod
    def stats(ns: str, dev: str) -> dict[str, int]:
        """The root qdisc's counters on `dev`: bytes, packets, dropped, overlimits, and its
        kind's name under "tbf" (1 if it is a tbf)."""
        out = run(["tc", "-n", ns, "-s", "qdisc", "show", "dev", dev, "root"])
        words = out.split()
        d = {"tbf": int(bool(words) and "tbf" in words[:2])}
        for key, name in (("Sent", "bytes"), ("bytes", "packets")):
            if key in words:
                d[name] = int(words[words.index(key) + 1])
        if "(dropped" in words:
            d["dropped"] = int(words[words.index("(dropped") + 1].rstrip(","))
        if "overlimits" in words:
            d["overlimits"] = int(words[words.index("overlimits") + 1])
        return d
