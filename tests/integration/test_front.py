"""`etc-cosim front` on real runs, tiny (two kinds, two or three settings, 0.2 s): periodic
sampling's messages counted by hand, every figure of the printed tables worked by hand from the
measured messages and IAE, stored rows reused and only a new setting computed, and
`etc-cosim baselines` writing scenarios with the gains and the period it computed."""

from __future__ import annotations

import csv
import itertools
import json
import math

import pytest

from etc_cosim import config
from etc_cosim.core.laws import LawGains
from etc_cosim.core.plugins import LawContext
from tests.helpers import cli

ARGS = ("front", "--kinds", "paper,periodic", "--axis", "paper.rho_scale=0.5,1",
        "--set", "run.duration_s=0.2", "--settle-s", "0.1", "--jobs", "1", "--quiet")
FACTORS = (1.02, 1.05, 1.1, 1.25, 1.5, 2.0)


def _points(out):
    with open(out / "front.csv", newline="") as fh:
        return {(r["kind"], r["setting"]): r for r in csv.DictReader(fh)}


def _log_read(line, x0):
    """y at x0 on a polyline sorted by x, linear in log-log; None outside."""
    for (xa, ya), (xb, yb) in itertools.pairwise(line):
        if xa <= x0 <= xb:
            w = math.log(x0 / xa) / math.log(xb / xa)
            return ya * (yb / ya) ** w
    return None


pytestmark = pytest.mark.xdist_group("front")   # its module fixture: once, on one worker


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    out = tmp_path_factory.mktemp("front")
    res = cli(*ARGS, "--axis", "periodic.period_samples=20,50", "--out", str(out), timeout=900)
    return out, res.stdout


def test_periodic_sends_ceil_k_over_n_per_joint_on_each_gated_link(first):
    out, _ = first
    pts = _points(out)
    # 200 samples, 2 joints, both links: 2 x 2 x ceil(200 / N)
    assert pts["periodic", "period_samples=20"]["messages"] == str(2 * 2 * 10)
    assert pts["periodic", "period_samples=50"]["messages"] == str(2 * 2 * 4)
    assert pts["periodic", "period_samples=50"]["sample_messages"] == str(2 * 4)
    paper = pts["paper", "rho_scale=1"]
    assert paper["scenario_setting"] == "True"
    assert pts["paper", "rho_scale=0.5"]["scenario_setting"] == "False"


def test_every_printed_figure_is_the_hand_computation_of_the_measured_ones(first):
    out, text = first
    pts = _points(out)
    m = {k: float(p["messages"]) for k, p in pts.items()}
    iae = {k: float(p["iae"]) for k, p in pts.items()}
    for kind, a, b in (("paper", "rho_scale=0.5", "rho_scale=1"),
                       ("periodic", "period_samples=20", "period_samples=50")):
        ka, kb = (kind, a), (kind, b)
        # two points: one dominates the other iff it is no worse on both and better on one
        a_beats = m[ka] <= m[kb] and iae[ka] <= iae[kb] and (m[ka], iae[ka]) != (m[kb], iae[kb])
        b_beats = m[kb] <= m[ka] and iae[kb] <= iae[ka] and (m[ka], iae[ka]) != (m[kb], iae[kb])
        assert pts[ka]["pareto_iae"] == str(not b_beats)
        assert pts[kb]["pareto_iae"] == str(not a_beats)
        for k in (ka, kb):
            line = next(x for x in text.splitlines() if x.strip().startswith(k[1] + " "))
            assert line.split()[1:3] == [f"{m[k]:.0f}", f"{iae[k]:.5f}"], line
    # the levels: the best IAE x the factors, to three digits; the cheapest point at or below
    best = min(iae.values())
    levels = [float(f"{best * f:.3g}") for f in FACTORS]
    rows = [x.split() for x in text.splitlines()
            if x.strip() and x.split()[0] in {f"{lv:.4g}" for lv in levels}]
    assert len(rows) == len(levels)
    for lv, row in zip(levels, rows, strict=True):
        for col, kind in ((1, "paper"), (2, "periodic")):
            reach = [m[k] for k in m if k[0] == kind and iae[k] <= lv]
            assert row[col] == (f"{min(reach):.0f}" if reach else "never"), (lv, kind)
    # the paper's front points against periodic's front read in log-log
    front = sorted((m[k], iae[k]) for k in m if k[0] == "periodic"
                   and pts[k]["pareto_iae"] == "True")
    with open(out / "versus.csv", newline="") as fh:
        versus = list(csv.DictReader(fh))
    on_front = [k for k in m if k[0] == "paper" and pts[k]["pareto_iae"] == "True"]
    assert sorted(v["setting"] for v in versus) == sorted(k[1] for k in on_front)
    for v in versus:
        k = ("paper", v["setting"])
        want = _log_read(front, m[k])
        got = v["iae_at_equal_messages"]
        assert (got == "") if want is None else float(got) == pytest.approx(want, rel=1e-9)
        inverse = sorted((y, x) for x, y in front)
        want = _log_read(inverse, iae[k])
        got = v["messages_at_equal_iae"]
        assert (got == "") if want is None else float(got) == pytest.approx(want, rel=1e-9)
    assert (out / "front.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "front-torque.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_the_same_front_again_computes_only_a_new_setting(first, tmp_path):
    out, _ = first
    res = cli(*ARGS, "--axis", "periodic.period_samples=20,50,100", "--out", str(out),
              timeout=900)
    assert "5 runs (1 computed now, 4 from" in res.stdout
    pts = _points(out)
    assert pts["periodic", "period_samples=100"]["messages"] == str(2 * 2 * 2)
    doc = json.loads((out / "front.json").read_text())
    assert [a["values"] for a in doc["kinds"]["periodic"]["axes"]] == [[20, 50, 100]]


def test_baselines_writes_the_scenarios_with_the_numbers_it_computed(tmp_path):
    res = cli("baselines", "--set", "run.duration_s=0.2", "--out", str(tmp_path), timeout=300)
    data = json.loads((tmp_path / "baselines.json").read_text())
    linear = config.load(tmp_path / "linear-matched.toml")
    assert linear.control.law == "linear"
    law = LawGains.build(config.load().control.params, LawContext(0, "p", 2))
    # the matched gain lies between the secants at the ends of the range
    assert law.phi_and_part(1e-2)[1] / 1e-2 < linear.control.params.k_p \
        < law.phi_and_part(1e-3)[1] / 1e-3
    assert linear.control.params.k_p == float(f"{data['k_p'][0]:.6g}")
    periodic = config.load(tmp_path / "periodic-budget.toml")
    n, sent = periodic.trigger.params_of("p").period_samples, data["budget_sample_messages"]
    # 200 samples, 2 joints: the smallest N with 2 ceil(200 / N) <= sent
    assert 2 * math.ceil(200 / n) <= sent
    assert n == 1 or 2 * math.ceil(200 / (n - 1)) > sent
    assert periodic.trigger.kind == "periodic" and f"N = {n} sends" in res.stdout
    assert config.load(tmp_path / "scenario.toml") == config.load(None,
                                                                  ["run.duration_s=0.2"])
