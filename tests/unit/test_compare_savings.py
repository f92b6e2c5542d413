"""Every figure a compare row, its CSV columns and its tables show, against values worked by hand
from a small handmade trace and handmade ledgers (report.build, then metrics.compare, then
compare.flat and compare.format_tables): the links' baselines and savings, the pooled saving of
both gated links (clamped at 0 when more was sent than the baseline, never averaged), a link
whose counters are missing, the tracking, torque and inter-event figures, and the Pareto
front of pareto.png.

h = 1/16 s and 4 samples: every time and sum below is exact."""

from __future__ import annotations

import math

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.outputs import metrics, plots, report
from etc_cosim.shell import compare

H, SETTLE = 0.0625, 0.125
SC = config.load(None, [f"run.period_s={H}", "run.duration_s=0.25"])
PLANT = {"samples_measured": 4, "resends": 0, "outage_samples": 0, "estimates_missing": 0,
         "late_estimates": 0, "late_commands": 0, "reordered_commands": 0,
         "commands_in_flight_at_end": 0, "brake_max_abs_hold_error": [0.0, 0.0]}


def _trace() -> dict[str, np.ndarray]:
    z = np.zeros((4, 2))
    return {"t": np.arange(4) * H, "q": z, "qd": z, "qdd": z, "x_d": z, "e_nu": z, "w": z,
            "w_hat": z,
            "e_p": np.array([[0.5, -0.25], [-0.25, 0.125], [0.125, 0.0], [0.0, 0.0625]]),
            "tau": np.array([[1.0, 0.0], [3.0, -1.0], [2.0, 1.0], [2.0, 1.0]]),
            "etm_p": np.array([[1, 1], [0, 1], [1, 0], [1, 0]], dtype=bool),
            "etm_nu": np.array([[1, 1], [0, 0], [0, 0], [0, 1]], dtype=bool)}


def _ledgers(sample: list, command: list | None) -> dict:
    """sample, command: per joint (messages, bytes) sent; command None: the controller's
    counters are missing."""
    def ledger(sent, received):
        return {"sent": sent, "received": received, "rejected": [], "lost": [],
                "duplicated": [], "resent": [], "deduplicated": []}

    s_rows = [["sample", j, m, b] for j, (m, b) in enumerate(sample)]
    c_rows = [["command", j, m, b] for j, (m, b) in enumerate(command or [])]
    out = {"plant": ledger([["measurement", None, 4, 400], *s_rows],
                           [["estimate", None, 4, 200], *c_rows]),
           "observer": ledger([["estimate", None, 4, 200]], [["measurement", None, 4, 400]])}
    if command is not None:
        out["controller"] = ledger(c_rows, s_rows)
    return out


def _row(name: str, sample: list, command: list | None) -> dict:
    trace = _trace()
    rep = report.build(SC, trace, _ledgers(sample, command), 1.0, "memory", {"plant": PLANT})
    row = {"key": name, "trigger.kind": name, **metrics.compare(rep, trace, SETTLE),
           "error": "", "wall_s": 0.0, "worker": ""}
    params = {"trigger.kind": name}
    return {**row, "variant": compare.label(params), "legend": compare.short_label(params)}


def _failed() -> dict:
    figures = {k: float("nan") for k in metrics.compare_keys()}
    return {"key": "f", "trigger.kind": "broken", **figures, "converged": False,
            "error": "RuntimeError: boom", "wall_s": 0.0, "worker": "",
            "variant": "trigger.kind=broken", "legend": "broken"}


# (messages, bytes) per joint; 4 samples, so a baseline of 8 messages per link
ROWS = {
    "within": ([(3, 90), (2, 70)], [(3, 60), (1, 25)]),
    "beyond": ([(6, 180), (4, 140)], [(1, 20), (1, 25)]),      # sample: 10 of 8
    "over": ([(6, 180), (4, 140)], [(5, 100), (4, 100)]),      # 19 of 16 in all
    "missing": ([(3, 90), (2, 70)], None),
}


def test_the_links_figures_of_a_row_by_hand():
    r = _row("within", *ROWS["within"])
    # sample: 5 of 8; bytes 160 of 4 x 90/3 + 4 x 70/2 = 260
    assert (r["sample_messages"], r["sample_bytes"], r["sample_baseline_messages"],
            r["sample_baseline_bytes"]) == (5, 160, 8, 260)
    assert r["sample_saved_messages_pct"] == 37.5
    assert r["sample_saved_bytes_pct"] == pytest.approx(100 * 100 / 260, rel=1e-15)
    # command: 4 of 8; bytes 85 of 4 x 60/3 + 4 x 25/1 = 180
    assert (r["command_messages"], r["command_bytes"], r["command_baseline_messages"],
            r["command_baseline_bytes"]) == (4, 85, 8, 180)
    assert r["command_saved_messages_pct"] == 50.0
    assert r["command_saved_bytes_pct"] == pytest.approx(100 * 95 / 180, rel=1e-15)
    assert r["sample_messages_per_joint"] == [3, 2] and r["command_messages_per_joint"] == [3, 1]
    assert r["gated_messages"] == 9
    assert compare._saved(r) == 100 * 7 / 16


