"""docker/compose.yaml under a real Docker engine: the run in containers equals the memory run
bit for bit, with compose v2 and with compose 1.29, and ends without an error in any log; the
monitor profile records the whole run."""

from __future__ import annotations

import time
from collections import Counter

import pytest

from etc_cosim import config
from etc_cosim.shell.reference import run_memory
from tests.container import compose as dc
from tests.helpers import assert_bitwise_equal, counters, log_problems

pytestmark = pytest.mark.docker

DURATION_S = 3
SCENARIOS = ("paper.toml", "paper-no-etc.toml")


def _memory(scenario: str, duration_s: float = DURATION_S):
    sc = config.load(dc.ROOT / "scenarios" / scenario,
                     [f"run.duration_s={duration_s}", f'run.run_id="{dc.RUN_ID}"'])
    return run_memory(sc)


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("major", ["2", "1"], ids=["compose-v2", "compose-v1.29"])
def test_the_compose_run_equals_the_memory_run_and_ends_quietly(project, tools, major, scenario):
    p = project(dc.compose_tool(tools, major), scenario=scenario,
                role_args=["--set", f"run.duration_s={DURATION_S}"])
    t0 = time.monotonic()
    res = p.up()
    elapsed = time.monotonic() - t0
    assert res.returncode == 0, f"{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    rep, trace = p.report(), p.trace()
    print(f"{p.tool.label} {scenario}: plant wall time {rep['wall_time_s']:.2f} s, "
          f"compose up {elapsed:.1f} s")
    mem = _memory(scenario)
    assert_bitwise_equal(mem.trace, trace)
    assert counters(rep) == counters(mem.report)
    for service in ("router", "plant", "observer", "controller"):
        assert log_problems(p.logs(service)) == [], service


def test_the_monitor_profile_records_every_sample_and_event(project):
    rr_chunk = pytest.importorskip("rerun.chunk")
    p = project(monitor=True, role_args=["--set", f"run.duration_s={DURATION_S}"])
    res = p.up()
    assert res.returncode == 0, f"{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    rep = p.report()
    rows: Counter = Counter()
    for chunk in rr_chunk.RrdReader(str(p.out / "run.rrd")).stream():
        if not chunk.is_static:
            rows[chunk.entity_path] += chunk.num_rows
    samples = rep["samples"][0]
    assert samples == DURATION_S * 1000
    for j in (1, 2):
        for name in ("q", "x_d", "e_p", "e_nu", "tau", "w", "w_hat", "w_err"):
            assert rows[f"/joint/{j}/{name}"] == samples, name
        for name in ("etm_p", "etm_nu"):
            assert rows[f"/events/{name}/{j}"] == rep["triggers"][name]["events"][j - 1]
    for link in ("measurement", "estimate", "sample", "command"):
        assert rows[f"/links/{link}/sent"] == samples
    for path in ("/arm/links", "/arm/joints", "/arm/tip_path", "/arm/desired_tip"):
        assert rows[path] == samples
    table = [line for line in p.logs("monitor").splitlines()
             if any(f" {k} " in f" {line.split('|')[-1].strip()} "
                    for k in ("measurement", "estimate", "sample", "command"))]
    assert len(table) == 4 and all(line.rstrip().endswith("yes") for line in table), table
    assert_bitwise_equal(_memory("paper.toml").trace, p.trace())
