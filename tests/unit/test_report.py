"""The report prints only what was measured: counters that could not be gathered are unknown,
never 0 sent or 100 % saved, and a run stopped early never shows a negative saving."""

from __future__ import annotations

import json

import pytest

from etc_cosim import config
from etc_cosim.outputs import report
from etc_cosim.shell.reference import run_memory

SC = config.load(None, ["run.duration_s=0.5"])
RUN = run_memory(SC)


def _build(ledgers: dict, samples: int | None = None, measured: int | None = None) -> dict:
    trace = {k: v[:samples] for k, v in RUN.trace.items()} if samples else RUN.trace
    extra = {"plant": {**RUN.report["plant"],
                       **({"samples_measured": measured} if measured else {})}}
    return report.build(SC, trace, ledgers, 1.0, "zenoh", extra)


def _link_row(table: str, link: str) -> str:
    return next(line for line in table.splitlines() if line.startswith(link + " "))


@pytest.mark.parametrize(("missing", "links"), [
    ("observer", ("measurement", "estimate")),
    ("controller", ("sample", "command")),
])
def test_links_of_a_node_whose_counters_are_missing_are_unknown(missing, links):
    ledgers = {k: v for k, v in RUN.ledgers.items() if k != missing}
    rep = _build(ledgers)
    for name in links:
        lk = rep["links"][name]
        assert f"the {missing}'s counters could not be gathered" in lk["unknown"]
    sent_by, received_by = links[1], links[0]   # the missing node sends one, receives the other
    assert rep["links"][sent_by]["sent_messages"] is None
    assert rep["links"][sent_by]["saved_messages_pct"] is None
    assert rep["links"][received_by]["received_messages"] is None
    assert rep["links"][received_by]["sent_messages"] == RUN.report["links"][received_by][
        "sent_messages"]                             # what the plant counted is still known
    json.dumps(rep)                                 # None is null, with the reason beside it
    table = report.format_table(rep)
    cells = _link_row(table, sent_by).split()   # link, sent, baseline, saved, bytes, ...
    assert cells[1] == cells[3] == cells[4] == cells[5] == cells[6] == "-", cells
    assert "not measured" in table


def test_a_run_stopped_early_saves_nothing_negative():
    """The plant measured sample 11 and stopped before completing it: 12 measurements were sent
    against 11 recorded samples. The baseline is the 12 measured."""
    led = json.loads(json.dumps(RUN.ledgers))
    for node in led.values():
        for row in node["sent"]:
            if row[0] == "measurement":
                row[2], row[3] = 12, 12 * (row[3] // row[2])
    rep = _build(led, samples=11, measured=12)
    assert rep["links"]["measurement"]["baseline_messages"] == 12
    for lk in rep["links"].values():
        assert lk["saved_messages_pct"] is None or lk["saved_messages_pct"] >= 0
    assert "-" not in _link_row(report.format_table(rep), "measurement").split()[3]


def test_beyond_the_baseline_is_counted_apart_not_as_a_negative_saving():
    led = json.loads(json.dumps(RUN.ledgers))
    samples = RUN.report["samples"][0]
    for row in led["plant"]["sent"]:
        if row[0] == "measurement":
            row[2] = samples + 5
    rep = _build(led)
    lk = rep["links"]["measurement"]
    assert lk["saved_messages_pct"] == 0.0 and lk["beyond_baseline_messages"] == 5
    assert "sent beyond the periodic baseline: measurement 5" in report.format_table(rep)
