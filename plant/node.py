"""The plant node: the arm, its sensor and its servo, and the time master of lockstep.

At sample k it publishes the measurement and the event samples of k; in lockstep, once the
estimate of k and an answer to every sample of k have arrived it applies the commands, computes
tau (36), records the sample, integrates to k+1 and starts again. It never waits on a joint that
had no event. On a wall clock the driver calls `tick()` instead, when the time has come: a
missing estimate is then replaced by the last one (and counted late), and commands apply when
they arrive.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from etc_cosim.core.arm import Vec
from etc_cosim.plant.actuator import SAFE_POLICIES, Actuator
from etc_cosim.plant.dynamics import TrueArm
from etc_cosim.plant.sensor import Readout, Sensor
from etc_cosim.plant.trace import Trace
from etc_cosim.protocol import (
    COMMAND,
    CONTROLLER,
    ESTIMATE,
    MEASUREMENT,
    NETDONE,
    NETTICK,
    NOCOMMAND,
    OBSERVER,
    PLANT,
    SAMPLE,
    TRUTH,
    Command,
    Estimate,
    Measurement,
    Message,
    NetDone,
    NetTick,
    NoCommand,
    Out,
    Rejected,
    Sample,
    Truth,
)


@dataclass(frozen=True)
class Limits:
    """Bounds the plant keeps its own state within; beyond one, the arm diverged and the run ends.
    `wire` is the largest magnitude a message can carry: nothing beyond it is ever sent."""

    q: float = math.inf        # rad
    qd: float = math.inf       # rad/s
    tau: float = math.inf      # N m
    wire: float = math.inf
    # per joint (empty: none): a joint's range [rad] and top speed [rad/s], e.g. a URDF's
    q_min: Vec = ()
    q_max: Vec = ()
    qd_max: Vec = ()
    source: str = ""           # where the per-joint bounds come from, for the reason given


def _beyond(t: float, name: str, unit: str, values: Vec, bound: float) -> str | None:
    """Why `values` break `bound` (NaN breaks every bound), or None."""
    for j, v in enumerate(values):
        if not -bound <= v <= bound:
            return (f"the arm diverged at t = {t:.3f} s: |{name}{j + 1}| = {abs(v):.4g} {unit} "
                    f"> {bound:g}")
    return None


def _outside(t: float, q: Vec, qd: Vec, lim: Limits) -> str | None:
    """Why the arm broke one of its joints' own bounds, or None."""
    for j, (x, lo, hi) in enumerate(zip(q, lim.q_min, lim.q_max, strict=True)):
        if not lo <= x <= hi:
            side, bound = ("<", lo) if x < lo else (">", hi)
            return (f"the arm left its joint range at t = {t:.3f} s: q{j + 1} = {x:.4g} rad "
                    f"{side} {bound:g} ({lim.source})")
    for j, (v, top) in enumerate(zip(qd, lim.qd_max, strict=True)):
        if not abs(v) <= top:
            return (f"the arm broke a joint speed limit at t = {t:.3f} s: |q'{j + 1}| = "
                    f"{abs(v):.4g} rad/s > {top:g} ({lim.source})")
    return None


