"""The Rerun monitor records a run exactly, recounts every link, and never changes the run.

rerun-sdk is part of the test extra: without it this module fails to import, it is not skipped.
"""

from __future__ import annotations

import json
import time
from collections import defaultdict

import numpy as np
import pyarrow as pa
import pytest
import rerun.chunk as rr_chunk

from etc_cosim import config
from etc_cosim.shell.reference import run_memory
from tests.helpers import assert_bitwise_equal, cli, load_run

pytestmark = pytest.mark.xdist_group("monitor")   # its module fixtures: once, on one worker

H_NS = 1_000_000     # the scenario's period, 1 ms, in the sim_time timeline's nanoseconds
LINKS = ("measurement", "estimate", "sample", "command")


class Entity:
    """The non-static rows of one entity path, in sample order, on both timelines."""

    def __init__(self) -> None:
        self.sample: list[np.ndarray] = []
        self.sim_time_ns: list[np.ndarray] = []
        self.scalars: list[np.ndarray] = []

    def add(self, batch: pa.RecordBatch) -> None:
        self.sample.append(batch.column("sample").to_numpy())
        self.sim_time_ns.append(batch.column("sim_time").cast(pa.int64()).to_numpy())
        if "Scalars:scalars" in batch.schema.names:
            col = batch.column("Scalars:scalars")
            assert all(len(v) == 1 for v in col.to_pylist()), "one scalar per row"
            self.scalars.append(col.flatten().to_numpy())

    def done(self) -> Entity:
        k = np.concatenate(self.sample)
        order = np.argsort(k, kind="stable")
        self.k = k[order]
        self.t_ns = np.concatenate(self.sim_time_ns)[order]
        self.values = np.concatenate(self.scalars)[order] if self.scalars else None
        assert (np.diff(self.k) > 0).all(), "one row per sample at most"
        return self


def _read(path) -> dict[str, Entity]:
    entities: dict[str, Entity] = defaultdict(Entity)
    for chunk in rr_chunk.RrdReader(str(path)).stream():
        if not chunk.is_static:
            assert set(chunk.timeline_names) == {"sample", "sim_time"}, chunk.entity_path
            entities[chunk.entity_path].add(chunk.to_record_batch())
    return {p: e.done() for p, e in entities.items()}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("monitor")
    rrd, counts = tmp / "run.rrd", tmp / "counts.json"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HOME", str(tmp))        # no Rerun settings in the real home
        cli("run", "--set", "run.duration_s=2", "--rerun-save", str(rrd), "--quiet",
            "--counts-json", str(counts), "--json", str(tmp / "r.json"),
            "--trace", str(tmp / "r.npz"))
    rep, trace = load_run(tmp, "r")
    return rep, trace, _read(rrd), json.loads(counts.read_text())


def _on_both_timelines(e: Entity, ks: np.ndarray) -> None:
    assert e.k.tolist() == ks.tolist()
    assert (e.t_ns == ks * H_NS).all(), "sim_time is k h"


@pytest.mark.parametrize("name", ["q", "x_d", "e_p", "e_nu", "tau", "w", "w_hat"])
def test_every_sample_of_every_joint_is_recorded_exactly(recorded, name):
    _, trace, entities, _ = recorded
    ks = np.arange(len(trace["t"]))
    for j in range(trace[name].shape[1]):
        e = entities[f"/joint/{j + 1}/{name}"]
        _on_both_timelines(e, ks)
        assert e.values is not None
        want = np.ascontiguousarray(trace[name][:, j])
        assert e.values.tobytes() == want.tobytes(), \
            f"{name} of joint {j + 1} differs at {np.flatnonzero(e.values != want)[:3]}"


def test_the_estimation_error_is_w_minus_w_hat_of_the_same_sample(recorded):
    _, trace, entities, _ = recorded
    ks = np.arange(len(trace["t"]))
    for j in range(trace["w"].shape[1]):
        e = entities[f"/joint/{j + 1}/w_err"]
        _on_both_timelines(e, ks)
        assert (e.values == np.abs(trace["w"][:, j] - trace["w_hat"][:, j])).all()


