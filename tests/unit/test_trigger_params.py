"""Each built-in trigger's parameters: the ranges at their boundaries, the refusal's text, and
each joint and loop built with its own entry (a loop given the other loop's value, or a joint
another joint's, would run a different rule on the same numbers)."""

from __future__ import annotations

import math

import pytest

from etc_cosim import config
from etc_cosim.core.params import ParamError
from etc_cosim.core.triggers.deadband import Deadband, DeadbandParams
from etc_cosim.core.triggers.dynamic import Dynamic, DynamicParams
from etc_cosim.core.triggers.paper import PaperParams
from etc_cosim.core.triggers.periodic import PeriodicParams
from etc_cosim.core.triggers.relative import RelativeParams
from etc_cosim.shell import wiring

UNIT = "entries must be in (0, 1)"
POSITIVE = "entries must be > 0"

# (Params class, field, keyword, refused values, accepted values, why)
RANGES = [
    *((cls, field, field, (0.0, 1.0, -0.1, 1.5), (1e-9, 0.999999), UNIT)
      for cls in (PaperParams, DynamicParams) for field in ("rho_p", "rho_nu")),
    (RelativeParams, "sigma", "sigma", (0.0, 1.0, -0.5), (1e-9, 0.999999), UNIT),
    (DeadbandParams, "delta_p", "delta_p", (0.0, -1e-9), (1e-12, 5.0), POSITIVE),
    (DeadbandParams, "delta_nu", "delta_nu", (0.0, -1e-9), (1e-12, 5.0), POSITIVE),
    (DynamicParams, "lambda", "lambda_", (0.0, -1.0), (1e-12, 1e6), POSITIVE),
    (DynamicParams, "theta", "theta", (0.0, -1.0), (1e-12, 1e6), POSITIVE),
]


@pytest.mark.parametrize("cls,name,kw,refused,accepted,why", RANGES,
                         ids=[f"{r[0].__name__}.{r[1]}" for r in RANGES])
def test_each_range_at_its_boundary_with_the_refusal_naming_field_and_value(
        cls, name, kw, refused, accepted, why):
    for v in refused:
        with pytest.raises(ParamError) as e:
            cls(**{kw: v})
        assert str(e.value) == f"{name} = {v!r}: {why}"
        with pytest.raises(ParamError):   # one bad entry of a per-joint list is enough
            cls(**{kw: (accepted[0], v)})
    for v in accepted:
        assert getattr(cls(**{kw: v}), kw) == v


def test_the_period_is_a_whole_number_of_samples_from_one():
    assert PeriodicParams(period_samples=1).period_samples == 1
    with pytest.raises(ParamError) as e:
        PeriodicParams(period_samples=0)
    assert str(e.value) == "period_samples = 0: must be >= 1"


@pytest.mark.parametrize("theta,h", [(0.0, 0.005), (10.0, 0.0), (-1.0, 0.005)])
def test_the_dynamic_rule_refuses_a_theta_or_period_of_zero(theta, h):
    with pytest.raises(ValueError) as e:
        Dynamic(0.1, 0.01, 1.0, theta, h)
    assert str(e.value) == f"lambda = 1.0, theta = {theta}, h = {h}: must be > 0"


def test_the_deadband_refuses_a_delta_of_zero():
    with pytest.raises(ValueError) as e:
        Deadband(0.0)
    assert str(e.value) == "delta = 0.0: must be > 0"


def _built(kind: str, sets: list[str]):
    sc = config.load(None, [f"trigger.kind={kind}", *sets])
    return sc, wiring.triggers(sc, wiring.joint_laws(sc))


def test_each_joint_and_loop_gets_its_own_entry():
    # four distinct values per parameter: joint 1/2 of loop p, joint 1/2 of loop nu
    rho = ["trigger.{k}.rho_p=[0.11,0.12]", "trigger.{k}.rho_nu=[0.13,0.14]"]
    for kind in ("paper", "dynamic", "slack_budget"):
        sc, built = _built(kind, [s.format(k=kind) for s in rho] +
                          ([f"trigger.{kind}.lambda=[2.0,3.0]", f"trigger.{kind}.theta=[5.0,7.0]"]
                           if kind != "paper" else []))
        assert [[t.rho for t in joint] for joint in built] == [[0.11, 0.13], [0.12, 0.14]], kind
        if kind != "paper":
            assert [[t.theta for t in joint] for joint in built] == [[5.0, 5.0], [7.0, 7.0]]
            h = sc.run.period_s
            assert [[t.decay for t in joint] for joint in built] == \
                [[math.exp(-2.0 * h)] * 2, [math.exp(-3.0 * h)] * 2]
    sc, built = _built("paper", [])
    assert [[t.k_0 for t in joint] for joint in built] == \
        [[law.k_0 for law in (laws.p, laws.nu)] for laws in wiring.joint_laws(sc)]
    _, built = _built("relative", ["trigger.relative.sigma=[0.3,0.6]"])
    assert [[t.sigma for t in joint] for joint in built] == [[0.3, 0.3], [0.6, 0.6]]
    _, built = _built("deadband", ["trigger.deadband.delta_p=[0.01,0.02]",
                                   "trigger.deadband.delta_nu=[0.3,0.4]"])
    assert [[t.delta for t in joint] for joint in built] == [[0.01, 0.3], [0.02, 0.4]]
    _, built = _built("periodic", ["trigger.periodic.period_samples=7"])
    assert [[t.n for t in joint] for joint in built] == [[7, 7], [7, 7]]
