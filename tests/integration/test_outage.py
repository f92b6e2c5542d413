"""A controller outage under each safe policy, scripted by the scenario (the same on every
transport): the brake holds the arm where the fault found it, and after the outage the arm is
resynchronised and converges again."""

from __future__ import annotations

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.shell.reference import run_memory
from tests.helpers import assert_bitwise_equal, cli, counters, load_run

pytestmark = pytest.mark.xdist_group("outage")   # its module fixtures: once, on one worker

AWAY = "faults.controller_away_s=[5, 35]"     # 30 s of a 40 s run


@pytest.fixture(scope="module")
def brake():
    """The first 3 s of the outage (the full 30 s and the return: under slow)."""
    return run_memory(config.load(None, [AWAY, 'control.on_controller_loss="brake"',
                                         "run.duration_s=8"]))


def _held(rep, trace, outage_samples: int) -> None:
    assert max(rep["plant"]["brake_max_abs_hold_error"]) <= 0.05
    q = trace["q"][5000:5000 + outage_samples]
    assert np.abs(q - trace["q"][5000]).max() <= 0.05        # held where the fault found it
    assert rep["plant"]["outage_samples"] == outage_samples
    sample = rep["links"]["sample"]["per_joint"]
    assert all(p["sent_messages"] < 2000 for p in sample)     # nothing sent while it is away


def test_the_brake_holds_the_arm_within_0_05_rad_where_the_fault_found_it(brake):
    assert [e["event"] for e in brake.report["faults"]["events"]] == ["left (scripted)"]
    _held(brake.report, brake.trace, 3000)


@pytest.mark.slow
def test_the_brake_holds_the_arm_within_0_05_rad_for_30_s_and_the_run_converges_again():
    run = run_memory(config.load(None, [AWAY, 'control.on_controller_loss="brake"']))
    rep, trace = run.report, run.trace
    assert [e["event"] for e in rep["faults"]["events"]] == ["left (scripted)",
                                                             "came back (scripted)"]
    _held(rep, trace, 30_000)
    assert max(rep["tracking"]["abs_e_p_final"]) <= 1e-3


def test_holding_the_last_commands_does_not_hold_the_arm(brake):
    # the first 3 s of the outage: it drifts 0.96 rad (0.34 within 1 s)
    other = run_memory(config.load(None, [AWAY, 'control.on_controller_loss="hold"',
                                          "run.duration_s=8"]))
    drift = np.abs(other.trace["q"][5000:35000] - other.trace["q"][5000]).max()
    assert drift > 10 * max(brake.report["plant"]["brake_max_abs_hold_error"])


def test_damped_gravity_compensation_brings_the_arm_to_rest_where_the_fault_found_it():
    """Without its damping the arm drifted 0.51 rad in the first 3 s (5.3 rad in 30 s); with
    it, it is at rest within 0.5 s and 0.007 rad from where the fault found it."""
    other = run_memory(config.load(None, [AWAY, 'control.on_controller_loss="gravity"',
                                          "run.duration_s=8"]))
    drift = np.abs(other.trace["q"][5000:] - other.trace["q"][5000]).max()
    assert drift <= 0.02
    assert np.abs(other.trace["qd"][5500:]).max() <= 1e-3


@pytest.mark.slow
def test_after_30_s_of_damped_gravity_compensation_the_arm_converges_again():
    other = run_memory(config.load(None, [AWAY, 'control.on_controller_loss="gravity"']))
    drift = np.abs(other.trace["q"][5000:35000] - other.trace["q"][5000]).max()
    assert drift <= 0.02
    assert max(other.report["tracking"]["abs_e_p_final"]) <= 1e-3


@pytest.mark.slow
def test_a_scripted_outage_over_zenoh_equals_the_memory_run(tmp_path):
    sets = ["run.duration_s=3", "faults.controller_away_s=[0.5, 2]"]
    mem = run_memory(config.load(None, sets))
    cli("run", *(a for s in sets for a in ("--set", s)), "--quiet", "--json",
        str(tmp_path / "z.json"), "--trace", str(tmp_path / "z.npz"))
    rep, trace = load_run(tmp_path, "z")
    assert_bitwise_equal(mem.trace, trace)
    assert counters(rep) == counters(mem.report)
    assert rep["faults"]["events"] == mem.report["faults"]["events"]