@pytest.mark.parametrize("name", ["etm_p", "etm_nu"])
def test_every_event_is_recorded_at_its_sample_with_the_time_since_the_last(recorded, name):
    rep, trace, entities, _ = recorded
    for j in range(trace[name].shape[1]):
        fired = np.flatnonzero(trace[name][:, j])
        assert len(fired) == rep["triggers"][name]["events"][j] > 1
        e = entities[f"/events/{name}/{j + 1}"]
        _on_both_timelines(e, fired)
        assert e.values is not None
        assert e.values[0] == 0.0 and (e.values[1:] == np.diff(fired) * 1e-3).all()


def test_the_message_counts_follow_the_run(recorded):
    _, trace, entities, _ = recorded
    ks = np.arange(len(trace["t"]))
    n = trace["q"].shape[1]
    events = (trace["etm_p"] | trace["etm_nu"]).sum(axis=1)
    # at the measurement of k: k + 1 measurements and the samples of 0..k-1 heard
    want = {"measurement": ks + 1, "sample": np.concatenate([[0], np.cumsum(events)[:-1]])}
    for link in LINKS:
        for name in ("sent", "baseline"):
            _on_both_timelines(entities[f"/links/{link}/{name}"], ks)
        base = entities[f"/links/{link}/baseline"].values
        assert (base == (ks + 1) * (1 if link in ("measurement", "estimate") else n)).all()
        if link in want:   # the others' order against the measurement is not fixed
            assert (entities[f"/links/{link}/sent"].values == want[link]).all(), link
    for path in ("/arm/links", "/arm/joints", "/arm/tip_path", "/arm/desired_tip"):
        _on_both_timelines(entities[path], ks)


def test_the_monitors_own_counts_equal_the_nodes_counters(recorded):
    rep, _, _, counts = recorded
    assert counts["report_heard"] and counts["agree"]
    for link in LINKS:
        sent = rep["links"][link]
        assert counts["links"][link] == {
            "heard_messages": sent["sent_messages"], "heard_bytes": sent["sent_bytes"],
            "sent_messages": sent["sent_messages"], "sent_bytes": sent["sent_bytes"],
            "agree": True, "heard_again_messages": sent["resent_messages"]}, link


def test_listening_changes_nothing(recorded):
    _, trace, _, _ = recorded
    assert_bitwise_equal(run_memory(config.load(None, ["run.duration_s=2"])).trace, trace)


@pytest.mark.parametrize("role", [pytest.param("observer", marks=pytest.mark.slow), "controller"])
def test_a_monitored_peer_joins_only_once_the_monitor_is_there(tmp_path, router, procs, role):
    """The plant starts on its peers' tokens, so a peer that announced itself before it knew of
    the monitor's subscription could send its first message past the monitor (the first
    estimate went missing in about one monitored run in eight)."""
    from etc_cosim.wire.keys import Keys
    from etc_cosim.wire.transport import NetConfig, open_session, token_present

    keys = Keys(f"waits-{role}", 2)
    run = ["--run-id", f"waits-{role}", "--mode", "client"]
    net = NetConfig("client", (), (router.endpoint,))
    with open_session(net) as session:
        # a subscriber to everything, as the plant and the monitor are together: the peer's
        # publishers are matched, so only the monitor's token is missing for it to join
        session.declare_subscriber(f"{keys.root}/**", lambda _s: None)
        procs.role(role, router, *run, "--monitor")
        peer = keys.alive(role, "*")
        time.sleep(3.0)                               # long enough to have announced itself
        assert not token_present(net, peer, 1.0), f"the {role} joined before the monitor came"
        procs.role("monitor", router, *run, "--rerun-save", str(tmp_path / "m.rrd"))
        deadline = time.monotonic() + 60
        while not token_present(net, peer, 1.0):
            assert time.monotonic() < deadline, f"the {role} never joined after the monitor came"
