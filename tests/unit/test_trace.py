"""The trace packs its rows into arrays in chunks: the same values, whatever the chunking."""

from __future__ import annotations

import numpy as np

from etc_cosim.plant import trace
from etc_cosim.plant.trace import Trace


def test_packed_rows_equal_the_rows_recorded(monkeypatch):
    monkeypatch.setattr(trace, "CHUNK", 7)
    t = Trace(0.001)
    rng = np.random.default_rng(1)
    rows = [tuple(tuple(rng.normal(size=3).tolist()) for _ in range(9))
            + (tuple(bool(b) for b in rng.integers(0, 2, 3)),) * 2 for _ in range(50)]
    for r in rows:
        t.record(*r)
    assert len(t) == 50
    a = t.arrays()
    for i, c in enumerate(trace.COLUMNS):
        assert a[c].dtype == (bool if c in trace.FLAGS else float)
        assert a[c].tolist() == [list(r[i]) for r in rows]
    assert np.array_equal(t.arrays()["q"], a["q"])           # asked twice, the same
    assert a["t"].tolist() == (np.arange(50) * 0.001).tolist()
    assert trace.bytes_per_sample(3) == a["q"].itemsize * 3 * 9 + 3 * 2


def test_no_sample_packs_more_than_one_column(monkeypatch):
    """Packing runs inside a realtime sample: a whole chunk at once stalled the clock 28 ms."""
    packed: list[int] = []
    fromiter = np.fromiter
    monkeypatch.setattr(trace.np, "fromiter", lambda *a, **k: packed.append(1) or fromiter(*a, **k))
    t = Trace(0.001)
    row = ((0.1, 0.2),) * 9 + ((True, False),) * 2
    most = 0
    for _ in range(3 * trace.CHUNK):
        packed.clear()
        t.record(*row)
        most = max(most, len(packed))
    assert most == 1                      # it packs, and one column at a time
    assert t.arrays()["q"].shape == (3 * trace.CHUNK, 2)
