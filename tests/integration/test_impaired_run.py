"""Impaired runs repeat exactly, equal across transports, and their ledger adds up."""

from __future__ import annotations

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.shell import wiring
from etc_cosim.shell.reference import run_memory
from tests.helpers import assert_bitwise_equal, cli, counters, load_run

IMPAIRED = ["impair.seed=11", "impair.sample.loss=0.2", "impair.sample.duplicate=0.1",
            "impair.sample.delay_ms=1", "impair.command.jitter_ms=4",
            "impair.command.burst_p=0.05", "impair.command.burst_r=0.4",
            "impair.command.duplicate=0.05"]
ON_IMPAIRED = pytest.mark.xdist_group("impaired")   # the tests of `impaired`: it runs once


@pytest.fixture(scope="module")
def impaired():
    return run_memory(config.load(None, [*IMPAIRED, "run.duration_s=5"]))


@ON_IMPAIRED
def test_the_same_impaired_scenario_twice_gives_identical_traces(impaired):
    again = run_memory(config.load(None, [*IMPAIRED, "run.duration_s=5"]))
    assert_bitwise_equal(impaired.trace, again.trace)
    assert counters(impaired.report) == counters(again.report)


@ON_IMPAIRED
def test_a_different_seed_gives_a_different_run(impaired):
    other = run_memory(config.load(None, [*IMPAIRED, "run.duration_s=5", "impair.seed=12"]))
    assert not (other.trace["tau"] == impaired.trace["tau"]).all()


@ON_IMPAIRED
def test_the_ledger_matches_an_independent_replay_of_the_impairments(impaired):
    """Loss and duplication are keyed decisions per (link, joint, seq): a fresh model of each
    link, asked about every message that was sent, predicts the ledger."""
    rep, sc = impaired.report, config.load(None, [*IMPAIRED, "run.duration_s=5"])
    models = wiring.impairments(sc, ("sample", "command"))
    fired = (impaired.trace["etm_p"] | impaired.trace["etm_nu"]).sum(axis=0).tolist()
    samples, commands = (rep["links"][lk]["per_joint"] for lk in ("sample", "command"))
    for j, (s, c) in enumerate(zip(samples, commands, strict=True)):
        assert s["baseline_messages"] == c["baseline_messages"] == rep["samples"][j]
        assert s["sent_messages"] == fired[j], "one sample per sample time with an event"
        delivered = [q for q in range(fired[j]) if not models["sample"].lost(j, q)]
        assert s["lost_messages"] == fired[j] - len(delivered)
        assert s["received_messages"] == len(delivered)
        assert s["duplicated_messages"] == sum(models["sample"].copies(j, q) == 2
                                               for q in delivered)
        # every delivered sample is answered by a command with its seq
        assert c["sent_messages"] == len(delivered)
        arrived = [q for q in delivered if not models["command"].lost(j, q)]
        assert c["lost_messages"] == len(delivered) - len(arrived)
        assert c["received_messages"] == len(arrived)
        assert c["duplicated_messages"] == sum(models["command"].copies(j, q) == 2
                                               for q in arrived)
    for name in ("sample", "command"):
        link = rep["links"][name]
        assert link["lost_messages"] > 0 and link["duplicated_messages"] > 0, name
        assert link["rejected"] == {}, "duplicates are counted apart from rejections"
    assert rep["plant"]["late_commands"] > 0


@ON_IMPAIRED
def test_loss_and_delay_cost_tracking_but_the_run_completes(impaired):
    clean = run_memory(config.load(None, ["run.duration_s=5"]))
    assert len(impaired.trace["t"]) == len(clean.trace["t"]) == 5000

    def rms_after_1s(trace) -> np.ndarray:
        e = trace["e_p"][trace["t"] >= 1.0]
        return np.sqrt((e ** 2).mean(axis=0))

    worse = rms_after_1s(impaired.trace) / rms_after_1s(clean.trace)
    assert (worse > 1.0).all(), f"rms |e_p| over [1, 5] s, impaired / clean: {worse}"
    assert np.abs(impaired.trace["e_p"][-1]).max() < 0.02, "still tracking at 5 s"


def test_zenoh_equals_memory_bit_for_bit_under_impairments(tmp_path):
    sets = [*IMPAIRED, "run.duration_s=3"]
    mem = run_memory(config.load(None, sets))
    cli("run", *(a for s in sets for a in ("--set", s)), "--quiet",
        "--json", str(tmp_path / "z.json"), "--trace", str(tmp_path / "z.npz"))
    rep, trace = load_run(tmp_path, "z")
    assert_bitwise_equal(mem.trace, trace)
    assert counters(rep) == counters(mem.report)
    assert rep["plant"] == mem.report["plant"]


@pytest.mark.slow
def test_realtime_applies_impairments_in_wall_time(tmp_path):
    cli("run", "--clock", "realtime", "--set", "run.duration_s=2",
        "--set", "impair.command.delay_ms=3", "--set", "impair.sample.loss=0.2",
        "--quiet", "--json", str(tmp_path / "rt.json"), "--trace", str(tmp_path / "rt.npz"))
    rep, _ = load_run(tmp_path, "rt")
    # it once stalled for minutes (a SimpleQueue timeout turned into forever: wire/inbox.py)
    assert rep["realtime"]["samples"] == 2000 and rep["wall_time_s"] < 10
    assert rep["links"]["sample"]["lost_messages"] > 0
    for p in rep["realtime"]["command_rtt_us"]:
        if p["count"]:
            assert p["p50"] >= 3000, "the held commands arrive 3 ms late at the earliest"
    assert rep["plant"]["late_commands"] > 0
    sample = rep["links"]["sample"]["per_joint"]
    assert all(p["sent_messages"] == p["received_messages"] + p["lost_messages"] for p in sample)


@pytest.mark.slow
def test_resend_after_costs_messages_and_buys_tracking_under_heavy_loss():
    lossy = ["run.duration_s=20", "impair.sample.loss=0.3", "impair.command.loss=0.3"]
    plain = run_memory(config.load(None, lossy)).report
    resent = run_memory(config.load(None, [*lossy, "trigger.resend_after=5"])).report
    assert plain["plant"]["resends"] == 0 and resent["plant"]["resends"] > 0
    assert resent["links"]["sample"]["sent_messages"] > plain["links"]["sample"]["sent_messages"]
    assert max(resent["tracking"]["abs_e_p_final"]) < max(plain["tracking"]["abs_e_p_final"])
