"""The figures of a compare row, worked by hand on a small trace, and the paper's bounds as
numbers (the literal evaluation of (47)-(48) included)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.core import bounds
from etc_cosim.core.laws import LawGains
from etc_cosim.outputs import metrics
from etc_cosim.shell import bounds as bounds_cmd
from etc_cosim.shell import compare


def _report(h=0.5):
    link = {"sent_messages": 5, "sent_bytes": 300, "baseline_messages": 8,
            "baseline_bytes": 480, "saved_messages_pct": 37.5, "saved_bytes_pct": 37.5,
            "per_joint": [{"sent_messages": 3}, {"sent_messages": 2}]}
    return {"scenario": {"period_s": h}, "links": {"sample": link, "command": dict(link)}}


def _trace():
    t = np.arange(4) * 0.5
    e_p = np.array([[0.4, -0.2], [-0.2, 0.1], [0.1, 0.0], [0.0, 0.05]])
    tau = np.array([[1.0, 0.0], [3.0, -1.0], [2.0, 1.0], [2.0, 1.0]])
    p = np.array([[1, 1], [0, 1], [1, 0], [1, 0]], dtype=bool)
    nu = np.array([[1, 1], [0, 0], [0, 0], [0, 1]], dtype=bool)
    return {"t": t, "e_p": e_p, "tau": tau, "etm_p": p, "etm_nu": nu}


def test_compare_figures_by_hand():
    row = metrics.compare(_report(), _trace(), settle_s=1.0)
    assert tuple(row) == metrics.compare_keys()
    assert row["iae_e_p"] == pytest.approx([0.5 * 0.7, 0.5 * 0.35])
    assert row["ise_e_p"] == pytest.approx([0.5 * 0.21, 0.5 * 0.0525])
    assert row["iae_e_p_total"] == pytest.approx(0.525)
    assert row["final_abs_e_p"] == [0.0, 0.05]
    assert row["worst_abs_e_p_after_settle"] == [0.1, 0.05]       # t = 1.0 and 1.5
    assert row["max_abs_tau"] == [3.0, 1.0]
    assert row["tv_tau"] == [2.0 + 1.0 + 0.0, 1.0 + 2.0 + 0.0]
    assert row["etm_p_events"] == [3, 2] and row["etm_nu_events"] == [1, 2]
    # ETM-p joint 1 at samples 0, 2, 3: gaps 1.0, 0.5 s; joint 2 at 0, 1: 0.5 s
    assert row["min_iet_p_s"] == [0.5, 0.5] and row["median_iet_p_s"] == [0.75, 0.5]
    nu_min = row["min_iet_nu_s"]
    assert math.isnan(nu_min[0]) and nu_min[1] == 1.5              # one event: no gap
    assert row["sample_messages"] == 5 and row["gated_messages"] == 10
    assert row["sample_messages_per_joint"] == [3, 2]
    assert row["settle_s"] == 1.0


def test_inter_event_times_are_the_minimum_and_the_median_of_the_gaps():
    fired = np.array([[1, 1], [1, 0], [0, 0], [0, 0], [0, 0], [1, 0], [1, 0]], dtype=bool)
    mins, medians = metrics.inter_event_times(fired, 0.5)
    assert mins[0] == 0.5 and medians[0] == 0.5          # gaps 1, 4, 1 samples: median 1
    assert math.isnan(mins[1]) and math.isnan(medians[1])


def test_worst_after_settling_is_nan_when_the_run_ends_before():
    row = metrics.compare(_report(), _trace(), settle_s=5.0)
    assert all(math.isnan(v) for v in row["worst_abs_e_p_after_settle"])


def test_a_compare_row_spreads_per_joint_lists_over_columns_and_a_failed_row_too():
    row = {"key": "k", "trigger.kind": "paper", "iae_e_p": [1.0, 2.0], "gated_messages": 4,
           "tv_tau": [3.0, 4.0], "error": ""}
    assert compare.flat(row, 2) == {"trigger.kind": "paper", "iae_e_p_j1": 1.0,
                                    "iae_e_p_j2": 2.0, "gated_messages": 4, "tv_tau_j1": 3.0,
                                    "tv_tau_j2": 4.0, "error": ""}
    failed = {"key": "k", "iae_e_p": float("nan"), "error": "boom"}
    flat = compare.flat(failed, 2)
    assert math.isnan(flat["iae_e_p_j1"]) and math.isnan(flat["iae_e_p_j2"])


def test_labels_name_the_setting_or_the_scenario_file():
    assert compare.label({"trigger.kind": "dynamic", "control.law": "linear"}) == \
        "trigger.kind=dynamic, control.law=linear"
    assert compare.short_label({"trigger.kind": "dynamic"}) == "dynamic"
    assert compare.short_label({"trigger.kind": "dynamic", "observer.kind": "none"}) == \
        "kind=dynamic, kind=none"
    assert compare.short_label({"scenario": "scenarios/paper-rho-0.01.toml"}) == \
        "paper-rho-0.01"


def test_the_overview_line_of_compare_by_hand():
    row = {"variant": "v", "error": "", **metrics.compare(_report(), _trace(), settle_s=1.0)}
    over = next(x for x in compare.format_tables([row]).splitlines()
                if x.startswith("v ") and len(x.split()) == 8)
    # 5 + 5 gated messages of 8 + 8 periodic: 37.5 % saved; IAE 0.35 + 0.175; final, worst
    # after 1 s and max |tau| of the worst joint (0.05, 0.1, 3); TV 3 + 3
    assert over.split()[1:] == ["10", "37.50", "5.2500e-01", "5.000e-02", "1.000e-01", "3.00",
                                "6.0"]
    row.update(max_abs_tau=[1.0, 4.0], worst_abs_e_p_after_settle=[0.1, float("nan")])
    over = next(x for x in compare.format_tables([row]).splitlines()
                if x.startswith("v ") and len(x.split()) == 8)
    assert over.split()[5:7] == ["-", "4.00"]   # a joint without a worst error; joint 2's tau
    row["sample_messages"] = row["command_messages"] = 9   # more than periodic: nothing saved
    row["gated_messages"] = 18
    assert compare._saved(row) == 0.0
    late = {"variant": "w", "error": "", **metrics.compare(_report(), _trace(), settle_s=5.0)}
    over = next(x for x in compare.format_tables([late]).splitlines()
                if x.startswith("w ") and len(x.split()) == 8)
    assert over.split()[5] == "-"            # no sample after settling: no worst error


# --- the paper's bounds ------------------------------------------------------------------------

def test_lemma2_and_the_loop_time_agree_with_the_closed_form():
    assert bounds.lemma2_time(2.0, 4.0, 0.5, 1.5) == pytest.approx(1 / (2 * 0.5) + 1 / (4 * 0.5))
    # (2n/(n-m)) (1/alpha + 1/beta) with m/n = 9/13: 6.5 (1/2 + 1/4)
    assert bounds.loop_time(2.0, 4.0, 9, 13) == pytest.approx(6.5 * 0.75)
    with pytest.raises(ValueError):
        bounds.lemma2_time(1.0, 1.0, 1.2, 1.5)


def test_the_observer_bound_is_14_over_k_nu_at_gamma_one_half():
    assert bounds.observer_time_coefficient(0.5) == pytest.approx(14.0)


def test_the_section_4_bounds_evaluate_literally_to_2652_s_or_1768_s_not_674():
    r = bounds_cmd.evaluate(config.load(), run=False)
    # alpha1 = 0.6 * 1 * 2^(15/13) * 2^(-2/13) = 1.2; alpha2 = 0.6 * 0.0025 * 2 = 0.003
    assert r["position"]["alpha1"] == pytest.approx(1.2)
    assert r["velocity"]["alpha2"] == pytest.approx(0.003)
    assert r["position"]["beta1"] == pytest.approx(0.6 * 2.5 * 2 ** (11 / 13))
    assert r["velocity"]["beta2"] == pytest.approx(0.6 * 0.025 * 2 ** (11 / 13))
    tot = r["total"]
    assert tot["alpha3"] == pytest.approx(0.003 * 2 ** (-2 / 13))
    assert tot["T_s"] == pytest.approx(2651.5, abs=0.1)
    assert tot["T_s_smallest_rho"] == pytest.approx(1767.7, abs=0.1)
    assert tot["alpha_term_s"] + tot["beta_term_s"] == pytest.approx(tot["T_s"])
    assert min(tot["T_s"], tot["T_s_smallest_rho"]) > tot["printed_T_es_s"] == 674.0
    # (48) without 2n/(n-m) = 6.5: (370.8 + 37.1) s; 674 s = 14 / k_nu + 407.9 s
    assert tot["T_s_without_factor"] == pytest.approx(2651.5 / 6.5, abs=0.02)
    assert tot["T_s_without_factor"] == pytest.approx(407.9, abs=0.05)
    assert tot["k_nu_for_printed"] == pytest.approx(14.0 / (674.0 - 407.93), rel=1e-3)
    assert r["observer"]["bound_s"] is None and tot["T_es"] is None
    with_k = bounds_cmd.evaluate(config.load(), k_nu=2.0, run=False)
    assert with_k["total"]["T_es"] == pytest.approx(7.0 + tot["T_s"])


def test_the_bound_table_names_every_equation():
    text = bounds_cmd.format_table(bounds_cmd.evaluate(config.load(), run=False))
    for eqn in ("(9), (21)", "(33), (11)", "(44), (11)", "(47)-(48)", "14/k_nu", "2652",
                "1767.7", "674", "optimistic", "without the factor 6.5 = 2n/(n-m): T_s = 407.9 s",
                "k_nu = 0.0526"):
        assert eqn in text, eqn


def test_the_inter_event_bound_by_hand():
    # phi = -(|e|^1.5 + |e|^0.5 + 0.5 |e| + 0.25); psi1 = max 1.5|e|^0.5 + 0.5|e|^-0.5 + 0.5
    g = LawGains(1.0, 1.0, 0.5, 0.25, 1.5, 0.5)
    e = np.array([1.0, 0.25, 0.0, -4.0])
    fired = np.array([True, True, True, False])
    psi1, psi2, bound = bounds.inter_event_bound(g, e, fired)
    # at 0.25: 0.75 + 1.0 + 0.5 = 2.25; at 1: 1.5 + 0.5 + 0.5 = 2.5; at 4: 3 + 0.25 + 0.5 = 3.75
    assert psi1 == pytest.approx(3.75)
    # events at 1, 0.25, 0: 1 + 1 + 0.5 + 0.25 = 2.75; 0.125 + 0.5 + 0.125 + 0.25; 0.25 (not
    # -4, which is no event: 8 + 2 + 2 + 0.25)
    assert psi2 == pytest.approx(2.75)
    assert bound == pytest.approx(0.25 / (3.75 * 2.75))
    assert all(math.isnan(v) for v in bounds.inter_event_bound(g, e, ~fired & False))
