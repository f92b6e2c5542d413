"""Any arm: the Pinocchio model of the paper's arm runs like the closed form, the shipped robots
converge with ETC on, the Panda over Zenoh equals its memory run bit for bit on 7 joints, and a
bad arm is refused before any process starts."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

import etc_cosim.core
from etc_cosim import config
from etc_cosim.security.acl import access_control
from etc_cosim.shell import cli as cli_main
from etc_cosim.shell.reference import run_memory
from etc_cosim.wire.keys import Keys
from tests.helpers import assert_bitwise_equal, cli, counters, load_run

pytest.importorskip("etc_cosim.core.pinocchio_arm")   # the robots extra

SCENARIOS = Path(__file__).parents[2] / "scenarios"
PANDA = SCENARIOS / "panda.toml"


def _pinocchio_like_closed_form(duration_s: float | None) -> None:
    """Same scenario, the arm built in code for Pinocchio. Its terms differ from the closed
    form's by rounding (1e-16), and the triggers amplify that: the event sequences are the same
    sample for sample for the first 13.5 s, then single events shift. Over the 40 s: events
    within 5 % (measured 2.6 % and 3.5 % at worst), final |e_p| within 5e-6 rad (2.1e-6)."""
    sets = [] if duration_s is None else [f"run.duration_s={duration_s}"]
    closed = run_memory(config.load(None, sets))
    chain = run_memory(config.load(None, ["arm.model=chain", *sets]))
    assert chain.report["arm"]["model"] == "chain" and closed.report["arm"]["model"] == "two_link"
    first_10_s = slice(0, 10_000)
    for flags in ("etm_p", "etm_nu"):
        assert (chain.trace[flags][first_10_s] == closed.trace[flags][first_10_s]).all(), flags
    assert abs(chain.trace["q"][first_10_s] - closed.trace["q"][first_10_s]).max() <= 1e-8
    for name in ("etm_p", "etm_nu", "any"):
        for a, b in zip(chain.report["triggers"][name]["events"],
                        closed.report["triggers"][name]["events"], strict=True):
            assert abs(a - b) <= 0.05 * b, (name, a, b)
    for a, b in zip(chain.report["tracking"]["abs_e_p_final"],
                    closed.report["tracking"]["abs_e_p_final"], strict=True):
        assert abs(a - b) <= 5e-6


def test_the_pinocchio_model_of_the_papers_arm_runs_like_the_closed_form_for_5_s():
    _pinocchio_like_closed_form(5.0)   # within the stretch where the two agree sample for sample


@pytest.mark.slow
def test_the_pinocchio_model_of_the_papers_arm_runs_like_the_closed_form():
    _pinocchio_like_closed_form(None)   # the scenario's 40 s


SHIPPED = [("panda.toml", 7), ("ur5.toml", 6), ("chain3.toml", 3)]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "joints"), SHIPPED)
def test_every_shipped_arm_converges_with_etc_on(name, joints):
    """|e_p| at the end (40 s) <= 1e-3 rad on every joint, the triggers saving most messages.
    Slow: the 6- and 7-joint arms reach 1e-3 only after about 30 s (1.4e-3 and 2.1e-3 at
    30 s), and a 40 s run of theirs takes half a minute or more on two cores."""
    sc = config.load(SCENARIOS / name)
    assert sc.trigger.etc
    rep = run_memory(sc).report
    assert len(rep["arm"]["joints"]) == joints
    assert max(rep["tracking"]["abs_e_p_final"]) <= 1e-3, rep["tracking"]["abs_e_p_final"]
    assert min(rep["links"]["sample"]["saved_messages_pct"],
               rep["links"]["command"]["saved_messages_pct"]) >= 95.0


@pytest.mark.parametrize(("name", "joints"), SHIPPED)
def test_every_shipped_arm_closes_in_on_its_trajectory_within_5_s_with_etc_on(name, joints):
    """The first 5 s of each shipped arm, started 0.1 rad off on every joint: |e_p| at 5 s
    below 0.05 rad (measured 0.026, 0.025 and 0.004), the triggers already saving 95 %."""
    sc = config.load(SCENARIOS / name, ["run.duration_s=5"])
    assert sc.trigger.etc
    rep = run_memory(sc).report
    assert len(rep["arm"]["joints"]) == joints
    assert max(rep["tracking"]["abs_e_p_final"]) <= 0.05, rep["tracking"]["abs_e_p_final"]
    assert min(rep["links"]["sample"]["saved_messages_pct"],
               rep["links"]["command"]["saved_messages_pct"]) >= 95.0


def _panda_over_zenoh_equals_memory(tmp_path: Path, duration_s: float) -> None:
    sets = [f"run.duration_s={duration_s}"]
    mem = run_memory(config.load(PANDA, sets))
    cli("run", "--scenario", str(PANDA), "--set", sets[0], "--quiet",
        "--json", str(tmp_path / "p.json"), "--trace", str(tmp_path / "p.npz"))
    rep, trace = load_run(tmp_path, "p")
    assert rep["scenario"]["transport"] == "zenoh"
    assert_bitwise_equal(mem.trace, trace)
    assert counters(rep) == counters(mem.report)
    assert rep["arm"] == mem.report["arm"] == {
        "model": "urdf", "robot": "panda", "urdf": None, "tool_frame": "panda_hand_tcp",
        "joints": [f"panda_joint{i}" for i in range(1, 8)],
        "locked": ["panda_finger_joint1", "panda_finger_joint2"]}
    # the wire scales per joint: 7 joints on the gated links, every one counted
    for link in ("sample", "command"):
        per = rep["links"][link]["per_joint"]
        assert [p["joint"] for p in per] == list(range(7))
        assert all(p["sent_messages"] == p["received_messages"] >= 1 for p in per)
    assert trace["q"].shape == (round(duration_s * 1000), 7)


@pytest.mark.slow
def test_the_panda_over_zenoh_equals_its_memory_run_bit_for_bit(tmp_path):
    _panda_over_zenoh_equals_memory(tmp_path, 3.0)


@pytest.mark.slow
def test_the_full_40_s_panda_over_zenoh_equals_its_memory_run_bit_for_bit(tmp_path):
    _panda_over_zenoh_equals_memory(tmp_path, 40.0)


def test_keys_and_the_router_acl_scale_to_7_joints():
    keys = Keys("panda", 7)
    assert keys.sample == [f"etc/panda/link/sample/{j}" for j in range(7)]
    assert keys.route("etc/panda/link/command/6") == ("command", 6)
    assert keys.route("etc/panda/link/command/7") is None
    acl = str(access_control("panda", 7))
    assert "etc/panda/link/command/6" in acl or "etc/panda/link/command/*" in acl


BAD = [  # (settings, the setting named, the value named)
    (["arm.model=urdf", "arm.urdf=NOWHERE/missing.urdf"], "arm.urdf", "missing.urdf"),
    (["arm.model=urdf", "arm.urdf=BAD"], "arm.urdf", "bad.urdf"),
    (["arm.model=urdf", "arm.robot=pandaa"], "arm.robot", "pandaa"),
    (["arm.tool_frame=panda_wrist"], "arm.tool_frame", "panda_wrist"),
    (["control.fixed_time.k5=[0.0025, 0.0025, 0.0025]"], "control.fixed_time.k5",
     "0.0025, 0.0025, 0.0025"),
    (["trigger.paper.rho_p=[0.1, 0.1]"], "trigger.paper.rho_p", "0.1, 0.1"),
    (["initial.q=[0.1, 0.1]", "initial.qd=[0.0, 0.0]", "trajectory.offset=[0.0, 0.0]",
      "trajectory.amplitude=[[0.3], [0.3]]", "trajectory.omega=[[1.0], [1.0]]",
      "trajectory.phase=[[0.0], [0.0]]"], "initial.q", "panda_joint7"),
]


@pytest.mark.parametrize(("sets", "setting", "value"), BAD, ids=[b[1] for b in BAD])
def test_a_bad_arm_is_refused_before_any_process_starts(tmp_path, sets, setting, value):
    """Exit code 2, the setting and its value named, no traceback, and no role ever started:
    the run would have printed its report or written its JSON."""
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/>")
    sets = [s.replace("NOWHERE", str(tmp_path)).replace("BAD", str(bad)) for s in sets]
    args = ["run", "--scenario", str(PANDA), "--json", str(tmp_path / "r.json")]
    for s in sets:
        args += ["--set", s]
    res = cli(*args, check=False, timeout=60)
    assert res.returncode == 2, res.stderr
    assert setting in res.stderr and value in res.stderr, res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "r.json").exists() and "ETM-p" not in res.stdout


def test_without_the_extra_a_urdf_model_names_the_extra(monkeypatch, capsys):
    for name in [m for m in sys.modules if m == "pinocchio" or m.startswith("pinocchio.")
                 or m == "etc_cosim.core.pinocchio_arm"]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.delattr(etc_cosim.core, "pinocchio_arm", raising=False)
    monkeypatch.setitem(sys.modules, "pinocchio", None)   # import pinocchio now fails
    code = cli_main.main(["run", "--transport", "memory", "--scenario", str(PANDA), "--set",
                          "run.duration_s=0.01"])
    err = capsys.readouterr().err
    assert code == 2
    assert "arm.model = 'urdf'" in err and "pip install 'etc-cosim[robots]'" in err
