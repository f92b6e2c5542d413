"""A fleet over Zenoh (a router, the network component and three processes per arm) equals its
memory run bit for bit: every arm's trace, counts and network figures."""

from __future__ import annotations

import pytest

from etc_cosim import config
from etc_cosim.shell.fleet import run_fleet
from tests.helpers import assert_bitwise_equal, cli, counters, load_run

pytestmark = pytest.mark.xdist_group("fleet_zenoh")   # 11 processes each: one at a time

NETWORKS = {
    # 3 s on a CAN bus too slow for the arms' samples: overflows at every instant of traffic
    "can_125k": (3.0, ['network.model="can"', "network.bit_rate=125e3"]),
    # Ethernet losing frames and keeping only the newest message per flow in its queues
    "ethernet_loss": (1.0, ['network.model="ethernet"', "network.loss=0.1",
                            'network.queue_policy="newest"', "network.bit_rate=1e6"]),
}


@pytest.mark.parametrize("name", [n if n == "ethernet_loss" else
                                  pytest.param(n, marks=pytest.mark.slow) for n in NETWORKS])
def test_three_arms_over_zenoh_equal_their_memory_run_bit_for_bit(tmp_path, name):
    duration_s, sets = NETWORKS[name]
    sets = [*sets, f"run.duration_s={duration_s}"]
    mem = run_fleet(config.load(None, [*sets, "fleet.arms=3"]))
    args = [a for s in sets for a in ("--set", s)]
    res = cli("run", "--arms", "3", *args, "--json", str(tmp_path / "z.json"),
              "--trace", str(tmp_path / "z.npz"), timeout=600)
    assert "fleet of 3 arms" in res.stdout
    for a, arm in enumerate(mem.arms):
        rep, trace = load_run(tmp_path, f"z.arm{a}")
        assert rep["scenario"]["transport"] == "zenoh" and rep["fleet"] == {"arm": a, "arms": 3}
        assert "missing_counters" not in rep
        assert_bitwise_equal(arm.trace, trace)
        assert counters(rep) == counters(arm.report)
        assert rep["network"] == arm.report["network"]
        assert rep["plant"] == arm.report["plant"]
    assert sum(arm.report["plant"]["network_dropped"] for arm in mem.arms) > 0


def test_a_fleet_option_the_run_cannot_honour_is_refused_naming_it():
    res = cli("run", "--arms", "0", check=False)
    assert res.returncode == 2 and "--arms = 0: must be >= 1" in res.stderr
    res = cli("run", "--arms", "2", "--clock", "realtime", check=False)
    assert res.returncode == 2 and "--clock = 'realtime'" in res.stderr
    res = cli("run", "--arms", "2", "--rerun-save", "x.rrd", check=False)
    assert res.returncode == 2 and "--rerun-save" in res.stderr
    res = cli("plant", "--set", "fleet.arms=2", "--arm", "2", "--connect", "tcp/127.0.0.1:9",
              check=False)
    assert res.returncode == 2 and "--arm = 2: the fleet has arms 0..1" in res.stderr
    assert "Traceback" not in res.stderr
