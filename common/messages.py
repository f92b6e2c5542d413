"""The messages the nodes exchange, as plain immutable records (no I/O here).

Joint indices are 0-based. `k` is the sample index (t_k = k h); `seq` numbers the messages of
one link and joint, from 0.
"""

from __future__ import annotations

from typing import NamedTuple

from common.arm import Vec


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


class Rejected(ValueError):
    """A well-formed message a node refuses (stale, duplicate, unexpected); `reason` is counted."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
