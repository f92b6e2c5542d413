"""What a realtime role does to its process: SCHED_FIFO, timer slack, memory lock, collector off;
and without the permission, a warning and the ordinary policy. Each case in a fresh process."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

CHECK = """
import gc, json, logging, os, sys
logging.basicConfig(level=logging.WARNING)
from etc_cosim.shell import realtime
if len(sys.argv) > 2:
    os.setgid(65534); os.setuid(65534)          # nobody: no SCHED_FIFO, no mlockall
applied = realtime.enter(int(sys.argv[1]))
now = {"policy": os.sched_getscheduler(0), "gc": gc.isenabled(),
       "slack": int(open("/proc/self/timerslack_ns").read())}
applied = realtime.leave(applied)
print(json.dumps({"applied": applied, "now": now, "gc_after": gc.isenabled(),
                  "policy_fifo": os.SCHED_FIFO}))
"""

needs_root = pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO needs root here")


def _run(*args: str) -> tuple[dict, str]:
    import json
    res = subprocess.run([sys.executable, "-c", CHECK, *args], capture_output=True, text=True,
                         timeout=60, check=True)
    return json.loads(res.stdout), res.stderr


@needs_root
def test_as_root_a_role_runs_sched_fifo_with_no_slack_locked_memory_and_no_collector():
    out, err = _run("10")
    assert out["now"]["policy"] == out["policy_fifo"]
    assert out["now"]["gc"] is False and out["gc_after"] is True
    assert out["now"]["slack"] <= 1          # 0: a SCHED_FIFO task has none at all
    assert out["applied"]["policy"] == "SCHED_FIFO" and out["applied"]["priority"] == 10
    assert out["applied"]["memory_locked"] is True
    assert isinstance(out["applied"]["gc_collected_after_run"], int)
    assert err == ""


@needs_root
def test_without_the_permission_a_role_warns_and_keeps_the_ordinary_policy():
    out, err = _run("10", "nobody")
    assert out["now"]["policy"] == os.SCHED_OTHER
    assert out["applied"]["policy"] == "SCHED_OTHER"
    assert "cannot use SCHED_FIFO priority 10" in err and "CAP_SYS_NICE" in err
    assert out["now"]["gc"] is False                # what needs no permission still happens


def test_priority_zero_asks_for_no_policy():
    out, err = _run("0")
    assert out["applied"]["policy"] == "SCHED_OTHER" and "SCHED_FIFO" not in err
