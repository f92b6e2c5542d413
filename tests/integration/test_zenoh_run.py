"""The Zenoh co-simulation equals the reference run bit for bit, and counts what it sends."""

from __future__ import annotations

import json
import signal
import subprocess
import threading
import time
from collections import Counter

import pytest
import zenoh

from etc_cosim import config
from etc_cosim.shell.reference import run_memory
from etc_cosim.wire.transport import NetConfig, open_session
from tests.helpers import (
    CLI,
    Router,
    assert_bitwise_equal,
    cli,
    counters,
    load_run,
    tokens,
    wait_for_samples,
    wait_for_subscriber,
    wait_for_token,
)

VARIANTS = {
    "paper": [],
    "no_etc": ["--set", "trigger.etc=false"],
    "rho_0.01": ["--set", "trigger.paper.rho_p=[0.01, 0.01]",
                 "--set", "trigger.paper.rho_nu=[0.01, 0.01]"],
    # a real arm's sensors and actuators: every noise draw and every clipped torque the same
    "noisy_limited": ["--set", "sensor.q_noise=1e-4", "--set", "sensor.qd_noise=1e-3",
                      "--set", "sensor.qdd_noise=0.05", "--set", "sensor.q_resolution=2e-5",
                      "--set", "sensor.seed=5", "--set", "actuator.tau_max=[20.0, 6.0]",
                      "--set", "actuator.tau_rate_max=20000"],
}


def _compare_with_memory(tmp_path, name: str, args: list[str], duration_s: float,
                         flags: tuple[str, ...] = ()) -> None:
    sets = [args[i + 1] for i in range(0, len(args), 2)] + [f"run.duration_s={duration_s}"]
    mem = run_memory(config.load(None, sets))
    cli("run", *args, *flags, "--set", f"run.duration_s={duration_s}", "--quiet",
        "--json", str(tmp_path / f"{name}.json"), "--trace", str(tmp_path / f"{name}.npz"))
    rep, trace = load_run(tmp_path, name)
    assert rep["scenario"]["transport"] == "zenoh"
    assert_bitwise_equal(mem.trace, trace)
    assert counters(rep) == counters(mem.report)


@pytest.mark.parametrize("name", [n if n in ("paper", "noisy_limited") else
                                  pytest.param(n, marks=pytest.mark.slow) for n in VARIANTS])
def test_zenoh_lockstep_equals_the_memory_run_bit_for_bit(tmp_path, name):
    _compare_with_memory(tmp_path, name, VARIANTS[name], 3.0)


@pytest.mark.slow
def test_every_link_through_python_callbacks_gives_the_same_run(tmp_path):
    """--no-hot-link: the estimate and the measurement reach their nodes like the other links."""
    _compare_with_memory(tmp_path, "callbacks", [], 3.0, flags=("--no-hot-link",))


@pytest.mark.slow
@pytest.mark.parametrize("name", list(VARIANTS))
def test_full_40_s_zenoh_lockstep_equals_the_memory_run_bit_for_bit(tmp_path, name):
    _compare_with_memory(tmp_path, name, VARIANTS[name], 40.0)


class Eavesdropper:
    """Our own Zenoh session on etc/<run>/link/**, counting messages and bytes per key."""

    def __init__(self, router: Router, run_id: str):
        self.session = open_session(NetConfig("client", (), (router.endpoint,)))
        self.counts: Counter[str] = Counter()
        self.bytes: Counter[str] = Counter()
        self._lock = threading.Lock()
        self.sub = self.session.declare_subscriber(f"etc/{run_id}/link/**", self._on)
        wait_for_subscriber(router, f"etc/{run_id}/link/probe")   # it reached the router

    def _on(self, s: zenoh.Sample) -> None:
        with self._lock:
            key = str(s.key_expr)
            self.counts[key] += 1
            self.bytes[key] += len(s.payload.to_bytes())

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


@pytest.mark.parametrize("etc", [True, pytest.param(False, marks=pytest.mark.slow)])
def test_an_independent_subscriber_recounts_every_gated_message(tmp_path, router, etc):
    run_id = f"count-{'etc' if etc else 'periodic'}"
    ear = Eavesdropper(router, run_id)
    try:
        cli("run", "--connect", router.endpoint, "--run-id", run_id, "--set",
            f"trigger.etc={'true' if etc else 'false'}", "--set", "run.duration_s=1.5", "--quiet",
            "--json", str(tmp_path / "r.json"), "--trace", str(tmp_path / "r.npz"))
        rep, trace = load_run(tmp_path, "r")
        deadline = time.monotonic() + 5
        total = sum(p["sent_messages"] for lk in ("sample", "command")
                    for p in rep["links"][lk]["per_joint"])
        while sum(ear.counts.values()) < total and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        ear.close()
    events = (trace["etm_p"] | trace["etm_nu"]).sum(axis=0).tolist()
    for link in ("sample", "command"):
        per = rep["links"][link]["per_joint"]
        heard = [ear.counts[f"etc/{run_id}/link/{link}/{j}"] for j in range(2)]
        heard_bytes = [ear.bytes[f"etc/{run_id}/link/{link}/{j}"] for j in range(2)]
        sent = [p["sent_messages"] for p in per]
        sent_bytes = [p["sent_bytes"] for p in per]
        assert sent == events
        # what was published again (tests.helpers.AGAIN) is heard again: exact when none was
        again = rep["links"][link]["resent_messages"]
        assert sum(heard) == sum(sent) + again, (heard, sent, again)
        assert all(h >= s for h, s in zip(heard, sent, strict=True)), (heard, sent)
        assert all(h >= s for h, s in zip(heard_bytes, sent_bytes, strict=True))
        assert again or heard_bytes == sent_bytes
        if not etc:
            assert sent == [1500, 1500]    # one per joint per sample period


