"""The Rerun monitor: the only module that imports rerun.

It only listens. Everything it hears on etc/<run>/** is decoded with the run's own schema,
recounted per link, buffered in columns and sent with `send_columns` in batches (one `rr.log`
per value would cost as much as a lockstep tick). Entity paths:

    joint/<j>/{q, x_d, e_p, e_nu, tau, w, w_hat, w_err}      one row per sample
    events/{etm_p, etm_nu}/<j>                              one row per event: the inter-event time
    links/<link>/{sent, baseline}                            cumulative messages, per sample
    links/<link>/bytes_per_s                                 payload bytes per second of sim time
    arm/{links, joints, tip_path, desired_tip}               a planar arm in 2-D, animated
    robot/<urdf>/...                                         a URDF arm in 3-D (Rerun's loader)
    robot/joints/<joint name>                                its joint transforms, one per sample
    robot/{tool, desired_tool}                               the tool frame and where x_d puts it
    robot/{tool_path, desired_path}                          both as lines, redrawn each batch
"""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Callable

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import rerun.urdf as rru

from etc_cosim.core.arm import Vec, planar_points
from etc_cosim.protocol import (
    COMMAND,
    ESTIMATE,
    MEASUREMENT,
    SAMPLE,
    Estimate,
    Measurement,
    Message,
    Sample,
    Truth,
    ident,
)

BATCH_SAMPLES = 2000
SIM_TIME, SAMPLE_INDEX = "sim_time", "sample"


def open_recording(run_id: str, save: str | None, connect: str | None, spawn: bool,
                   serve: bool) -> rr.RecordingStream:
    """One recording id per run, so every process that logs joins the same recording."""
    rec = rr.RecordingStream("etc-cosim", recording_id=f"etc-cosim-{run_id}")
    if save:
        rec.save(save)
    elif connect:
        rec.connect_grpc(connect)
    elif spawn:
        rec.spawn()
    elif serve:
        uri = rec.serve_grpc()
        rr.serve_web_viewer(open_browser=False, connect_to=uri)
    return rec


Point3 = tuple[float, float, float]


class PlanarView:
    """A planar arm in 2-D from its link lengths: links, joints, the tip and its desired place."""

    def __init__(self, links: Vec):
        self.links = links
        self._rows: list[tuple[int, list[tuple[float, float]]]] = []
        self._desired: list[tuple[int, tuple[float, float]]] = []

    def view(self) -> rrb.View:
        return rrb.Spatial2DView(name="arm", origin="/arm")

    def pose(self, k: int, q: Vec) -> None:
        self._rows.append((k, planar_points(self.links, q)))

    def desired(self, k: int, x_d: Vec) -> None:
        self._desired.append((k, planar_points(self.links, x_d)[-1]))

    def flush(self, rec: rr.RecordingStream, index: Callable[[np.ndarray], list]) -> None:
        rows, self._rows = self._rows, []
        desired, self._desired = self._desired, []
        if desired:
            rr.send_columns("arm/desired_tip", indexes=index(np.array([d[0] for d in desired])),
                            columns=rr.Points2D.columns(positions=[d[1] for d in desired]),
                            recording=rec)
        if not rows:
            return
        idx = index(np.array([r[0] for r in rows]))
        rr.send_columns("arm/links", indexes=idx,
                        columns=rr.LineStrips2D.columns(strips=[[r[1]] for r in rows])
                        .partition([1] * len(rows)), recording=rec)
        rr.send_columns("arm/joints", indexes=idx,
                        columns=rr.Points2D.columns(positions=[p for r in rows for p in r[1]])
                        .partition([len(r[1]) for r in rows]), recording=rec)
        rr.send_columns("arm/tip_path", indexes=idx,
                        columns=rr.Points2D.columns(positions=[r[1][-1] for r in rows]),
                        recording=rec)


