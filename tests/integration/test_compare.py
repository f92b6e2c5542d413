"""`etc-cosim compare` and the trigger policies on real runs: the dynamic trigger against the
paper's on the default scenario, periodic N = 1 against no ETC, Zenoh against memory, the
paper's Figs. 13-14 in one command, `etc-cosim bounds` next to a run, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.shell.reference import run_memory
from tests.helpers import assert_bitwise_equal, cli
from tests.integration.conftest import ON_PAPER

SCENARIOS = "scenarios"


@pytest.mark.slow
@ON_PAPER
@pytest.mark.parametrize("kind", ["dynamic", "slack_budget"])
def test_the_dynamic_triggers_send_no_more_than_the_papers_and_track_to_1e_3_rad(paper, kind):
    """A result of these runs (compare.toml's settings), not a theorem: on the closed loop the
    runs part at the first delayed event."""
    dyn = run_memory(config.load(f"{SCENARIOS}/compare.toml", [f"trigger.kind={kind}"]))
    for link in ("sample", "command"):
        assert dyn.report["links"][link]["sent_messages"] <= \
            paper.report["links"][link]["sent_messages"], link
    assert max(dyn.report["tracking"]["abs_e_p_final"]) <= 1e-3
    assert not np.array_equal(dyn.trace["etm_p"], paper.trace["etm_p"])   # another policy ran


def _periodic_1_is_no_etc(duration_s: float) -> None:
    sets = [f"run.duration_s={duration_s}"]
    periodic = run_memory(config.load(None, ["trigger.kind=periodic",
                                             "trigger.periodic.period_samples=1", *sets]))
    no_etc = run_memory(config.load(f"{SCENARIOS}/paper-no-etc.toml", sets))
    assert_bitwise_equal(periodic.trace, no_etc.trace)
    assert periodic.report["links"] == no_etc.report["links"]


def test_periodic_1_is_the_no_etc_scenario_bit_for_bit():
    _periodic_1_is_no_etc(3.0)     # every sample sent from the first: 3 s show it as well as 40


@pytest.mark.slow
def test_periodic_1_is_the_no_etc_scenario_bit_for_bit_over_the_full_40_s():
    _periodic_1_is_no_etc(40.0)


VARIANTS = {
    "dyn-dead.toml": ('[trigger]\nkind_p = "dynamic"\nkind_nu = "deadband"\n'
                      "[trigger.dynamic]\nlambda = 1.0\ntheta = 10.0\n"
                      "[trigger.deadband]\ndelta_nu = 0.1\n"),
    "rel-per.toml": ('[trigger]\nkind_p = "relative"\nkind_nu = "periodic"\n'
                     "[trigger.relative]\nsigma = 0.5\n[trigger.periodic]\nperiod_samples = 7\n"),
    "linear.toml": '[control]\nlaw = "linear"\n',
    "no-observer.toml": '[observer]\nkind = "none"\n',
}


def _compare(tmp_path, transport, files):
    out = tmp_path / transport
    res = cli("compare", "--vary", "scenario=" + ",".join(files), "--set", "run.duration_s=2",
              "--settle-s", "1", "--transport", transport, "--out", str(out), "--quiet",
              timeout=600)
    rows = json.loads((out / "compare.json").read_text())
    return res.stdout, rows, out


@pytest.mark.slow
def test_compare_over_four_variants_on_zenoh_gives_the_table_of_memory(tmp_path):
    files = []
    for name, text in VARIANTS.items():
        (tmp_path / name).write_text(text)
        files.append(str(tmp_path / name))
    mem_out, mem, _ = _compare(tmp_path, "memory", files)
    zen_out, zen, out = _compare(tmp_path, "zenoh", files)
    timing = ("key", "wall_s", "worker")
    assert [{k: v for k, v in r.items() if k not in timing} for r in zen] == \
        [{k: v for k, v in r.items() if k not in timing} for r in mem]
    table = mem_out.splitlines()[:-1]          # the last line names the output folder
    assert zen_out.splitlines()[:-1] == table
    assert len([line for line in table if line.startswith("variant ") and " of 4: " in line]) == 4
    assert all(not r["error"] for r in zen)
    # every policy and ablation did what it says on the wire (2 s: 2000 samples per joint)
    by = {r["scenario"].rsplit("/", 1)[-1]: r for r in zen}
    assert by["rel-per.toml"]["etm_nu_events"] == [286, 286]                 # ceil(2000 / 7)
    assert by["no-observer.toml"]["iae_e_p_total"] > 10 * by["linear.toml"]["iae_e_p_total"]
    assert (out / "tau.png").read_bytes()[:4] == b"\x89PNG"


def _cells(lines: list[str], label: str, start: int = 0) -> list[str]:
    line = next(s for s in lines[start:] if s.startswith(label))
    return line[len(label):].split()


@pytest.mark.parametrize("transport", ["memory", pytest.param("zenoh", marks=pytest.mark.slow)])
def test_the_savings_of_periodic_variants_in_the_table_by_number(tmp_path, transport):
    """Periodic N over 250 samples sends ceil(250 / N) samples per joint, each answered by one
    command: N = 4 saves 374 of 500 messages per link (74.80 %), N = 5 saves 400 (80.00 %), and
    as many bytes (every payload of a link has nearly one size). Worked by hand, not taken from
    another run, so that a formula shared by both transports cannot pass."""
    res = cli("compare", "--vary", "trigger.periodic.period_samples=4,5", "--set",
              "trigger.kind=periodic", "--set", "run.duration_s=0.25", "--settle-s", "0.1",
              "--transport", transport, "--out", str(tmp_path), "--quiet", timeout=600)
    lines = res.stdout.splitlines()
    rows = json.loads((tmp_path / "compare.json").read_text())
    for i, (n, per_joint, saved) in enumerate([(4, 63, "74.80"), (5, 50, "80.00")]):
        first = lines.index(f"variant {i + 1} of 2: trigger.periodic.period_samples={n}")
        assert _cells(lines, "sample messages sent", first) == [str(per_joint)] * 2
        assert _cells(lines, "command messages sent", first) == [str(per_joint)] * 2
        for lk in ("sample", "command"):
            sent_m, base_m, saved_m, sent_b, base_b, saved_b = _cells(lines, f"{lk:10}", first)
            assert (sent_m, base_m, saved_m) == (str(2 * per_joint), "500", saved), lk
            assert saved_b == saved, lk
            # the byte baseline: 250 payloads per joint of the mean size sent (rounded per joint)
            assert abs(int(base_b) - 250 * int(sent_b) / per_joint) <= 1, lk
            assert rows[i][f"{lk}_saved_messages_pct"] == 100 * (500 - 2 * per_joint) / 500
        overview = _cells(lines, f"trigger.periodic.period_samples={n} ",
                          next(j for j, s in enumerate(lines) if "gated msgs" in s))
        assert overview[:2] == [str(4 * per_joint), saved]
        assert rows[i]["gated_messages"] == 4 * per_joint


@pytest.mark.slow
def test_the_papers_figs_13_14_in_one_command_and_a_second_run_reuses_every_variant(tmp_path):
    variants = ",".join(f"{SCENARIOS}/{n}.toml" for n in ("paper", "paper-rho-0.01",
                                                         "paper-no-etc"))
    args = ("compare", "--vary", f"scenario={variants}", "--set", "run.duration_s=2",
            "--out", str(tmp_path), "--quiet")
    first = cli(*args)
    assert "3 variants (3 computed now" in first.stdout
    (tmp_path / "tau.png").unlink()
    second = cli(*args)
    assert "3 variants (0 computed now, 3 from" in second.stdout
    assert second.stdout.splitlines()[:-1] == first.stdout.splitlines()[:-1]
    png = (tmp_path / "tau.png").read_bytes()                 # drawn again from the store
    assert png[:4] == b"\x89PNG" and len(png) > 20_000
    assert len(list((tmp_path / "series").glob("*.npz"))) == 3
    rows = json.loads((tmp_path / "compare.json").read_text())
    etc, rho, none = (r["max_abs_tau"][0] for r in rows)
    assert none < rho < etc                                   # no ETC chatters least


def test_bounds_next_to_a_run(tmp_path):
    res = cli("bounds", "--set", "run.duration_s=2", "--json", str(tmp_path / "b.json"))
    for text in ("(9), (21)", "(33), (11)", "(44), (11)", "(47)-(48)", "14/k_nu",
                 "ETM-p lower bound k0/(psi1 psi2) (55)", "ETM-nu psi1 (51)", "ETM-p psi2 (52)"):
        assert text in res.stdout, text
    r = json.loads((tmp_path / "b.json").read_text())
    for name in ("etm_p", "etm_nu"):
        for j in r["measured"]["inter_event"][name]:
            assert j["measured_min_s"] >= 0.001 > j["bound_s"] > 0


@pytest.mark.parametrize(("args", "named"), [
    (["run", "--transport", "memory", "--set", "trigger.kind=sometimes"],
     "trigger.kind = 'sometimes'"),
    (["run", "--transport", "memory", "--set", "trigger.kind=relative",
      "--set", "trigger.relative.sigma=0"], "trigger.relative.sigma = 0.0: entries must be in"),
    (["run", "--set", "trigger.kind_p=deadband", "--set", "trigger.deadband.delta_p=-1"],
     "trigger.deadband.delta_p = -1.0"),
    (["run", "--set", "trigger.sigma=0.5"], "trigger.sigma = 0.5: this setting has moved to "
                                            "trigger.relative.sigma"),
    (["compare", "--vary", "trigger.nope=1,2"], "trigger.nope"),
    (["compare", "--vary", "trigger.kind=paper,sometimes"], "'sometimes'"),
    (["compare", "--vary", "trigger.periodic.period_samples=a,b"],
     "trigger.periodic.period_samples = 'a': expected an integer"),
    (["compare", "--vary", "control.law=linear", "--set", "control.linear.k_p=fast"],
     "control.linear.k_p = 'fast': expected a number"),
    (["compare"], "compare needs at least one axis"),
    (["compare", "--vary", "scenario=missing.toml"], "missing.toml"),
    (["compare", "--scenario", f"{SCENARIOS}/paper.toml", "--vary",
      f"scenario={SCENARIOS}/paper.toml"], "both choose the scenario"),
    (["bounds", "--set", "trigger.dynamic.theta=-1"], "trigger.dynamic.theta = -1.0"),
])
def test_bad_input_is_refused_naming_it(tmp_path, args, named):
    extra = {"compare": ["--out", str(tmp_path)], "run": ["--quiet"], "bounds": ["--no-run"]}
    res = cli(*args, *extra[args[0]], check=False, timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    assert named in res.stderr and "Traceback" not in res.stderr, res.stderr
    assert not (tmp_path / "runs.csv").exists()               # nothing ran
