"""The single-process reference run reproduces the paper's scenario and counts every message."""

import json
import subprocess

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.shell import wiring
from etc_cosim.shell.launch import ETC_COSIM
from etc_cosim.shell.reference import run_memory
from tests.integration.conftest import ON_PAPER
from tests.paper import phi, trigger

pytestmark = ON_PAPER   # with `paper` (conftest) and `no_etc`: once, on one worker


@pytest.fixture(scope="module")
def no_etc():
    return run_memory(config.load(None, ["trigger.etc=false"]))


def test_both_triggers_save_at_least_95_percent_on_each_joint(paper):
    tr = paper.report["triggers"]
    assert paper.report["samples"] == [40_000, 40_000]
    for name in ("etm_p", "etm_nu"):
        assert all(s >= 95.0 for s in tr[name]["saved_pct"]), tr[name]


@pytest.mark.parametrize("run", ["paper", pytest.param("no_etc", marks=pytest.mark.slow)])
def test_tracks_to_1e_3_rad_and_estimates_w_to_1e_7(run, request):
    rep = request.getfixturevalue(run).report
    assert max(rep["tracking"]["abs_e_p_final"]) <= 1e-3
    assert max(rep["observer"]["max_abs_error_after_5s"]) <= 1e-7


def _replay_triggers(trace, sc) -> tuple[np.ndarray, np.ndarray]:
    """ETM-p (28)-(29) and ETM-nu (38)-(39) recomputed from the logged errors alone: per joint,
    fire when Y(phi(e) - phi(e at the last event)) >= 0, both at t = 0."""
    e_p, e_nu = trace["e_p"].tolist(), trace["e_nu"].tolist()
    n = len(e_p[0])
    fired_p = np.zeros((len(e_p), n), dtype=bool)
    fired_nu = np.zeros_like(fired_p)
    rho = sc.trigger.tables["paper"]
    for j, law in enumerate(wiring.joint_laws(sc)):
        held_p = held_nu = 0.0
        gp, gv = law.p, law.nu
        rho_p, rho_nu = config.per_joint(rho.rho_p, n)[j], config.per_joint(rho.rho_nu, n)[j]
        for k in range(len(e_p)):
            ep, env = e_p[k][j], e_nu[k][j]
            if k == 0 or trigger(phi(ep, gp) - held_p, ep, rho_p, gp) >= 0.0:
                fired_p[k, j], held_p = True, phi(ep, gp)
            if k == 0 or trigger(phi(env, gv) - held_nu, env, rho_nu, gv) >= 0.0:
                fired_nu[k, j], held_nu = True, phi(env, gv)
    return fired_p, fired_nu


def test_events_and_gated_messages_equal_an_independent_replay_of_the_triggers(paper):
    fired_p, fired_nu = _replay_triggers(paper.trace, config.load())
    assert (fired_p == paper.trace["etm_p"]).all() and (fired_nu == paper.trace["etm_nu"]).all()
    tr = paper.report["triggers"]
    assert tr["etm_p"]["events"] == fired_p.sum(axis=0).tolist()
    assert tr["etm_nu"]["events"] == fired_nu.sum(axis=0).tolist()
    events = (fired_p | fired_nu).sum(axis=0).tolist()
    assert tr["any"]["events"] == events
    for link in ("sample", "command"):
        per = paper.report["links"][link]["per_joint"]
        assert [p["sent_messages"] for p in per] == events
        assert [p["received_messages"] for p in per] == events


def _one_message_per_joint_per_period(report: dict, samples: int) -> None:
    for link in ("sample", "command"):
        per = report["links"][link]["per_joint"]
        assert [p["sent_messages"] for p in per] == [samples, samples]
        assert report["links"][link]["saved_messages_pct"] == 0.0
    assert report["links"]["measurement"]["sent_messages"] == samples
    assert report["links"]["estimate"]["received_messages"] == samples


def test_no_etc_sends_one_sample_and_one_command_per_joint_per_period():
    rep = run_memory(config.load(None, ["trigger.etc=false", "run.duration_s=0.5"])).report
    _one_message_per_joint_per_period(rep, 500)


@pytest.mark.slow
def test_no_etc_sends_one_sample_and_one_command_per_joint_per_period_over_40_s(no_etc):
    _one_message_per_joint_per_period(no_etc.report, 40_000)


def test_nothing_is_rejected_or_lost_in_a_clean_run(paper):
    for name, link in paper.report["links"].items():
        assert link["rejected"] == {}, name
        assert link["sent_messages"] == link["received_messages"], name
        assert link["sent_bytes"] == link["received_bytes"], name


def test_same_scenario_twice_gives_identical_traces():
    sc = config.load(None, ["run.duration_s=1.0"])
    a, b = run_memory(sc).trace, run_memory(sc).trace
    for key in a:
        assert np.array_equal(a[key], b[key]), key


def test_cli_writes_report_json_and_trace(tmp_path):
    js, tr = tmp_path / "r.json", tmp_path / "t.npz"
    res = subprocess.run([*ETC_COSIM, "run", "--transport", "memory",
                          "--set", "run.duration_s=0.5", "--json", str(js), "--trace", str(tr)],
                         capture_output=True, text=True, timeout=60, check=True)
    assert "ETM-p events" in res.stdout
    rep = json.loads(js.read_text())
    for path in ("triggers.etm_p.events", "triggers.etm_nu.events", "samples",
                 "links.sample.sent_messages", "links.command.sent_bytes",
                 "links.sample.baseline_messages", "tracking.abs_e_p_final",
                 "tracking.settle_time_s", "observer.max_abs_error_after_5s", "torque.max_abs",
                 "wall_time_s"):
        node = rep
        for part in path.split("."):
            node = node[part]
    assert rep["samples"] == [500, 500]
    with np.load(tr) as data:
        assert data["q"].shape == (500, 2)
        assert set(data.files) >= {"t", "q", "qd", "tau", "e_p", "e_nu", "w", "w_hat", "etm_p",
                                   "etm_nu"}


def test_cli_rejects_a_bad_setting_naming_field_and_value():
    res = subprocess.run([*ETC_COSIM, "run", "--set", "trigger.paper.rho_p=[0.1, 1.5]"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert "trigger.paper.rho_p" in res.stderr and "1.5" in res.stderr