class PlantNode:
    """The arm, sensor and servo of one run.

    Parameters
    ----------
    arm, sensor, actuator
        The true arm (3), the sensor with both triggers, the servo (36).
    period_s, substeps, samples
        h, RK4 steps per sample, and how many samples the run has.
    q0, qd0
        The initial state.
    lockstep
        Virtual time (the plant waits for every answer) or a wall-clock driver calling `tick`.
    truth
        Publish ground truth for a monitor.
    resend_after
        Re-sample a joint whose command has not been applied this many samples later (0: off).
    on_controller_loss
        The servo's policy while the controller is away: "hold" or "gravity".
    command_delay
        Lockstep only: whole samples that the sample of (joint, seq) and its command spend on
        the two gated links together; None when neither link delays.
    limits, outage
        The bounds of the arm's state; the scripted controller outage in samples.
    readout
        The sensors' quantisation and noise (None: exact readings). Every reading at the robot
        is the measured one; the trace keeps the true state and errors, and the readings.
    network
        Lockstep with a network component: the links in `network` (some of sample, command)
        cross it. At every sample the plant tells the network it is done with k (NetDone) and
        waits for its tick of k instead of an answer to each sample: a command the network
        delivered in (t_k-1, t_k] applies at sample k.
    """

    name: str = PLANT
    subscriptions: tuple[str, ...] = (ESTIMATE, COMMAND, NOCOMMAND)
    publications: tuple[str, ...] = (MEASUREMENT, SAMPLE)

    def __init__(self, arm: TrueArm, sensor: Sensor, actuator: Actuator, *, period_s: float,
                 substeps: int, samples: int, q0: Vec, qd0: Vec, lockstep: bool = True,
                 truth: bool = False, resend_after: int = 0, on_controller_loss: str = "hold",
                 command_delay: Callable[[int, int], int] | None = None,
                 limits: Limits = Limits(), outage: tuple[int, int] | None = None,
                 readout: Readout | None = None, network: tuple[str, ...] = ()):
        if on_controller_loss not in SAFE_POLICIES:
            raise ValueError(f"control.on_controller_loss: unknown policy {on_controller_loss!r}")
        n = len(q0)
        self.arm, self.sensor, self.actuator = arm, sensor, actuator
        self.h, self.substeps, self.samples = period_s, substeps, samples
        self.readout = readout
        self.trace = Trace(self.h, measured=readout is not None)
        self.limits = limits
        self._sent: list[Out] = []
        self.outage = outage            # (first sample without the controller, sample it is back)
        self.faults: list[dict[str, object]] = []    # the scripted ones
        self.stopped: str | None = None   # why the run ended before its last sample
        self.k = 0
        self.measured = 0               # samples measured (the last may not be complete)
        self.q, self.qd = q0, qd0
        self._q_m, self._qd_m = q0, qd0   # what the sensors read at the last sample
        self._measured: tuple[Vec, ...] = ()
        self.tau_prev = (0.0,) * n                # no torque before t = 0
        self._seq = [0] * n
        self.lockstep = lockstep
        self.truth = truth              # publish ground truth for a monitor
        if truth:
            self.publications = (*self.publications, TRUTH)
        self._w_hat: tuple[float, ...] | None = None
        self._w_hat_last = (0.0,) * n
        self._outstanding = [0] * n                # samples sent and not yet answered, per joint
        # commands in virtual flight: (due sample, joint, seq, command)
        self._pending: list[tuple[int, int, int, Command]] = []
        # on a wall clock the receiving endpoints hold delayed messages instead
        self._delay = command_delay if lockstep else None
        self._last_applied = [-1] * n
        self.resend_after = resend_after
        self._unanswered_since: list[int | None] = [None] * n   # oldest sample awaiting its command
        self.resends = 0
        self.on_loss = on_controller_loss
        self.controller_up = self.observer_up = True
        self.outage_samples = 0         # samples taken while the controller was away
        self.estimates_missing = 0      # samples servoed with the last estimate: observer away
        self.late_estimates = 0
        self.late_commands = 0          # applied at a later sample than their own
        self.reordered_commands = 0     # overtaken by a newer one of their joint: not applied
        self.network = network          # the links that cross a network component
        if network:
            self.subscriptions = (*self.subscriptions, NETTICK)
            self.publications = (*self.publications, NETDONE)
        self._tick: NetTick | None = None   # the network's tick of this sample
        self._from_net = 0              # messages the network caused, handled this sample
        self._final_sent = False        # a stopped plant told the network
        self.network_dropped = 0        # samples and commands the network dropped

    @property
    def done(self) -> bool:
        return self.k >= self.samples or self.stopped is not None

    def start(self) -> list[Out]:
        return self._sample()

    def _sample(self) -> list[Out]:
        """Measure at sample k and run both triggers."""
        k, t = self.k, self.k * self.h
        if self.outage:
            self._scripted_outage(k)
        if self.resend_after:
            for j, since in enumerate(self._unanswered_since):
                if since is not None and k - since >= self.resend_after:
                    self.sensor.force_next(j)
                    self.resends += 1
        self._qdd, self._w = self.arm.accel(t, self.q, self.qd, self.tau_prev)
        lim = self.limits
        self.stopped = (_beyond(t, "q", "rad", self.q, lim.q)
                        or _beyond(t, "q'", "rad/s", self.qd, lim.qd)
                        or _beyond(t, "q''", "rad/s^2", self._qdd, lim.wire)
                        or _beyond(t, "w", "N m", self._w, lim.wire)
                        or (_outside(t, self.q, self.qd, lim) if lim.source else None))
        if self.stopped:
            return self._final()
        self.measured = k + 1
        q_m, qd_m, qdd_m = self.q, self.qd, self._qdd
        if self.readout is not None:
            q_m, qd_m, qdd_m = self._measured = self.readout.read(k, q_m, qd_m, qdd_m)
        self._q_m, self._qd_m = q_m, qd_m
        self._fired, self._x_d, self._e_p, self._e_nu = self.sensor.check(t, q_m, qd_m)
        if self.readout is not None:   # the trace's errors are the true ones
            self._e_p = tuple([x - d for x, d in zip(self.q, self._x_d, strict=True)])
            self._e_nu = tuple([v - a for v, a in zip(self.qd, self.sensor.alpha_nu,
                                                      strict=True)])
        outs: list[Out] = [(MEASUREMENT, None,
                            Measurement(k, t, q_m, qd_m, qdd_m, self.tau_prev))]
        self._sent = outs               # what `unanswered` publishes again
        if not self.controller_up:
            self.outage_samples += 1
            return self._done_with(k, outs)
        for j, (p, v) in enumerate(self._fired):
            if p or v:
                outs.append((SAMPLE, j, Sample(k, self._seq[j], j, t, q_m[j], qd_m[j], p, v)))
                self._seq[j] += 1
                if self.resend_after:
                    self._unanswered_since[j] = k
                self._outstanding[j] += 1
        return self._done_with(k, outs) if self.network else outs

    def _done_with(self, k: int, outs: list[Out]) -> list[Out]:
        """A networked plant's sample ends with its NetDone: what of it entered the network."""
        if not self.network:
            return outs
        # each sample enters the network now, or its answer does (only commands cross)
        into = sum(1 for o in outs if o[0] == SAMPLE)
        outs.append((NETDONE, None, NetDone(k, into, False)))
        return outs

    def _final(self) -> list[Out]:
        """A stopped networked plant tells the network once that nothing more will come."""
        if not self.network or self._final_sent:
            return []
        self._final_sent = True
        return [(NETDONE, None, NetDone(self.k, 0, True))]

    @property
    def ready(self) -> bool:
        """The estimate of this sample and an answer to every sample sent have arrived."""
        if self.network:
            tick = self._tick
            return ((self._w_hat is not None or not self.observer_up) and tick is not None
                    and self._from_net >= tick.expect)
        return ((self._w_hat is not None or not self.observer_up)
                and not any(self._outstanding))

    def handle(self, link: str, msg: Message) -> list[Out]:
        if type(msg) is Estimate:
            if msg.k > self.k:
                raise Rejected("future", f"estimate k = {msg.k} at sample {self.k}")
            if msg.k != self.k or self._w_hat is not None:
                late = msg.k < self.k and not self.lockstep
                raise Rejected("late" if late else "stale",
                               f"estimate k = {msg.k} at sample {self.k}")
            self._w_hat = msg.w_hat
        elif type(msg) is Command or type(msg) is NoCommand:
            self._answered(msg)
            if type(msg) is Command:
                due = msg.k + (self._delay(msg.joint, msg.seq) if self._delay else 0)
                self._pending.append((max(due, self.k), msg.joint, msg.seq, msg))
                if self.network:
                    self._from_net += 1
        elif type(msg) is NetTick and self.network:
            if msg.k != self.k or self._tick is not None:
                raise Rejected("future" if msg.k > self.k else "stale",
                               f"tick k = {msg.k} at sample {self.k}")
            self._tick = msg
            for link, j, _seq, _reason in msg.dropped:
                self.network_dropped += 1
                if self._outstanding[j] and link in (SAMPLE, COMMAND):
                    self._outstanding[j] -= 1      # no command will come for it
        else:
            raise Rejected("kind", f"{type(msg).__name__} on the {link} link")
        return self._maybe_advance()

    def lost(self, link: str, msg: Message) -> list[Out]:
        """A command lost on its way: the sample is answered, and nothing will be applied."""
        if type(msg) is not Command:
            raise Rejected("kind", f"{type(msg).__name__} lost on the {link} link")
        self._answered(msg)
        return self._maybe_advance()

    def _answered(self, msg: Command | NoCommand) -> None:
        """An answer must be to a sample sent and not yet answered: in lockstep, to the one
        sample of its joint in flight."""
        j, last = msg.joint, self._seq[msg.joint] - 1   # the newest sample of the joint
        if msg.k > self.k or msg.seq > last:
            raise Rejected("future", f"answer k = {msg.k} seq {msg.seq} joint {j} at sample "
                                     f"{self.k}, newest sample seq {last}")
        if (self._outstanding[j] == 0
                or (self.lockstep and not self.network and (msg.k != self.k or msg.seq != last))):
            raise Rejected("stale", f"answer k = {msg.k} seq {msg.seq} joint {j} at sample "
                                    f"{self.k}")
        self._outstanding[j] -= 1

    def _maybe_advance(self) -> list[Out]:
        outs: list[Out] = []
        while self.lockstep and self.ready and not self.done:  # several, if nothing is awaited
            outs += self._advance()
        if self.network and self.stopped:
            outs += self._final()
        return outs

    def peer_lost(self, node: str) -> list[Out]:
        """A role is gone: the controller's safe policy, or servo on the last estimate."""
        if node == CONTROLLER:
            self._controller_gone()
        elif node == OBSERVER:
            self.observer_up = False
        return self._maybe_advance()

    def peer_back(self, node: str) -> None:
        """A role is back: a new controller gets a fresh sample of every joint."""
        if node == CONTROLLER:
            self._controller_back()
        elif node == OBSERVER:
            self.observer_up = True

    def _controller_gone(self) -> None:
        self.controller_up = False
        self._outstanding = [0] * len(self._outstanding)   # no answer will come
        self.actuator.engage(self.on_loss)   # the brake holds its first reading

    def _controller_back(self) -> None:
        self.controller_up = True
        self.actuator.release()
        self.sensor.force_next()

    def _scripted_outage(self, k: int) -> None:
        """The scenario's own controller outage: the plant acts as if it had been lost."""
        start, end = self.outage or (-1, -1)
        if k == start and self.controller_up:
            self._controller_gone()
            self.faults.append({"node": CONTROLLER, "event": "left (scripted)", "sample": k})
        elif k == end and not self.controller_up:
            self._controller_back()
            self.faults.append({"node": CONTROLLER, "event": "came back (scripted)",
                                "sample": k})

    def counters(self) -> dict[str, int | list[float] | list[int]]:
        act = self.actuator
        out: dict[str, int | list[float] | list[int]] = {
            "samples_measured": self.measured,
            "resends": self.resends, "outage_samples": self.outage_samples,
            "estimates_missing": self.estimates_missing,
            "late_estimates": self.late_estimates, "late_commands": self.late_commands,
            "reordered_commands": self.reordered_commands,
            "commands_in_flight_at_end": len(self._pending),
            **({"network_dropped": self.network_dropped} if self.network else {}),
            "brake_max_abs_hold_error": list(act.hold_error)}
        if act.limits is not None:     # without limits the report is the one it always was
            out.update(tau_saturated_samples=list(act.saturated),
                       tau_rate_limited_samples=list(act.rate_limited),
                       tau_commanded_max_abs=list(act.commanded_max_abs))
        return out

    def unanswered(self) -> list[Out]:
        """What this sample still waits an answer to, to be published again as it was: the
        measurement without its estimate, the samples of joints without their command."""
        if self.network:     # everything of this sample until the network's tick
            return [o for o in self._sent
                    if (o[0] == MEASUREMENT and self._w_hat is None and self.observer_up)
                    or (o[0] != MEASUREMENT and self._tick is None)]
        return [o for o in self._sent
                if (o[0] == MEASUREMENT and self._w_hat is None and self.observer_up)
                or (o[0] == SAMPLE and o[1] is not None and self._outstanding[o[1]])]

    def waiting_for(self) -> str:
        """What the lockstep is waiting on, for error messages."""
        parts = ["the estimate"] if self._w_hat is None else []
        if self.network:
            if self._tick is None:
                parts.append(f"the network's tick of sample {self.k}")
            elif self._from_net < self._tick.expect:
                parts.append(f"{self._tick.expect - self._from_net} commands the network "
                             "delivered")
            return " and ".join(parts) or "nothing"
        joints = [j for j, c in enumerate(self._outstanding) if c]
        if joints:
            parts.append(f"commands of joints {joints}")
        return " and ".join(parts) or "nothing"

    def tick(self) -> list[Out]:
        """Advance now, with what has arrived (the wall-clock driver)."""
        if self._w_hat is None and self.observer_up:
            self.late_estimates += 1
        return self._advance()

    def _advance(self) -> list[Out]:
        """Apply the commands of k, compute tau (36), record, integrate to k+1."""
        if self._w_hat is None:          # realtime and late, or the observer is away
            self.estimates_missing += not self.observer_up
            self._w_hat = self._w_hat_last
        t = self.k * self.h
        due = sorted(p for p in self._pending if p[0] <= self.k) if self._pending else []
        if due:  # in order of delivery time, never of arrival
            self._pending = [p for p in self._pending if p[0] > self.k]
        for _, j, seq, c in due:
            if seq < self._last_applied[j]:
                self.reordered_commands += 1
                continue
            self._last_applied[j] = seq
            if seq == self._seq[j] - 1:
                self._unanswered_since[j] = None   # the newest sample of the joint is served
            self.late_commands += c.k < self.k
            self.actuator.apply(j, c.phi_p, c.u_nu)
        tau = self.actuator.torque(t, self._q_m, self._qd_m, self._w_hat)   # on the readings
        self.stopped = _beyond(t, "tau", "N m", self.actuator.commanded, self.limits.tau)
        if self.stopped:
            return self._final()
        self.trace.record(self.q, self.qd, self._qdd, tau, self._x_d, self._e_p, self._e_nu,
                          self._w, self._w_hat, tuple(p for p, _ in self._fired),
                          tuple(v for _, v in self._fired), *self._measured)
        truth: list[Out] = ([(TRUTH, None, Truth(self.k, self._x_d, self._e_p, self._e_nu, self._w,
                                                 tau))] if self.truth else [])
        self.q, self.qd = self.arm.step(t, self.q, self.qd, tau, self.h, self.substeps)
        self.tau_prev = tau
        self._w_hat_last, self._w_hat = self._w_hat, None
        self._tick, self._from_net = None, 0
        self.k += 1
        return truth if self.done else self._sample() + truth   # the critical message first
