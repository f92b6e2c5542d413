"""Each trigger policy on a hand-worked sequence (fire or not, sample by sample), the settings
that choose them, and the ablations' laws and observer."""

from __future__ import annotations

import math

import pytest

from etc_cosim import config, registry
from etc_cosim.config import ConfigError
from etc_cosim.core.laws import JointLaws, LawGains
from etc_cosim.core.params import ParamError
from etc_cosim.core.trajectory import SumOfSines
from etc_cosim.core.triggers import Deadband, Dynamic, Paper, Periodic, Relative, SlackBudget
from etc_cosim.core.triggers.periodic import PeriodicParams
from etc_cosim.observer.fxo import NoObserver
from etc_cosim.plant.sensor import Sensor
from etc_cosim.shell import wiring


def fires(trigger, steps):
    """Feed (e, y, z, part, force) steps; the fire flags."""
    return [trigger.fire(*step) for step in steps]


# --- paper (28)-(29) ---------------------------------------------------------------------------

def test_paper_fires_when_abs_z_reaches_rho_part_plus_k0():
    # rho = 0.5, k0 = 0.25: the threshold is 0.5 part + 0.25
    t = Paper(0.5, 0.25)
    steps = [(0.0, 0.0, 0.0, 2.0, True),     # forced (t = 0)
             (0.0, 0.0, 1.0, 2.0, False),    # |z| = 1.0 < 1.25
             (0.0, 0.0, -1.25, 2.0, False),  # |z| = 1.25: equality fires (Y >= 0)
             (0.0, 0.0, 1.24, 2.0, False),
             (0.0, 0.0, 0.3, 0.0, False),    # part 0: threshold k0 = 0.25 < 0.3
             (0.0, 0.0, 0.2, 0.0, False)]
    assert fires(t, steps) == [True, False, True, False, True, False]


# --- periodic ----------------------------------------------------------------------------------

def test_periodic_fires_every_n_samples_and_restarts_its_count_at_a_forced_event():
    t = Periodic(3)
    force = [True, False, False, False, False, True, False, False, False]
    assert fires(t, [(0.0, 0.0, 0.0, 0.0, f) for f in force]) == \
        [True, False, False, True, False, True, False, False, True]


def test_periodic_with_an_offset_fires_first_at_the_offset_then_every_n_samples():
    t = Periodic(4, 1)
    assert fires(t, [(0.0, 0.0, 0.0, 0.0, k == 0) for k in range(10)]) == \
        [True, True, False, False, False, True, False, False, False, True]
    assert fires(Periodic(4, 0), [(0.0, 0.0, 0.0, 0.0, k == 0) for k in range(6)]) == \
        [True, False, False, False, True, False]


def test_periodic_offsets_run_from_0_to_one_below_the_period_and_others_are_refused():
    assert PeriodicParams(5, 0).offset_samples == 0
    assert PeriodicParams(5, 4).offset_samples == 4
    for bad in (5, -1):
        with pytest.raises(ParamError) as e:
            PeriodicParams(5, bad)
        assert str(e.value) == f"offset_samples = {bad}: must be in 0 .. period_samples - 1"


def test_periodic_built_from_its_parameters_keeps_its_offset():
    t = Periodic.build(PeriodicParams(4, 1), None)   # the context is not read
    assert fires(t, [(0.0, 0.0, 0.0, 0.0, k == 0) for k in range(6)]) == \
        [True, True, False, False, False, True]


def test_periodic_1_fires_every_sample():
    t = Periodic(1)
    assert fires(t, [(9.0, 9.0, 0.0, 0.0, False)] * 5) == [True] * 5


# --- relative (Tabuada) ------------------------------------------------------------------------

def test_relative_fires_when_the_error_moved_sigma_of_itself_since_its_last_event():
    t = Relative(0.5)
    es = [1.0, 0.8, 0.67, 0.66, 0.5, 0.34, 0.2, -0.1, 0.0]
    # e_k = 1.0; |0.8 - 1| = 0.2 < 0.4; |0.67 - 1| = 0.33 < 0.335; |0.66 - 1| = 0.34 >= 0.33
    # fires (e_k = 0.66); |0.5 - 0.66| = 0.16 < 0.25; |0.34 - 0.66| = 0.32 >= 0.17 fires
    # (e_k = 0.34); |0.2 - 0.34| = 0.14 >= 0.1 fires (e_k = 0.2); a sign change always fires,
    # and so does e = 0 (no floor)
    assert fires(t, [(e, 0.0, 0.0, 0.0, i == 0) for i, e in enumerate(es)]) == \
        [True, False, False, True, False, True, True, True, True]