class RobotView:
    """A URDF arm in 3-D: the URDF logged once by Rerun's loader, then one transform per joint
    per sample (`UrdfJoint.compute_transform_columns`), the tool frame and its desired place
    per sample, and both paths as lines.

    Parameters
    ----------
    urdf
        The URDF file; `package://` meshes resolve in `package_dirs` (ROS_PACKAGE_PATH).
    joints
        The controlled joints, in the order of q; the others stay at the URDF's zero.
    tool
        Forward kinematics of the tool frame: q -> its position in the URDF's world.
    home
        A posture to frame the camera on (the initial one).
    """

    PATH_EVERY = 10    # samples between two points of the drawn paths

    def __init__(self, rec: rr.RecordingStream, urdf: str, joints: tuple[str, ...],
                 tool: Callable[[Vec], Point3], home: Vec, package_dirs: tuple[str, ...] = ()):
        if package_dirs:
            old = os.environ.get("ROS_PACKAGE_PATH")
            os.environ["ROS_PACKAGE_PATH"] = os.pathsep.join([*package_dirs, *([old] if old
                                                                               else [])])
        rec.log_file_from_path(urdf, entity_path_prefix="robot", static=True)
        tree = rru.UrdfTree.from_file_path(urdf, entity_path_prefix="robot")
        found = [tree.get_joint_by_name(name) for name in joints]
        missing = [name for name, j in zip(joints, found, strict=True) if j is None]
        if missing:
            raise ValueError(f"{urdf}: no joint {missing[0]!r} for the 3-D view")
        self.joints = [j for j in found if j is not None]
        self.name = tree.name
        self.tool = tool
        self.reach = max(0.3, float(np.linalg.norm(tool(home))))   # for the camera
        self._k: list[int] = []
        self._q: list[Vec] = []
        self._tool: list[Point3] = []
        self._desired: list[tuple[int, Point3]] = []
        self._path: list[Point3] = []
        self._desired_path: list[Point3] = []
        # the tool's positions are in the URDF's world, its root link's frame; styling only
        # (static data of a component would hide its temporal rows)
        root = tree.root_link().name
        for path in ("robot/tool_path", "robot/desired_path", "robot/tool", "robot/desired_tool"):
            rec.log(path, rr.CoordinateFrame(root), static=True)
        rec.log("robot/tool_path", rr.LineStrips3D.from_fields(colors=[255, 160, 0]),
                static=True)
        rec.log("robot/desired_path", rr.LineStrips3D.from_fields(colors=[120, 120, 255]),
                static=True)
        rec.log("robot/tool", rr.Points3D.from_fields(colors=[255, 160, 0], radii=0.01),
                static=True)
        rec.log("robot/desired_tool", rr.Points3D.from_fields(colors=[120, 120, 255],
                                                              radii=0.01), static=True)

    def view(self) -> rrb.View:
        r = self.reach
        eye = rrb.EyeControls3D(position=(2.2 * r, -2.2 * r, 1.6 * r), look_target=(0, 0, 0.5 * r),
                                eye_up=(0, 0, 1))
        return rrb.Spatial3DView(name="robot", origin="/robot", eye_controls=eye, overrides={
            f"/robot/{self.name}/collision_geometries": rrb.EntityBehavior(visible=False)})

    def pose(self, k: int, q: Vec) -> None:
        self._k.append(k)
        self._q.append(q)
        p = self.tool(q)
        self._tool.append(p)
        if k % self.PATH_EVERY == 0:
            self._path.append(p)

    def desired(self, k: int, x_d: Vec) -> None:
        p = self.tool(x_d)
        self._desired.append((k, p))
        if k % self.PATH_EVERY == 0:
            self._desired_path.append(p)

    def flush(self, rec: rr.RecordingStream, index: Callable[[np.ndarray], list]) -> None:
        if self._desired:
            rr.send_columns("robot/desired_tool",
                            indexes=index(np.array([d[0] for d in self._desired])),
                            columns=rr.Points3D.columns(positions=[d[1] for d in self._desired]),
                            recording=rec)
            self._desired = []
        if not self._k:
            return
        ks = np.array(self._k)
        idx = index(ks)
        for j, joint in enumerate(self.joints):
            rr.send_columns(f"robot/joints/{joint.name}", indexes=idx,
                            columns=joint.compute_transform_columns([q[j] for q in self._q],
                                                                    clamp=False),
                            recording=rec)
        rr.send_columns("robot/tool", indexes=idx,
                        columns=rr.Points3D.columns(positions=self._tool), recording=rec)
        last = index(ks[-1:])
        for path, points in (("robot/tool_path", self._path),
                             ("robot/desired_path", self._desired_path)):
            if len(points) > 1:
                rr.send_columns(path, indexes=last,
                                columns=rr.LineStrips3D.columns(strips=[points]), recording=rec)
        self._k, self._q, self._tool = [], [], []


