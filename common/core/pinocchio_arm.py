"""Arms from Pinocchio: a URDF (a file, or a robot shipped by example-robot-data) or a planar
chain built in code. The only module that imports pinocchio (the `robots` extra).

M(q) by CRBA (upper triangle, symmetrised), C(q, q') q' + G(q) by RNEA (`nonLinearEffects`),
G(q) by `computeGeneralizedGravity`, M^-1 b by the Cholesky factors of the CRBA, inverse
dynamics M a + C q' + G by RNEA, C(q, q') by `computeCoriolisMatrix`, the tool frame's
Jacobian by `computeFrameJacobian`. Joints that are not controlled (a gripper, say) are locked
at 0 with `buildReducedModel`, so they become part of the link that carries them.

States   q [rad or m], qd (one entry per controlled joint, in the model's joint order); a
         continuous (unbounded) joint's angle is mapped to Pinocchio's (cos q, sin q)
Params   the URDF's inertias; gravity as the URDF's world has it (-z), or -y for the chain
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from etc_cosim.core.arm import JointLimits, LinkParams, Mat, Vec


class ArmError(ValueError):
    """A model that cannot be built: names the setting, its value and why."""

    def __init__(self, setting: str, value: object, why: str):
        super().__init__(f"{setting} = {value!r}: {why}")
        self.setting, self.value, self.why = setting, value, why


@dataclass(frozen=True)
class Robot:
    """A robot shipped by example-robot-data: its URDF, the joints to lock, its tool frame."""

    urdf: str            # relative to the share folder (where package:// paths resolve too)
    locked: tuple[str, ...]
    tool_frame: str


_ERD = "example-robot-data/robots"
ROBOTS: dict[str, Robot] = {
    "panda": Robot(f"{_ERD}/panda_description/urdf/panda.urdf",
                   ("panda_finger_joint1", "panda_finger_joint2"), "panda_hand_tcp"),
    "ur3": Robot(f"{_ERD}/ur_description/urdf/ur3_robot.urdf", (), "tool0"),
    "ur5": Robot(f"{_ERD}/ur_description/urdf/ur5_robot.urdf", (), "tool0"),
    "ur10": Robot(f"{_ERD}/ur_description/urdf/ur10_robot.urdf", (), "tool0"),
    "kinova": Robot(f"{_ERD}/kinova_description/robots/kinova.urdf", (),
                    "j2s6s200_end_effector"),
    "z1": Robot(f"{_ERD}/z1_description/urdf/z1.urdf", ("jointGripper",), "link06"),
    "so100": Robot(f"{_ERD}/so_arm_description/urdf/so100.urdf", ("gripper",), "wrist_roll"),
    "so101": Robot(f"{_ERD}/so_arm_description/urdf/so101.urdf", ("gripper",),
                   "gripper_frame_link"),
    "xarm7": Robot(f"{_ERD}/xarm_description/urdf/xarm7.urdf", (), "link_eef"),
    "double_pendulum": Robot(f"{_ERD}/double_pendulum_description/urdf/double_pendulum.urdf",
                             (), "link2"),
}


def share_dir() -> Path:
    """Where example-robot-data's files are installed (`<site-packages>/cmeel.prefix/share`)."""
    for entry in sys.path:
        share = Path(entry or ".") / "cmeel.prefix" / "share"
        if (share / _ERD).is_dir():
            return share
    raise ArmError("arm.robot", "", "example-robot-data is not installed: "
                   "pip install 'etc-cosim[robots]'")


def robot_urdf(name: str) -> tuple[Path, Robot]:
    """The URDF file of a named robot, and its table entry."""
    if name not in ROBOTS:
        raise ArmError("arm.robot", name, f"unknown robot (known: {', '.join(sorted(ROBOTS))})")
    entry = ROBOTS[name]
    path = share_dir() / entry.urdf
    if not path.is_file():
        raise ArmError("arm.robot", name, f"its URDF {path} is missing")
    return path, entry


