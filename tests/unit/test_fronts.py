"""Fronts and tuned baselines, against values worked by hand: Pareto points with ties and a failed
run, the fewest messages to reach a level (a kind that never does), fronts read in log space,
the reference against another kind, the matched linear gain and the periodic budget; the front
axes of the built-ins, and bad front options refused naming them (exit 2)."""

from __future__ import annotations

import math

import pytest

from etc_cosim import config
from etc_cosim.core import tuning
from etc_cosim.core.laws import LawGains
from etc_cosim.core.plugins import FrontAxis, LawContext
from etc_cosim.outputs import fronts
from etc_cosim.registry import TRIGGERS
from etc_cosim.shell import front
from etc_cosim.shell.cli import main

NAN = float("nan")
# (messages, IAE): index 0 and 5 are equal; 2 ties 1 on x, 3 ties 1 on y; 6 failed
POINTS = [(10, 5), (20, 3), (20, 4), (30, 3), (5, 9), (10, 5), (NAN, 1), (40, 1)]


def test_pareto_keeps_equal_points_drops_one_coordinate_ties_and_failed_runs():
    assert fronts.pareto(POINTS) == [True, True, False, False, True, True, False, True]
    assert fronts.front(POINTS) == [4, 0, 5, 1, 7]            # by messages: 5, 10, 10, 20, 40


def test_fewest_messages_to_reach_a_level_is_a_measured_point_or_never():
    assert fronts.fewest_to_reach(POINTS, 3) == 20         # IAE 3 reaches a level of 3
    assert fronts.fewest_to_reach(POINTS, 2.9) == 40
    assert fronts.fewest_to_reach(POINTS, 1) == 40         # not the failed run's NaN
    assert fronts.fewest_to_reach(POINTS, 100) == 5
    assert fronts.fewest_to_reach(POINTS, 0.5) is None     # never
    assert fronts.fewest_to_reach([], 1.0) is None


def test_a_front_is_read_in_log_space_between_its_bracketing_points_and_not_beyond():
    # sqrt(200) is halfway between 10 and 20 in log x: y = sqrt(5 x 3)
    assert fronts.read(POINTS, math.sqrt(200)) == pytest.approx(math.sqrt(15), rel=1e-12)
    assert fronts.read(POINTS, math.sqrt(800)) == pytest.approx(math.sqrt(3), rel=1e-12)
    assert fronts.read(POINTS, 10) == 5 and fronts.read(POINTS, 40) == 1
    assert fronts.read(POINTS, 5) == 9
    assert fronts.read(POINTS, 30) == pytest.approx(3 ** (1 - math.log(1.5) / math.log(2)))
    assert fronts.read(POINTS, 4.9) is None and fronts.read(POINTS, 41) is None
    assert fronts.read_inverse(POINTS, math.sqrt(15)) == pytest.approx(math.sqrt(200))
    assert fronts.read_inverse(POINTS, 9) == 5 and fronts.read_inverse(POINTS, 0.5) is None
    assert fronts.read([(3, 2)], 3) == 2 and fronts.read([(3, 2)], 4) is None


def _row(kind, setting, messages, iae, tau=(1.0, 2.0), tv=(3.0, 4.0), error=""):
    if error:   # a failed run's row: NaN everywhere (etc_cosim.shell.batch.run_cell)
        return {"kind": kind, "setting": setting, "point": {"x": setting},
                "gated_messages": NAN, "sample_messages": NAN, "iae_e_p_total": NAN,
                "max_abs_tau": NAN, "tv_tau": NAN, "final_abs_e_p": NAN,
                "worst_abs_e_p_after_settle": NAN, "error": error}
    return {"kind": kind, "setting": setting, "point": {"x": setting},
            "gated_messages": messages, "sample_messages": messages // 2,
            "iae_e_p_total": iae, "max_abs_tau": list(tau), "tv_tau": list(tv),
            "final_abs_e_p": [iae / 10, iae / 20], "worst_abs_e_p_after_settle": [NAN, NAN],
            "error": error}


