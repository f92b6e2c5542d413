"""The report's cells for a link one of whose nodes' counters are missing, on a handmade trace
and handmade ledgers: every figure that node would have counted is None in the JSON (null) and
"-" in the table, with the reason beside it, never 0 or 100 %; what the other end counted is
still shown, worked by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.outputs import report

SC = config.load(None, ["run.duration_s=0.004"])     # 2 joints; the trace has 4 samples
SAMPLES = 4
PLANT = {"samples_measured": SAMPLES, "resends": 0, "outage_samples": 0, "estimates_missing": 0,
         "late_estimates": 0, "late_commands": 0, "reordered_commands": 0,
         "commands_in_flight_at_end": 0, "brake_max_abs_hold_error": [0.0, 0.0]}


def _trace() -> dict[str, np.ndarray]:
    z = np.zeros((SAMPLES, 2))
    fired = np.array([[1, 1], [1, 0], [0, 1], [1, 0]], dtype=bool)
    return {"t": np.arange(SAMPLES) * 1e-3, "q": z, "qd": z, "qdd": z, "tau": z + 1.0,
            "x_d": z, "e_p": z + 0.01, "e_nu": z, "w": z, "w_hat": z, "etm_p": fired,
            "etm_nu": fired}


def _ledgers() -> dict[str, dict]:
    def ledger(**rows):
        return {k: rows.get(k, []) for k in ("sent", "received", "rejected", "lost",
                                              "duplicated", "resent", "deduplicated")}

    return {
        "plant": ledger(sent=[["measurement", None, 4, 400], ["sample", 0, 3, 90],
                              ["sample", 1, 2, 70]],
                        received=[["command", 0, 3, 60], ["command", 1, 1, 25],
                                  ["estimate", None, 4, 200]],
                        rejected=[["command", 1, "stale", 2]],
                        lost=[["command", 1, 1]], duplicated=[["command", 0, 1]],
                        resent=[["sample", 0, 1], ["measurement", None, 2]],
                        deduplicated=[["command", 0, 1], ["estimate", None, 3]]),
        "observer": ledger(sent=[["estimate", None, 4, 200]],
                           received=[["measurement", None, 4, 400]],
                           resent=[["estimate", None, 3]],
                           deduplicated=[["measurement", None, 2]]),
        "controller": ledger(sent=[["command", 0, 3, 60], ["command", 1, 2, 50]],
                             received=[["sample", 0, 3, 90], ["sample", 1, 2, 70]],
                             resent=[["command", 0, 1]], deduplicated=[["sample", 0, 1]]),
    }


def _report(missing: tuple[str, ...]) -> dict:
    ledgers = {k: v for k, v in _ledgers().items() if k not in missing}
    rep = report.build(SC, _trace(), ledgers, 1.0, "zenoh",
                       {"plant": PLANT})
    return json.loads(json.dumps(rep))       # as `--json` writes it: None is null


def _cells(table: str, link: str) -> list[str]:
    """link, sent msgs, baseline, saved, sent bytes, baseline, saved, lost, dup, rejected."""
    return next(line for line in table.splitlines() if line.startswith(link + " ")).split()


RECEIVED = ("received_messages", "received_bytes", "lost_messages", "duplicated_messages",
            "deduplicated_messages", "rejected")
SENT = ("sent_messages", "sent_bytes", "baseline_bytes", "saved_messages_pct", "saved_bytes_pct",
        "beyond_baseline_messages", "resent_messages")


def test_the_sample_link_without_its_receivers_counters():
    rep = _report(("controller",))
    lk = rep["links"]["sample"]
    assert {k: lk[k] for k in RECEIVED} == dict.fromkeys(RECEIVED)
    for p in lk["per_joint"]:
        assert (p["received_messages"], p["lost_messages"], p["duplicated_messages"]) == \
            (None, None, None)
    assert lk["unknown"] == "the controller's counters could not be gathered"
    # what the plant sent: 3 + 2 of a baseline of 2 x 4; bytes 160 of 4 x 30 + 4 x 35 = 260
    assert {k: lk[k] for k in SENT} == {
        "sent_messages": 5, "sent_bytes": 160, "baseline_bytes": 260,
        "saved_messages_pct": 37.5, "saved_bytes_pct": pytest.approx(100 * 100 / 260),
        "beyond_baseline_messages": 0, "resent_messages": 1}
    assert lk["baseline_messages"] == 8
    assert [(p["sent_messages"], p["sent_bytes"], p["baseline_bytes"]) for p in lk["per_joint"]] \
        == [(3, 90, 120), (2, 70, 140)]
    cells = _cells(report.format_table(rep), "sample")
    assert cells == ["sample", "5", "8", "37.50%", "160", "260", "38.46%", "-", "-", "-"]


def test_the_command_link_without_its_senders_counters():
    rep = _report(("controller",))
    lk = rep["links"]["command"]
    assert {k: lk[k] for k in SENT} == dict.fromkeys(SENT)
    for p in lk["per_joint"]:
        assert (p["sent_messages"], p["sent_bytes"], p["baseline_bytes"],
                p["beyond_baseline_messages"]) == (None, None, None, None)
    assert lk["unknown"] == "the controller's counters could not be gathered"
    assert lk["baseline_messages"] == 8
    # what the plant received, lost, saw twice, dropped as repeats and refused
    assert {k: lk[k] for k in RECEIVED} == {
        "received_messages": 4, "received_bytes": 85, "lost_messages": 1,
        "duplicated_messages": 1, "deduplicated_messages": 1, "rejected": {"stale": 2}}
    assert [(p["received_messages"], p["lost_messages"], p["duplicated_messages"])
            for p in lk["per_joint"]] == [(3, 0, 1), (1, 1, 0)]
    table = report.format_table(rep)
    assert _cells(table, "command") == ["command", "-", "8", "-", "-", "-", "-", "1", "1", "2"]
    assert "-: not measured (the controller's counters could not be gathered)" in table


def test_the_observers_links_without_its_counters():
    rep = _report(("observer",))
    m, e = rep["links"]["measurement"], rep["links"]["estimate"]
    assert {k: m[k] for k in RECEIVED} == dict.fromkeys(RECEIVED)
    assert (m["sent_messages"], m["sent_bytes"], m["baseline_messages"], m["baseline_bytes"],
            m["saved_messages_pct"], m["resent_messages"]) == (4, 400, 4, 400, 0.0, 2)
    assert {k: e[k] for k in SENT} == dict.fromkeys(SENT)
    assert (e["received_messages"], e["received_bytes"], e["deduplicated_messages"]) == \
        (4, 200, 3)
    assert m["unknown"] == e["unknown"] == "the observer's counters could not be gathered"
    table = report.format_table(rep)
    assert _cells(table, "measurement") == ["measurement", "4", "4", "0.00%", "400", "400",
                                            "0.00%", "-", "-", "-"]
    assert _cells(table, "estimate") == ["estimate", "-", "4", "-", "-", "-", "-", "0", "0",
                                         "0"]


def test_the_re_sent_and_deduplicated_line_shows_a_dash_for_what_was_not_counted():
    table = report.format_table(_report(("controller",)))
    line = next(s for s in table.splitlines() if s.startswith("sent again"))
    # sample: re-sent 1 by the plant, repeats dropped by the controller unknown; command: the
    # reverse; measurement and estimate: both ends known
    assert line.endswith(": measurement 2 / 2, estimate 3 / 3, sample 1 / -, command - / 1")
    assert "None" not in table


def test_with_every_counter_known_nothing_is_unknown():
    rep = _report(())
    assert all(lk["unknown"] is None for lk in rep["links"].values())
    assert rep["links"]["command"]["sent_messages"] == 5
    assert rep["links"]["command"]["saved_messages_pct"] == 100 * 3 / 8
    assert rep["links"]["sample"]["deduplicated_messages"] == 1
    assert "not measured" not in report.format_table(rep)
