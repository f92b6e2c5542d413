"""Faults across containers: `docker kill` of the controller's container is noticed, the safe
policy holds the arm, `docker start` of the same container resumes the run; `compose down`
during a run still leaves the report and trace of the samples completed."""

from __future__ import annotations

import subprocess
import time

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.shell.reference import run_memory
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.transport import NetConfig, TransportError, open_session
from tests.container import compose as dc

pytestmark = pytest.mark.docker


class Heard:
    """Counts the plant's measurements, heard from this machine through the router's published
    port with the monitor's certificate (the access control lets the monitor only listen)."""

    def __init__(self, p: dc.Project, certs) -> None:
        self.n = 0
        net = NetConfig("client", (), (p.endpoint(),), secure=str(certs), identity="monitor")
        self.session = None

        def connect() -> bool:
            try:
                self.session = open_session(net)
            except TransportError:
                return False
            return True

        dc.wait_for(connect, 120, "the router's published port", poll_s=0.5)
        assert self.session is not None
        self.sub = self.session.declare_subscriber(Keys(dc.RUN_ID, 2).measurement, self._on)

    def _on(self, _sample) -> None:
        self.n += 1

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


def _after(p: dc.Project, certs, samples: int) -> None:
    """Return once the run has done `samples` samples."""
    heard = Heard(p, certs)
    try:
        dc.wait_for(lambda: heard.n >= samples, 180, f"{samples} samples of the run")
    finally:
        heard.close()


def _docker(*args: str) -> None:
    subprocess.run(["docker", *args], check=True, capture_output=True, timeout=60)


def test_a_killed_controller_container_is_noticed_held_and_resumed_by_docker_start(project,
                                                                                   certs):
    p = project(role_args=["--set", "run.duration_s=30",
                           "--set", 'control.on_controller_loss="hold"'])
    p.up_detached()
    _after(p, certs, 2000)
    controller = p.container("controller")
    killed_at = time.time()
    _docker("kill", controller)
    _docker("start", controller)
    assert p.wait("plant", 300) == 0, p.logs("plant")[-3000:]
    rep = p.report()
    events = rep["faults"]["events"]
    assert [(e["node"], e["event"]) for e in events] == [("controller", "left"),
                                                         ("controller", "came back")], events
    detection_s = events[0]["wall_time"] - killed_at
    assert rep["faults"]["on_controller_loss"] == "hold"
    assert rep["plant"]["outage_samples"] > 0
    assert rep["samples"] == [30_000, 30_000], "the run completes"
    e_p = np.abs(p.trace()["e_p"])
    left, back = events[0]["sample"], events[1]["sample"]
    worst = float(e_p[left:back + 1000].max())
    before = float(e_p[left - 1000:left].max())
    print(f"controller container killed at sample {left}, back at {back} "
          f"({rep['plant']['outage_samples']} samples held); noticed {1e3 * detection_s:.0f} ms "
          f"after `docker kill` began; worst |e_p| in the outage {worst:.3g} rad "
          f"(before it {before:.3g}); final {e_p[-1].max():.3g}")
    assert detection_s < 1.0, "noticed within a second of `docker kill` (its latency included)"
    assert worst < 0.05, "holding the last commands keeps the arm near its path"
    assert e_p[-1].max() < 0.2 * worst, "tracking recovers after the resync"
    assert p.wait("controller", 60) == 0 and p.wait("observer", 60) == 0


@pytest.mark.parametrize("major", ["2", "1"], ids=["compose-v2", "compose-v1.29"])
def test_compose_down_during_a_run_leaves_the_report_of_the_samples_completed(project, tools,
                                                                              certs, major):
    p = project(dc.compose_tool(tools, major), role_args=["--set", "run.duration_s=40"])
    p.up_detached()
    _after(p, certs, 2000)
    t0 = time.monotonic()
    p.down()
    took = time.monotonic() - t0
    rep, trace = p.report(), p.trace()
    done = rep["samples"][0]
    total = round(rep["scenario"]["duration_s"] / rep["scenario"]["period_s"])
    print(f"{p.tool.label}: down at sample >= 2000 took {took:.1f} s; the report has {done} of "
          f"{total} samples; faults {rep['faults']['events']}")
    assert 2000 <= done < total == 40_000, "the run was interrupted, not finished blind"
    assert len(trace["e_p"]) == done
    # what was done before any role left is the memory run's, bit for bit
    events = rep["faults"]["events"]
    upto = events[0]["sample"] if events else done
    sc = config.load(dc.ROOT / "scenarios" / "paper.toml",
                     ["run.duration_s=40", f'run.run_id="{dc.RUN_ID}"'])
    mem = run_memory(sc).trace
    for key, col in trace.items():
        assert col[:upto].tobytes() == np.ascontiguousarray(mem[key][:upto]).tobytes(), key
