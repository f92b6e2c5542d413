"""What the nodes and the transports agree on: role and link names, the message records, the
Node interface. Plain Python, no I/O: the nodes import this, never the wire.

Joint indices are 0-based. `k` is the sample index (t_k = k h); `seq` numbers the messages of
one link and joint, from 0.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

from etc_cosim.core.arm import Vec

# The roles of a run, each a process of its own (the monitor only listens).
PLANT, OBSERVER, CONTROLLER, MONITOR = "plant", "observer", "controller", "monitor"
ROLES = (PLANT, OBSERVER, CONTROLLER)
PEERS = (OBSERVER, CONTROLLER)             # the roles the plant waits for
ROUTER = "router"                          # not a node, but an identity with a certificate
NETWORK = "network"                        # the network component of a networked run

# The links. Measurement and estimate form the plant-side bus; sample and command are gated.
MEASUREMENT, ESTIMATE, SAMPLE, COMMAND = "measurement", "estimate", "sample", "command"
NOCOMMAND = "nocommand"                    # the lockstep's sync channel, per joint
TRUTH = "truth"                            # ground truth for the monitor, never control traffic
NETDONE = "netdone"                        # plant -> network: done with sample k (the barrier)
NETTICK = "nettick"                        # network -> plant: what it delivered through t_k
LINKS = (MEASUREMENT, ESTIMATE, SAMPLE, COMMAND)
ENDS = {MEASUREMENT: (PLANT, OBSERVER), ESTIMATE: (OBSERVER, PLANT),      # (sender, receiver)
        SAMPLE: (PLANT, CONTROLLER), COMMAND: (CONTROLLER, PLANT)}
GATED = (SAMPLE, COMMAND)
PER_JOINT = (SAMPLE, COMMAND, NOCOMMAND)


class Measurement(NamedTuple):
    """plant -> observer, every sample: the state, the measured q'' and the torque behind it."""

    k: int
    t: float
    q: Vec
    qd: Vec
    qdd: Vec
    tau: Vec


class Estimate(NamedTuple):
    """observer -> plant, every sample: w_hat (19) at sample k."""

    k: int
    w_hat: Vec


class Sample(NamedTuple):
    """sensor -> controller, one joint, when its ETM-p or ETM-nu fires."""

    k: int
    seq: int
    joint: int
    t: float
    q: float
    qd: float
    etm_p: bool
    etm_nu: bool


class Command(NamedTuple):
    """controller -> actuator, one joint: the answer to a delivered sample.

    phi_p = phi_p(e_p(t_k)) when ETM-p fired, u_nu = phi_nu(e_nu(t_k)) when ETM-nu fired.
    """

    k: int
    seq: int
    joint: int
    phi_p: float | None
    u_nu: float | None


class NoCommand(NamedTuple):
    """controller -> plant on the sync channel, lockstep only: the sample (k, seq) of this joint
    was lost on its way, so no command will come. Not control traffic."""

    k: int
    seq: int
    joint: int


class Truth(NamedTuple):
    """plant -> monitor only, when monitored: what the trace records at sample k."""

    k: int
    x_d: Vec
    e_p: Vec
    e_nu: Vec
    w: Vec
    tau: Vec


class NetDone(NamedTuple):
    """plant -> network, every sample of a networked run: the plant is done with sample k;
    `into` messages of this arm entered the network at t_k (its samples, and the answers to
    samples it sent past the network). `stop`: the plant stopped (it diverged), no more come."""

    k: int
    into: int
    stop: bool


class NetTick(NamedTuple):
    """network -> plant: every delivery through t_k is decided. `expect`: the messages to this
    plant that the network caused in this round (commands it delivered, or commands answering
    samples it delivered); `dropped`: (link, joint, seq, reason) of this arm's messages dropped
    through t_k."""

    k: int
    expect: int
    dropped: tuple[tuple[str, int, int, str], ...]


Message = Measurement | Estimate | Sample | Command | NoCommand | Truth | NetDone | NetTick


def ident(msg: Message) -> int:
    """What tells a message from the others of its key: its seq on the per-joint links, else its
    sample index. A message sent again keeps it."""
    return msg.seq if type(msg) in (Sample, Command, NoCommand) else msg.k  # type: ignore[union-attr]


class Rejected(ValueError):
    """A well-formed message a node refuses (stale, duplicate, unexpected); `reason` is counted."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


Out = tuple[str, int | None, Message]      # what a node sends: (link, joint or None, message)


class Node(Protocol):
    """A state machine: messages in, messages out. It knows nothing of how they travel."""

    name: str
    subscriptions: tuple[str, ...]
    publications: tuple[str, ...]

    def start(self) -> list[Out]: ...

    def handle(self, link: str, msg: Message) -> list[Out]: ...

    def lost(self, link: str, msg: Message) -> list[Out]:
        """An impairment dropped `msg` on its way here."""
        ...