class PinocchioArm:
    """An ArmModel on a Pinocchio model whose every joint is controlled (others locked)."""

    def __init__(self, model: pin.Model, tool_frame: str, locked: tuple[str, ...] = ()):
        if not model.existFrame(tool_frame):
            raise ArmError("arm.tool_frame", tool_frame,
                           f"no such frame (frames: {', '.join(f.name for f in model.frames)})")
        self.model, self.data = model, model.createData()
        self.n = model.nv
        self.joint_names = tuple(model.names[1:])
        self.tool_frame = tool_frame
        self.locked = locked      # the joints of the URDF held at 0
        self._fid = model.getFrameId(tool_frame)
        # continuous joints: Pinocchio's configuration holds (cos q, sin q), 2 entries for 1 dof
        self._joints = [(jm.idx_q, jm.idx_v, jm.nq == 2) for jm in list(model.joints)[1:]]
        self._circle = model.nq != model.nv
        self._qt: Vec | None = None
        self._qa = pin.neutral(model)
        self._factored: Vec | None = None      # the q whose M's Cholesky factors data holds

    def _config(self, q: Vec) -> np.ndarray:
        """Pinocchio's configuration vector for q (the last one is kept: callers repeat q)."""
        if q is self._qt:
            return self._qa
        if self._circle:
            qa = np.empty(self.model.nq)
            for iq, iv, circle in self._joints:
                if circle:
                    qa[iq], qa[iq + 1] = math.cos(q[iv]), math.sin(q[iv])
                else:
                    qa[iq] = q[iv]
        else:
            qa = np.array(q, dtype=float)
        self._qt, self._qa = q, qa
        return qa

    def joint_limits(self) -> JointLimits:
        """The URDF's limits of each controlled joint: model.effortLimit, velocityLimit and the
        position limits (none for a continuous joint); a limit of 0, not finite or beyond
        1e30 is read as none given (a URDF that leaves it out)."""
        m = self.model

        def given(v: float) -> float | None:
            return v if 0 < v < 1e30 else None     # NaN is none either

        effort, velocity, lower, upper = [], [], [], []
        for iq, iv, circle in self._joints:
            effort.append(given(float(m.effortLimit[iv])))
            velocity.append(given(float(m.velocityLimit[iv])))
            lo, hi = float(m.lowerPositionLimit[iq]), float(m.upperPositionLimit[iq])
            ranged = not circle and -1e30 < lo < hi < 1e30
            lower.append(lo if ranged else None)
            upper.append(hi if ranged else None)
        return JointLimits(tuple(effort), tuple(velocity), tuple(lower), tuple(upper))

    def mass(self, q: Vec) -> np.ndarray:
        """M(q), symmetric (CRBA computes the upper triangle; 4.1's binding returns it whole)."""
        self._factored = None   # data.M changes; the factors are then recomputed too
        Mu = pin.crba(self.model, self.data, self._config(q))
        return np.triu(Mu) + np.triu(Mu, 1).T

    def terms(self, q: Vec, qd: Vec) -> tuple[Mat, Vec, Vec]:
        Cqd, G = self.bias(q, qd)
        return _mat(self.mass(q)), Cqd, G

    def bias(self, q: Vec, qd: Vec) -> tuple[Vec, Vec]:
        qa = self._config(q)
        nle = pin.nonLinearEffects(self.model, self.data, qa, np.array(qd, dtype=float))
        G = pin.computeGeneralizedGravity(self.model, self.data, qa)
        return tuple((nle - G).tolist()), tuple(G.tolist())

    def loads(self, q: Vec, qd: Vec, wrench: Vec, local: bool) -> tuple[Vec, Vec, Vec]:
        qa = self._config(q)
        nle = pin.nonLinearEffects(self.model, self.data, qa, np.array(qd, dtype=float))
        G = pin.computeGeneralizedGravity(self.model, self.data, qa)
        JtW = np.array(wrench, dtype=float) @ self._jacobian(q, local)
        return tuple((nle - G).tolist()), tuple(G.tolist()), tuple(JtW.tolist())

    def solve(self, q: Vec, b: Vec) -> Vec:
        if q is not self._factored:   # only solve() writes the factors, so they are q's
            pin.crba(self.model, self.data, self._config(q))
            pin.cholesky.decompose(self.model, self.data)
            self._factored = q
        return tuple(pin.cholesky.solve(self.model, self.data, np.array(b, dtype=float)).tolist())

    def inverse(self, q: Vec, qd: Vec, a: Vec) -> Vec:
        tau = pin.rnea(self.model, self.data, self._config(q), np.array(qd, dtype=float),
                       np.array(a, dtype=float))
        return tuple(tau.tolist())

    def coriolis(self, q: Vec, qd: Vec) -> Mat:
        C = pin.computeCoriolisMatrix(self.model, self.data, self._config(q),
                                      np.array(qd, dtype=float))
        return _mat(C)

    def _jacobian(self, q: Vec, local: bool) -> np.ndarray:
        frame = pin.LOCAL if local else pin.LOCAL_WORLD_ALIGNED
        return pin.computeFrameJacobian(self.model, self.data, self._config(q), self._fid, frame)

    def jacobian(self, q: Vec) -> Mat:
        return _mat(self._jacobian(q, False))

    def tool_torques(self, q: Vec, wrench: Vec, local: bool) -> Vec:
        return tuple((np.array(wrench, dtype=float) @ self._jacobian(q, local)).tolist())

    def tip(self, q: Vec) -> tuple[float, float, float]:
        pin.framesForwardKinematics(self.model, self.data, self._config(q))
        x, y, z = self.data.oMf[self._fid].translation.tolist()
        return x, y, z

    def potential(self, q: Vec) -> float:
        return float(pin.computePotentialEnergy(self.model, self.data, self._config(q)))


