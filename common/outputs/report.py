"""The end-of-run report: figures from the plant's trace and every node's ledger.

The periodic baseline is one message per joint per sample on each gated link (one per sample on
the plant-side bus), each the size of the mean payload actually sent on that link.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from etc_cosim.config import Scenario
from etc_cosim.protocol import GATED, LINKS

SETTLE_TOL_RAD = 1e-3
CHECK_TIMES_S = (1.0, 5.0, 10.0)
OBSERVER_FROM_S = 5.0


def build(sc: Scenario, trace: dict[str, np.ndarray], ledgers: dict[str, dict[str, Any]],
          wall_time_s: float, transport: str, extra: dict[str, Any] | None = None
          ) -> dict[str, Any]:
    n, samples = sc.arm.n_joints, len(trace["t"])
    t, e_p = trace["t"], np.abs(trace["e_p"])
    h = sc.run.period_s
    triggers = {}
    for name, fired in (("etm_p", trace["etm_p"]), ("etm_nu", trace["etm_nu"]),
                        ("any", trace["etm_p"] | trace["etm_nu"])):
        events = fired.sum(axis=0).tolist()
        triggers[name] = {"events": events,
                          "saved_pct": [_pct(samples - e, samples) for e in events]}
    at = {f"{ts:g}": e_p[round(ts / h)].tolist() for ts in CHECK_TIMES_S if round(ts / h) < samples}
    settle = []
    for j in range(n):
        over = np.flatnonzero(e_p[:, j] > SETTLE_TOL_RAD)
        settle.append(float(t[over[-1]]) if over.size else None)
    late = t >= OBSERVER_FROM_S
    w_err = np.abs(trace["w"] - trace["w_hat"])
    return {
        **(extra or {}),
        "scenario": {"run_id": sc.run.run_id, "duration_s": sc.run.duration_s,
                     "period_s": h, "etc": sc.trigger.etc, "transport": transport},
        "samples": [samples] * n,
        "triggers": triggers,
        "links": _links(ledgers, n, samples),
        "rejections": _rejections(ledgers),
        "tracking": {
            "abs_e_p_at": at,
            "abs_e_p_final": e_p[-1].tolist(),
            "final_time_s": float(t[-1]),
            "settle_tol_rad": SETTLE_TOL_RAD,
            "settle_time_s": settle,
        },
        "observer": {"max_abs_error_after_5s": (w_err[late].max(axis=0).tolist()
                                                if late.any() else [None] * n)},
        "torque": {"max_abs": np.abs(trace["tau"]).max(axis=0).tolist()},
        "wall_time_s": wall_time_s,
    }


def _pct(part: float, whole: float) -> float:
    return 100.0 * part / whole if whole else 0.0


def _links(ledgers: dict[str, dict[str, Any]], n: int, samples: int) -> dict[str, Any]:
    def rows(kind: str, link: str) -> list[list]:
        return [r for led in ledgers.values() for r in led[kind] if r[0] == link]

    out = {}
    for link in LINKS:
        sent, recv = rows("sent", link), rows("received", link)
        joints = range(n) if link in GATED else [None]
        per = []
        for j in joints:
            m = sum(r[2] for r in sent if r[1] == j)
            b = sum(r[3] for r in sent if r[1] == j)
            per.append({"joint": j, "sent_messages": m, "sent_bytes": b,
                        "received_messages": sum(r[2] for r in recv if r[1] == j),
                        "baseline_messages": samples,
                        "baseline_bytes": round(samples * b / m) if m else 0})
        m, b = sum(p["sent_messages"] for p in per), sum(p["sent_bytes"] for p in per)
        base_m = sum(p["baseline_messages"] for p in per)
        base_b = sum(p["baseline_bytes"] for p in per)
        rejected: dict[str, int] = {}
        for led in ledgers.values():
            for lk, _, reason, c in led["rejected"]:
                if lk == link:
                    rejected[reason] = rejected.get(reason, 0) + c
        lost = [sum(r[2] for led in ledgers.values() for r in led["lost"]
                    if r[0] == link and r[1] == p["joint"]) for p in per]
        dups = [sum(r[2] for led in ledgers.values() for r in led["duplicated"]
                    if r[0] == link and r[1] == p["joint"]) for p in per]
        for p, lo, du in zip(per, lost, dups, strict=True):
            p["lost_messages"], p["duplicated_messages"] = lo, du
        out[link] = {
            "sent_messages": m, "sent_bytes": b,
            "received_messages": sum(p["received_messages"] for p in per),
            "received_bytes": sum(r[3] for r in recv),
            "baseline_messages": base_m, "baseline_bytes": base_b,
            "saved_messages_pct": _pct(base_m - m, base_m),
            "saved_bytes_pct": _pct(base_b - b, base_b),
            "lost_messages": sum(lost),
            "duplicated_messages": sum(dups),
            "rejected": rejected,
            "per_joint": per if link in GATED else [],
        }
    return out


def _rejections(ledgers: dict[str, dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Every refused payload, by receiving node, key and reason (sync channel and unknown keys
    too): "link/reason", or "link/joint/reason" on the per-joint keys (0-based, as in the key)."""
    out: dict[str, dict[str, int]] = {}
    for node, led in ledgers.items():
        for link, joint, reason, c in led["rejected"]:
            key = f"{link}/{reason}" if joint is None else f"{link}/{joint}/{reason}"
            out.setdefault(node, {})[key] = out.get(node, {}).get(key, 0) + c
    return out