KINDS = [front.Kind("paper", (FrontAxis("x", (1, 2)),)),
         front.Kind("periodic", (FrontAxis("x", (1, 2, 3)),))]
ROWS = [_row("paper", "a", 100, 0.15), _row("paper", "b", 400, 0.1, tau=(9.0, 1.0)),
        _row("periodic", "c", 50, 0.4, tau=(5.0, 1.0)),
        _row("periodic", "d", 200, 0.1, tau=(2.0, 1.0)),
        _row("periodic", "e", 800, 0.05, tau=(1.0, 1.0), tv=(10.0, 10.0)),
        _row("periodic", "f", 0, 0.0, error="boom")]


def test_the_reference_against_another_kind_at_equal_messages_and_at_equal_iae():
    r = front.analyse(ROWS, KINDS, [0.1, 0.05, 0.01])
    # periodic's front: (50, 0.4), (200, 0.1), (800, 0.05). From 50 to 200 IAE x messages = 20:
    # at 100 messages IAE 0.2 (ratio 0.2 / 0.15), at IAE 0.15 133.33 messages (ratio 4 / 3).
    # From 200 to 800 IAE ~ messages^-1/2: at 400, 0.1 / sqrt(2); IAE 0.1 at 200 exactly.
    a, b = r["versus"]
    assert (a["setting"], a["kind"], b["setting"]) == ("a", "periodic", "b")
    assert a["iae_at_equal_messages"] == pytest.approx(0.2, rel=1e-12)
    assert a["iae_ratio"] == pytest.approx(0.2 / 0.15, rel=1e-12)
    assert a["messages_at_equal_iae"] == pytest.approx(20 / 0.15, rel=1e-12)
    assert a["messages_ratio"] == pytest.approx(4 / 3, rel=1e-12)
    assert b["iae_at_equal_messages"] == pytest.approx(0.1 / math.sqrt(2), rel=1e-12)
    assert b["messages_at_equal_iae"] == 200 and b["messages_ratio"] == 0.5
    # periodic's max |tau| front: (50, 5), (200, 2), (800, 1): at 100 messages sqrt(5 x 2), at
    # 400 sqrt(2 x 1), against the paper's own 2 and 9. Its TV front is (50, 7) alone ((200, 7)
    # ties it and costs more): nothing at 100 or 400.
    assert a["max_tau_at_equal_messages"] == pytest.approx(math.sqrt(10), rel=1e-12)
    assert a["max_tau_ratio"] == pytest.approx(math.sqrt(10) / 2, rel=1e-12)
    assert b["max_tau_ratio"] == pytest.approx(math.sqrt(2) / 9, rel=1e-12)
    assert a["tv_tau_at_equal_messages"] is None and b["tv_tau_ratio"] is None
    assert r["fewest_messages"] == {"paper": {0.1: 400, 0.05: None, 0.01: None},
                                    "periodic": {0.1: 200, 0.05: 800, 0.01: None}}
    pts = {p["setting"]: p for p in r["kinds"]["periodic"]["points"]}
    assert pts["e"]["tv_tau"] == 20.0 and pts["e"]["max_tau"] == 1.0
    assert pts["e"]["final_e_p"] == 0.05 / 10 and math.isnan(pts["e"]["worst_e_p_after_settle"])
    assert math.isnan(pts["f"]["max_tau"]) and math.isnan(pts["f"]["messages"])
    assert [pts[s]["pareto_iae"] for s in "cdef"] == [True, True, True, False]
    assert [pts[s]["pareto_max_tau"] for s in "cdef"] == [True, True, True, False]
    assert [pts[s]["pareto_tv_tau"] for s in "cdef"] == [True, False, False, False]
    paper = {p["setting"]: p for p in r["kinds"]["paper"]["points"]}
    assert paper["b"]["max_tau"] == 9.0 and paper["b"]["pareto_max_tau"] is False
    text = front.format_tables(r)
    assert "    0.05     never       800" in text
    rows = [x.split() for x in text.splitlines() if x.lstrip().startswith(("a ", "b "))
            and x.endswith(("x)", "-"))]
    assert rows[4:] == [["a", "100", "2.0", "3.2", "(1.58x)"],
                        ["b", "400", "9.0", "1.4", "(0.157x)"],
                        ["a", "100", "7", "-"], ["b", "400", "7", "-"]]
    assert rows[:4] == [["a", "100", "0.1500", "0.2000", "(1.33x)"],
                        ["b", "400", "0.1000", "0.0707", "(0.707x)"],
                        ["a", "100", "0.1500", "133", "(1.33x)"],
                        ["b", "400", "0.1000", "200", "(0.5x)"]]
    assert "failed: boom" in text


