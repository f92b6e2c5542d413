"""Bad settings are refused with the field and the value named, before anything runs."""

from __future__ import annotations

import dataclasses

import pytest

from etc_cosim import network as net

FLOWS = [net.Flow("a", "sink", "x", arm=0), net.Flow("b", "sink", "x", arm=1)]


@pytest.mark.parametrize("model", ["can", "ethernet", "tdma"])
@pytest.mark.parametrize(("value", "message"), [
    (0, "bit_rate = 0: must be > 0"),
    (-125e3, "bit_rate = -125000.0: must be > 0"),
    ("fast", "bit_rate = 'fast': expected a finite number"),
    (float("inf"), "bit_rate = inf: expected a finite number"),
])
def test_a_bit_rate_must_be_positive(model, value, message):
    with pytest.raises(net.ParamError, match=message) as err:
        net.make_params(model, {"bit_rate": value})
    assert err.value.field == "bit_rate" and err.value.value == value
    assert isinstance(err.value, ValueError)


@pytest.mark.parametrize("model", ["can", "ethernet", "tdma"])
def test_a_queue_depth_must_be_at_least_one(model):
    with pytest.raises(net.ParamError, match="queue_depth = 0: must be >= 1"):
        net.make_params(model, {"queue_depth": 0})
    with pytest.raises(net.ParamError, match=r"queue_depth = 2\.5: expected an integer"):
        net.make_params(model, {"queue_depth": 2.5})


@pytest.mark.parametrize(("model", "values", "message"), [
    ("token-ring", {}, "model = 'token-ring': unknown network model, expected one of 'ideal'"),
    ("can", {"queue_policy": "lifo"}, "queue_policy = 'lifo': expected one of 'fifo', "
                                      "'priority', 'newest'"),
    ("can", {"priority": "random"}, "priority = 'random': expected one of 'arm'"),
    ("can", {"baud": 5}, "baud = 5: not a setting of the 'can' network model"),
    ("ideal", {"bit_rate": 1e6}, "bit_rate = 1000000.0: not a setting of the 'ideal'"),
    ("can", {"id_bits": 12}, "id_bits = 12: expected 11 or 29"),
    ("can", {"stuffing": "none"}, "stuffing = 'none': expected 'exact' or 'worst'"),
    ("can", {"id_base": 2048}, "id_base = 2048: does not fit in 11 bits"),
    ("can", {"propagation_s": -1e-6}, "propagation_s = -1e-06: must be >= 0"),
    ("can", {"link_order": ["sample", "sample"]}, "link_order = .*names a link twice"),
    ("ethernet", {"port_depth": 0}, "port_depth = 0: must be >= 1"),
    ("ethernet", {"mtu": 20}, "mtu = 20: must be >= 46"),
    ("ethernet", {"header_bytes": 1500}, "header_bytes = 1500: leaves no room"),
    ("ethernet", {"switch_latency_s": -1.0}, "switch_latency_s = -1.0: must be >= 0"),
    ("tdma", {"slot_s": 0}, "slot_s = 0: must be > 0"),
    ("tdma", {"slot_s": 5e-6, "bit_rate": 1e6}, "slot_s = 5e-06: a slot of this length"),
    ("tdma", {"guard_s": 1e-3}, "guard_s = 0.001: must be >= 0 and less than slot_s"),
    ("tdma", {"overhead_bytes": -1}, "overhead_bytes = -1: must be >= 0"),
    ("tdma", {"schedule": ["a", ""]}, "schedule = .*expected a list of node names"),
])
def test_bad_settings_name_the_field(model, values, message):
    with pytest.raises(net.ParamError, match=message):
        net.make_params(model, values)


def test_a_schedule_that_leaves_a_sender_without_a_slot():
    params = net.make_params("tdma", {"schedule": ["a", "-"]})
    with pytest.raises(net.ParamError, match=r"schedule = \('a', '-'\): leaves node 'b' "
                                             "without a slot"):
        net.build(params, FLOWS)


@pytest.mark.parametrize(("flow", "message"), [
    (lambda: net.Flow("a", "a", "x"), "flow.dst = 'a': a flow needs two different nodes"),
    (lambda: net.Flow("", "b", "x"), "flow.src = '': expected a non-empty name"),
    (lambda: net.Flow("a", "b", "x", arm=-1), "flow.arm = -1"),
    (lambda: net.Flow("a", "b", "x", joint=-2), "flow.joint = -2"),
    (lambda: net.Flow("a", "b", "x", period_s=0.0), "flow.period_s = 0.0: must be > 0"),
])
def test_bad_flows_name_the_field(flow, message):
    with pytest.raises(net.ParamError, match=message):
        flow()


def test_flows_and_identifiers_that_clash():
    with pytest.raises(net.ParamError, match="declares arm 0, link 'x', joint -1 twice"):
        net.build(net.CanParams(), [FLOWS[0], net.Flow("c", "d", "x", arm=0)])
    with pytest.raises(net.ParamError, match="two flows share an identifier"):
        net.build(net.CanParams(), FLOWS, {FLOWS[0]: 3, FLOWS[1]: 3})
    with pytest.raises(net.ParamError, match="identifiers = None: flow arm1/x needs"):
        net.build(net.CanParams(), FLOWS, {FLOWS[0]: 3})
    many = [net.Flow("a", "b", "x", arm=i) for i in range(3)]
    with pytest.raises(net.ParamError, match="identifiers = 2048: flow arm2/x: does not fit"):
        net.build(net.CanParams(id_base=2046), many)
    with pytest.raises(net.ParamError, match="params = 'dict': not a network parameter"):
        net.build({"model": "can"}, FLOWS)   # type: ignore[arg-type]


def test_plain_values_become_records():
    p = net.make_params("ethernet", {"link_order": ["command", "sample"],
                                     "link_propagation_s": {"b": 1e-6, "a": 2e-6}})
    assert p == net.EthernetParams(link_order=("command", "sample"),
                                   link_propagation_s=(("a", 2e-6), ("b", 1e-6)))
    assert net.make_params("tdma", {"schedule": ["a", "b"]}).schedule == ("a", "b")
    pairs = net.make_params("ethernet", {"link_propagation_s": [["a", 2e-6]]})
    assert pairs.link_propagation_s == (("a", 2e-6),)
    assert net.make_params("ideal") == net.IdealParams()
    assert "bit_rate" in net.settings("can") and "model" not in net.settings("can")
    with pytest.raises(dataclasses.FrozenInstanceError):
        net.CanParams().bit_rate = 2.0    # type: ignore[misc]

