"""Sequence numbers: what each node does with a stale, a next and a future message."""

from __future__ import annotations

import pytest

from etc_cosim import config
from etc_cosim.outputs import report
from etc_cosim.protocol import (
    COMMAND,
    ESTIMATE,
    MEASUREMENT,
    NOCOMMAND,
    SAMPLE,
    Command,
    Estimate,
    Measurement,
    NoCommand,
    Rejected,
    Sample,
)
from etc_cosim.shell import wiring
from etc_cosim.wire.endpoint import Endpoint
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.schema import Codec

SC = config.load()


def _sample(seq: int, joint: int = 0, k: int | None = None) -> Sample:
    k = seq if k is None else k
    return Sample(k, seq, joint, k * 1e-3, 0.1, 0.0, True, True)


def _reason(node, link: str, msg) -> str:
    with pytest.raises(Rejected) as info:
        node.handle(link, msg)
    return info.value.reason


# -- controller ---------------------------------------------------------------------------

def test_the_first_sample_of_a_joint_sets_its_start_then_each_is_answered_once_in_order():
    c = wiring.controller(SC)
    assert c.handle(SAMPLE, _sample(40))[0][2].seq == 40     # joined mid-run: takes 40
    assert _reason(c, SAMPLE, _sample(40)) == "stale"
    assert _reason(c, SAMPLE, _sample(39)) == "stale"
    assert c.handle(SAMPLE, _sample(41))[0][2].seq == 41
    assert c.handle(SAMPLE, _sample(0, joint=1))[0][2].seq == 0   # joints are apart


def test_in_lockstep_a_future_sample_is_refused_and_changes_nothing():
    c = wiring.controller(SC, lockstep=True)
    c.handle(SAMPLE, _sample(0))
    assert _reason(c, SAMPLE, _sample(2)) == "future"
    assert _reason(c, SAMPLE, _sample(10**9, k=1)) == "future"
    out = c.handle(SAMPLE, _sample(1))         # the real next one is still answered
    assert [(lk, j, m.seq) for lk, j, m in out] == [(COMMAND, 0, 1)]


def test_a_lost_sample_uses_up_its_sequence_number():
    c = wiring.controller(SC, lockstep=True)
    c.handle(SAMPLE, _sample(0))
    assert c.lost(SAMPLE, _sample(1)) == [(NOCOMMAND, 0, NoCommand(1, 1, 0))]
    assert c.handle(SAMPLE, _sample(2))[0][2].seq == 2
    assert _reason(c, SAMPLE, _sample(1)) == "stale"


def test_on_a_wall_clock_a_newer_sample_overtakes_and_the_overtaken_one_is_stale():
    c = wiring.controller(SC, lockstep=False)
    c.handle(SAMPLE, _sample(0))
    assert c.handle(SAMPLE, _sample(2))[0][2].seq == 2
    assert _reason(c, SAMPLE, _sample(1)) == "stale"
    assert c.handle(SAMPLE, _sample(3))[0][2].seq == 3


# -- plant --------------------------------------------------------------------------------

@pytest.fixture
def plant():
    p = wiring.plant(SC)
    outs = p.start()
    assert [(lk, j, m.seq) for lk, j, m in outs if lk == SAMPLE] == [(SAMPLE, 0, 0),
                                                                      (SAMPLE, 1, 0)]
    return p


def test_the_plant_refuses_answers_to_samples_it_never_sent(plant):
    assert _reason(plant, COMMAND, Command(0, 1, 0, 1.0, 1.0)) == "future"
    assert _reason(plant, COMMAND, Command(1, 0, 0, 1.0, 1.0)) == "future"
    assert _reason(plant, NOCOMMAND, NoCommand(0, 10**9, 1)) == "future"
    assert _reason(plant, ESTIMATE, Estimate(3, (0.0, 0.0))) == "future"
    assert plant.k == 0 and plant.waiting_for() == "the estimate and commands of joints [0, 1]"


def test_the_plant_takes_each_answer_once(plant):
    assert plant.handle(COMMAND, Command(0, 0, 0, -0.1, -0.2)) == []
    assert _reason(plant, COMMAND, Command(0, 0, 0, -0.1, -0.2)) == "stale"
    assert plant.handle(NOCOMMAND, NoCommand(0, 0, 1)) == []
    outs = plant.handle(ESTIMATE, Estimate(0, (0.0, 0.0)))
    assert plant.k == 1 and outs[0][0] == MEASUREMENT        # all answered: on to sample 1
    assert _reason(plant, ESTIMATE, Estimate(0, (0.0, 0.0))) == "stale"
    assert _reason(plant, COMMAND, Command(0, 0, 0, -0.1, -0.2)) == "stale"


def test_in_lockstep_an_answer_must_carry_the_seq_of_the_sample_in_flight(plant):
    plant.handle(COMMAND, Command(0, 0, 0, -0.1, -0.2))
    plant.handle(COMMAND, Command(0, 0, 1, -0.1, -0.2))
    plant.sensor.force_next(0)                 # joint 0 samples again at k = 1: seq 1
    outs = plant.handle(ESTIMATE, Estimate(0, (0.0, 0.0)))
    assert (SAMPLE, 0, 1) in [(lk, j, getattr(m, "seq", None)) for lk, j, m in outs]
    assert _reason(plant, COMMAND, Command(1, 0, 0, 1.0, 1.0)) == "stale"   # k now, seq old
    assert plant.handle(COMMAND, Command(1, 1, 0, -0.1, -0.2)) == []


# -- observer -----------------------------------------------------------------------------

def test_the_observer_takes_measurements_in_order_from_its_first():
    o = wiring.observer(SC)
    z = (0.0, 0.0)
    assert o.handle(MEASUREMENT, Measurement(7, 0.007, z, z, z, z))[0][2].k == 7
    assert _reason(o, MEASUREMENT, Measurement(9, 0.009, z, z, z, z)) == "future"
    assert _reason(o, MEASUREMENT, Measurement(7, 0.007, z, z, z, z)) == "stale"
    assert o.handle(MEASUREMENT, Measurement(8, 0.008, z, z, z, z))[0][2].k == 8


# -- counted per key and reason -----------------------------------------------------------

def test_a_refused_payload_is_counted_under_its_key_and_reason():
    keys, codec = Keys("seq", 2), Codec("seq", 2)
    ep = Endpoint(wiring.controller(SC), codec, keys)
    assert ep.deliver(keys.sample[1], codec.encode(_sample(0, joint=1)))
    answer = ep.deliver(keys.sample[1], codec.encode(_sample(1, joint=1)))
    assert ep.deliver(keys.sample[1], codec.encode(_sample(5, joint=1))) == []
    assert ep.deliver(keys.sample[1], codec.encode(_sample(0, joint=1))) == []
    # the last one again is a repeat, not a refusal: dropped, and answered again as it was
    assert ep.deliver(keys.sample[1], codec.encode(_sample(1, joint=1))) == answer
    assert ep.deliver(keys.sample[0], b"\xc1") == []
    assert ep.deliver(keys.sample[1], codec.encode(_sample(0, joint=0))) == []
    led = ep.ledger.to_dict()
    assert led["deduplicated"] == [["sample", 1, 1]] and led["resent"] == [["command", 1, 1]]
    assert led["rejected"] == [["sample", 0, "malformed", 1], ["sample", 1, "future", 1],
                               ["sample", 1, "joint", 1], ["sample", 1, "stale", 1]]
    assert report._rejections({"controller": led}) == {"controller": {
        "sample/0/malformed": 1, "sample/1/future": 1, "sample/1/joint": 1,
        "sample/1/stale": 1}}
