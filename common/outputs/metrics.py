"""The figures a batch study keeps of each run: a handful of numbers from its report and trace.

Every batch command (sweep, montecarlo) stores one row of these per run. NaN means "does not
apply" (no sample after 10 s, or a run that never converged), never "not measured".
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

CONVERGED_RAD = 1e-3      # |e_p| below this on every joint, to the end, counts as converged
WORST_FROM_S = 10.0

FIGURES = {
    "final_abs_e_p": "final |e_p| [rad]",
    "worst_abs_e_p_after_10s": "worst |e_p| after 10 s [rad]",
    "messages_saved_pct": "gated messages saved [%]",
    "commands_lost": "commands lost (samples or commands dropped)",
    "convergence_time_s": f"convergence time to |e_p| < {CONVERGED_RAD:g} rad [s]",
    "max_abs_tau": "max |tau| [N m]",
}


def convergence_time(t: np.ndarray, e_p: np.ndarray, tol: float = CONVERGED_RAD) -> float:
    """The first sample time from which max_j |e_p,j| stays below `tol` to the end; NaN if the
    last sample is not below it."""
    worst = np.abs(e_p).max(axis=1)
    above = np.flatnonzero(worst >= tol)
    if not above.size:
        return float(t[0])
    if above[-1] == len(t) - 1:
        return float("nan")
    return float(t[above[-1] + 1])


def study(rep: Mapping[str, Any], trace: dict[str, np.ndarray]) -> dict[str, Any]:
    """The figures of one run (see FIGURES), plus whether it converged within the horizon."""
    t, e_p = trace["t"], np.abs(trace["e_p"])
    late = t >= WORST_FROM_S
    links = rep["links"]
    sent = links["sample"]["sent_messages"] + links["command"]["sent_messages"]
    base = links["sample"]["baseline_messages"] + links["command"]["baseline_messages"]
    conv = convergence_time(t, e_p)
    return {
        "final_abs_e_p": float(e_p[-1].max()),
        "worst_abs_e_p_after_10s": float(e_p[late].max()) if late.any() else float("nan"),
        "messages_saved_pct": 100.0 * (base - sent) / base,
        "commands_lost": links["sample"]["lost_messages"] + links["command"]["lost_messages"],
        "convergence_time_s": conv,
        "max_abs_tau": float(np.abs(trace["tau"]).max()),
        "converged": conv == conv,
    }


def distribution(values: list[float]) -> dict[str, float | int | None]:
    """Summary of one figure over runs: count, mean, std, min, percentiles, max (NaN ignored)."""
    a = np.asarray([v for v in values if v == v], dtype=float)
    if not a.size:
        return {"count": 0, "mean": None, "std": None, "min": None, "p5": None, "p50": None,
                "p95": None, "max": None}
    p5, p50, p95 = np.percentile(a, [5, 50, 95])
    return {"count": int(a.size), "mean": float(a.mean()), "std": float(a.std()),
            "min": float(a.min()), "p5": float(p5), "p50": float(p50), "p95": float(p95),
            "max": float(a.max())}


# --- compare: one row per variant --------------------------------------------------------------

GATED_LINKS = ("sample", "command")
SERIES = ("t", "tau", "e_p")      # what a compare run keeps of its trace, for the overlays


def compare_keys() -> tuple[str, ...]:
    """The columns of a compare row (a failed run has the same ones, NaN)."""
    link = ("messages", "bytes", "baseline_messages", "baseline_bytes", "saved_messages_pct",
            "saved_bytes_pct", "messages_per_joint")
    return (*(f"{lk}_{k}" for lk in GATED_LINKS for k in link),
            "gated_messages", "iae_e_p_total", "settle_s", "etm_p_events", "etm_nu_events",
            "iae_e_p", "ise_e_p", "final_abs_e_p", "worst_abs_e_p_after_settle", "max_abs_tau",
            "tv_tau", "min_iet_p_s", "median_iet_p_s", "min_iet_nu_s", "median_iet_nu_s",
            "convergence_time_s", "converged")


def inter_event_times(fired: np.ndarray, h: float) -> tuple[list[float], list[float]]:
    """Per joint, the minimum and the median time between successive events (NaN with fewer
    than two events)."""
    mins, medians = [], []
    for j in range(fired.shape[1]):
        gaps = np.diff(np.flatnonzero(fired[:, j])) * h
        mins.append(float(gaps.min()) if gaps.size else float("nan"))
        medians.append(float(np.median(gaps)) if gaps.size else float("nan"))
    return mins, medians


def compare(rep: Mapping[str, Any], trace: dict[str, np.ndarray],
            settle_s: float) -> dict[str, Any]:
    """The figures `etc-cosim compare` shows of one variant; per-joint figures are lists.

    IAE and ISE are h sum_k |e_p(t_k)| and h sum_k e_p(t_k)^2 over every sample (each sample's
    error held for one period); the total variation of tau is sum_k |tau(t_k+1) - tau(t_k)|;
    worst |e_p| is the largest from `settle_s` on (NaN if the run ends before)."""
    t, e_p, tau = trace["t"], trace["e_p"], trace["tau"]
    h = rep["scenario"]["period_s"]
    ae = np.abs(e_p)
    late = t >= settle_s
    row: dict[str, Any] = {}
    for lk in GATED_LINKS:
        link = rep["links"][lk]
        row.update({f"{lk}_messages": link["sent_messages"], f"{lk}_bytes": link["sent_bytes"],
                    f"{lk}_baseline_messages": link["baseline_messages"],
                    f"{lk}_baseline_bytes": link["baseline_bytes"],
                    f"{lk}_saved_messages_pct": link["saved_messages_pct"],
                    f"{lk}_saved_bytes_pct": link["saved_bytes_pct"],
                    f"{lk}_messages_per_joint": [p["sent_messages"] for p in link["per_joint"]]})
    iae = (ae.sum(axis=0) * h).tolist()
    min_p, med_p = inter_event_times(trace["etm_p"], h)
    min_nu, med_nu = inter_event_times(trace["etm_nu"], h)
    conv = convergence_time(t, e_p)
    sent = [row[f"{lk}_messages"] for lk in GATED_LINKS]
    row.update({
        "gated_messages": None if None in sent else sum(sent),
        "iae_e_p_total": float(sum(iae)),
        "settle_s": settle_s,
        "etm_p_events": trace["etm_p"].sum(axis=0).tolist(),
        "etm_nu_events": trace["etm_nu"].sum(axis=0).tolist(),
        "iae_e_p": iae,
        "ise_e_p": ((e_p ** 2).sum(axis=0) * h).tolist(),
        "final_abs_e_p": ae[-1].tolist(),
        "worst_abs_e_p_after_settle": (ae[late].max(axis=0).tolist() if late.any()
                                       else [float("nan")] * ae.shape[1]),
        "max_abs_tau": np.abs(tau).max(axis=0).tolist(),
        "tv_tau": np.abs(np.diff(tau, axis=0)).sum(axis=0).tolist(),
        "min_iet_p_s": min_p, "median_iet_p_s": med_p,
        "min_iet_nu_s": min_nu, "median_iet_nu_s": med_nu,
        "convergence_time_s": conv,
        "converged": conv == conv,
    })
    return {k: row[k] for k in compare_keys()}   # a failed run's row has the same columns


# --- capacity: one row per fleet run ------------------------------------------------------------

CAPACITY = {
    "worst_abs_e_p": "worst |e_p| after settling, over the arms [rad]",
    "utilisation_max": "busiest medium's utilisation",
    "p99_latency_ms": "p99 latency, worst arm and link [ms]",
}


def capacity_keys() -> tuple[str, ...]:
    """The columns of a capacity row (a failed run has the same ones, NaN)."""
    return ("arms_run", *CAPACITY, "worst_arm", "p99_sample_ms", "p99_command_ms",
            "overflow", "overflow_total", "superseded", "loss", "in_flight_at_end",
            "stopped_arms",
            "gated_messages_per_arm_s", "sample_messages_per_joint")


def capacity(reports: list[Mapping[str, Any]], traces: list[dict[str, np.ndarray]],
             settle_s: float) -> dict[str, Any]:
    """The figures of one fleet run (`etc-cosim capacity`): the worst arm's |e_p| from
    `settle_s` on, the largest p99 latency of any arm and link and the overflows (both count
    from network.measure_from_s on; `overflow_total` from the start), the busiest medium's
    utilisation, and the other drops by reason over the whole run."""
    worst, worst_arm = -1.0, -1
    for a, tr in enumerate(traces):
        late = tr["t"] >= settle_s
        w = float(np.abs(tr["e_p"][late]).max()) if late.any() else float("nan")
        if not w <= worst:       # NaN wins: a run too short to judge is not good
            worst, worst_arm = w, a
    net = reports[0].get("network") or {}
    counts = net.get("counts", {})

    def p99(link: str) -> float:
        vals = [(r.get("network") or {}).get("links", {}).get(link, {})
                .get("latency_us", {}).get("p99") for r in reports]
        known = [v for v in vals if v is not None]
        return max(known) / 1e3 if known else 0.0

    duration = reports[0]["samples"][0] * reports[0]["scenario"]["period_s"]
    sent = sum(r["links"]["sample"]["sent_messages"] + r["links"]["command"]["sent_messages"]
               for r in reports)
    n = len(reports[0]["samples"])
    return {"arms_run": len(reports), "worst_abs_e_p": worst,
            "utilisation_max": float(net.get("utilisation_max", 0.0)),
            "p99_latency_ms": max(p99("sample"), p99("command")),
            "worst_arm": worst_arm, "p99_sample_ms": p99("sample"),
            "p99_command_ms": p99("command"),
            "overflow": int(net.get("dropped_after", {}).get("overflow", 0)),
            "overflow_total": int(counts.get("overflow", 0)),
            "superseded": int(counts.get("superseded", 0)),
            "loss": int(counts.get("loss", 0)),
            "in_flight_at_end": int(net.get("in_flight_at_end", 0)),
            "stopped_arms": sum(1 for r in reports if r.get("stopped")),
            "gated_messages_per_arm_s": sent / len(reports) / duration if duration else 0.0,
            "sample_messages_per_joint": sum(r["links"]["sample"]["sent_messages"]
                                             for r in reports) / (len(reports) * n)}
