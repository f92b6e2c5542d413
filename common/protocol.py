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

# The links. Measurement and estimate form the plant-side bus; sample and command are gated.
MEASUREMENT, ESTIMATE, SAMPLE, COMMAND = "measurement", "estimate", "sample", "command"
NOCOMMAND = "nocommand"                    # the lockstep's sync channel, per joint
TRUTH = "truth"                            # ground truth for the monitor, never control traffic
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


Message = Measurement | Estimate | Sample | Command | NoCommand | Truth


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