def _mat(a: np.ndarray) -> Mat:
    return tuple(tuple(row) for row in a.tolist())


def _reduce(model: pin.Model, joints: tuple[str, ...], locked: tuple[str, ...],
            setting: str, value: object) -> tuple[pin.Model, tuple[str, ...]]:
    """Lock every joint but `joints` (empty: every joint but `locked`) at 0; return the model
    and the names of the joints locked."""
    names = list(model.names[1:])
    unknown = [j for j in (*joints, *locked) if j not in names]
    if unknown:
        raise ArmError("arm.joints" if set(unknown) & set(joints) else setting,
                       joints if set(unknown) & set(joints) else value,
                       f"no joint {unknown[0]!r} in the model (joints: {', '.join(names)})")
    keep = set(joints) if joints else set(names) - set(locked)
    lock = [j for j in names if j not in keep]
    if not lock:
        return model, ()
    return (pin.buildReducedModel(model, [model.getJointId(j) for j in lock], pin.neutral(model)),
            tuple(lock))


def from_urdf(path: str | Path, joints: tuple[str, ...] = (), tool_frame: str = "",
              locked: tuple[str, ...] = (), setting: str = "arm.urdf") -> PinocchioArm:
    """The arm of a URDF file: `joints` controlled (empty: all but `locked`), the rest locked.

    The tool frame defaults to the model's last frame."""
    p = Path(path)
    if not p.is_file():
        raise ArmError(setting, str(path), "no such file")
    try:
        model = pin.buildModelFromUrdf(str(p))
    except (RuntimeError, ValueError) as exc:
        raise ArmError(setting, str(path), f"not a URDF Pinocchio can read ({exc})") from None
    if model.nv == 0:
        raise ArmError(setting, str(path), "the URDF has no movable joint")
    reduced, lock = _reduce(model, joints, locked, setting, str(path))
    bad = [reduced.names[j] for j in range(1, reduced.njoints) if reduced.joints[j].nv != 1]
    if bad:
        raise ArmError(setting, str(path), f"joints with more than one degree of freedom: {bad}")
    return PinocchioArm(reduced, tool_frame or reduced.frames[len(reduced.frames) - 1].name, lock)


def from_robot(name: str, joints: tuple[str, ...] = (), tool_frame: str = "") -> PinocchioArm:
    """A robot of example-robot-data by name (see ROBOTS), its gripper locked."""
    path, entry = robot_urdf(name)
    return from_urdf(path, joints, tool_frame or entry.tool_frame,
                     () if joints else entry.locked, setting="arm.robot")


def planar_chain(p: LinkParams) -> PinocchioArm:
    """A planar chain of revolute links in the x-y plane, gravity along -y (the closed form's).

    Link i turns about z at the end of link i-1, its centre of mass r_i along its x axis, its
    inertia I_i about the centre of mass; the tool frame "tip" is at the end of the last link."""
    model = pin.Model()
    model.gravity.linear = np.array([0.0, -p.g, 0.0])
    parent, offset = 0, 0.0
    for i, (m, l, r, inertia) in enumerate(zip(p.m, p.l, p.r, p.I, strict=True)):
        placement = pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0]))
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
        model.appendBodyToJoint(parent, pin.Inertia(m, np.array([r, 0.0, 0.0]),
                                                    np.diag([inertia] * 3)), pin.SE3.Identity())
        offset = l
    model.addFrame(pin.Frame("tip", parent, 0, pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0])),
                             pin.FrameType.OP_FRAME))
    return PinocchioArm(model, "tip")
