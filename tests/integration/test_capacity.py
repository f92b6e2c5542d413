"""`etc-cosim capacity` on a small study (CAN at 125 kbit/s, 0.4 s runs, up to 4 arms): the
answer is bracketed by runs that pass and fail by the bounds, as an independent reading of the
fleet's own reports says; the study is stored and resumable like any batch study."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.shell import capacity
from etc_cosim.shell.fleet import run_fleet

pytestmark = pytest.mark.xdist_group("capacity")   # its module fixture: once, on one worker

BASE = ["run.duration_s=0.4", "compare.settle_s=0.2", 'network.model="can"',
        "network.bit_rate=125e3", "network.payload_bytes=8"]
BOUNDS = capacity.Bounds(max_error=0.05, max_p99_ms=5.0, max_arms=4)
POLICIES = ["paper", "sample-rate", "budget"]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("capacity")
    summary = capacity.run(None, BASE, POLICIES, BOUNDS, "memory", out, 1, None, False, False)
    return out, summary


def _answers(summary: dict) -> dict:
    """The policies' answers and figures, without the timing of the runs."""
    return {p: {**r, "at_largest": {k: v for k, v in (r["at_largest"] or {}).items()
                                    if k not in ("wall_s", "worker")}}
            for p, r in summary["policies"].items()}


def _passes(arms: int, policy: str, period: int | None) -> bool:
    """The bounds read from a fleet run's reports and traces directly (from 0.2 s on)."""
    sets = [*BASE, "network.measure_from_s=0.2", *capacity.policy_sets(policy, period),
            f"fleet.arms={arms}"]
    out = run_fleet(config.load(None, sets))
    worst = max(float(np.abs(a.trace["e_p"][a.trace["t"] >= 0.2]).max()) for a in out.arms)
    p99 = max((lk["latency_us"]["p99"] or 0.0) for a in out.arms
              for lk in a.report["network"]["links"].values())
    return (worst <= BOUNDS.max_error and p99 / 1e3 <= BOUNDS.max_p99_ms
            and sum(lk["dropped_after"].get("overflow", 0) for a in out.arms
                    for lk in a.report["network"]["links"].values()) == 0
            and not any(a.report.get("stopped") for a in out.arms))


def test_each_policy_s_answer_is_bracketed_by_a_passing_and_a_failing_fleet(study):
    _, summary = study
    period = summary["budget_period_samples"]
    for policy, r in summary["policies"].items():
        n = r["largest_arms"]
        assert r["capped"] == (r["first_failing_arms"] is None)
        if n:
            assert _passes(n, policy, period), (policy, n)
        if not r["capped"]:
            assert r["first_failing_arms"] == n + 1
            assert not _passes(n + 1, policy, period), (policy, n + 1)
    # at 125 kbit/s one 8-byte frame takes 1.08 ms: sampling every 1 ms cannot fit one arm
    assert summary["policies"]["sample-rate"]["largest_arms"] == 0
    assert summary["policies"]["paper"]["largest_arms"] >= 1


def test_the_budget_is_the_paper_s_messages_per_joint(study):
    _, summary = study
    ref = summary["budget_reference"]
    samples = 400
    assert summary["budget_period_samples"] == round(samples
                                                     / ref["sample_messages_per_joint"])
    plain = run_fleet(config.load(None, [*BASE[:2], "fleet.arms=1"])).arms[0].report
    assert ref["sample_messages_per_joint"] == plain["links"]["sample"]["sent_messages"] / 2


def test_the_study_writes_its_table_summary_and_figures(study):
    out, summary = study
    with open(out / "capacity.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["policy"] for r in rows} == set(POLICIES)
    assert sum(len(p["tried"]) for p in summary["policies"].values()) == len(rows)
    for r in rows:
        assert (r["passes"] == "True") == (r["why"] == "")
    assert json.loads((out / "capacity.json").read_text())["policies"].keys() == set(POLICIES)
    for p in POLICIES:
        assert (out / f"capacity-{p}.png").stat().st_size > 10_000


@pytest.mark.slow
def test_a_study_started_again_computes_only_what_its_store_lacks(study, tmp_path):
    out, summary = study
    again = capacity.run(None, BASE, POLICIES, BOUNDS, "memory", out, 1, None, False, False)
    assert again["computed_now"] == 0
    assert again["policies"] == summary["policies"]       # the very rows, read back
    lines = (out / "runs.csv").read_text().splitlines(keepends=True)
    (out / "runs.csv").write_text("".join(lines[:-1]))        # as if killed before the last
    resumed = capacity.run(None, BASE, POLICIES, BOUNDS, "memory", out, 1, None, False, False)
    assert resumed["computed_now"] == 1
    assert _answers(resumed) == _answers(summary)
    # other bounds judge the stored runs again: a looser error bound never lowers an answer
    loose = capacity.Bounds(max_error=1.0, max_p99_ms=5.0, max_arms=4)
    other = capacity.run(None, BASE, POLICIES, loose, "memory", out, 1, None, False, False)
    for p, r in other["policies"].items():
        assert r["largest_arms"] >= summary["policies"][p]["largest_arms"]


def test_the_start_s_overflows_are_reported_but_not_judged(tmp_path):
    """Four arms on Ethernet with one controller host whose switch port holds 6 frames: at
    sample 0 every arm samples both joints, 8 frames for that port at once, and one is lost;
    afterwards the paper's triggers never fill it. The fleet passes, its start overflow told."""
    base = ["run.duration_s=0.4", "compare.settle_s=0.2", 'network.model="ethernet"',
            'network.controllers="shared"', "network.port_depth=6", "network.payload_bytes=8"]
    s = capacity.run(None, base, ["paper"], BOUNDS, "memory", tmp_path, 1, None, False, False)
    r = s["policies"]["paper"]
    assert r["largest_arms"] == 4 and r["capped"]
    at = r["at_largest"]
    assert at["overflow"] == 0 and at["overflow_total"] >= 1