ArmView = PlanarView | RobotView


def blueprint(n: int, arm: rrb.View) -> rrb.Blueprint:
    """The paper's figures at a glance: tracking, torques, estimation, events, messages, the arm."""
    def per_joint(name: str, title: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=title, origin="/",
                                  contents=[f"+ /joint/{j + 1}/{name}" for j in range(n)]
                                  + ([f"+ /joint/{j + 1}/x_d" for j in range(n)]
                                     if name == "q" else []))

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(per_joint("q", "q and x_d (Figs. 3-4)"),
                         per_joint("e_p", "tracking error e_p"),
                         per_joint("tau", "torque tau (Fig. 5)")),
            rrb.Vertical(per_joint("w_err", "|w - w_hat| (Figs. 6-7)"),
                         rrb.TimeSeriesView(name="inter-event times (Figs. 8-9)",
                                            origin="/events"),
                         rrb.TimeSeriesView(name="messages vs periodic (Fig. 10)",
                                            origin="/links")),
            arm,
        ),
        collapse_panels=True,
    )


class Recorder:
    """Columns of one run, flushed to a RecordingStream in batches."""

    def __init__(self, rec: rr.RecordingStream, n: int, period_s: float, arm: ArmView):
        self.rec, self.n, self.h, self.arm = rec, n, period_s, arm
        self.rows: dict[str, list[tuple[int, float]]] = defaultdict(list)   # path -> (k, value)
        self.counts: dict[str, list[int]] = defaultdict(lambda: [0, 0])     # link -> msgs, bytes
        self.repeats: dict[str, int] = defaultdict(int)   # link -> messages heard again
        self._last: dict[str, int] = {}                   # key -> ident of its last message
        self._last_event: dict[str, int] = {}
        self._bytes_at_last_rate: dict[str, int] = defaultdict(int)
        self._w: dict[int, Vec] = {}        # w and w_hat of a sample meet whichever comes first
        self._w_hat: dict[int, Vec] = {}
        self._flushed_k = -1
        rec.send_blueprint(blueprint(n, arm.view()))
        for j in range(n):   # styling, logged once
            for name in ("q", "x_d", "e_p", "e_nu", "tau", "w", "w_hat", "w_err"):
                rec.log(f"joint/{j + 1}/{name}", rr.SeriesLines(names=f"{name} {j + 1}"),
                        static=True)
            for name in ("etm_p", "etm_nu"):
                rec.log(f"events/{name}/{j + 1}",
                        rr.SeriesPoints(names=f"{name} {j + 1}", marker_sizes=2.0), static=True)

    def hear(self, link: str, msg: Message, nbytes: int, key: str = "") -> None:
        """Count one decoded message of `link` and record what it says. A message published
        again (at-least-once delivery: the same key and sequence as the last of its key) is a
        repeat, counted apart, as the nodes count it."""
        tag = ident(msg)
        if self._last.get(key) == tag:
            self.repeats[link] += 1
            return
        self._last[key] = tag
        c = self.counts[link]
        c[0] += 1
        c[1] += nbytes
        if type(msg) is Measurement:
            self.measurement(msg)
        elif type(msg) is Estimate:
            self.estimate(msg)
        elif type(msg) is Sample:
            self.sample(msg)
        elif type(msg) is Truth:
            self.truth(msg)

    def measurement(self, m: Measurement) -> None:
        for j in range(self.n):
            self.rows[f"joint/{j + 1}/q"].append((m.k, m.q[j]))
        self.arm.pose(m.k, m.q)
        for link in (MEASUREMENT, ESTIMATE, SAMPLE, COMMAND):
            self.rows[f"links/{link}/sent"].append((m.k, float(self.counts[link][0])))
            self.rows[f"links/{link}/baseline"].append(
                (m.k, float((m.k + 1) * (1 if link in (MEASUREMENT, ESTIMATE) else self.n))))
        if m.k % 100 == 99:   # bytes per second over the last 0.1 s of sim time
            for link in (MEASUREMENT, ESTIMATE, SAMPLE, COMMAND):
                b = self.counts[link][1]
                prev = self._bytes_at_last_rate[link]
                self.rows[f"links/{link}/bytes_per_s"].append((m.k, (b - prev) / (100 * self.h)))
                self._bytes_at_last_rate[link] = b
        if m.k - self._flushed_k >= BATCH_SAMPLES:
            self.flush()
            self._flushed_k = m.k

    def estimate(self, e: Estimate) -> None:
        for j in range(self.n):
            self.rows[f"joint/{j + 1}/w_hat"].append((e.k, e.w_hat[j]))
        w = self._w.pop(e.k, None)
        if w is None:
            self._w_hat[e.k] = e.w_hat
        else:
            self._estimation_error(e.k, w, e.w_hat)

    def sample(self, s: Sample) -> None:
        for name, fired in (("etm_p", s.etm_p), ("etm_nu", s.etm_nu)):
            if fired:
                path = f"events/{name}/{s.joint + 1}"
                last = self._last_event.get(path)
                self.rows[path].append((s.k, (s.k - last) * self.h if last is not None else 0.0))
                self._last_event[path] = s.k

    def truth(self, t: Truth) -> None:
        for j in range(self.n):
            for name in ("x_d", "e_p", "e_nu", "w", "tau"):
                self.rows[f"joint/{j + 1}/{name}"].append((t.k, getattr(t, name)[j]))
        self.arm.desired(t.k, t.x_d)
        w_hat = self._w_hat.pop(t.k, None)
        if w_hat is None:
            self._w[t.k] = t.w
        else:
            self._estimation_error(t.k, t.w, w_hat)

    def _estimation_error(self, k: int, w: Vec, w_hat: Vec) -> None:
        for j in range(self.n):
            self.rows[f"joint/{j + 1}/w_err"].append((k, abs(w[j] - w_hat[j])))

    def flush(self) -> None:
        for path, rows in self.rows.items():
            if not rows:
                continue
            ks = np.fromiter((r[0] for r in rows), dtype=np.int64, count=len(rows))
            vals = np.fromiter((r[1] for r in rows), dtype=float, count=len(rows))
            rr.send_columns(path, indexes=self._index(ks),
                            columns=rr.Scalars.columns(scalars=vals), recording=self.rec)
            rows.clear()
        self.arm.flush(self.rec, self._index)

    def _index(self, ks: np.ndarray) -> list[rr.TimeColumn]:
        # whole nanoseconds, rounded: Rerun truncates float seconds (k h = 1.025 s became
        # 1.024999999 s)
        ns = np.round(ks * (self.h * 1e9)).astype(np.int64).astype("timedelta64[ns]")
        return [rr.TimeColumn(SIM_TIME, duration=ns), rr.TimeColumn(SAMPLE_INDEX, sequence=ks)]
