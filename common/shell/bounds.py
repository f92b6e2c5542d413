"""`etc-cosim bounds`: the paper's fixed-time settling bounds and inter-event bound for a scenario,
evaluated with its gains (`etc_cosim.core.bounds`), next to what its memory run measures.

A settling bound is for convergence to zero; a run settles to a level, so the measured time is
the first sample from which the error stays below a tolerance to the end (`TOLERANCES`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, cast

from etc_cosim.config import Scenario
from etc_cosim.core import bounds as eq
from etc_cosim.core.laws import LawGains
from etc_cosim.core.params import per_joint
from etc_cosim.outputs.metrics import convergence_time
from etc_cosim.shell import wiring

PRINTED_T_ES_S = 674.0        # the paper's Section 4: "T_es <= 674 s"
TOLERANCES = {"observer": (1e-6, "N m"), "position": (1e-3, "rad"), "velocity": (1e-3, "rad/s")}
MEASURED = {"observer": "|w - w_hat| < 1e-06 N m", "position": "|e_p| < 0.001 rad",
            "velocity": "|e_nu| < 0.001 rad/s", "both": "both loops"}


def evaluate(sc: Scenario, k_nu: float | None = None, run: bool = True) -> dict[str, Any]:
    """Every bound with its equation and the quantities it is made of; with `run`, the
    scenario's memory run measured next to it."""
    paper = paper_scheme(sc)
    c, t, n_j = paper.control.params, paper.trigger.params_of("p"), sc.n_joints
    gamma = paper.observer.params.gamma
    m, n = c.m, c.n
    k = {i: per_joint(getattr(c, f"k{i}"), n_j) for i in range(1, 9)}
    rho_p, rho_nu = per_joint(t.rho_p, n_j), per_joint(t.rho_nu, n_j)
    a1, b1 = eq.loop_coefficients(rho_p, k[1], k[2], m, n)
    a2, b2 = eq.loop_coefficients(rho_nu, k[5], k[6], m, n)
    a3, b3, t_s = eq.theorem2(a1, b1, a2, b2, m, n)
    factor = 2 * n / (n - m)
    # the other reading of min_d((1 - rho_d) k_d): the smallest rho with the smallest gain, an
    # optimistic one (the proof's minimum over the joints is taken at the largest rho)
    lo = [(min(r),) * n_j for r in (rho_p, rho_nu)]
    la1, lb1 = eq.loop_coefficients(lo[0], k[1], k[2], m, n)
    la2, lb2 = eq.loop_coefficients(lo[1], k[5], k[6], m, n)
    t_s_other = eq.theorem2(la1, lb1, la2, lb2, m, n)[2]
    c_e = eq.observer_time_coefficient(gamma)
    t_e = c_e / k_nu if k_nu else None
    out: dict[str, Any] = {
        "scenario": sc.run.run_id, "joints": n_j, "m": m, "n": n, "gamma": gamma,
        "applies": _applies(sc),
        "observer": {"equation": "(9), (21)", "bound_s": t_e, "coefficient": c_e,
                     "k_nu": k_nu},
        "position": {"equation": "(33), (11)", "alpha1": a1, "beta1": b1,
                     "bound_s": eq.loop_time(a1, b1, m, n)},
        "velocity": {"equation": "(44), (11)", "alpha2": a2, "beta2": b2,
                     "bound_s": eq.loop_time(a2, b2, m, n)},
        "total": {"equation": "(47)-(48)", "factor": factor, "alpha3": a3, "beta3": b3,
                  "T_s": t_s, "alpha_term_s": factor / a3, "beta_term_s": factor / b3,
                  "alpha_from": "alpha1" if a1 <= a2 else "alpha2",
                  "beta_from": "beta1" if b1 <= b2 else "beta2",
                  "T_s_smallest_rho": t_s_other,
                  # (48) without its factor 2n/(n-m), and the k_nu that then gives the printed T_es
                  "T_s_without_factor": t_s / factor,
                  "k_nu_for_printed": (c_e / (PRINTED_T_ES_S - t_s / factor)
                                       if t_s / factor < PRINTED_T_ES_S else None),
                  "T_es": None if t_e is None else t_e + t_s,
                  "printed_T_es_s": PRINTED_T_ES_S},
        "period_s": sc.run.period_s,
    }
    if run:
        out["measured"] = measure(sc)
    return out


