"""The sensor at the robot: samples q and q' every h and runs ETM-p (29) and ETM-nu (39).

Per joint, in the paper's order: ETM-p on e_p = x - x_d; then alpha_nu (26) from the joint's
latest event-sampled e_p(t_k); then ETM-nu on e_nu = nu - alpha_nu. Each joint has its own
trigger, last event and held error. Both fire at t = 0; with ETC off both fire every sample.
"""

from __future__ import annotations

from etc_cosim.core.arm import Vec
from etc_cosim.core.laws import JointLaws, phi_and_trigger
from etc_cosim.core.trajectory import SumOfSines


class Sensor:
    def __init__(self, traj: SumOfSines, laws: tuple[JointLaws, ...], etc: bool):
        n = len(laws)
        self.traj, self.laws, self.etc = traj, laws, etc
        self._phi_p_k = [0.0] * n     # phi_p(e_p(t_k)) of the last ETM-p event
        self._phi_nu_k = [0.0] * n    # phi_nu(e_nu(t_k)) of the last ETM-nu event
        self._started = False
        self._force: set[int] = set()

    def force_next(self, joint: int | None = None) -> None:
        """Fire both triggers at the next sample: on every joint (resynchronisation) or one."""
        if joint is None:
            self._started = False
        else:
            self._force.add(joint)

    def check(self, t: float, q: Vec, qd: Vec) -> tuple[list[tuple[bool, bool]], Vec, Vec, Vec]:
        """Return per joint (ETM-p fired, ETM-nu fired), and x_d, e_p, e_nu at this sample."""
        xd, vd, _ = self.traj.at(t)
        force_all = not (self.etc and self._started)
        self._started = True
        fired, e_p, e_nu = [], [], []
        for j, law in enumerate(self.laws):
            force = force_all or j in self._force
            ep = q[j] - xd[j]
            phi_p, y_p = phi_and_trigger(ep, self._phi_p_k[j], law.rho_p, law.p)  # (27)-(28)
            p = force or y_p >= 0.0                                                 # (29)
            if p:
                self._phi_p_k[j] = phi_p
            env = qd[j] - (vd[j] + self._phi_p_k[j])  # e_nu = nu - alpha_nu (26)
            phi_nu, y_nu = phi_and_trigger(env, self._phi_nu_k[j], law.rho_nu, law.nu)  # (37)-(38)
            v = force or y_nu >= 0.0                                                    # (39)
            if v:
                self._phi_nu_k[j] = phi_nu
            fired.append((p, v))
            e_p.append(ep)
            e_nu.append(env)
        self._force.clear()
        return fired, xd, tuple(e_p), tuple(e_nu)