@pytest.mark.slow
def test_two_runs_on_one_router_at_once_each_equal_their_solo_runs(tmp_path, router, procs):
    runs = {"iso-a": [], "iso-b": ["--set", "trigger.etc=false"]}
    started = {
        rid: procs.start([*CLI, "run", "--connect", router.endpoint, "--run-id", rid, *args,
                          "--set", "run.duration_s=2", "--quiet",
                          "--json", str(tmp_path / f"{rid}.json"),
                          "--trace", str(tmp_path / f"{rid}.npz")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for rid, args in runs.items()}
    for rid, p in started.items():
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, (rid, out, err)
    for rid, args in runs.items():
        sets = [args[i + 1] for i in range(0, len(args), 2)] + ["run.duration_s=2"]
        mem = run_memory(config.load(None, sets))
        rep, trace = load_run(tmp_path, rid)
        assert_bitwise_equal(mem.trace, trace)
        assert counters(rep) == counters(mem.report)


@pytest.mark.slow
def test_realtime_run_paces_on_the_wall_clock_and_reports_its_misses(tmp_path):
    t0 = time.monotonic()
    cli("run", "--clock", "realtime", "--set", "run.duration_s=2", "--quiet",
        "--json", str(tmp_path / "rt.json"), "--trace", str(tmp_path / "rt.npz"))
    rep, trace = load_run(tmp_path, "rt")
    rt = rep["realtime"]
    assert rt["samples"] == 2000 and len(trace["t"]) == 2000
    assert rep["wall_time_s"] >= 2.0 - 1e-3             # paced, not as fast as possible
    assert time.monotonic() - t0 >= 2.0
    # the miss rate is a figure of the machine: bench/realtime.py measures it
    # every sample was servoed with its own estimate or counted late; a late one is refused as
    # such if it arrives before the end (under load the observer may still be behind then)
    est = rep["links"]["estimate"]
    assert est["received_messages"] + rt["late_estimates"] == rt["samples"]
    assert est["rejected"].get("late", 0) <= rt["late_estimates"]
    assert est["sent_messages"] >= est["received_messages"] + est["rejected"].get("late", 0)
    for j, p in enumerate(rt["command_rtt_us"]):
        assert p["count"] == rep["links"]["command"]["per_joint"][j]["received_messages"]
        assert 0 < p["p50"] <= p["p99"] <= p["max"]
    # still tracking after 2 s: below the initial 0.1 rad (0.005 when no estimate is late; the
    # late ones, which a loaded machine makes, leave it at up to 0.07)
    assert max(rep["tracking"]["abs_e_p_final"]) < 0.1


def test_roles_started_by_hand_run_and_report_like_run(tmp_path, router, procs):
    common = ("--run-id", "by-hand", "--set", "run.duration_s=1")
    plant = procs.role("plant", router, *common, "--json", str(tmp_path / "h.json"),
                       "--trace", str(tmp_path / "h.npz"),
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_subscriber(router, "etc/by-hand/observer/estimate")   # first: it waits for them
    observer = procs.role("observer", router, *common)
    controller = procs.role("controller", router, *common)
    out, err = plant.communicate(timeout=120)
    assert plant.returncode == 0, err
    assert "ETM-p events" in out
    for p in (observer, controller):
        p.wait(timeout=20)                   # they leave by themselves when the run ends
        assert p.returncode == 0
    _, trace = load_run(tmp_path, "h")
    assert_bitwise_equal(run_memory(config.load(None, ["run.duration_s=1"])).trace, trace)


def test_sigterm_to_run_stops_every_role_and_still_writes_the_report(tmp_path, router, procs):
    run = procs.start([*CLI, "run", "--connect", router.endpoint, "--run-id", "term",
                       "--set", "run.duration_s=40", "--quiet",
                       "--json", str(tmp_path / "t.json")],
                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_samples(router, "term", 300)
    run.send_signal(signal.SIGTERM)
    _, err = run.communicate(timeout=60)
    assert run.returncode == 1, err
    rep = json.loads((tmp_path / "t.json").read_text())
    assert 300 <= rep["samples"][0] < 40_000
    assert tokens(router, "term") == set()   # every role has left


def test_run_fails_clearly_when_a_role_cannot_start(tmp_path):
    res = cli("run", "--set", "run.duration_s=1", "--set", "arm.model=chain", "--set",
              "arm.m=[1.0, 1.0, 1.0]", check=False, timeout=60)
    assert res.returncode == 2 and "arm.l" in res.stderr


@pytest.mark.slow
def test_probe_reports_each_live_role_for_container_healthchecks(tmp_path, router, procs):
    run = procs.start([*CLI, "run", "--connect", router.endpoint, "--run-id", "probed",
                       "--set", "run.duration_s=40", "--quiet"],
                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_token(router, "probed", "plant")
    for name in ("plant", "observer", "controller"):
        res = cli("probe", "--role", name, "--run-id", "probed", "--connect", router.endpoint)
        assert f"{name} of probed: live" in res.stdout
    res = cli("probe", "--role", "plant", "--run-id", "elsewhere", "--connect",
              router.endpoint, check=False)
    assert res.returncode == 1 and "not live" in res.stdout
    run.send_signal(signal.SIGTERM)
    run.communicate(timeout=60)