def test_relative_ignores_z_and_part():
    a, b = Relative(0.3), Relative(0.3)
    es = [0.5, 0.45, 0.3, 0.31, -0.2]
    assert fires(a, [(e, 0.0, 0.0, 0.0, i == 0) for i, e in enumerate(es)]) == \
        fires(b, [(e, 7.0, 1e6, 1e6, i == 0) for i, e in enumerate(es)])


# --- deadband (send on delta) ------------------------------------------------------------------

def test_deadband_fires_when_the_measured_value_moved_delta_since_its_last_event():
    t = Deadband(0.1)
    ys = [0.0, 0.05, 0.0999, 0.1, 0.15, 0.2, 0.25, 0.05]
    assert fires(t, [(9.0, y, 9.0, 9.0, i == 0) for i, y in enumerate(ys)]) == \
        [True, False, False, True, False, True, False, True]


# --- dynamic (Girard, on the Lyapunov slack) and the slack budget -----------------------------

# lambda = 0.5 and h = 2 ln 2: exp(-lambda h) = 1/2 and (1 - exp(-lambda h)) / lambda = 1, so
# eta(k + 1) = eta(k) / 2 + s, with |z| = 0 after an event. rho = 0.5, k0 = 0:
# Theta = 0.5 part = 1 for part = 2.
H = 2 * math.log(2)


@pytest.mark.parametrize("kind", [Dynamic, SlackBudget])
def test_dynamic_discretisation_is_the_exact_hold_of_eta_over_a_period(kind):
    t = kind(0.5, 0.0, 0.5, 1.0, H)
    assert t.decay == pytest.approx(0.5, rel=1e-15)
    assert t.gain == pytest.approx(1.0, rel=1e-15)


def run_steps(t, steps):
    fired, eta = [], []
    for step in steps:
        fired.append(t.fire(*step))
        eta.append(t.eta)
    return fired, eta


def test_dynamic_fires_when_eta_plus_theta_times_the_lyapunov_slack_is_below_zero():
    """s = |e| (Theta - |z|): eta' = -lambda eta + s, fire when eta + theta s < 0."""
    # k  e    |z|  s = |e|(1 - |z|)  eta + s   fires  eta after (s = |e| if fired)
    # 0  2    -    forced                    yes    0/2 + 2 = 2
    # 1  2    1.5  -1                1       no     2/2 - 1 = 0
    # 2  2    1.2  -0.4              -0.4    yes    0/2 + 2 = 2
    # 3  2    0.5  1                 3       no     2/2 + 1 = 2
    # 4  0.5  3.0  -1                1       no     2/2 - 1 = 0
    # 5  0.5  3.0  -1                -1      yes    0/2 + 0.5 = 0.5
    # 6  0    5.0  0                 0.5     no     0.5/2 + 0 = 0.25 (static fires: Y = 5 >= 0)
    steps = [(e, 0.0, z, 0.0 if e == 0.0 else 2.0, k == 0)
             for k, (e, z) in enumerate([(2.0, 0.0), (2.0, 1.5), (2.0, 1.2), (2.0, 0.5),
                                         (0.5, 3.0), (0.5, 3.0), (0.0, 5.0)])]
    fired, eta = run_steps(Dynamic(0.5, 0.0, 0.5, 1.0, H), steps)
    assert fired == [True, False, True, False, False, True, False]
    assert eta == pytest.approx([2.0, 0.0, 2.0, 2.0, 0.0, 0.5, 0.25], abs=1e-12)
    assert fires(Paper(0.5, 0.0), steps) == [True, True, True, False, True, True, True]


def test_the_slack_budget_is_driven_by_the_threshold_slack_without_the_error():
    t = SlackBudget(0.5, 0.0, 0.5, 1.0, H)
    # k  |z|   s = 1 - |z|   eta + s  fires   eta after (s = 1 if fired)
    # 0  -     forced                 yes     0/2 + 1 = 1
    # 1  1.5   -0.5          0.5      no      1/2 - 0.5 = 0
    # 2  1.2   -0.2          -0.2     yes     0/2 + 1 = 1
    # 3  0.5   0.5           1.5      no      1/2 + 0.5 = 1
    # 4  3.0   -2.0          -1.0     yes     1/2 + 1 = 1.5
    steps = [(7.0, 0.0, z, 2.0, k == 0) for k, z in enumerate([0.0, 1.5, 1.2, 0.5, 3.0])]
    fired, eta = run_steps(t, steps)      # e = 7 changes nothing here: it is not in the rule
    assert fired == [True, False, True, False, True]
    assert eta == pytest.approx([1.0, 0.0, 1.0, 1.0, 1.5], abs=1e-12)
    # the static trigger with the same threshold fires at k = 1 too: the dynamic one waits
    assert fires(Paper(0.5, 0.0), steps) == [True, True, True, False, True]


