"""The Rerun monitor records a run completely, recounts every link, and never changes the run."""

from __future__ import annotations

from collections import Counter

import pytest

from etc_cosim import config
from etc_cosim.shell.reference import run_memory
from tests.helpers import assert_bitwise_equal, cli, load_run

rr_chunk = pytest.importorskip("rerun.chunk")


def _rows(path) -> Counter:
    """Non-static rows per entity path in an .rrd file."""
    rows: Counter = Counter()
    for chunk in rr_chunk.RrdReader(str(path)).stream():
        if not chunk.is_static:
            rows[chunk.entity_path] += chunk.num_rows
    return rows


def test_rerun_save_records_every_sample_and_every_event(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))        # no Rerun settings in the real home
    rrd = tmp_path / "run.rrd"
    res = cli("run", "--set", "run.duration_s=2", "--rerun-save", str(rrd), "--quiet",
              "--json", str(tmp_path / "r.json"), "--trace", str(tmp_path / "r.npz"))
    rep, trace = load_run(tmp_path, "r")
    rows = _rows(rrd)
    samples = rep["samples"][0]
    for j in (1, 2):
        for name in ("q", "x_d", "e_p", "e_nu", "tau", "w", "w_hat", "w_err"):
            assert rows[f"/joint/{j}/{name}"] == samples, name
        for name in ("etm_p", "etm_nu"):
            assert rows[f"/events/{name}/{j}"] == rep["triggers"][name]["events"][j - 1]
    for link in ("measurement", "estimate", "sample", "command"):
        assert rows[f"/links/{link}/sent"] == samples
        assert rows[f"/links/{link}/baseline"] == samples
    for path in ("/arm/links", "/arm/joints", "/arm/tip_path", "/arm/desired_tip"):
        assert rows[path] == samples
    # the monitor's own recount agrees with the nodes' counters, link by link
    table = [line for line in res.stdout.splitlines()
             if line.split()[:1] in (["measurement"], ["estimate"], ["sample"], ["command"])]
    assert len(table) == 4 and all(line.endswith("yes") for line in table), res.stdout
    # and listening changed nothing
    assert_bitwise_equal(run_memory(config.load(None, ["run.duration_s=2"])).trace, trace)
