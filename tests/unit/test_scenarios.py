"""The shipped scenario files load, and each variant differs from the paper only where it says."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from etc_cosim import config

SCENARIOS = Path(__file__).parents[2] / "scenarios"
FILES = sorted(SCENARIOS.glob("*.toml"))

# What each variant changes relative to the paper's scenario (besides run.run_id).
CLAIMS: dict[str, dict[str, Any]] = {
    "paper.toml": {},
    "paper-no-etc.toml": {"trigger.etc": False},
    "paper-rho-0.01.toml": {"trigger.paper.rho_p": (0.01, 0.01),
                            "trigger.paper.rho_nu": (0.01, 0.01)},
    "paper-q0-neg-pos.toml": {"initial.q": (-0.1, 0.1)},
    "paper-q0-pos-neg.toml": {"initial.q": (0.1, -0.1)},
    "study-initial-states.toml": {"sweep.vary": ("initial.q[0]=-0.5:0.5:21",
                                                 "initial.q[1]=-0.5:0.5:21")},
    "study-montecarlo.toml": {
        "impair.sample.loss": 0.05,
        "montecarlo.runs": 200, "montecarlo.seed": 1,
        "montecarlo.draw": ("initial.q[0]=uniform(-0.5, 0.5)", "initial.q[1]=uniform(-0.5, 0.5)",
                            "initial.qd[0]=uniform(-0.2, 0.2)", "initial.qd[1]=uniform(-0.2, 0.2)",
                            "disturbance.force_gain=uniform(0.5, 2.0)",
                            "disturbance.force_phase[0]=uniform(0, 6.283185307179586)",
                            "disturbance.force_phase[1]=uniform(0, 6.283185307179586)",
                            "trajectory.amplitude[0][0]=uniform(0.3, 0.7)",
                            "trajectory.amplitude[1][0]=uniform(0.3, 0.7)",
                            "impair.seed=integers(0, 1000000)")},
    # every trigger kind's parameters, for the comparison; the paper's own run is unchanged
    "compare.toml": {"trigger.periodic.period_samples": 94, "trigger.relative.sigma": 0.5,
                     "trigger.dynamic.rho_p": (0.1, 0.4), "trigger.dynamic.rho_nu": (0.1, 0.4),
                     "trigger.dynamic.lambda": 1.0, "trigger.dynamic.theta": 1000.0,
                     "trigger.slack_budget.rho_p": (0.1, 0.4),
                     "trigger.slack_budget.rho_nu": (0.1, 0.4),
                     "trigger.slack_budget.lambda": 1.0, "trigger.slack_budget.theta": 10.0,
                     "trigger.deadband.delta_p": 0.01, "trigger.deadband.delta_nu": 0.1,
                     "compare.vary": ("trigger.kind=paper,dynamic,slack_budget,relative,deadband,"
                                      "periodic",)},
}


# Other arms: controlled joints, and what they keep of the paper (the laws, gains, observer).
ARMS: dict[str, tuple[str, ...]] = {
    "panda.toml": tuple(f"panda_joint{i}" for i in range(1, 8)),
    "ur5.toml": ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                 "wrist_2_joint", "wrist_3_joint"),
    "chain3.toml": ("joint1", "joint2", "joint3"),
}
KEPT = ("observer", "control", "run.period_s", "run.duration_s", "trigger.etc",
        "disturbance.c_ratio", "disturbance.g_ratio", "disturbance.force")


def _flat(s: config.Scenario | dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Every setting by its dotted name (impair.sample.loss)."""
    out: dict[str, Any] = {}
    for key, value in (s.to_dict() if isinstance(s, config.Scenario) else s).items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _tuples(x: Any) -> Any:
    return tuple(_tuples(v) for v in x) if isinstance(x, list | tuple) else x


def test_the_scenario_directory_is_found_and_populated():
    assert SCENARIOS.is_dir()
    assert (SCENARIOS / "paper.toml") in FILES
    assert len(FILES) >= 2


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_every_scenario_loads(path):
    s = config.load(path)
    assert isinstance(s, config.Scenario)
    assert s.n_joints == len(s.initial.q)


def test_every_scenario_file_has_a_stated_claim():
    assert sorted(p.name for p in FILES) == sorted([*CLAIMS, *ARMS])


@pytest.mark.parametrize("name", sorted(ARMS))
def test_an_arm_scenario_keeps_the_papers_laws_gains_observer_and_disturbance(name):
    paper, arm = _flat(config.load(SCENARIOS / "paper.toml")), _flat(config.load(SCENARIOS / name))
    kept = [k for k in paper if any(k == p or k.startswith(p + ".") for p in KEPT)]
    assert len(kept) > 15
    assert {k: arm[k] for k in kept} == {k: paper[k] for k in kept}


@pytest.mark.parametrize("name", sorted(ARMS))
def test_an_arm_scenario_builds_its_arm_with_the_named_joints(name):
    pytest.importorskip("etc_cosim.core.pinocchio_arm")
    from etc_cosim.shell import wiring

    sc = config.load(SCENARIOS / name)
    assert wiring.arm_model(sc).joint_names == ARMS[name]
    assert sc.n_joints == len(ARMS[name])


def test_paper_toml_is_the_builtin_default():
    assert config.load(SCENARIOS / "paper.toml") == config.load()


@pytest.mark.parametrize("name", sorted(CLAIMS))
def test_a_variant_differs_from_the_paper_only_where_it_claims(name):
    paper = _flat(config.load(SCENARIOS / "paper.toml"))
    variant = _flat(config.load(SCENARIOS / name))
    changed = {k: _tuples(v) for k, v in variant.items()
               if k != "run.run_id" and (k not in paper or _tuples(v) != _tuples(paper[k]))}
    assert changed == CLAIMS[name]
    assert paper.keys() <= variant.keys()     # a variant may add a plugin's table, not drop one


@pytest.mark.parametrize("name", sorted(set(CLAIMS) - {"paper.toml"}))
def test_a_variant_equals_the_paper_with_its_overrides(name):
    claim = CLAIMS[name]
    variant = config.load(SCENARIOS / name)
    overrides = [f"{k}={_toml(v)}" for k, v in claim.items()]
    overrides.append(f'run.run_id="{variant.run.run_id}"')
    assert variant == config.load(SCENARIOS / "paper.toml", overrides)


def test_run_ids_are_distinct_so_runs_cannot_cross_talk():
    ids = [config.load(p).run.run_id for p in FILES]
    assert len(set(ids)) == len(ids), ids


def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return repr(v)