def _measured(kind, setting, messages, iae, tau, tv, final=(1e-4, 2e-4), worst=(NAN, NAN)):
    return {"kind": kind, "setting": setting, "point": {"x": setting},
            "gated_messages": messages, "sample_messages": messages // 2 - 1,
            "iae_e_p_total": iae, "max_abs_tau": list(tau), "tv_tau": list(tv),
            "final_abs_e_p": list(final), "worst_abs_e_p_after_settle": list(worst), "error": ""}


# The paper's "c" is dominated by "b" (more messages, more IAE). The relative rule's three points
# lie on IAE = 20 / m, max |tau| = 40 sqrt(2) / sqrt(m) and TV = 400 sqrt(2) / sqrt(m), straight
# lines in log-log, so reading them at the paper's 100 and 400 messages is worked by hand.
KINDS2 = [front.Kind("paper", (FrontAxis("x", (1, 2)),)),
          front.Kind("relative", (FrontAxis("x", (1, 2)),))]
ROWS2 = [_measured("paper", "a", 100, 0.25, (3.0, 1.0), (10.0, 20.0), worst=(0.002, NAN)),
         _measured("paper", "b", 400, 0.04, (1.0, 2.0), (5.0, 5.0), worst=(0.002, 0.003)),
         _measured("paper", "c", 500, 0.3, (1.0, 1.0), (50.0, 50.0)),
         _measured("relative", "r1", 50, 0.4, (8.0, 1.0), (40.0, 40.0)),
         _measured("relative", "r2", 200, 0.1, (4.0, 1.0), (20.0, 20.0)),
         _measured("relative", "r3", 800, 0.025, (2.0, 1.0), (10.0, 10.0))]


def test_each_figure_of_a_front_by_hand_a_dominated_reference_point_and_the_levels():
    r = front.analyse(ROWS2, KINDS2, [0.3, 0.1, 0.04, 0.03, 0.01], own={"paper": {"x": "b"}})
    paper = {p["setting"]: p for p in r["kinds"]["paper"]["points"]}
    # a row's costs: IAE as measured, max |tau| of the worst joint, TV summed over the joints,
    # worst |e_p| after settling NaN when a joint has none, else of the worst joint
    assert [paper[s]["max_tau"] for s in "abc"] == [3.0, 2.0, 1.0]
    assert [paper[s]["tv_tau"] for s in "abc"] == [30.0, 10.0, 100.0]
    assert [paper[s]["sample_messages"] for s in "abc"] == [49, 199, 249]
    assert paper["b"]["worst_e_p_after_settle"] == 0.003 and paper["c"]["final_e_p"] == 2e-4
    assert math.isnan(paper["a"]["worst_e_p_after_settle"])
    assert [paper[s]["scenario_setting"] for s in "abc"] == [False, True, False]
    # Pareto: c is dominated in IAE (by b) and in TV (by b), not in max |tau| (the smallest)
    assert [paper[s]["pareto_iae"] for s in "abc"] == [True, True, False]
    assert [paper[s]["pareto_max_tau"] for s in "abc"] == [True, True, True]
    assert [paper[s]["pareto_tv_tau"] for s in "abc"] == [True, True, False]
    # the fewest messages to reach each level: the cheapest measured point at or below it
    assert r["fewest_messages"] == {
        "paper": {0.3: 100, 0.1: 400, 0.04: 400, 0.03: None, 0.01: None},
        "relative": {0.3: 200, 0.1: 200, 0.04: 800, 0.03: 800, 0.01: None}}
    # the reference against relative at the points of its own front only: a and b, not c
    a, b = r["versus"]
    assert (a["setting"], b["setting"]) == ("a", "b") and a["kind"] == b["kind"] == "relative"
    want = {"a": (0.2, 0.8, 80.0, 0.8, 4 * math.sqrt(2), 4 * math.sqrt(2) / 3,
                  40 * math.sqrt(2), 40 * math.sqrt(2) / 30),
            "b": (0.05, 1.25, 500.0, 1.25, 2 * math.sqrt(2), math.sqrt(2),
                  20 * math.sqrt(2), 2 * math.sqrt(2))}
    keys = ("iae_at_equal_messages", "iae_ratio", "messages_at_equal_iae", "messages_ratio",
            "max_tau_at_equal_messages", "max_tau_ratio", "tv_tau_at_equal_messages",
            "tv_tau_ratio")
    for row in (a, b):
        got = tuple(row[k] for k in keys)
        assert got == pytest.approx(want[row["setting"]], rel=1e-12), row["setting"]
    assert (a["scenario_setting"], b["scenario_setting"]) == (False, True)
    text = front.format_tables(r)
    levels = {x.split()[0]: x.split()[1:] for x in text.splitlines()
              if x.startswith("  ") and x.split()[0] in {"0.3", "0.1", "0.04", "0.03", "0.01"}}
    assert levels == {"0.3": ["100", "200"], "0.1": ["400", "200"], "0.04": ["400", "800"],
                      "0.03": ["never", "800"], "0.01": ["never", "never"]}
    assert any(x.split()[:4] == ["b", "*", "400", "0.0400"] for x in text.splitlines())