@pytest.mark.parametrize("kind", [Dynamic, SlackBudget])
def test_dynamic_keeps_eta_at_or_above_zero(kind):
    t = kind(0.5, 0.0, 0.5, 0.1, H)         # theta small: eta + 0.1 s stays >= 0 at k = 1
    t.fire(1.0, 0.0, 0.0, 2.0, True)        # eta = 1 (|e| = 1: both rules give s = 1)
    assert t.fire(1.0, 0.0, 3.0, 2.0, False) is False   # 1 + 0.1 (1 - 3) = 0.8 >= 0
    assert t.eta == 0.0                     # 1/2 + (1 - 3) = -1.5, clamped


@pytest.mark.parametrize("kind", [Dynamic, SlackBudget])
def test_dynamic_with_a_large_theta_is_the_static_trigger_where_the_error_is_not_zero(kind):
    dyn, static = kind(0.5, 0.0, 0.5, 1e12, H), Paper(0.5, 0.0)
    steps = [(1.0, 0.0, z, 2.0, i == 0) for i, z in enumerate([0, 1.5, 0.2, 1.01, 0.99, 2.0])]
    assert fires(dyn, steps) == fires(static, steps)


# --- registry and bad parameters ---------------------------------------------------------------

def test_the_built_in_kinds_come_from_the_entry_points_of_this_distribution():
    builtin = {"paper", "periodic", "relative", "dynamic", "slack_budget", "deadband"}
    assert builtin <= set(registry.TRIGGERS.names())
    for name, cls in [("paper", Paper), ("periodic", Periodic), ("relative", Relative),
                      ("dynamic", Dynamic), ("slack_budget", SlackBudget),
                      ("deadband", Deadband)]:
        assert registry.TRIGGERS.load(name) is cls
        assert registry.TRIGGERS.origin(name).distribution == "etc-cosim"


@pytest.mark.parametrize(("make", "named"), [
    (lambda: Periodic(0), "period_samples"), (lambda: Relative(0.0), "sigma"),
    (lambda: Relative(1.0), "sigma"), (lambda: Deadband(0.0), "delta"),
    (lambda: Dynamic(0.1, 0.0, 0.0, 1.0, 1e-3), "lambda"),
    (lambda: Dynamic(0.1, 0.0, 1.0, -1.0, 1e-3), "theta"),
])
def test_a_policy_refuses_a_parameter_out_of_range(make, named):
    with pytest.raises(ValueError, match=named):
        make()


@pytest.mark.parametrize(("overrides", "named"), [
    (["trigger.kind=sometimes"], "trigger.kind = 'sometimes': unknown trigger kind 'sometimes' "
                                 "(known: deadband, dynamic, paper, periodic, relative, "
                                 "slack_budget"),
    (["trigger.kind_nu=often"], "trigger.kind_nu = 'often'"),
    (["trigger.often.x=1"], "trigger.often: unknown trigger kind 'often'"),
    (["trigger.dynamic.theta=0"], "trigger.dynamic.theta = 0.0: entries must be > 0"),
    (["trigger.dynamic.lambda=-1"], "trigger.dynamic.lambda = -1.0: entries must be > 0"),
    (["trigger.dynamic.eta0=1"], "trigger.dynamic.eta0 = 1: unknown setting (known: rho_p, "
                                 "rho_nu, lambda, theta)"),
    (["trigger.deadband.delta_nu=0"], "trigger.deadband.delta_nu = 0.0: entries must be > 0"),
    (["trigger.relative.sigma=1.5"], "trigger.relative.sigma = 1.5: entries must be in (0, 1)"),
    (["trigger.relative.sigma=[0.2, 0.0]"], "trigger.relative.sigma = (0.2, 0.0)"),
    (["trigger.kind=relative", "trigger.relative.sigma=[0.2]"],
     "trigger.relative.sigma = (0.2,): needs one entry per joint (2)"),
    (["trigger.periodic.period_samples=0"], "trigger.periodic.period_samples = 0: must be >= 1"),
    (["trigger.periodic.period_samples=2.5"],
     "trigger.periodic.period_samples = 2.5: expected an integer"),
    (["trigger.paper.rho_p=[0.1, 1.0]"], "trigger.paper.rho_p = (0.1, 1.0): entries must be"),
    (["control.law=quadratic"], "control.law = 'quadratic': unknown law kind 'quadratic' "
                                "(known: fixed_time, linear"),
    (["control.linear.k_p=0"], "control.linear.k_p = 0.0: must be > 0"),
    (["control.fixed_time.m=13"], "control.fixed_time.m = 13: needs 0 < m < n = 13"),
    (["observer.kind=kalman"], "observer.kind = 'kalman': unknown observer kind 'kalman' "
                               "(known: fixed_time, none"),
    (["observer.fixed_time.gamma=1.0"], "observer.fixed_time.gamma = 1.0: must be in (0, 1)"),
])
def test_bad_trigger_and_ablation_settings_are_refused_naming_them(overrides, named):
    with pytest.raises(ConfigError) as exc:
        config.load(None, overrides)
    assert named in str(exc.value)


