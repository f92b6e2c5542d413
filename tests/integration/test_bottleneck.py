"""The wall-clock bottleneck is real: namespaces, a tbf at 250 kbit/s on the switch's port to the
controller host, a burst of real sample payloads over real Zenoh that must queue behind it; and
the namespaces go away afterwards, also when building them fails half way.

Traffic goes only between the namespaces the test makes. Needs root and `ip netns`.
"""

import os
import subprocess

import pytest

from etc_cosim.protocol import SAMPLE
from etc_cosim.shell import bottleneck as bn
from etc_cosim.shell import netns


def _why_not() -> str | None:
    try:
        netns.require()
    except netns.NetnsError as exc:
        return str(exc)
    return None


pytestmark = pytest.mark.skipif(_why_not() is not None,
                                reason=f"needs network namespaces: {_why_not()}")

RATE = 250e3
BURST = 1600


def _host_links() -> str:
    return subprocess.run(["ip", "-o", "link", "show"], capture_output=True, text=True).stdout


def test_a_burst_queues_behind_the_tbf_and_nothing_is_left_behind():
    prefix = f"etcbt{os.getpid()}"
    links_before = _host_links()
    plan = bn.burst_plan(400)
    payload = sum(len(m[3]) for m in plan.arms[0])         # 30,160 B: 0.97 s at the rate
    res = bn.experiment(plan, netns.Shaping(RATE, BURST), "shared", prefix=prefix)

    assert res.lost() == 0 and len(res.sent) == 400
    tc = res.tc["down:ctrl"]
    assert tc["tbf"] == 1 and tc["bytes"] >= payload and tc["dropped"] == 0
    # every payload byte crossed the shaped port, which passes at most the bucket at once
    # and then RATE: the last arrival is at least that long after the first send
    serialisation_ns = (payload - BURST) * 8 / RATE * 1e9
    sends = [t for m, t in res.sent.items() if m[1] == SAMPLE]
    span = max(res.received.values()) - min(sends)
    assert span >= serialisation_ns, (span, serialisation_ns)
    worst = max(res.measured().values())
    assert worst >= serialisation_ns - (max(sends) - min(sends))
    # the models see the same bottleneck
    assert max(res.bucket.values()) >= serialisation_ns - (max(sends) - min(sends))

    assert res.shape == "shared"
    assert [n for n in netns.namespaces() if n.startswith(prefix)] == []
    assert _host_links() == links_before


def test_teardown_removes_what_it_made_and_only_that_when_building_fails():
    prefix = f"etcbt{os.getpid()}x"
    theirs = f"{prefix}-arm1"              # in the way: building stops at the second arm
    netns.run(["ip", "netns", "add", theirs])
    try:
        topo = netns.Topology(3, netns.Shaping(RATE), "all", prefix=prefix)
        with pytest.raises(netns.NetnsError, match="exists already"), topo:
            pass
        assert topo.made == []
        assert [n for n in netns.namespaces() if n.startswith(prefix)] == [theirs]
    finally:
        netns.run(["ip", "netns", "del", theirs])