def test_default_levels_are_the_best_iae_times_the_factors_to_three_digits():
    r = front.analyse(ROWS, KINDS)
    assert r["levels"] == [0.051, 0.0525, 0.055, 0.0625, 0.075, 0.1]
    assert r["fewest_messages"]["paper"][0.1] == 400
    assert r["fewest_messages"]["paper"][0.075] is None


def test_matched_gain_of_a_power_law_is_its_secant_at_the_geometric_middle():
    # part = 2.5 |e|^0.5: log(part / e) is linear in log e, so its mean over [1e-3, 1e-1] is its
    # value at 1e-2: k = 2.5 / sqrt(1e-2) = 25
    law = LawGains(0.0, 2.5, 0.0, 7.0, 1.0, 0.5)           # k_0 = 7 is not stiffness
    assert tuning.matched_gain(law, 1e-3, 1e-1) == pytest.approx(25.0, rel=1e-12)
    assert tuning.matched_gain(LawGains.linear(3.0), 1e-3, 1e-2) == pytest.approx(3.0)
    with pytest.raises(ValueError, match="range"):
        tuning.matched_gain(law, 1e-2, 1e-3)


def test_matched_gains_of_the_papers_laws_against_a_quadrature():
    scipy = pytest.importorskip("scipy.integrate")
    params = config.load().control.params
    for loop, (ka, kb, kl) in (("p", (1.0, 2.5, 0.025)), ("nu", (0.0025, 0.025, 0.025))):
        a, b = 2 - 9 / 13, 9 / 13
        def log_secant(u, ka=ka, kb=kb, kl=kl, a=a, b=b):
            e = math.exp(u)
            return math.log((ka * e ** a + kb * e ** b + kl * e) / e)
        lo, hi = math.log(1e-3), math.log(1e-2)
        want = math.exp(scipy.quad(log_secant, lo, hi)[0] / (hi - lo))
        law = LawGains.build(params, LawContext(0, loop, 2))
        assert tuning.matched_gain(law, 1e-3, 1e-2) == pytest.approx(want, rel=1e-6), loop