@pytest.mark.parametrize(("old", "new"), [
    ("trigger.sigma=0.3", "trigger.relative.sigma"),
    ("trigger.rho_p=[0.1, 0.4]", "trigger.paper.rho_p (or trigger.dynamic.rho_p)"),
    ("trigger.period_samples=5", "trigger.periodic.period_samples"),
    ("trigger.dynamic_lambda=1", "trigger.dynamic.lambda"),
    ("trigger.dynamic_theta=1", "trigger.dynamic.theta"),
    ("trigger.delta_p=0.1", "trigger.deadband.delta_p"),
    ("control.k1=1.0", "control.fixed_time.k1"), ("control.m=9", "control.fixed_time.m"),
    ("control.k_nu=0.1", "control.linear.k_nu"),
    ("observer.gamma=0.5", "observer.fixed_time.gamma"),
    ("observer.enabled=false", 'observer.kind = "none"'),
])
def test_the_flat_keys_of_before_are_refused_naming_the_new_key(old, new):
    with pytest.raises(ConfigError) as exc:
        config.load(None, [old])
    assert f"{old.split('=')[0]} = " in str(exc.value)
    assert f"has moved to {new}" in str(exc.value)


def test_a_kind_in_use_without_a_table_gets_its_defaults_and_one_not_in_use_is_kept():
    sc = config.load(None, ["trigger.kind_p=periodic", "trigger.relative.sigma=0.3"])
    assert (sc.trigger.kind_of("p"), sc.trigger.kind_of("nu")) == ("periodic", "paper")
    assert sc.trigger.tables["periodic"].period_samples == 1
    assert sc.trigger.tables["relative"].sigma == 0.3            # validated, not used
    assert config.from_dict(sc.to_dict()) == sc
    assert config.load(None, ["trigger.kind=relative"]).trigger.params_of("p").sigma == 0.5


def test_the_scenario_file_holds_each_kinds_table_under_its_section(tmp_path):
    sc = config.load(None, ["trigger.kind=dynamic", "trigger.dynamic.lambda=2.0",
                            "control.law=linear", 'observer.kind="none"'])
    text = config.dumps(sc)
    assert "[trigger.dynamic]\nrho_p = [0.1, 0.4]\nrho_nu = [0.1, 0.4]\nlambda = 2.0\n" in text
    assert "[control.linear]\nk_p = 5.59\nk_nu = 0.077\n" in text
    assert "[observer.none]\n" in text
    (tmp_path / "s.toml").write_text(text)
    assert config.load(tmp_path / "s.toml") == sc


# --- wiring: the kinds, per loop and per joint ------------------------------------------------

def test_wiring_gives_each_loop_and_joint_its_policy_and_parameters():
    sc = config.load(None, ["trigger.kind=dynamic", "trigger.kind_nu=deadband",
                            "trigger.dynamic.lambda=[1.0, 2.0]", "trigger.dynamic.theta=3.0",
                            "trigger.dynamic.rho_p=[0.2, 0.3]",
                            "trigger.deadband.delta_nu=[0.1, 0.2]", "run.period_s=0.002"])
    laws = wiring.joint_laws(sc)
    pairs = wiring.triggers(sc, laws)
    assert [type(p).__name__ + type(v).__name__ for p, v in pairs] == ["DynamicDeadband"] * 2
    (p0, v0), (p1, v1) = pairs
    assert p0.decay == pytest.approx(math.exp(-0.002)) and p1.decay == \
        pytest.approx(math.exp(-0.004))
    assert p0.theta == p1.theta == 3.0
    assert (p0.rho, p1.rho) == (0.2, 0.3) and p0.k_0 == laws[0].p.k_0 == 1e-7
    assert (v0.delta, v1.delta) == (0.1, 0.2)


