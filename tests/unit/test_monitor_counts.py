"""The monitor's recount: a message published again (at-least-once delivery) is a repeat,
counted apart, never a second message; a new message of the same key is counted."""

from __future__ import annotations

import pytest

from etc_cosim.protocol import MEASUREMENT, SAMPLE, Measurement, Sample


@pytest.fixture
def recorder(tmp_path):
    rr = pytest.importorskip("rerun")
    from etc_cosim.outputs import monitor

    rec = rr.RecordingStream("etc-cosim-test")
    rec.save(str(tmp_path / "r.rrd"))
    return monitor.Recorder(rec, 2, 0.001, monitor.PlanarView((0.35, 0.31)))


def test_a_message_heard_again_is_a_repeat_and_a_new_one_is_counted(recorder):
    m0 = Measurement(0, 0.0, (0.1, 0.1), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    m1 = m0._replace(k=1, t=0.001)
    s0 = Sample(0, 0, 1, 0.0, 0.1, 0.0, True, True)
    for link, msg, key in ((MEASUREMENT, m0, "m"), (MEASUREMENT, m0, "m"), (SAMPLE, s0, "s/1"),
                           (SAMPLE, s0, "s/1"), (SAMPLE, s0, "s/1"), (MEASUREMENT, m1, "m"),
                           (SAMPLE, s0._replace(joint=0), "s/0")):
        recorder.hear(link, msg, 100, key)
    assert recorder.counts[MEASUREMENT] == [2, 200]
    assert recorder.counts[SAMPLE] == [2, 200]          # joint 1's sample once, joint 0's once
    assert dict(recorder.repeats) == {MEASUREMENT: 1, SAMPLE: 2}
    assert [k for k, _ in recorder.rows["joint/1/q"]] == [0, 1]