def test_periodic_at_budget_is_the_smallest_period_within_the_budget():
    assert tuning.periodic_at_budget(40000, 2, 852) == 94     # 2 x 426 = 852; N = 93: 862
    assert tuning.periodic_at_budget(10, 1, 3) == 4           # ceil(10 / 4) = 3; N = 3: 4
    assert tuning.periodic_at_budget(10, 1, 10) == 1
    assert tuning.periodic_at_budget(10, 2, 2) == 10
    with pytest.raises(ValueError, match="budget"):
        tuning.periodic_at_budget(10, 2, 1)


def test_every_builtin_trigger_declares_a_front_of_at_least_six_settings():
    kinds = {k.name: k for k in front.kinds_of(None, [])}
    assert next(iter(kinds)) == "paper"
    names = ("paper", "periodic", "relative", "dynamic", "slack_budget", "deadband")
    assert set(names) <= set(kinds)
    for name in names:
        assert kinds[name].settings >= 6, name
    for name in ("dynamic", "slack_budget"):
        assert [a.name for a in kinds[name].axes] == ["lambda", "theta"], name
    # each its own: theta multiplies |e| (Theta - |z|) in dynamic, about 1e3 times smaller than
    # slack_budget's Theta - |z|, so dynamic's theta reaches 1e5 (the static trigger, nearly)
    theta = {n: kinds[n].axes[1].values for n in ("dynamic", "slack_budget")}
    assert theta["slack_budget"] == (1.0, 10.0, 100.0)
    assert min(theta["dynamic"]) <= 1.0 and max(theta["dynamic"]) >= 1e5


def test_a_point_sets_its_fields_scaled_from_the_scenario_or_as_given():
    sc = config.load(None, ["trigger.deadband.delta_nu=[0.2, 0.3]"])
    paper, dead = (front.Kind(n, front.declared(n)) for n in ("paper", "deadband"))
    assert front.overrides(sc, paper, {"rho_scale": 0.5})[3:] == [
        "trigger.paper.rho_p=[0.05, 0.2]", "trigger.paper.rho_nu=[0.05, 0.2]"]
    assert front.overrides(sc, dead, {"delta_scale": 0.1})[3:] == [
        "trigger.deadband.delta_p=0.001", "trigger.deadband.delta_nu=[0.02, 0.03]"]
    _, a = front.parse_axis("periodic.period_samples=10:30:3")    # floats from a range
    assert front.overrides(sc, front.Kind("periodic", (a,)), {"period_samples": 20.0})[3:] == [
        "trigger.periodic.period_samples=20"]
    _, a = front.parse_axis("dynamic.rho_p=0.1,0.2")               # a parameter, not an axis
    assert a.sets == ("rho_p",) and not a.scale
    assert front.at_scenario(config.load(), [paper, dead]) == {"paper": {"rho_scale": 1.0},
                                                               "deadband": {"delta_scale": 1.0}}


