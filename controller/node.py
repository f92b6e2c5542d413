"""The controller node: answers each delivered event sample with that joint's new law outputs.

Per joint it holds phi_p(e_p(t_k)) of the last ETM-p sample, for alpha_nu (26) when only
ETM-nu fires. It keeps no clock: it is purely reactive.
"""

from __future__ import annotations

from common import build
from common.config import Scenario
from common.endpoint import Out
from common.keys import COMMAND, NOCOMMAND, SAMPLE
from common.laws import phi
from common.messages import Command, Message, NoCommand, Rejected, Sample


class ControllerNode:
    name: str = "controller"
    subscriptions: tuple[str, ...] = (SAMPLE,)
    publications: tuple[str, ...] = (COMMAND, NOCOMMAND)

    def __init__(self, sc: Scenario):
        n = sc.arm.n_joints
        self.traj = build.trajectory(sc)
        self.gp, self.gv = build.position_gains(sc), build.velocity_gains(sc)
        self._phi_p = [0.0] * n
        self._next_seq = [0] * n

    def start(self) -> list[Out]:
        return []

    def lost(self, link: str, msg: Message) -> list[Out]:
        """A sample lost on its way: tell the lockstep no command will come (sync channel)."""
        assert type(msg) is Sample
        return [(NOCOMMAND, msg.joint, NoCommand(msg.k, msg.seq, msg.joint))]

    def handle(self, link: str, msg: Message) -> list[Out]:
        assert type(msg) is Sample
        j = msg.joint
        if msg.seq < self._next_seq[j]:
            raise Rejected("stale", f"sample seq {msg.seq} of joint {j} already answered")
        self._next_seq[j] = msg.seq + 1
        xd, vd, _ = self.traj.at(msg.t)
        phi_p = u_nu = None
        if msg.etm_p:
            phi_p = self._phi_p[j] = phi(msg.q - xd[j], self.gp)          # in (26)
        if msg.etm_nu:
            u_nu = phi(msg.qd - (vd[j] + self._phi_p[j]), self.gv)        # in (36)
        return [(COMMAND, j, Command(msg.k, msg.seq, j, phi_p, u_nu))]
