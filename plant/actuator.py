"""The local servo at the robot (36), with the latest delivered commands:

    tau = M(x) (u_nu + alpha_nu') + C(x, nu) nu + G(x) - w_hat                      (36)

u_nu = phi_nu(e_nu(t_k)) and phi_p(e_p(t_k)) come from the controller and are held between
events; M, C, G and w_hat use every sample's state (holding them too diverges). Between ETM-p
events alpha_nu' = x_d''; the sample a new phi_p is applied, its jump is fed forward once:
alpha_nu' = x_d'' + (phi_p,new - phi_p,old) / h. At t = 0 there is no old value: by default
no jump is fed forward (ASSUMPTION); `from_zero` differentiates alpha_nu from alpha_nu(0-) = 0
instead, which brings the velocity loop on track at once at the price of one large torque.

While the controller is away the servo runs a safe policy at the robot, on its own state and the
latest estimate: "brake", a computed-torque PD hold of the configuration q_hold at the moment the
fault was detected,

    tau = M(q) (-Kp (q - q_hold) - Kd q') + C(q, q') q' + G(q) - w_hat                (brake)

"hold", (36) with the last delivered commands; or "gravity", gravity compensation with
damping, the brake without its position term (the arm comes to rest where it is, and can be
pushed):

    tau = M(q) (-Kd q') + C(q, q') q' + G(q) - w_hat                                (gravity)

The controller back, each joint's velocity loop is brought from the arm's actual velocity to
alpha_nu: in one sample by default, a velocity jump (alpha_nu - nu) / h through M; or spread
evenly over `resync_ramp_s`.

The actuators are limited, each joint on its own (`TorqueLimits`): first the rate, |tau -
tau_prev| <= rate h (tau_prev the torque applied at the last sample, 0 before t = 0), then the
magnitude, |tau| <= tau_max. The torque returned, and so the one the arm integrates, the
trace records and the observer's measurement carries, is the applied one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from etc_cosim.core.arm import ArmModel, Vec
from etc_cosim.core.trajectory import SumOfSines

SAFE_POLICIES = ("brake", "hold", "gravity")


@dataclass(frozen=True)
class TorqueLimits:
    """Per joint, what the actuator can apply: |tau| <= tau_max [N m] and |tau'| <= rate_max
    [N m/s]; math.inf is no limit."""

    tau_max: Vec
    rate_max: Vec

    def __post_init__(self) -> None:
        if len(self.tau_max) != len(self.rate_max):
            raise ValueError("tau_max and rate_max need one entry per joint each")
        for name in ("tau_max", "rate_max"):
            if not all(v > 0 for v in getattr(self, name)):   # NaN is refused too
                raise ValueError(f"{name} = {getattr(self, name)!r}: entries must be > 0")

    @property
    def active(self) -> bool:
        return any(v < math.inf for v in (*self.tau_max, *self.rate_max))


class Actuator:
    def __init__(self, model: ArmModel, traj: SumOfSines, period_s: float, initial_jump: str,
                 brake_kp: Vec | None = None, brake_kd: Vec | None = None,
                 limits: TorqueLimits | None = None, resync_ramp_s: float = 0.0):
        if initial_jump not in ("none", "from_zero"):
            raise ValueError(f"control.initial_jump: unknown policy {initial_jump!r}")
        n = model.n
        self.model, self.traj, self.h = model, traj, period_s
        self._kick = initial_jump == "from_zero"  # pending: the first sample's alpha_nu(0) / h
        self.phi_p: list[float | None] = [None] * n
        self.u_nu = [0.0] * n                    # zero until the first command arrives
        self._jump = [0.0] * n
        self.kp = brake_kp or (100.0,) * n
        self.kd = brake_kd or (20.0,) * n
        self.safe: str | None = None             # the safe policy in force, if any
        self._hold: Vec | None = None            # q_hold, once known
        self.hold_error = [0.0] * n              # the brake's worst |q - q_hold| so far
        self._resync: set[int] = set()           # joints whose first phi_p after an outage
        self._from_velocity: set[int] = set()    # ... jumps from the arm's actual velocity
        self._ramp_n = max(1, round(resync_ramp_s / period_s))   # samples of the resync ramp
        self._ramp: dict[int, tuple[int, float]] = {}   # joint -> (samples left, acceleration)
        self.limits = limits if limits is not None and limits.active else None
        if self.limits is not None and len(self.limits.tau_max) != n:
            raise ValueError(f"torque limits for {len(self.limits.tau_max)} joints, arm has {n}")
        self._step = (tuple(r * period_s for r in self.limits.rate_max)
                      if self.limits is not None else ())
        self.tau_last: Vec = (0.0,) * n          # applied at the last sample
        self.commanded: Vec = (0.0,) * n         # what (36) or the safe policy asked, this sample
        self.saturated = [0] * n                 # samples clipped to tau_max, per joint
        self.rate_limited = [0] * n              # samples held to the rate limit, per joint
        self.commanded_max_abs = [0.0] * n       # the largest |commanded tau| (with limits)

    def engage(self, policy: str, q: Vec | None = None) -> None:
        """The controller is away: run `policy` from now on, holding `q` if it brakes (None: the
        first reading it brakes on, that of the sample the fault is acted on)."""
        if policy not in SAFE_POLICIES:
            raise ValueError(f"control.on_controller_loss: unknown policy {policy!r}")
        self.safe, self._hold = policy, q
        self._ramp.clear()

    @property
    def q_hold(self) -> Vec | None:
        """The configuration the brake holds (None before it has braked)."""
        return self._hold

    def release(self) -> None:
        """The controller is back: its commands rule again. The first new phi_p of each joint
        brings the velocity loop from the arm's actual velocity to alpha_nu,new: while the safe
        policy ran, nu did not follow alpha_nu. In one sample, alpha_nu' = x_d'' +
        (alpha_nu,new - nu) / h; with a ramp of T = resync_ramp_s, (alpha_nu,new - nu) / T is
        added to alpha_nu' for T / h samples."""
        self.safe = None
        self._resync = set(range(len(self.u_nu)))

    def apply(self, joint: int, phi_p: float | None, u_nu: float | None) -> None:
        """Take one delivered command."""
        if phi_p is not None:
            old = self.phi_p[joint]
            if joint in self._resync:
                self._resync.discard(joint)
                self._from_velocity.add(joint)
            else:
                self._jump[joint] += phi_p - (phi_p if old is None else old)
            self.phi_p[joint] = phi_p
        if u_nu is not None:
            self.u_nu[joint] = u_nu

    def torque(self, t: float, q: Vec, qd: Vec, w_hat: Vec) -> Vec:
        """The torque applied at this sample, within the limits; consumes the pending jumps.
        `commanded` keeps what was asked before the limits."""
        tau = self.commanded = self._servo(t, q, qd, w_hat)
        if self.limits is not None:
            tau = self._limited(tau)
        self.tau_last = tau
        return tau

    def _limited(self, tau: Vec) -> Vec:
        """The rate limit from the last applied torque, then the magnitude (NaN passes through:
        the plant's bounds stop the run on it)."""
        assert self.limits is not None
        out = []
        for j, (x, last, step, cap) in enumerate(zip(tau, self.tau_last, self._step,
                                                     self.limits.tau_max, strict=True)):
            self.commanded_max_abs[j] = max(self.commanded_max_abs[j], abs(x))
            if x > last + step:
                x = last + step
                self.rate_limited[j] += 1
            elif x < last - step:
                x = last - step
                self.rate_limited[j] += 1
            if x > cap:
                x = cap
                self.saturated[j] += 1
            elif x < -cap:
                x = -cap
                self.saturated[j] += 1
            out.append(x)
        return tuple(out)

    def _servo(self, t: float, q: Vec, qd: Vec, w_hat: Vec) -> Vec:
        """tau of (36), or of the safe policy in force."""
        _, vd, xdd = self.traj.at(t)
        if self._kick:
            self._kick = False
            self._jump = [jmp + v + (p or 0.0) for jmp, v, p in zip(self._jump, vd, self.phi_p,
                                                                    strict=True)]
        for j in self._from_velocity:
            jump = vd[j] + (self.phi_p[j] or 0.0) - qd[j]
            if self._ramp_n > 1:
                self._jump[j] = 0.0
                self._ramp[j] = (self._ramp_n, jump / (self._ramp_n * self.h))
            else:
                self._jump[j] = jump
        self._from_velocity.clear()
        if self.safe == "gravity":
            self._jump = [0.0] * len(q)
            a = tuple(-kd * v for kd, v in zip(self.kd, qd, strict=True))
            return tuple(f - w for f, w in zip(self.model.inverse(q, qd, a), w_hat,  # (gravity)
                                               strict=True))
        if self.safe == "brake":
            self._jump = [0.0] * len(q)
            if self._hold is None:
                self._hold = q
            self.hold_error = [max(e, abs(x - x0))
                               for e, x, x0 in zip(self.hold_error, q, self._hold, strict=True)]
            a = tuple(-kp * (x - x0) - kd * v
                      for kp, kd, x, x0, v in zip(self.kp, self.kd, q, self._hold, qd,
                                                  strict=True))
            return tuple(f - w for f, w in zip(self.model.inverse(q, qd, a), w_hat,  # (brake)
                                               strict=True))
        acc = [u + a + jmp / self.h
               for u, a, jmp in zip(self.u_nu, xdd, self._jump, strict=True)]
        if self._ramp:
            for j, (left, ramp) in list(self._ramp.items()):
                acc[j] += ramp
                if left > 1:
                    self._ramp[j] = (left - 1, ramp)
                else:
                    del self._ramp[j]
        self._jump = [0.0] * len(q)
        # (36): M(x) (u_nu + alpha_nu') + C(x, nu) nu + G(x), less w_hat
        return tuple(f - w for f, w in zip(self.model.inverse(q, qd, tuple(acc)), w_hat,
                                           strict=True))