@pytest.mark.parametrize(("argv", "named"), [
    (["--axis", "paper.rho_scale=0.5"], "--axis paper.rho_scale = [0.5]: a front axis needs "
                                        "at least two values"),
    (["--axis", "paper.rho_scale=1:2:1"], "--axis paper.rho_scale = [1.0]: a front axis needs "
                                          "at least two values"),
    (["--axis", "paper.rho_scale=0.5,0.5"], "a value is repeated"),
    (["--axis", "paper.rho_scale=0.5,x"], "'x' is not a finite number"),
    (["--axis", "paper.rho_scale=1,inf"], "--axis paper.rho_scale = [1, inf]: inf is not a "
                                          "finite number"),
    (["--axis", "paper.rho_scale"], "--axis 'paper.rho_scale': expected KIND.AXIS=V1,V2,..."),
    (["--axis", "rho_scale=1,2"], "--axis 'rho_scale=1,2': expected KIND.AXIS"),
    (["--axis", "paper.rho_scale=1,2", "--axis", "paper.rho_scale=2,3"],
     "--axis paper.rho_scale: given twice"),
    (["--kinds", "paper,,relative"], "--kinds 'paper,,relative': an empty kind"),
    (["--axis", "periodic.period_samples=10,20.5"],
     "front of periodic, period_samples=20.5: trigger.periodic.period_samples = 20.5: expected "
     "an integer"),
    (["--axis", "dynamic.theta=0,1"], "front of dynamic, theta=0: trigger.dynamic.theta = 0.0: "
                                      "entries must be > 0"),
    (["--jobs", "0"], "argument --jobs: expected a whole number >= 1, got '0'"),
    (["--axis", "paper.wobble=1,2"], "trigger 'paper' has no front axis or parameter 'wobble'"),
    (["--kinds", "paper,nosuch"], "--kinds nosuch: unknown trigger kind 'nosuch'"),
    (["--axis", "nosuch.x=1,2"], "unknown trigger kind 'nosuch'"),
    (["--kinds", "paper", "--axis", "relative.sigma=0.1,0.2"], "kind 'relative' is not among"),
    (["--kinds", "paper", "--reference", "relative"], "--reference relative"),
    (["--levels", "0.1,-1"], "--levels [0.1, -1.0]: every IAE level must be a finite number > 0"),
    (["--levels", "inf"], "--levels [inf]: every IAE level must be a finite number > 0"),
    (["--settle-s", "-1"], "compare.settle_s = -1.0: must be >= 0"),
    (["--kinds", "paper", "--axis", "paper.rho_scale=1,3"],
     "front of paper, rho_scale=3: trigger.paper.rho_p = (0.3, 1.2): entries must be in (0, 1)"),
    (["--set", "trigger.etc=false"], "trigger.etc = false"),
])
def test_bad_front_options_are_refused_naming_them(capsys, tmp_path, argv, named):
    try:
        code = main(["front", "--out", str(tmp_path), "--quiet", "--set",
                     "run.duration_s=0.002", "--jobs", "1", *argv])
    except SystemExit as exc:   # argparse's own refusal (a flag's type)
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err
    assert not (tmp_path / "runs.csv").exists()


class OneValued:
    """A trigger whose declared front has one value: refused when a front uses it."""

    Params = TRIGGERS.load("relative").Params
    front = (FrontAxis("sigma", (0.5,)),)
    build = TRIGGERS.load("relative").build

    def fire(self, e, y, z, part, force):
        return True


def test_a_plugins_declared_axis_of_one_value_is_refused_naming_it(capsys, tmp_path):
    TRIGGERS.register("one_valued", OneValued)
    try:
        assert main(["front", "--kinds", "one_valued", "--out", str(tmp_path), "--quiet",
                     "--set", "run.duration_s=0.002", "--jobs", "1"]) == 2
    finally:
        TRIGGERS.unregister("one_valued")
    err = capsys.readouterr().err
    assert "trigger 'one_valued': its front axis 'sigma' = [0.5]: a front axis needs at least " \
           "two values" in err


def test_a_kind_without_a_front_needs_an_axis(capsys, tmp_path):
    class NoFront(OneValued):
        front = ()

    TRIGGERS.register("no_front", NoFront)
    try:
        assert main(["front", "--kinds", "no_front", "--out", str(tmp_path)]) == 2
        assert "declares no front axis; give one with --axis no_front." in capsys.readouterr().err
        kinds = front.kinds_of(["no_front"], ["no_front.sigma=0.1,0.2"])
        assert kinds[0].axes == (FrontAxis("sigma", (0.1, 0.2)),)
    finally:
        TRIGGERS.unregister("no_front")


@pytest.mark.parametrize(("argv", "named"), [
    (["--range", "1"], "--range [1.0]: expected LOW,HIGH"),
    (["--range", "0.01,0.001"], "--range 0.01,0.001: needs 0 < LOW < HIGH, both finite"),
    (["--range", "1,inf"], "--range 1.0,inf: needs 0 < LOW < HIGH, both finite"),
    (["--set", "control.law=linear"], "control.law = 'linear': the linear baseline is matched "
                                      "to the fixed-time laws"),
])
def test_bad_baselines_options_are_refused_naming_them(capsys, tmp_path, argv, named):
    assert main(["baselines", "--out", str(tmp_path), "--set", "run.duration_s=0.002",
                 *argv]) == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err
    assert not (tmp_path / "baselines.json").exists()
