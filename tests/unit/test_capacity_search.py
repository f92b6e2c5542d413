"""The capacity search: for any threshold it finds the largest passing fleet in few runs; the
bounds judge a run by every criterion; a policy it does not know is refused by name."""

from __future__ import annotations

import math

import pytest

from etc_cosim.config import ConfigError
from etc_cosim.shell.capacity import Bounds, Search, budget_period, check_policies, policy_sets
from etc_cosim.shell.cli import main
from etc_cosim.shell.options import OptionError

GOOD = {"error": "", "stopped_arms": 0, "overflow": 0, "worst_abs_e_p": 0.001,
        "p99_latency_ms": 0.5}


def _search(threshold: int, max_arms: int) -> tuple[Search, list[int]]:
    """Search a fleet that passes exactly up to `threshold` arms."""
    bounds = Bounds(max_arms=max_arms)
    s, order = Search("x"), []
    while (n := s.next_n(max_arms)) is not None:
        assert n not in s.tried and 1 <= n <= max_arms
        order.append(n)
        s.record(n, GOOD if n <= threshold else {**GOOD, "overflow": 1}, bounds)
    return s, order


@pytest.mark.parametrize("max_arms", [1, 5, 64, 100])
def test_the_search_finds_the_largest_passing_fleet_for_every_threshold(max_arms):
    for threshold in range(0, max_arms + 3):
        s, order = _search(threshold, max_arms)
        assert s.lo == min(threshold, max_arms), (threshold, order)
        assert s.capped == (threshold >= max_arms)
        if not s.capped:
            assert s.hi == s.lo + 1        # the answer is bracketed by a run either side
        # doubling then bisection: about 2 log2(max_arms) runs at most
        assert len(order) <= 2 * math.ceil(math.log2(max_arms)) + 2, order


def test_the_search_doubles_from_one_then_bisects():
    order = _search(5, 64)[1]
    assert order[:4] == [1, 2, 4, 8] and set(order[4:]) <= {5, 6, 7}
    assert _search(0, 64)[1] == [1]


@pytest.mark.parametrize(("row", "why"), [
    ({}, ""),
    ({"overflow": 3}, "3 messages overflowed"),
    ({"stopped_arms": 1}, "1 arms stopped"),
    ({"worst_abs_e_p": 0.03}, "worst |e_p| 0.03 rad > 0.02"),
    ({"worst_abs_e_p": float("nan")}, "worst |e_p| nan rad"),     # a run too short to judge
    ({"p99_latency_ms": 5.5}, "p99 latency 5.5 ms > 5"),
    ({"error": "RuntimeError: boom"}, "the run failed: RuntimeError: boom"),
])
def test_a_run_passes_only_within_every_bound(row, why):
    got = Bounds().judge({**GOOD, **row})
    assert (why in got and why) or (not why and got == ""), got


def test_the_budget_period_sends_what_the_paper_sent():
    # 4000 samples, the paper's triggers sent 50 per joint: periodic every 80 samples
    assert budget_period({"error": "", "sample_messages_per_joint": 50.0,
                          "samples_run": 4000}) == 80
    assert budget_period({"error": "", "sample_messages_per_joint": 4000.0,
                          "samples_run": 4000}) == 1
    # 39 per joint in 4000 samples: every 102.6, so every 103 (the docs' study), not 102
    assert budget_period({"error": "", "sample_messages_per_joint": 39.0,
                          "samples_run": 4000}) == 103
    with pytest.raises(ConfigError, match="message budget is unknown"):
        budget_period({"error": "boom", "sample_messages_per_joint": 1.0, "samples_run": 1})


def test_the_policies_are_trigger_settings():
    assert policy_sets("sample-rate") == ["trigger.etc=false"]
    assert 'trigger.kind="periodic"' in policy_sets("budget", 80)
    assert "trigger.periodic.period_samples=80" in policy_sets("budget", 80)
    assert 'trigger.kind="relative"' in policy_sets("relative")
    assert check_policies(["paper", " budget", "paper", "dynamic"]) == ["paper", "budget",
                                                                       "dynamic"]
    with pytest.raises(OptionError, match="--policy = 'fastest': unknown policy"):
        check_policies(["fastest"])


@pytest.mark.parametrize(("argv", "named"), [
    (["--policy", "paper,fastest"], "--policy = 'fastest': unknown policy"),
    (["--max-error", "0"], "--max-error = 0.0: must be > 0"),
    (["--max-p99-ms", "-1"], "--max-p99-ms = -1.0: must be > 0"),
    (["--max-arms", "0"], "--max-arms = 0: must be in 1..4096"),
    (["--settle-s", "50"], "compare.settle_s = 50: the worst |e_p| is taken from then on"),
    (["--set", "fleet.arms=3"], "fleet.arms = 3: the capacity study chooses"),
    (["--set", 'network.model="can"', "--set", "network.bit_rate=0"], "network.bit_rate = 0.0"),
])
def test_bad_capacity_options_exit_2_naming_them(capsys, tmp_path, argv, named):
    assert main(["capacity", "--out", str(tmp_path), "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err
