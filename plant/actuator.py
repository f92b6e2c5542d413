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

"hold", (36) with the last delivered commands; or "gravity", tau = G(q) - w_hat.
"""

from __future__ import annotations

from etc_cosim.core.arm import ArmModel, Vec
from etc_cosim.core.trajectory import SumOfSines

SAFE_POLICIES = ("brake", "hold", "gravity")


class Actuator:
    def __init__(self, model: ArmModel, traj: SumOfSines, period_s: float, initial_jump: str,
                 brake_kp: Vec | None = None, brake_kd: Vec | None = None):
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
        self.q_hold: Vec = (0.0,) * n
        self.hold_error = [0.0] * n              # the brake's worst |q - q_hold| so far
        self._resync: set[int] = set()           # joints whose first phi_p after an outage
        self._from_velocity: set[int] = set()    # ... jumps from the arm's actual velocity

    def engage(self, policy: str, q: Vec) -> None:
        """The controller is away: run `policy` from now on, holding `q` if it brakes."""
        if policy not in SAFE_POLICIES:
            raise ValueError(f"control.on_controller_loss: unknown policy {policy!r}")
        self.safe, self.q_hold = policy, q

    def release(self) -> None:
        """The controller is back: its commands rule again. The first new phi_p of each joint
        feeds forward the jump from the arm's actual velocity, alpha_nu' = x_d'' +
        (alpha_nu,new - nu) / h: while the safe policy ran, nu did not follow alpha_nu."""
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
        """tau of (36) at this sample; consumes the pending phi_p jumps."""
        _, vd, xdd = self.traj.at(t)
        if self._kick:
            self._kick = False
            self._jump = [jmp + v + (p or 0.0) for jmp, v, p in zip(self._jump, vd, self.phi_p,
                                                                    strict=True)]
        for j in self._from_velocity:
            self._jump[j] = vd[j] + (self.phi_p[j] or 0.0) - qd[j]
        self._from_velocity.clear()
        if self.safe == "gravity":
            self._jump = [0.0] * len(q)
            _, G = self.model.bias(q, qd)
            return tuple(g - w for g, w in zip(G, w_hat, strict=True))
        if self.safe == "brake":
            self._jump = [0.0] * len(q)
            self.hold_error = [max(e, abs(x - x0))
                               for e, x, x0 in zip(self.hold_error, q, self.q_hold, strict=True)]
            a = tuple(-kp * (x - x0) - kd * v
                      for kp, kd, x, x0, v in zip(self.kp, self.kd, q, self.q_hold, qd,
                                                  strict=True))
            return tuple(f - w for f, w in zip(self.model.inverse(q, qd, a), w_hat,  # (brake)
                                               strict=True))
        acc = tuple(u + a + jmp / self.h
                    for u, a, jmp in zip(self.u_nu, xdd, self._jump, strict=True))
        self._jump = [0.0] * len(q)
        # (36): M(x) (u_nu + alpha_nu') + C(x, nu) nu + G(x), less w_hat
        return tuple(f - w for f, w in zip(self.model.inverse(q, qd, acc), w_hat, strict=True))
