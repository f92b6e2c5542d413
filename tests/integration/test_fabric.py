"""Zenoh's router mesh as the distribution layer: a run whose roles sit on different routers."""

from __future__ import annotations

import signal
import subprocess

import pytest

from etc_cosim import config
from etc_cosim.shell.launch import free_port
from etc_cosim.shell.reference import run_memory
from tests.helpers import CLI, assert_bitwise_equal, counters, load_run


def _router(listen: str, *connect: str) -> subprocess.Popen:
    args = [*CLI, "router", "--listen", listen, *(a for c in connect for a in ("--connect", c))]
    p = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
    assert p.stdout is not None and p.stdout.readline().startswith("router ready")
    return p


@pytest.mark.slow
def test_a_run_across_two_linked_routers_equals_the_memory_run(tmp_path):
    a, b = (f"tcp/127.0.0.1:{free_port()}" for _ in range(2))
    routers = [_router(a), _router(b, a)]
    observer = controller = None
    try:
        common = ["--run-id", "two-routers", "--set", "run.duration_s=2", "--mode", "client"]
        robot = ["--connect", a]
        remote = ["--connect", b]
        observer = subprocess.Popen([*CLI, "observer", *common, *robot])
        controller = subprocess.Popen([*CLI, "controller", *common, *remote])
        plant = subprocess.run([*CLI, "plant", *common, *robot, "--quiet",
                                "--json", str(tmp_path / "r.json"),
                                "--trace", str(tmp_path / "r.npz")],
                               capture_output=True, text=True, timeout=300)
        assert plant.returncode == 0, plant.stderr
        assert observer.wait(timeout=30) == 0 and controller.wait(timeout=30) == 0
    finally:
        for p in (observer, controller):
            if p is not None and p.poll() is None:
                p.kill()
        for r in routers:
            r.send_signal(signal.SIGTERM)
            r.wait(timeout=10)
    rep, trace = load_run(tmp_path, "r")
    mem = run_memory(config.load(None, ["run.duration_s=2"]))
    assert_bitwise_equal(mem.trace, trace)
    assert counters(rep) == counters(mem.report)


def test_a_role_announces_itself_only_once_its_publishers_reach_a_subscriber(router):
    from etc_cosim.wire.keys import Keys
    from etc_cosim.wire.transport import Fabric, NetConfig, TransportError, open_session

    keys = Keys("matched", 2)
    net = NetConfig("client", (), (router.endpoint,))
    with open_session(net) as a, open_session(net) as b:
        fabric = Fabric(a, keys, "observer")
        fabric.publish([keys.estimate])
        with pytest.raises(TransportError, match="nobody subscribes to"):
            fabric.wait_matched(0.5)
        sub = b.declare_subscriber(keys.estimate, lambda s: None)
        fabric.announce(30)            # returns once b's subscriber is known to a
        assert a.liveliness().get(keys.alive("observer"), timeout=5).recv().ok is not None
        sub.undeclare()
        fabric.close()
