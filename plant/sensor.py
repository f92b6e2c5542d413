"""The sensor at the robot: samples q and q' every h and runs ETM-p (29) and ETM-nu (39).

Per joint, in the paper's order: ETM-p on e_p = x - x_d; then alpha_nu (26) from the joint's
latest event-sampled e_p(t_k); then ETM-nu on e_nu = nu - alpha_nu. Each joint has its own
triggers, last events and held law outputs. Both fire at t = 0; with ETC off both fire every
sample. Which rule decides an event is the trigger's policy (`etc_cosim.core.triggers`, the
paper's (28)/(38) by default); the law outputs it guards are always the joint's own laws.

What the sensor reads (`Readout`): the encoder's count of q and Gaussian noise on q, q' and q'',
each draw a pure function of (seed, quantity, sample, joint), never of a process's random state:

    q_m = s round((q + n_q) / s),   q'_m = q' + n_qd,   q''_m = q'' + n_qdd

(s the encoder's step, 0: not quantised; n ~ N(0, sigma^2)). The noise is the arm's vibration
and the electronics' before the encoder counts. Every reading at the robot is the measured one.
A draw is Box-Muller on two uniforms from SplitMix64 finalisers of (seed, quantity) and (k,
joint): integer arithmetic only, the same on every machine and in every process.
"""

from __future__ import annotations

import math

from etc_cosim.core.arm import Vec
from etc_cosim.core.laws import JointLaws
from etc_cosim.core.plugins import Trigger
from etc_cosim.core.trajectory import SumOfSines


class Sensor:
    """Both triggers of every joint.

    Parameters
    ----------
    traj, laws
        x_d and each joint's laws.
    etc
        False: every sample fires both triggers (no ETC).
    triggers
        Per joint, the policies of (ETM-p, ETM-nu).
    """

    def __init__(self, traj: SumOfSines, laws: tuple[JointLaws, ...], etc: bool,
                 triggers: tuple[tuple[Trigger, Trigger], ...]):
        n = len(laws)
        self.traj, self.laws, self.etc = traj, laws, etc
        self.triggers = triggers
        if len(self.triggers) != n:
            raise ValueError(f"{len(self.triggers)} pairs of triggers for {n} joints")
        self._phi_p_k = [0.0] * n     # phi_p(e_p(t_k)) of the last ETM-p event
        self._phi_nu_k = [0.0] * n    # phi_nu(e_nu(t_k)) of the last ETM-nu event
        self._started = False
        self._force: set[int] = set()
        self.alpha_nu: Vec = (0.0,) * n   # alpha_nu (26) of the last check, per joint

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
        fired, e_p, e_nu, alpha = [], [], [], []
        for j, law in enumerate(self.laws):
            force = force_all or j in self._force
            trig_p, trig_nu = self.triggers[j]
            ep = q[j] - xd[j]
            phi_p, part = law.p.phi_and_part(ep)
            p = trig_p.fire(ep, q[j], phi_p - self._phi_p_k[j], part, force)   # (27)-(29)
            if p:
                self._phi_p_k[j] = phi_p
            a_nu = vd[j] + self._phi_p_k[j]           # alpha_nu (26)
            env = qd[j] - a_nu                        # e_nu = nu - alpha_nu
            phi_nu, part = law.nu.phi_and_part(env)
            v = trig_nu.fire(env, qd[j], phi_nu - self._phi_nu_k[j], part, force)  # (37)-(39)
            if v:
                self._phi_nu_k[j] = phi_nu
            fired.append((p, v))
            e_p.append(ep)
            e_nu.append(env)
            alpha.append(a_nu)
        self._force.clear()
        self.alpha_nu = tuple(alpha)
        return fired, xd, tuple(e_p), tuple(e_nu)


_M64 = (1 << 64) - 1
_QUANTITY = {"q": 1, "qd": 2, "qdd": 3}


def _mix(x: int) -> int:
    """SplitMix64's step and finaliser (Steele, Lea, Flood 2014): a bijection of 64-bit words."""
    x = (x + 0x9E3779B97F4A7C15) & _M64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _M64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _M64
    return x ^ (x >> 31)


class Readout:
    """The robot's sensors: quantised, noisy readings of q, q', q'' at sample k.

    Parameters
    ----------
    seed
        The master seed of the draws.
    q_step, q_noise, qd_noise, qdd_noise
        Per joint: the encoder's step [rad] and the noise's standard deviations [rad, rad/s,
        rad/s^2]; 0 is none.
    """

    def __init__(self, seed: int, q_step: Vec, q_noise: Vec, qd_noise: Vec, qdd_noise: Vec):
        self.seed = seed
        self._keys = {what: _mix((seed << 2) | i) for what, i in _QUANTITY.items()}
        self.q_step, self.q_noise, self.qd_noise, self.qdd_noise = q_step, q_noise, qd_noise, \
            qdd_noise

    def gauss(self, what: str, k: int, joint: int) -> float:
        """A standard normal draw keyed by (seed, what, k, joint)."""
        h = _mix(self._keys[what] ^ ((k << 12) | joint))   # k < 2^52, joint < 4096
        u1 = ((h >> 11) + 1) * 2.0**-53                 # (0, 1]
        u2 = (_mix(h) >> 11) * 2.0**-53                 # [0, 1)
        return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)

    def _noisy(self, what: str, k: int, x: Vec, sigma: Vec) -> Vec:
        return tuple([v + s * self.gauss(what, k, j) if s > 0 else v
                      for j, (v, s) in enumerate(zip(x, sigma, strict=True))])

    def read(self, k: int, q: Vec, qd: Vec, qdd: Vec) -> tuple[Vec, Vec, Vec]:
        """(q_m, q'_m, q''_m) at sample k of the true (q, q', q'')."""
        qn = self._noisy("q", k, q, self.q_noise)
        q_m = tuple([s * math.floor(v / s + 0.5) if s > 0 else v
                     for v, s in zip(qn, self.q_step, strict=True)])
        return q_m, self._noisy("qd", k, qd, self.qd_noise), self._noisy("qdd", k, qdd,
                                                                           self.qdd_noise)
