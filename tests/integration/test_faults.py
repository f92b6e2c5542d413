"""Node faults: the plant notices a lost role at once, applies its safe policy, resynchronises
when the role comes back, and finishes the run; a hung role is noticed within the lease."""

from __future__ import annotations

import json
import signal
import subprocess
import time

import numpy as np
import pytest

from etc_cosim.shell.options import DEFAULTS
from tests.helpers import wait_for_samples


@pytest.mark.parametrize("policy", ["hold", *(pytest.param(p, marks=pytest.mark.slow)
                                              for p in ("brake", "gravity"))])
def test_a_killed_controller_is_replaced_and_the_run_recovers(tmp_path, router, procs, policy):
    run_id = f"kill-{policy}"
    # 12 s: the replacement was back within 2,100 samples at a load of 20 on two cores
    common = ("--run-id", run_id, "--set", "run.duration_s=12",
              "--set", f'control.on_controller_loss="{policy}"')
    observer = procs.role("observer", router, *common)
    first = procs.role("controller", router, *common)
    plant = procs.role("plant", router, *common, "--json", str(tmp_path / "k.json"),
                       "--trace", str(tmp_path / "k.npz"),
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_samples(router, run_id, 200)          # under way
    killed_at = time.time()
    first.send_signal(signal.SIGKILL)
    first.wait(timeout=10)
    second = procs.role("controller", router, *common)
    out, err = plant.communicate(timeout=300)
    assert plant.returncode == 0, err
    assert second.wait(timeout=30) == 0 and observer.wait(timeout=30) == 0
    rep = json.loads((tmp_path / "k.json").read_text())
    events = rep["faults"]["events"]
    assert [e["event"] for e in events] == ["left", "came back"], events
    # in lockstep a vanished token is a loss once gone for the grace, or as soon as another
    # process of the role shows up (a client that moved to another router shows its own again)
    noticed = events[0]["wall_time"] - killed_at
    # + 0.4 s: on a loaded machine (parallel tests) the plant wakes that late; the lease is 10 s
    assert noticed < DEFAULTS.grace_s + 0.4, "noticed within the grace"
    if noticed < DEFAULTS.grace_s:
        assert events[1]["wall_time"] - events[0]["wall_time"] < 0.1, "its replacement told"
    assert rep["faults"]["on_controller_loss"] == policy
    assert rep["plant"]["outage_samples"] > 0
    assert "the controller left at sample" in out and "came back" in out
    assert rep["samples"] == [12_000, 12_000], "the run completes"
    with np.load(tmp_path / "k.npz") as data:
        e_p = np.abs(data["e_p"])
    back = events[1]["sample"]
    worst = e_p[events[0]["sample"]:back + 1000].max()
    print(f"{policy}: outage samples {events[0]['sample']}..{back}, worst |e_p| {worst:.3g}, "
          f"final {e_p[-1].max():.3g}")
    assert e_p[-1].max() < 0.2 * worst, "tracking recovers after the resync"


@pytest.mark.slow
def test_a_controller_killed_for_30_s_of_a_40_s_run_leaves_the_arm_braked(tmp_path, router,
                                                                          procs):
    """The real fault over Zenoh: killed about 5 s in, a new controller started once the plant
    has run 30,000 samples without it. The brake holds the arm within 0.05 rad of where the fault
    found it; after the resync the run converges again."""
    run_id = "kill-30s"
    common = ("--run-id", run_id, "--set", "run.duration_s=40")
    procs.role("observer", router, *common)
    first = procs.role("controller", router, *common)
    plant = procs.role("plant", router, *common, "--json", str(tmp_path / "k.json"),
                       "--trace", str(tmp_path / "k.npz"), "--quiet",
                       stderr=subprocess.PIPE, text=True)
    wait_for_samples(router, run_id, 5000)
    first.send_signal(signal.SIGKILL)
    first.wait(timeout=10)
    wait_for_samples(router, run_id, 30_000, timeout_s=120)
    procs.role("controller", router, *common)
    _, err = plant.communicate(timeout=300)
    assert plant.returncode == 0, err
    rep = json.loads((tmp_path / "k.json").read_text())
    left, back = (e["sample"] for e in rep["faults"]["events"])
    assert back - left >= 30_000
    with np.load(tmp_path / "k.npz") as data:
        q, e_p = data["q"], np.abs(data["e_p"])
    hold_error = np.abs(q[left:back] - q[left]).max()
    print(f"outage samples {left}..{back}: worst |q - q_hold| {hold_error:.3g} rad, worst |e_p| "
          f"{e_p[left:back].max():.3g} rad, final |e_p| {e_p[-1].max():.3g} rad")
    assert hold_error <= 0.05
    assert max(rep["plant"]["brake_max_abs_hold_error"]) <= 0.05
    assert e_p[-1].max() <= 1e-3


@pytest.mark.slow
def test_a_hung_controller_is_declared_gone_within_the_lease(tmp_path, router, procs):
    run_id = "hung"
    lease_ms = 1000
    # 10 s: the plant can go no further than the next event without the controller
    common = ("--run-id", run_id, "--set", "run.duration_s=10", "--lease-ms", str(lease_ms))
    procs.role("observer", router, *common)
    controller = procs.role("controller", router, *common)
    plant = procs.role("plant", router, *common, "--json", str(tmp_path / "h.json"), "--quiet",
                       stderr=subprocess.PIPE, text=True)
    wait_for_samples(router, run_id, 200)
    stopped_at = time.time()
    controller.send_signal(signal.SIGSTOP)         # the fixture kills it, stopped or not
    _, err = plant.communicate(timeout=300)
    assert plant.returncode == 0, err
    rep = json.loads((tmp_path / "h.json").read_text())
    left = rep["faults"]["events"][0]
    assert left["node"] == "controller" and left["event"] == "left"
    assert left["wall_time"] - stopped_at < lease_ms / 1000 + DEFAULTS.grace_s + 0.5
    assert rep["samples"] == [10_000, 10_000]


def test_a_lost_observer_leaves_the_servo_on_its_last_estimate_and_is_flagged(tmp_path, router,
                                                                             procs):
    common = ("--run-id", "no-observer", "--set", "run.duration_s=5")   # waited for at each sample
    observer = procs.role("observer", router, *common)
    controller = procs.role("controller", router, *common)
    plant = procs.role("plant", router, *common, "--json", str(tmp_path / "o.json"),
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_samples(router, "no-observer", 200)
    observer.send_signal(signal.SIGKILL)
    out, err = plant.communicate(timeout=300)
    assert plant.returncode == 0, err
    assert controller.wait(timeout=30) == 0
    rep = json.loads((tmp_path / "o.json").read_text())
    assert rep["faults"]["events"][0]["node"] == "observer"
    assert rep["plant"]["estimates_missing"] > 0
    assert rep["samples"] == [5_000, 5_000]
    assert "the observer left at sample" in out and "without an estimate" in out


def test_when_the_plant_vanishes_observer_and_controller_exit_with_a_clear_message(router,
                                                                                 procs):
    common = ("--run-id", "no-plant", "--set", "run.duration_s=40")
    others = [procs.role(r, router, *common, stderr=subprocess.PIPE, text=True)
              for r in ("observer", "controller")]
    plant = procs.role("plant", router, *common, "--quiet")
    wait_for_samples(router, "no-plant", 200)
    plant.send_signal(signal.SIGKILL)
    plant.wait(timeout=10)
    for p in others:
        _, err = p.communicate(timeout=30)
        assert p.returncode == 3
        assert "the plant left etc/no-plant without ending the run" in err


def test_a_peer_that_stops_answering_ends_the_lockstep_with_a_clear_error(tmp_path, router,
                                                                         procs):
    common = ("--run-id", "silent", "--set", "run.duration_s=40")
    observer = procs.role("observer", router, *common)
    controller = procs.role("controller", router, *common)
    plant = procs.role("plant", router, *common, "--timeout-s", "2", "--json",
                       str(tmp_path / "s.json"), "--quiet", stderr=subprocess.PIPE, text=True)
    wait_for_samples(router, "silent", 200)
    observer.send_signal(signal.SIGSTOP)     # alive (within its 10 s lease) but silent
    t0 = time.monotonic()
    _, err = plant.communicate(timeout=60)
    waited = time.monotonic() - t0
    observer.send_signal(signal.SIGCONT)
    assert plant.returncode == 1
    assert "no answer for 2 s at sample" in err and "waiting for the estimate" in err
    assert waited < 8, "the timeout, not the lease, ended it"
    assert json.loads((tmp_path / "s.json").read_text())["samples"][0] > 0
    for p in (observer, controller):
        p.wait(timeout=30)
