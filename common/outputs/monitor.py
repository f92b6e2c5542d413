"""The Rerun monitor: the only module that imports rerun.

It only listens. Everything it hears on etc/<run>/** is decoded with the run's own schema,
recounted per link, buffered in columns and sent with `send_columns` in batches (one `rr.log`
per value would cost as much as a lockstep tick). Entity paths:

    joint/<j>/{q, x_d, e_p, e_nu, tau, w, w_hat, w_err}      one row per sample
    events/{etm_p, etm_nu}/<j>                              one row per event: the inter-event time
    links/<link>/{sent, baseline}                            cumulative messages, per sample
    links/<link>/bytes_per_s                                 payload bytes per second of sim time
    arm/{links, joints, tip_path, desired_tip}               forward kinematics, animated
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from etc_cosim.core.arm import PlanarChain, Vec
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


def blueprint(n: int) -> rrb.Blueprint:
    """The paper's figures at a glance: tracking, torques, estimation, events, messages, the arm."""
    def per_joint(name: str, title: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=title, origin="/",
                                  contents=[f"+ /joint/{j + 1}/{name}" for j in range(n)]
                                  + ([f"+ /joint/{j + 1}/x_d" for j in range(n)]
                                     if name == "q" else []))

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(per_joint("q", "q and x_d (Figs. 2-3)"),
                         per_joint("e_p", "tracking error e_p"),
                         per_joint("tau", "torque tau (Figs. 4-5)")),
            rrb.Vertical(per_joint("w_err", "|w - w_hat| (Figs. 6-7)"),
                         rrb.TimeSeriesView(name="inter-event times (Figs. 8-9)",
                                            origin="/events"),
                         rrb.TimeSeriesView(name="messages vs periodic (Fig. 10)",
                                            origin="/links")),
            rrb.Spatial2DView(name="arm", origin="/arm"),
        ),
        collapse_panels=True,
    )


class Recorder:
    """Columns of one run, flushed to a RecordingStream in batches."""

    def __init__(self, rec: rr.RecordingStream, n: int, period_s: float, arm: PlanarChain):
        self.rec, self.n, self.h, self.arm = rec, n, period_s, arm
        self.rows: dict[str, list[tuple[int, float]]] = defaultdict(list)   # path -> (k, value)
        self.counts: dict[str, list[int]] = defaultdict(lambda: [0, 0])     # link -> msgs, bytes
        self._last_event: dict[str, int] = {}
        self._bytes_at_last_rate: dict[str, int] = defaultdict(int)
        self._w: dict[int, Vec] = {}        # w and w_hat of a sample meet whichever comes first
        self._w_hat: dict[int, Vec] = {}
        self._arm_rows: list[tuple[int, list[tuple[float, float]], tuple[float, float]]] = []
        self._desired: list[tuple[int, tuple[float, float]]] = []
        self._flushed_k = -1
        rec.send_blueprint(blueprint(n))
        for j in range(n):   # styling, logged once
            for name in ("q", "x_d", "e_p", "e_nu", "tau", "w", "w_hat", "w_err"):
                rec.log(f"joint/{j + 1}/{name}", rr.SeriesLines(names=f"{name} {j + 1}"),
                        static=True)
            for name in ("etm_p", "etm_nu"):
                rec.log(f"events/{name}/{j + 1}",
                        rr.SeriesPoints(names=f"{name} {j + 1}", marker_sizes=2.0), static=True)

    def hear(self, link: str, msg: Message, nbytes: int) -> None:
        """Count one decoded message of `link` and record what it says."""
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
        self._arm_rows.append((m.k, self.arm.joints(m.q), self.arm.tip(m.q)))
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
        self._desired.append((t.k, self.arm.tip(t.x_d)))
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
        self._flush_arm()

    def _flush_arm(self) -> None:
        rows, self._arm_rows = self._arm_rows, []
        desired, self._desired = self._desired, []
        if desired:
            ks = np.array([d[0] for d in desired])
            rr.send_columns("arm/desired_tip", indexes=self._index(ks),
                            columns=rr.Points2D.columns(positions=[d[1] for d in desired]),
                            recording=self.rec)
        if not rows:
            return
        ks = np.array([r[0] for r in rows])
        rr.send_columns("arm/links", indexes=self._index(ks),
                        columns=rr.LineStrips2D.columns(strips=[[r[1]] for r in rows])
                        .partition([1] * len(rows)), recording=self.rec)
        rr.send_columns("arm/joints", indexes=self._index(ks),
                        columns=rr.Points2D.columns(positions=[p for r in rows for p in r[1]])
                        .partition([len(r[1]) for r in rows]), recording=self.rec)
        rr.send_columns("arm/tip_path", indexes=self._index(ks),
                        columns=rr.Points2D.columns(positions=[r[2] for r in rows]),
                        recording=self.rec)

    def _index(self, ks: np.ndarray) -> list[rr.TimeColumn]:
        # whole nanoseconds, rounded: Rerun truncates float seconds (k h = 1.025 s became
        # 1.024999999 s)
        ns = np.round(ks * (self.h * 1e9)).astype(np.int64).astype("timedelta64[ns]")
        return [rr.TimeColumn(SIM_TIME, duration=ns), rr.TimeColumn(SAMPLE_INDEX, sequence=ks)]