def format_table(r: dict[str, Any]) -> str:
    """The report as a terminal table."""
    n = len(r["samples"])
    sc = r["scenario"]
    lines = [f"run {sc['run_id']}: {r['samples'][0]} samples of {sc['period_s'] * 1e3:g} ms, "
             f"ETC {'on' if sc['etc'] else 'off'}, transport {sc['transport']}, "
             f"wall time {r['wall_time_s']:.2f} s", ""]
    head = f"{'':34}" + "".join(f"{'joint ' + str(j + 1):>14}" for j in range(n))
    lines.append(head)

    def row(label: str, values: list, fmt: str) -> None:
        cells = "".join(f"{'-' if v is None else format(v, fmt):>14}" for v in values)
        lines.append(f"{label:34}{cells}")

    tr = r["triggers"]
    row("ETM-p events", tr["etm_p"]["events"], "d")
    row("ETM-p saved [%]", tr["etm_p"]["saved_pct"], ".2f")
    row("ETM-nu events", tr["etm_nu"]["events"], "d")
    row("ETM-nu saved [%]", tr["etm_nu"]["saved_pct"], ".2f")
    row("samples sent (either trigger)", tr["any"]["events"], "d")
    tk = r["tracking"]
    for ts, values in tk["abs_e_p_at"].items():
        row(f"|e_p| at {ts} s [rad]", values, ".3e")
    row(f"|e_p| at end ({tk['final_time_s']:g} s) [rad]", tk["abs_e_p_final"], ".3e")
    row(f"last |e_p| > {tk['settle_tol_rad']:g} rad [s]", tk["settle_time_s"], ".3f")
    row("max |tau| [N m]", r["torque"]["max_abs"], ".3f")
    row(f"max |w - w_hat| after {OBSERVER_FROM_S:g} s [N m]",
        r["observer"]["max_abs_error_after_5s"], ".3e")
    lines += ["", f"{'link':13}{'sent msgs':>10}{'baseline':>10}{'saved':>9}"
                  f"{'sent bytes':>12}{'baseline':>11}{'saved':>9}{'lost':>7}{'dup':>6}"
                  f"{'rejected':>9}"]
    for name, lk in r["links"].items():
        lines.append(f"{name:13}{lk['sent_messages']:>10d}{lk['baseline_messages']:>10d}"
                     f"{lk['saved_messages_pct']:>8.2f}%{lk['sent_bytes']:>12d}"
                     f"{lk['baseline_bytes']:>11d}{lk['saved_bytes_pct']:>8.2f}%"
                     f"{lk['lost_messages']:>7d}{lk['duplicated_messages']:>6d}"
                     f"{sum(lk['rejected'].values()):>9d}")
    pc = r.get("plant")
    if pc and (pc["late_commands"] or pc["reordered_commands"] or pc["commands_in_flight_at_end"]):
        lines.append(f"commands: {pc['late_commands']} applied after their own sample, "
                     f"{pc['reordered_commands']} overtaken (not applied), "
                     f"{pc['commands_in_flight_at_end']} still in flight at the end")
    rt = r.get("realtime")
    if rt:
        lines += ["", f"realtime: {rt['deadline_misses']} deadline misses in {rt['samples']} "
                      f"samples ({rt['deadline_miss_pct']:.3f} %); servo at t_k + "
                      f"{rt['apply_at']:g} h at the latest: {rt['late_estimates']} late "
                      f"estimates, {rt['late_commands']} commands applied a sample late"]
        for j, p in enumerate(rt["command_rtt_us"]):
            if p["count"]:
                lines.append(f"  joint {j + 1} sample->command round trip [us]: p50 "
                             f"{p['p50']:.0f}, p99 {p['p99']:.0f}, max {p['max']:.0f} "
                             f"({p['count']} samples)")
    faults = r.get("faults", {}).get("events")
    if faults:
        lines.append(f"faults (safe policy while the controller is away: "
                     f"{r['faults']['on_controller_loss']}):")
        lines += [f"  the {f['node']} {f['event']} at sample {f['sample']}" for f in faults]
        lines.append(f"  {pc['outage_samples']} samples without a controller, "
                     f"{pc['estimates_missing']} without an estimate" if pc else "")
    if r.get("missing_counters"):
        lines.append(f"counters missing from: {', '.join(r['missing_counters'])}")
    return "\n".join(lines)
