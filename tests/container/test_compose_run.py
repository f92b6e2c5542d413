"""docker/compose.yaml under a real Docker engine with another scenario (no ETC): the run in
containers equals the memory run bit for bit and ends without an error in any log. The paper's
scenario, plain and with the monitor profile, with compose v2 and with compose 1.29, runs
through the documented commands themselves (test_documented_commands.py); this one is there
for a second scenario, so compose v2 alone.
"""

from __future__ import annotations

import time

import pytest

from tests.container import compose as dc
from tests.helpers import assert_bitwise_equal, log_problems

pytestmark = pytest.mark.docker

DURATION_S = 3
SCENARIOS = ("paper-no-etc.toml",)


def _memory(scenario: str, duration_s: float = DURATION_S):
    return dc.memory_run(scenario, duration_s)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_the_compose_run_equals_the_memory_run_and_ends_quietly(project, tools, scenario):
    p = project(dc.compose_tool(tools, "2"), scenario=scenario,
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
    assert dc.fixed_counters(rep) == dc.fixed_counters(mem.report)
    for service in ("router", "plant", "observer", "controller"):
        assert log_problems(p.logs(service)) == [], service