def test_the_default_sensor_runs_the_papers_triggers_with_each_joints_rho_and_k0():
    sc = config.load()
    laws = wiring.joint_laws(sc)
    for j, ((p, v), law) in enumerate(zip(wiring.triggers(sc, laws), laws, strict=True)):
        assert type(p) is Paper and type(v) is Paper
        assert (p.rho, p.k_0, v.rho, v.k_0) == ((0.1, 0.4)[j], law.p.k_0, (0.1, 0.4)[j],
                                                law.nu.k_0)
        assert (law.p.k_0, law.nu.k_0) == (1e-7, 1e-9)


def test_the_sensor_feeds_each_trigger_e_y_z_and_part_of_its_own_loop():
    seen: dict[str, list] = {"p": [], "nu": []}

    class Spy:
        def __init__(self, loop):
            self.loop = loop

        def fire(self, e, y, z, part, force):
            seen[self.loop].append((e, y, z, part, force))
            return force

    traj = SumOfSines((0.0,), ((0.5,),), ((1.0,),), ((0.0,),))
    g = LawGains.from_paper((1.0, 2.5, 0.025, 1e-7), 9, 13)
    gv = LawGains.from_paper((0.0025, 0.025, 0.025, 1e-9), 9, 13)
    sensor = Sensor(traj, (JointLaws(g, gv),), True, ((Spy("p"), Spy("nu")),))
    sensor.check(0.0, (0.1,), (0.0,))              # forced: both fire, held values set
    sensor.check(0.001, (0.2,), (0.3,))
    xd, vd, _ = traj.at(0.001)
    ep = 0.2 - xd[0]
    phi0 = g.phi(0.1)
    assert seen["p"][1] == (ep, 0.2, g.phi(ep) - phi0, g.phi_and_part(ep)[1], False)
    env0 = 0.0 - (0.5 + phi0)
    env = 0.3 - (vd[0] + phi0)                      # alpha_nu from the held phi_p
    assert seen["nu"][1] == (env, 0.3, gv.phi(env) - gv.phi(env0), gv.phi_and_part(env)[1],
                             False)


# --- the ablations -----------------------------------------------------------------------------

def test_the_linear_law_is_minus_k_e_to_the_bit_and_its_paper_trigger_is_tabuadas():
    g = LawGains.linear(5.59)
    for e in (0.3, -0.3, 1e-9, -7.0, 0.0):
        assert g.phi(e) == -5.59 * e or (e == 0.0 and g.phi(e) == 0.0)
        p, part = g.phi_and_part(e)
        assert p == g.phi(e) and part == 5.59 * abs(e)


def test_control_law_linear_gives_every_joint_k_p_and_k_nu_and_keeps_rho():
    sc = config.load(None, ["control.law=linear", "control.linear.k_p=[2.0, 3.0]",
                            "control.linear.k_nu=0.5"])
    laws = wiring.joint_laws(sc)
    assert [(law.p.k_lin, law.nu.k_lin) for law in laws] == [(2.0, 0.5), (3.0, 0.5)]
    assert all(law.p.k_a == law.p.k_b == law.p.k_0 == 0.0 for law in laws)
    assert [p.rho for p, _ in wiring.triggers(sc, laws)] == [0.1, 0.4]


def test_the_default_linear_gains_are_the_secants_of_the_papers_laws_at_0_1_rad():
    linear = config.load(None, ["control.law=linear"]).control.params
    laws = wiring.joint_laws(config.load())
    assert linear.k_p == pytest.approx(-laws[0].p.phi(0.1) / 0.1, rel=1e-3)
    assert linear.k_nu == pytest.approx(-laws[0].nu.phi(0.1) / 0.1, rel=1e-3)


def test_the_observer_switched_off_estimates_zero():
    node = wiring.observer(config.load(None, ['observer.kind="none"']))
    assert isinstance(node.fxo, NoObserver)
    assert node.fxo.update((0.1, 0.2), (1.0, 2.0), (3.0, 4.0), (5.0, 6.0)) == (0.0, 0.0)


def test_the_report_names_a_scheme_other_than_the_papers():
    from etc_cosim.outputs import report
    from etc_cosim.shell.reference import run_memory

    out = run_memory(config.load(None, ["run.duration_s=0.01", "trigger.kind_nu=periodic",
                                        'observer.kind="none"']))
    assert out.report["scenario"]["triggers"] == ["paper", "periodic"]
    assert "not the paper's scheme: ETM-p paper, ETM-nu periodic, observer off" in \
        report.format_table(out.report)
    assert (out.trace["w_hat"] == 0.0).all()
    default = run_memory(config.load(None, ["run.duration_s=0.01"]))
    assert "not the paper's scheme" not in report.format_table(default.report)
