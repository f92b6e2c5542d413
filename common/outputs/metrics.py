"""The figures a batch study keeps of each run: a handful of numbers from its report and trace.

Every batch command (sweep, montecarlo) stores one row of these per run. NaN means "does not
apply" (no sample after 10 s, or a run that never converged), never "not measured".
"""

from __future__ import annotations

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


def study(rep: dict[str, Any], trace: dict[str, np.ndarray]) -> dict[str, Any]:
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