def _applies(sc: Scenario) -> str:
    """Empty when the scenario runs the paper's laws, triggers and observer; else what differs."""
    diffs = []
    if sc.control.law != "fixed_time":
        diffs.append(f"control.law = {sc.control.law!r}")
    for loop in ("p", "nu"):
        if sc.trigger.kind_of(loop) != "paper":
            diffs.append(f"ETM-{loop} is {sc.trigger.kind_of(loop)!r}")
    if sc.observer.kind != "fixed_time":
        diffs.append(f"observer.kind = {sc.observer.kind!r}")
    if not sc.trigger.etc:
        diffs.append("ETC is off")
    if sc.sensor.active:        # the bounds assume exact readings and any torque
        diffs.append("the sensors are noisy or quantised")
    if sc.actuator.limited or sc.arm.urdf_limits:
        diffs.append("the actuators are limited")
    return "; ".join(diffs)


def measure(sc: Scenario) -> dict[str, Any]:
    """The scenario's memory run: settling times and the inter-event figures of (49)-(55)."""
    from etc_cosim.shell.reference import run_memory

    trace = run_memory(sc).trace
    errors = {"observer": trace["w"] - trace["w_hat"], "position": trace["e_p"],
              "velocity": trace["e_nu"]}
    settle = {name: convergence_time(trace["t"], err, TOLERANCES[name][0])
              for name, err in errors.items()}
    # T_s is of V3 = V1 + V2: both loops settled (NaN if either has not by the end)
    settle["both"] = max(settle["position"], settle["velocity"]) \
        if settle["position"] == settle["position"] and settle["velocity"] == settle["velocity"] \
        else math.nan
    laws = wiring.joint_laws(paper_scheme(sc))   # the fixed-time law's: LawGains
    events: dict[str, list[dict[str, float]]] = {}
    for name, err, gains in (("etm_p", "e_p", [cast(LawGains, law.p) for law in laws]),
                             ("etm_nu", "e_nu", [cast(LawGains, law.nu) for law in laws])):
        rows = []
        for j, g in enumerate(gains):
            fired = trace[name][:, j]
            psi1, psi2, bound = eq.inter_event_bound(g, trace[err][:, j], fired)
            idx = fired.nonzero()[0]
            gaps = (idx[1:] - idx[:-1]) * sc.run.period_s
            rows.append({"psi1": psi1, "psi2": psi2, "bound_s": bound,
                         "measured_min_s": float(gaps.min()) if gaps.size else math.nan})
        events[name] = rows
    return {"settle_s": settle, "tolerances": {k: v[0] for k, v in TOLERANCES.items()},
            "inter_event": events}


def paper_scheme(sc: Scenario) -> Scenario:
    """The scenario with the paper's laws, triggers and observer (their tables as given, or
    their defaults): the bounds are of k1..k8, rho and gamma whatever the scenario runs."""
    rep = dataclasses.replace
    return rep(sc, control=rep(sc.control, law="fixed_time"),
               trigger=rep(sc.trigger, kind="paper", kind_p="", kind_nu=""),
               observer=rep(sc.observer, kind="fixed_time"))


def _s(v: float | None) -> str:
    if v is None or v != v:
        return "-"
    return f"{v:.4g}"