def test_more_than_the_baseline_saves_nothing_and_the_saving_is_pooled_not_averaged():
    b = _row("beyond", *ROWS["beyond"])
    assert b["sample_saved_messages_pct"] == 0.0 and b["sample_saved_bytes_pct"] == 0.0
    assert b["command_saved_messages_pct"] == 75.0 and b["command_saved_bytes_pct"] == 75.0
    assert b["gated_messages"] == 12
    assert compare._saved(b) == 25.0           # 4 of 16; the mean of 0 % and 75 % is 37.5 %
    o = _row("over", *ROWS["over"])
    assert o["gated_messages"] == 19 and o["command_saved_messages_pct"] == 0.0
    assert compare._saved(o) == 0.0             # not -18.75
    m = _row("missing", *ROWS["missing"])
    assert m["command_messages"] is None and m["command_saved_messages_pct"] is None
    assert m["command_messages_per_joint"] == [None, None]
    assert m["gated_messages"] is None and compare._saved(m) is None
    assert m["sample_saved_messages_pct"] == 37.5       # the plant's counters are known


def test_the_saving_of_rows_with_unequal_baselines_pools_their_messages():
    row = {"gated_messages": 30, "sample_baseline_messages": 40, "command_baseline_messages": 10}
    assert compare._saved(row) == 40.0                   # 20 of 50
    assert compare._saved({**row, "gated_messages": 60}) == 0.0
    assert compare._saved({**row, "sample_baseline_messages": 0,
                           "command_baseline_messages": 0}) is None


def test_the_tracking_torque_and_event_figures_by_hand():
    r = _row("within", *ROWS["within"])
    assert r["iae_e_p"] == [0.875 * H, 0.4375 * H] and r["iae_e_p_total"] == 1.3125 * H
    assert r["ise_e_p"] == [0.328125 * H, 0.08203125 * H]
    assert r["final_abs_e_p"] == [0.0, 0.0625]
    assert r["worst_abs_e_p_after_settle"] == [0.125, 0.0625]     # samples 2 and 3
    assert r["max_abs_tau"] == [3.0, 1.0] and r["tv_tau"] == [3.0, 3.0]
    assert r["etm_p_events"] == [3, 2] and r["etm_nu_events"] == [1, 2]
    assert r["min_iet_p_s"] == [H, H] and r["median_iet_p_s"] == [1.5 * H, H]
    assert math.isnan(r["min_iet_nu_s"][0]) and math.isnan(r["median_iet_nu_s"][0])
    assert r["min_iet_nu_s"][1] == r["median_iet_nu_s"][1] == 3 * H
    assert r["settle_s"] == SETTLE
    assert r["convergence_time_s"] != r["convergence_time_s"] and r["converged"] is False


def test_the_csv_columns_by_hand():
    flat = compare.flat(_row("within", *ROWS["within"]), 2)
    assert flat["variant"] == "trigger.kind=within" and "key" not in flat and "legend" not in flat
    want = {"sample_messages": 5, "sample_baseline_bytes": 260, "command_bytes": 85,
            "gated_messages": 9, "iae_e_p_total": 1.3125 * H, "settle_s": SETTLE,
            "sample_messages_per_joint_j1": 3, "sample_messages_per_joint_j2": 2,
            "command_messages_per_joint_j1": 3, "command_messages_per_joint_j2": 1,
            "etm_p_events_j1": 3, "etm_p_events_j2": 2, "etm_nu_events_j1": 1,
            "etm_nu_events_j2": 2, "iae_e_p_j1": 0.875 * H, "iae_e_p_j2": 0.4375 * H,
            "final_abs_e_p_j1": 0.0, "final_abs_e_p_j2": 0.0625, "max_abs_tau_j1": 3.0,
            "max_abs_tau_j2": 1.0, "tv_tau_j1": 3.0, "tv_tau_j2": 3.0,
            "worst_abs_e_p_after_settle_j1": 0.125, "worst_abs_e_p_after_settle_j2": 0.0625,
            "min_iet_p_s_j1": H, "min_iet_p_s_j2": H, "median_iet_p_s_j1": 1.5 * H,
            "min_iet_nu_s_j2": 3 * H, "error": ""}
    assert {k: flat[k] for k in want} == want
    assert math.isnan(flat["min_iet_nu_s_j1"])
    failed = compare.flat(_failed(), 2)
    assert all(math.isnan(failed[f"{k}_j{j}"]) for k in ("iae_e_p", "max_abs_tau", "tv_tau")
               for j in (1, 2))
    assert failed["error"] == "RuntimeError: boom"


