"""The plant node: the arm, its sensor and its servo, and the time master of lockstep.

At sample k it publishes the measurement and the event samples of k; once the estimate of k and
an answer to every sample of k have arrived it applies the commands, computes tau (36), records
the sample, integrates to k+1 and starts again. It never waits on a joint that had no event.
"""

from __future__ import annotations

from common import build
from common.config import Scenario
from common.endpoint import Out
from common.keys import COMMAND, ESTIMATE, MEASUREMENT, SAMPLE
from common.messages import Command, Estimate, Measurement, Message, Rejected, Sample
from plant.actuator import Actuator
from plant.disturbance import Disturbance
from plant.dynamics import TrueArm
from plant.sensor import Sensor
from plant.trace import Trace


class PlantNode:
    name: str = "plant"
    subscriptions: tuple[str, ...] = (ESTIMATE, COMMAND)

    def __init__(self, sc: Scenario):
        n, d = sc.arm.n_joints, sc.disturbance
        model = build.arm_model(sc)
        self.traj = build.trajectory(sc)
        dist = (Disturbance(d.c_ratio, d.g_ratio, d.force, d.force_omega, d.force_gain)
                if d.enabled else None)
        self.arm = TrueArm(model, dist)
        self.sensor = Sensor(self.traj, build.position_gains(sc), build.velocity_gains(sc),
                             sc.trigger.rho_p, sc.trigger.rho_nu, sc.trigger.etc)
        self.actuator = Actuator(model, self.traj, sc.run.period_s, sc.control.initial_jump)
        self.h, self.substeps, self.samples = sc.run.period_s, sc.run.substeps, sc.run.samples
        self.trace = Trace(self.h)
        self.k = 0
        self.q, self.qd = sc.initial.q, sc.initial.qd
        self.tau_prev = (0.0,) * n                # no torque before t = 0
        self._seq = [0] * n
        self._w_hat: tuple[float, ...] | None = None
        self._awaiting: set[int] = set()
        self._commands: list[Command] = []

    @property
    def done(self) -> bool:
        return self.k >= self.samples

    def start(self) -> list[Out]:
        return self._sample()

    def _sample(self) -> list[Out]:
        """Measure at sample k and run both triggers."""
        k, t = self.k, self.k * self.h
        self._qdd, self._w = self.arm.accel(t, self.q, self.qd, self.tau_prev)
        self._fired, self._x_d, self._e_p, self._e_nu = self.sensor.check(t, self.q, self.qd)
        outs: list[Out] = [(MEASUREMENT, None,
                            Measurement(k, t, self.q, self.qd, self._qdd, self.tau_prev))]
        for j, (p, v) in enumerate(self._fired):
            if p or v:
                outs.append((SAMPLE, j, Sample(k, self._seq[j], j, t, self.q[j], self.qd[j], p, v)))
                self._seq[j] += 1
                self._awaiting.add(j)
        return outs

    def handle(self, link: str, msg: Message) -> list[Out]:
        if type(msg) is Estimate:
            if msg.k != self.k or self._w_hat is not None:
                raise Rejected("stale", f"estimate k = {msg.k} at sample {self.k}")
            self._w_hat = msg.w_hat
        else:
            assert type(msg) is Command
            if msg.k != self.k or msg.joint not in self._awaiting:
                raise Rejected("stale", f"command k = {msg.k} joint {msg.joint} at sample {self.k}")
            self._awaiting.discard(msg.joint)
            self._commands.append(msg)
        if self._w_hat is None or self._awaiting or self.done:
            return []
        return self._advance()

    def _advance(self) -> list[Out]:
        """Apply the commands of k, compute tau (36), record, integrate to k+1."""
        assert self._w_hat is not None
        t = self.k * self.h
        for c in sorted(self._commands, key=lambda c: c.joint):  # arrival order must not matter
            self.actuator.apply(c.joint, c.phi_p, c.u_nu)
        self._commands.clear()
        tau = self.actuator.torque(t, self.q, self.qd, self._w_hat)
        self.trace.record(self.q, self.qd, self._qdd, tau, self._x_d, self._e_p, self._e_nu,
                          self._w, self._w_hat, tuple(p for p, _ in self._fired),
                          tuple(v for _, v in self._fired))
        self.q, self.qd = self.arm.step(t, self.q, self.qd, tau, self.h, self.substeps)
        self.tau_prev = tau
        self._w_hat = None
        self.k += 1
        return [] if self.done else self._sample()