def format_table(r: dict[str, Any]) -> str:
    meas = r.get("measured")
    settle = meas["settle_s"] if meas else {}
    tot = r["total"]
    lines = [f"the paper's guarantees for scenario {r['scenario']}: {r['joints']} joints, "
             f"m/n = {r['m']}/{r['n']}, gamma = {r['gamma']:g}"]
    if r["applies"]:
        lines.append(f"note: {r['applies']}; these are the bounds of the paper's laws and "
                     "triggers with this scenario's gains")
    lines += ["", f"{'settling (fixed-time) bound':38}{'eq.':>11}{'bound [s]':>11}"
                  f"{'measured [s]':>13}  measured: from then on to the end"]
    obs = r["observer"]
    rows = [("observer: w - w_hat -> 0", obs["equation"],
             _s(obs["bound_s"]) if obs["k_nu"] else f"{obs['coefficient']:g}/k_nu", "observer"),
            ("position loop: e_p -> 0", r["position"]["equation"],
             _s(r["position"]["bound_s"]), "position"),
            ("velocity loop: e_nu -> 0 (after T_e)", r["velocity"]["equation"],
             _s(r["velocity"]["bound_s"]), "velocity"),
            ("both loops: T_s", tot["equation"], _s(tot["T_s"]), "both"),
            ("total: T_es = T_e + T_s", "(48)",
             _s(tot["T_es"]) if tot["T_es"] is not None else f"> {tot['T_s']:.4g}", "both")]
    for name, eqn, bound, which in rows:
        got = "-"
        if meas:
            v = settle[which]
            got = _s(v) if v == v else "not in run"
        lines.append(f"{name:38}{eqn:>11}{bound:>11}{got:>13}  " + (MEASURED[which] if meas
                                                                    else ""))
    lines += ["", f"(47)-(48): T_s = {tot['factor']:g} (1/alpha3 + 1/beta3), alpha3 = "
                  f"{tot['alpha3']:.4g} (from {tot['alpha_from']}), beta3 = {tot['beta3']:.4g} "
                  f"(from {tot['beta_from']})",
              f"  {tot['factor']:g}/alpha3 = {tot['alpha_term_s']:.1f} s, "
              f"{tot['factor']:g}/beta3 = {tot['beta_term_s']:.1f} s; alpha1 = "
              f"{r['position']['alpha1']:.4g}, beta1 = {r['position']['beta1']:.4g}, alpha2 = "
              f"{r['velocity']['alpha2']:.4g}, beta2 = {r['velocity']['beta2']:.4g}",
              f"  min_d((1 - rho_d) k_d) read with the smallest rho instead (optimistic: the "
              f"proof's minimum is at the largest rho): T_s = {tot['T_s_smallest_rho']:.1f} s",
              f"  without the factor {tot['factor']:g} = 2n/(n-m): T_s = "
              f"{tot['T_s_without_factor']:.1f} s"
              + (f", and the printed T_es <= {tot['printed_T_es_s']:g} s follows with k_nu = "
                 f"{tot['k_nu_for_printed']:.3g}" if tot["k_nu_for_printed"] else
                 f", still above the printed T_es <= {tot['printed_T_es_s']:g} s")]
    if meas:
        n = r["joints"]
        lines += ["", f"{'inter-event time (49)-(55)':38}"
                      + "".join(f"{'joint ' + str(j + 1):>13}" for j in range(n))]
        for name, title in (("etm_p", "ETM-p"), ("etm_nu", "ETM-nu")):
            ev = meas["inter_event"][name]
            for key, label in (("psi1", "psi1 (51)"), ("psi2", "psi2 (52)"),
                               ("bound_s", "lower bound k0/(psi1 psi2) (55) [s]"),
                               ("measured_min_s", "measured minimum [s]")):
                lines.append(f"{title + ' ' + label:38}"
                             + "".join(f"{_s(e[key]):>13}" for e in ev))
        lines.append(f"(checked every h = {r['period_s']:g} s, an inter-event time is at least h; "
                     "ETM-nu's bound follows (49)-(55) with k5..k8 and e_nu)")
    return "\n".join(line.rstrip() for line in lines)