def _cells(lines: list[str], label: str, start: int = 0) -> list[str]:
    """The cells after `label` in the first line from `start` that begins with it."""
    line = next(s for s in lines[start:] if s.startswith(label))
    return line[len(label):].split()


def test_every_cell_of_the_tables_by_hand():
    rows = [_row(name, *ROWS[name]) for name in ROWS] + [_failed()]
    lines = compare.format_tables(rows).splitlines()
    first = lines.index("variant 1 of 5: trigger.kind=within")
    per_variant = {
        "sample messages sent": ["3", "2"], "command messages sent": ["3", "1"],
        "ETM-p events": ["3", "2"], "ETM-nu events": ["1", "2"],
        "IAE of e_p [rad s]": [f"{0.875 * H:.4e}", f"{0.4375 * H:.4e}"],
        "ISE of e_p [rad^2 s]": [f"{0.328125 * H:.4e}", f"{0.08203125 * H:.4e}"],
        "|e_p| at the end [rad]": ["0.000e+00", "6.250e-02"],
        "worst |e_p| from 0.125 s [rad]": ["1.250e-01", "6.250e-02"],
        "max |tau| [N m]": ["3.000", "1.000"],
        "total variation of tau [N m]": ["3.0", "3.0"],
        "min inter-event time ETM-p [ms]": [f"{62.5:.0f}", f"{62.5:.0f}"],
        "median inter-event time ETM-p [ms]": [f"{93.75:.1f}", "62.5"],
        "min inter-event time ETM-nu [ms]": ["-", f"{187.5:.0f}"],
        "median inter-event time ETM-nu [ms]": ["-", "187.5"],
    }
    for label, want in per_variant.items():
        assert _cells(lines, label, first) == want, label
    # link, sent msgs, periodic, saved [%], sent bytes, periodic, saved [%]
    assert _cells(lines, f"{'sample':10}", first) == ["5", "8", "37.50", "160", "260",
                                                f"{100 * 100 / 260:.2f}"]
    assert _cells(lines, f"{'command':10}", first) == ["4", "8", "50.00", "85", "180",
                                                 f"{100 * 95 / 180:.2f}"]
    second = lines.index("variant 2 of 5: trigger.kind=beyond")
    assert _cells(lines, f"{'sample':10}", second) == ["10", "8", "0.00", "320", "260", "0.00"]
    assert _cells(lines, f"{'command':10}", second) == ["2", "8", "75.00", "45", "180", "75.00"]
    fourth = lines.index("variant 4 of 5: trigger.kind=missing")
    assert _cells(lines, "command messages sent", fourth) == ["-", "-"]
    assert _cells(lines, f"{'command':10}", fourth) == ["-", "8", "-", "-", "-", "-"]
    assert lines[lines.index("variant 5 of 5: trigger.kind=broken") + 1] == \
        "  failed: RuntimeError: boom"
    # the overview: gated msgs, saved, IAE, worst final |e_p|, worst |e_p| after settling,
    # max |tau| (the worst joint), TV of tau (summed over joints)
    head = next(i for i, s in enumerate(lines) if s.startswith("variant ") and "gated" in s)
    tail = [f"{1.3125 * H:.4e}", "6.250e-02", "1.250e-01", "3.00", "6.0"]
    assert _cells(lines, "trigger.kind=within ", head) == ["9", "43.75", *tail]
    assert _cells(lines, "trigger.kind=beyond ", head) == ["12", "25.00", *tail]
    assert _cells(lines, "trigger.kind=over ", head) == ["19", "0.00", *tail]
    assert _cells(lines, "trigger.kind=missing ", head) == ["-", "-", *tail]
    assert _cells(lines, "trigger.kind=broken ", head) == ["failed"]


def test_the_pareto_front_by_hand():
    points = [("a", 10, 1.0), ("b", 20, 0.5), ("c", 20, 0.8), ("d", 5, 2.0), ("e", 30, 0.5),
              ("a again", 10, 1.0), ("nan", float("nan"), 0.1), ("zero", 0, 0.1),
              ("no iae", 2, 0.0), ("i", 40, 0.25), ("j", 50, 0.3)]
    # c: b sends as many with less IAE; e: b has its IAE with fewer; j: i betters both;
    # NaN, 0 messages and 0 IAE cannot be drawn on log axes, so beat nothing
    assert plots.pareto_front(points) == [(5, 2.0), (10, 1.0), (20, 0.5), (40, 0.25)]
    assert plots.pareto_front([("x", 1, 1.0)]) == [(1, 1.0)]
    assert plots.pareto_front([("f", float("nan"), float("nan"))]) == []
