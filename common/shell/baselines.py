"""`etc-cosim baselines`: the tuned baselines of a scenario, computed, written as scenario files.

- **Linear laws matched to the fixed-time laws' stiffness** over an operating error range (default
  1e-3 to 1e-2 rad, and rad/s for the velocity loop): per joint and loop, k of phi = -k e is the
  geometric mean of the fixed-time law's secant stiffness over the range
  (`etc_cosim.core.tuning.matched_gain`). Written as `linear-matched.toml`: the scenario with
  `control.law = "linear"` and these gains, every trigger as it was.
- **Periodic sampling at the scenario's message budget**: the scenario is run (memory transport)
  and N is the smallest period at which periodic sampling sends no more sample messages than that
  run did (`etc_cosim.core.tuning.periodic_at_budget`). Written as `periodic-budget.toml`.

Also `scenario.toml` (the scenario itself, resolved) and `baselines.json` (every number), so
that `etc-cosim compare --vary scenario=OUT/scenario.toml,OUT/linear-matched.toml,...` compares
them with it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from etc_cosim import config
from etc_cosim.config import ConfigError
from etc_cosim.core import tuning
from etc_cosim.core.plugins import NU, LawContext, P
from etc_cosim.registry import LAWS

RANGE = (1e-3, 1e-2)


def matched(sc: config.Scenario, lo: float, hi: float) -> dict[str, Any]:
    """The linear gains matched to the scenario's fixed-time laws over [lo, hi], per joint, with
    the secant stiffness at both ends of the range."""
    if sc.control.law != "fixed_time":
        raise ConfigError(f"control.law = {sc.control.law!r}: the linear baseline is matched "
                          "to the fixed-time laws (control.law = \"fixed_time\")")
    cls, n = LAWS.load("fixed_time"), sc.n_joints
    out: dict[str, Any] = {}
    for loop, key in ((P, "k_p"), (NU, "k_nu")):
        laws = [cls.build(sc.control.params, LawContext(j, loop, n)) for j in range(n)]
        out[key] = [tuning.matched_gain(law, lo, hi) for law in laws]
        out[f"{key}_secant_at_lo"] = [tuning.secant(law, lo) for law in laws]
        out[f"{key}_secant_at_hi"] = [tuning.secant(law, hi) for law in laws]
    return out


def _gain(values: list[float]) -> Any:
    v = [float(f"{x:.6g}") for x in values]
    return v[0] if len(set(v)) == 1 else v


HEADER = """\
# Written by `etc-cosim baselines` ({what}); every number computed, none typed in.
# {how}
"""


def run(scenario: str | None, base: list[str], out_dir: Path, lo: float = RANGE[0],
        hi: float = RANGE[1]) -> dict[str, Any]:
    """Compute both baselines of the scenario, write their scenario files; every number."""
    from etc_cosim.shell import wiring
    from etc_cosim.shell.reference import run_memory

    if not (0 < lo < hi < math.inf):
        raise ConfigError(f"--range {lo!r},{hi!r}: needs 0 < LOW < HIGH, both finite")
    sc = config.load(scenario, base)
    wiring.check(sc)
    gains = matched(sc, lo, hi)
    measured = run_memory(sc).report
    sent = measured["links"]["sample"]["sent_messages"]
    samples, n = sc.run.samples, sc.n_joints
    period = tuning.periodic_at_budget(samples, n, sent)
    k_p, k_nu = _gain(gains["k_p"]), _gain(gains["k_nu"])
    linear = config.load(scenario, [*base, 'control.law="linear"',
                                    f"control.linear.k_p={config.toml_value(k_p)}",
                                    f"control.linear.k_nu={config.toml_value(k_nu)}",
                                    'run.run_id="linear-matched"'])
    periodic = config.load(scenario, [*base, 'trigger.kind="periodic"', 'trigger.kind_p=""',
                                      'trigger.kind_nu=""',
                                      f"trigger.periodic.period_samples={period}",
                                      'run.run_id="periodic-budget"'])
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "scenario.toml").write_text(
        HEADER.format(what="the scenario the baselines are tuned on",
                      how="The scenario as given, resolved.") + config.dumps(sc))
    (out_dir / "linear-matched.toml").write_text(HEADER.format(
        what="linear laws matched to the fixed-time laws",
        how=f"k = geometric mean of the fixed-time law's secant stiffness over |e| in "
            f"[{lo:g}, {hi:g}]: k_p = {k_p}, k_nu = {k_nu}.") + config.dumps(linear))
    (out_dir / "periodic-budget.toml").write_text(HEADER.format(
        what="periodic sampling at the scenario's message budget",
        how=f"The scenario's run sent {sent} sample messages over {samples} samples and {n} "
            f"joints; N = {period} is the smallest with {n} ceil({samples} / N) <= {sent}.")
        + config.dumps(periodic))
    result = {"range": [lo, hi], **gains, "k_p_written": k_p, "k_nu_written": k_nu,
              "budget_sample_messages": sent, "samples": samples, "joints": n,
              "period_samples": period,
              "periodic_sample_messages": n * -(-samples // period)}
    (out_dir / "baselines.json").write_text(json.dumps(result, indent=1) + "\n")
    return result


def format_table(r: dict[str, Any], out_dir: Path) -> str:
    n = r["joints"]
    lo, hi = r["range"]
    lines = [f"linear laws matched to the fixed-time laws over |e| in [{lo:g}, {hi:g}] "
             "(geometric mean of the secant stiffness part(e) / e):",
             f"{'':26}" + "".join(f"{'joint ' + str(j + 1):>12}" for j in range(n))]
    for key, unit in (("k_p", "1/s"), ("k_nu", "1/s")):
        for what, name in ((f"{key}_secant_at_lo", f"secant at {lo:g}"),
                           (f"{key}_secant_at_hi", f"secant at {hi:g}"),
                           (key, "matched")):
            lines.append(f"{key + ' ' + name + ' [' + unit + ']':26}"
                         + "".join(f"{v:>12.5g}" for v in r[what]))
    lines += ["", f"periodic sampling at the scenario's budget: its run sent "
              f"{r['budget_sample_messages']} sample messages in {r['samples']} samples; "
              f"N = {r['period_samples']} sends {r['periodic_sample_messages']}", "",
              f"written: {out_dir / 'scenario.toml'}, {out_dir / 'linear-matched.toml'}, "
              f"{out_dir / 'periodic-budget.toml'}, {out_dir / 'baselines.json'}",
              "compare them: etc-cosim compare --vary scenario="
              + ",".join(str(out_dir / f) for f in ("scenario.toml", "linear-matched.toml",
                                                    "periodic-budget.toml"))]
    return "\n".join(lines)
