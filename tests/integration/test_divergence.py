"""Divergence is a result, not a hang: the plant checks its own state every sample, and when it
leaves the safety bounds the run ends at once with exit code 5, a one-line reason and the report
of the samples completed, on both transports."""

from __future__ import annotations

import json

import pytest

from etc_cosim import config
from etc_cosim.shell.reference import run_memory
from tests.helpers import assert_bitwise_equal, cli, counters, load_run

HUGE_FORCE = ["disturbance.force_gain=1e6", "run.duration_s=5"]
# the default run leaves |q| < 0.3 rad only after about 1.6 s of x_d = 0.5 sin t
TIGHT = ["safety.max_abs_q=0.3", "run.duration_s=3"]


@pytest.mark.parametrize("transport", ["memory", "zenoh"])
def test_a_diverging_arm_ends_the_run_at_once_with_exit_code_5(tmp_path, transport):
    sets = [a for s in HUGE_FORCE for a in ("--set", s)]
    res = cli("run", "--transport", transport, *sets, "--json", str(tmp_path / "r.json"),
              check=False, timeout=60)
    assert res.returncode == 5, res.stderr
    reason = [line for line in res.stderr.splitlines() if "the arm diverged at t = " in line]
    assert reason and "|tau1| = " in reason[0] and "Traceback" not in res.stderr
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["stopped"].startswith("the arm diverged at t = 0.000 s")
    assert rep["wall_time_s"] < 1.0
    assert "stopped early: the arm diverged" in res.stdout


def test_the_run_stops_at_the_sample_the_bound_breaks_and_zenoh_agrees(tmp_path):
    mem = run_memory(config.load(None, TIGHT))
    k = len(mem.trace["t"])
    assert 0 < k < 3000
    assert mem.report["stopped"].startswith(f"the arm diverged at t = {k / 1000:.3f} s: |q")
    assert abs(mem.trace["q"]).max() <= 0.3                  # every recorded sample in bounds
    res = cli("run", *(a for s in TIGHT for a in ("--set", s)), "--quiet", "--json",
              str(tmp_path / "z.json"), "--trace", str(tmp_path / "z.npz"), check=False)
    assert res.returncode == 5, res.stderr
    rep, trace = load_run(tmp_path, "z")
    assert_bitwise_equal(mem.trace, trace)
    assert counters(rep) == counters(mem.report)
    assert rep["stopped"] == mem.report["stopped"]


def test_the_safety_bounds_cannot_exceed_what_the_wire_carries():
    from etc_cosim.wire.schema import MAX_ABS

    assert config.WIRE_MAX == MAX_ABS
    with pytest.raises(config.ConfigError, match=r"safety\.max_abs_tau"):
        config.load(None, ["safety.max_abs_tau=1e10"])
