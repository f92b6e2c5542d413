"""The end-of-run report: figures from the plant's trace and every node's ledger.

The periodic baseline is one message per joint per sample measured on each gated link (one per
sample on the plant-side bus), each the size of the mean payload actually sent on that link. A
figure the report could not measure (a node's counters were not gathered) is None in the JSON
and "-" in the table, with the reason; a saving is never negative.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NotRequired, TypedDict, cast

import numpy as np

from etc_cosim.config import Scenario
from etc_cosim.protocol import ENDS, GATED, LINKS, NETWORK

SETTLE_TOL_RAD = 1e-3
CHECK_TIMES_S = (1.0, 5.0, 10.0)
OBSERVER_FROM_S = 5.0


class Report(TypedDict):
    """The end-of-run report, as `etc-cosim run --json` writes it (per-joint lists are indexed by
    joint; a figure that was not measured is None)."""

    scenario: dict[str, Any]          # run id, duration, period, ETC, transport, scheme
    samples: list[int]                # per joint
    triggers: dict[str, Any]          # etm_p, etm_nu, any: events and saved_pct per joint
    links: dict[str, Any]             # per link: sent, received, baseline, saved, lost, ...
    rejections: dict[str, dict[str, int]]   # per receiving node: "link/reason" -> count
    tracking: dict[str, Any]          # |e_p| at check times, at the end, settle times
    observer: dict[str, Any]          # max |w - w_hat| after 5 s, per joint
    torque: dict[str, Any]            # max |tau| per joint; with limits, samples at them
    wall_time_s: float
    plant: NotRequired[dict[str, Any]]      # the plant's own counters
    arm: NotRequired[dict[str, Any]]        # model, origin, controlled joints, tool frame
    limits: NotRequired[dict[str, Any]]     # the actuators' and joints' limits, when any
    sensor: NotRequired[dict[str, Any]]     # the sensors' quantisation and noise, when any
    plugins: NotRequired[list[dict[str, str]]]   # the third-party plugins it ran
    faults: NotRequired[dict[str, Any]]
    stopped: NotRequired[str]               # why the run ended early (it diverged)
    realtime: NotRequired[dict[str, Any]]
    missing_counters: NotRequired[list[str]]
    network: NotRequired[dict[str, Any]]    # a networked run: latency, drops, utilisation
    fleet: NotRequired[dict[str, Any]]      # which arm of how many


def build(sc: Scenario, trace: dict[str, np.ndarray], ledgers: dict[str, dict[str, Any]],
          wall_time_s: float, transport: str, extra: dict[str, Any] | None = None
          ) -> Report:
    n, samples = sc.n_joints, len(trace["t"])
    if not samples:   # stopped before its first sample was complete: nothing was measured
        trace = {k: v if k == "t" else v.reshape(0, n) for k, v in trace.items()}
    t, e_p = trace["t"], np.abs(trace["e_p"])
    h = sc.run.period_s
    triggers = {}
    for name, fired in (("etm_p", trace["etm_p"]), ("etm_nu", trace["etm_nu"]),
                        ("any", trace["etm_p"] | trace["etm_nu"])):
        events = fired.sum(axis=0).tolist()
        triggers[name] = {"events": events,
                          "saved_pct": [_pct(samples - e, samples) if samples else None
                                        for e in events]}
    at = {f"{ts:g}": e_p[round(ts / h)].tolist() for ts in CHECK_TIMES_S if round(ts / h) < samples}
    settle = []
    for j in range(n):
        over = np.flatnonzero(e_p[:, j] > SETTLE_TOL_RAD)
        settle.append(float(t[over[-1]]) if over.size else None)
    late = t >= OBSERVER_FROM_S
    w_err = np.abs(trace["w"] - trace["w_hat"])
    return cast(Report, {
        **(extra or {}),
        "scenario": {"run_id": sc.run.run_id, "duration_s": sc.run.duration_s,
                     "period_s": h, "etc": sc.trigger.etc, "transport": transport,
                     "triggers": [sc.trigger.kind_of("p"), sc.trigger.kind_of("nu")],
                     "law": sc.control.law, "observer": sc.observer.kind != "none"},
        "samples": [samples] * n,
        "triggers": triggers,
        "links": _links(ledgers, n, (extra or {}).get("plant", {}).get("samples_measured",
                                                                     samples)),
        "rejections": _rejections(ledgers),
        "tracking": {
            "abs_e_p_at": at,
            "abs_e_p_final": e_p[-1].tolist() if samples else [None] * n,
            "final_time_s": float(t[-1]) if samples else None,
            "settle_tol_rad": SETTLE_TOL_RAD,
            "settle_time_s": settle,
        },
        "observer": {"max_abs_error_after_5s": (w_err[late].max(axis=0).tolist()
                                                if late.any() else [None] * n)},
        "torque": {"max_abs": (np.abs(trace["tau"]).max(axis=0).tolist() if samples
                               else [None] * n), **_saturation(extra or {})},
        "wall_time_s": wall_time_s,
    })


def _saturation(extra: dict[str, Any]) -> dict[str, Any]:
    """With torque limits: each joint's limits, the samples the actuator clipped to them and
    the largest torque asked for (the plant's counters)."""
    lim, pc = extra.get("limits", {}), extra.get("plant")
    if "tau_max" not in lim:
        return {}

    def counted(key: str) -> Any:
        return None if pc is None else pc.get(key)

    return {"limit": lim["tau_max"], "rate_limit": lim["tau_rate_max"],
            "saturated_samples": counted("tau_saturated_samples"),
            "rate_limited_samples": counted("tau_rate_limited_samples"),
            "max_abs_commanded": counted("tau_commanded_max_abs")}


def _pct(part: float, whole: float) -> float:
    return 100.0 * part / whole if whole else 0.0


def _saved(base: int | None, sent: int | None) -> float | None:
    """Percent of the baseline not sent; never below 0 (what goes beyond is counted apart)."""
    if base is None or sent is None or not base:
        return None
    return _pct(max(0, base - sent), base)


def _links(ledgers: dict[str, dict[str, Any]], n: int, samples: int) -> dict[str, Any]:
    """Per link (and joint, on the gated links): what its sender sent and its receiver received,
    lost, saw duplicated and refused, against the periodic baseline of `samples` samples. A
    figure whose node's counters could not be gathered is None, with the reason."""
    def rows(kind: str, link: str, node: str) -> list[list]:
        return [r for r in ledgers[node][kind] if r[0] == link]

    def total(values: list[int | None]) -> int | None:
        return None if any(v is None for v in values) else sum(v for v in values if v is not None)

    out = {}
    for link in LINKS:
        sender, receiver = ENDS[link]
        known_s, known_r = sender in ledgers, receiver in ledgers
        sent = rows("sent", link, sender) if known_s else []
        recv = rows("received", link, receiver) if known_r else []
        per = []
        for j in (range(n) if link in GATED else [None]):
            m = sum(r[2] for r in sent if r[1] == j) if known_s else None
            b = sum(r[3] for r in sent if r[1] == j) if known_s else None
            per.append({
                "joint": j, "sent_messages": m, "sent_bytes": b,
                "received_messages": sum(r[2] for r in recv if r[1] == j) if known_r else None,
                "baseline_messages": samples,
                "baseline_bytes": round(samples * b / m) if m and b is not None else None,
                "beyond_baseline_messages": max(0, m - samples) if m is not None else None,
                "lost_messages": (sum(r[2] for r in rows("lost", link, receiver) if r[1] == j)
                                  + _net_dropped(ledgers, link, j) if known_r else None),
                "duplicated_messages": (sum(r[2] for r in rows("duplicated", link, receiver)
                                            if r[1] == j) if known_r else None),
            })
        rejected: dict[str, int] = {}
        for led in ledgers.values():
            for lk, _, reason, c in led["rejected"]:
                if lk == link:
                    rejected[reason] = rejected.get(reason, 0) + c
        m, b = total([p["sent_messages"] for p in per]), total([p["sent_bytes"] for p in per])
        base_m = samples * len(per)
        base_b = total([p["baseline_bytes"] for p in per])
        unknown = [f"the {node}'s counters could not be gathered"
                   for node, known in ((sender, known_s), (receiver, known_r)) if not known]
        out[link] = {
            "sent_messages": m, "sent_bytes": b,
            "received_messages": total([p["received_messages"] for p in per]),
            "received_bytes": sum(r[3] for r in recv) if known_r else None,
            "baseline_messages": base_m, "baseline_bytes": base_b,
            "saved_messages_pct": _saved(base_m, m),
            "saved_bytes_pct": _saved(base_b, b),
            "beyond_baseline_messages": total([p["beyond_baseline_messages"] for p in per]),
            "resent_messages": (sum(r[2] for r in rows("resent", link, sender))
                                if known_s else None),
            "deduplicated_messages": (sum(r[2] for r in rows("deduplicated", link, receiver))
                                      if known_r else None),
            "lost_messages": total([p["lost_messages"] for p in per]),
            "duplicated_messages": total([p["duplicated_messages"] for p in per]),
            "rejected": rejected if known_r else None,
            "per_joint": per if link in GATED else [],
            "unknown": "; ".join(unknown) or None,
        }
        if NETWORK in ledgers:   # a network component ran: its drops, by reason
            dropped: dict[str, int] = {}
            for lk, _j, reason, c in ledgers[NETWORK]["dropped"]:
                if lk == link:
                    dropped[reason] = dropped.get(reason, 0) + c
            out[link]["dropped"] = dropped
    return out


def _net_dropped(ledgers: dict[str, dict[str, Any]], link: str, joint: int | None) -> int:
    """Messages of this link and joint the network component dropped (0 without one)."""
    led = ledgers.get(NETWORK)
    return sum(r[3] for r in led["dropped"] if r[0] == link and r[1] == joint) if led else 0


def _rejections(ledgers: dict[str, dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Every refused payload, by receiving node, key and reason (sync channel and unknown keys
    too): "link/reason", or "link/joint/reason" on the per-joint keys (0-based, as in the key)."""
    out: dict[str, dict[str, int]] = {}
    for node, led in ledgers.items():
        for link, joint, reason, c in led["rejected"]:
            key = f"{link}/{reason}" if joint is None else f"{link}/{joint}/{reason}"
            out.setdefault(node, {})[key] = out.get(node, {}).get(key, 0) + c
    return out


def _num(v: float | None, fmt: str, width: int) -> str:
    """A cell of the table: "-" for what was not measured; fmt ending in % appends one."""
    text = "-" if v is None else format(v, fmt.rstrip("%")) + "%" * fmt.endswith("%")
    return f"{text:>{width}}"


def network_lines(net: Mapping[str, Any]) -> list[str]:
    """A networked run's figures for one arm: per link the latency and the drops; the
    network's busiest medium."""
    use = (f"busiest medium {net['busiest']} {100 * net['utilisation_max']:.1f} % busy"
           if net.get("busiest") else "no medium busy (ideal)")
    lines = [f"network {net['model']} ({net['arms']} arm{'s' if net['arms'] != 1 else ''}): "
             f"{use}, {net['in_flight_at_end']} messages in flight at the end",
             f"{'link':13}{'delivered':>10}{'p50 [us]':>11}{'p99 [us]':>11}{'max [us]':>11}"
             f"{'queueing p99':>14}  dropped"]
    for name, lk in net["links"].items():
        lat, q = lk["latency_us"], lk["queueing_us"]
        drops = ", ".join(f"{reason} {c}" for reason, c in sorted(lk["dropped"].items()))
        lines.append(f"{name:13}{lk['delivered']:>10d}{_num(lat['p50'], '.1f', 11)}"
                     f"{_num(lat['p99'], '.1f', 11)}{_num(lat['max'], '.1f', 11)}"
                     f"{_num(q['p99'], '.1f', 14)}  {drops or '-'}")
    return lines


def format_fleet(reports: Sequence[Mapping[str, Any]]) -> str:
    """A fleet's reports as one table: a row per arm, the network's figures on top."""
    r0 = reports[0]
    net = r0["network"]
    sc = r0["scenario"]
    lines = [f"fleet of {len(reports)} arms, run {sc['run_id']}: {r0['samples'][0]} samples of "
             f"{sc['period_s'] * 1e3:g} ms, ETC {'on' if sc['etc'] else 'off'}, transport "
             f"{sc['transport']}, network {net['model']}"
             + (f", busiest medium {net['busiest']} {100 * net['utilisation_max']:.1f} % busy"
                if net.get("busiest") else ""),
             "",
             f"{'arm':>4}{'samples':>9}{'commands':>9}{'dropped':>9}{'sample p99':>12}"
             f"{'command p99':>13}{'max |e_p| at end':>18}   drop reasons"]
    for a, r in enumerate(reports):
        links, nl = r["links"], r["network"]["links"]
        drops: dict[str, int] = {}
        for lk in nl.values():
            for reason, c in lk["dropped"].items():
                drops[reason] = drops.get(reason, 0) + c

        def p99(link: str, nl: Mapping[str, Any] = nl) -> float | None:
            return nl[link]["latency_us"]["p99"] if link in nl else None

        lines.append(f"{a:>4}{_num(links['sample']['sent_messages'], 'd', 9)}"
                     f"{_num(links['command']['sent_messages'], 'd', 9)}"
                     f"{sum(drops.values()):>9d}{_num(p99('sample'), '.1f', 12)}"
                     f"{_num(p99('command'), '.1f', 13)}"
                     f"{max(r['tracking']['abs_e_p_final']):>18.3e}   "
                     + (", ".join(f"{k} {v}" for k, v in sorted(drops.items())) or "-"))
    lines.append("latencies in us; one report per arm with --json")
    return "\n".join(lines)


def format_table(r: Mapping[str, Any]) -> str:
    """The report as a terminal table."""
    n = len(r["samples"])
    sc = r["scenario"]
    variant = [f"ETM-p {sc['triggers'][0]}, ETM-nu {sc['triggers'][1]}"
               if sc.get("triggers", ["paper"] * 2) != ["paper"] * 2 else "",
               f"{sc['law']} laws" if sc.get("law", "fixed_time") != "fixed_time" else "",
               "observer off" if not sc.get("observer", True) else ""]
    lines = [f"run {sc['run_id']}: {r['samples'][0]} samples of {sc['period_s'] * 1e3:g} ms, "
             f"ETC {'on' if sc['etc'] else 'off'}, transport {sc['transport']}, "
             f"wall time {r['wall_time_s']:.2f} s"]
    if any(variant):     # the paper's scheme says nothing more
        lines.append("not the paper's scheme: " + ", ".join(v for v in variant if v))
    arm = r.get("arm")
    if arm:
        origin = arm["robot"] or arm["urdf"] or ("closed form" if arm["model"] == "two_link"
                                                 else "planar chain")
        lines.append(f"arm {arm['model']} ({origin}), tool frame {arm['tool_frame']}, "
                     f"controlled joints: "
                     + ", ".join(f"{j + 1} {name}" for j, name in enumerate(arm["joints"]))
                     + (f"; locked: {', '.join(arm['locked'])}" if arm.get("locked") else ""))
    lims, sensor = r.get("limits", {}), r.get("sensor")
    if lims.get("source") == "urdf":
        lines.append("the URDF's limits: effort at the servo, joint range and speed as safety "
                     "bounds")
    if lims.get("resync_ramp_s"):
        lines.append(f"a returning controller's velocity jump ramped over "
                     f"{lims['resync_ramp_s']:g} s")
    if sensor:
        lines.append("sensors (per joint, 0: exact): " + ", ".join(
            f"{k} {v}" for k, v in sensor.items()) + "; |e_p| below is the true error")
    lines.append("")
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
    end = "-" if tk["final_time_s"] is None else f"{tk['final_time_s']:g} s"
    row(f"|e_p| at end ({end}) [rad]", tk["abs_e_p_final"], ".3e")
    row(f"last |e_p| > {tk['settle_tol_rad']:g} rad [s]", tk["settle_time_s"], ".3f")
    row("max |tau| [N m]", r["torque"]["max_abs"], ".3f")
    tq = r["torque"]
    if "limit" in tq:
        n_ = len(tq["limit"])
        row("tau limit [N m]", tq["limit"], ".3f")
        rated = any(v is not None for v in tq["rate_limit"])
        if rated:
            row("tau rate limit [N m/s]", tq["rate_limit"], ".1f")
        row("max |tau| asked for [N m]", tq["max_abs_commanded"] or [None] * n_, ".3f")
        row("samples at the tau limit", tq["saturated_samples"] or [None] * n_, "d")
        if rated:
            row("samples at the rate limit", tq["rate_limited_samples"] or [None] * n_, "d")
    row(f"max |w - w_hat| after {OBSERVER_FROM_S:g} s [N m]",
        r["observer"]["max_abs_error_after_5s"], ".3e")
    lines += ["", f"{'link':13}{'sent msgs':>10}{'baseline':>10}{'saved':>9}"
                  f"{'sent bytes':>12}{'baseline':>11}{'saved':>9}{'lost':>7}{'dup':>6}"
                  f"{'rejected':>9}"]
    for name, lk in r["links"].items():
        rej = lk["rejected"]
        lines.append(f"{name:13}{_num(lk['sent_messages'], 'd', 10)}"
                     f"{lk['baseline_messages']:>10d}{_num(lk['saved_messages_pct'], '.2f%', 9)}"
                     f"{_num(lk['sent_bytes'], 'd', 12)}{_num(lk['baseline_bytes'], 'd', 11)}"
                     f"{_num(lk['saved_bytes_pct'], '.2f%', 9)}"
                     f"{_num(lk['lost_messages'], 'd', 7)}{_num(lk['duplicated_messages'], 'd', 6)}"
                     f"{_num(None if rej is None else sum(rej.values()), 'd', 9)}")
    unknown = sorted({lk["unknown"] for lk in r["links"].values() if lk["unknown"]})
    if unknown:
        lines.append("-: not measured (" + "; ".join(unknown) + ")")
    again = {name: (lk["resent_messages"], lk["deduplicated_messages"])
             for name, lk in r["links"].items()
             if lk["resent_messages"] or lk["deduplicated_messages"]}
    if again:
        lines.append("sent again (at least once, same sequence numbers), and repeats dropped by "
                     "the receiver: " + ", ".join(f"{name} {_num(s, 'd', 0)} / {_num(d, 'd', 0)}"
                                                  for name, (s, d) in again.items()))
    beyond = {name: lk["beyond_baseline_messages"] for name, lk in r["links"].items()
              if lk["beyond_baseline_messages"]}
    if beyond:
        lines.append("sent beyond the periodic baseline: "
                     + ", ".join(f"{name} {m}" for name, m in beyond.items()))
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
        if (proc := r.get("realtime_process")) is not None:
            prio = f" priority {proc['priority']}" if proc["priority"] else ""
            lines.append(f"  plant process: {proc['policy']}{prio}, "
                         f"memory {'locked' if proc['memory_locked'] else 'not locked'}, "
                         f"collector off during the run ({proc['gc_collected_after_run']} "
                         "objects collected after it)")
    if r.get("network"):
        lines += ["", *network_lines(r["network"])]
    faults = r.get("faults", {}).get("events")
    if faults:
        lines.append(f"faults (safe policy while the controller is away: "
                     f"{r['faults']['on_controller_loss']}):")
        lines += [f"  the {f['node']} {f['event']} at sample {f['sample']}" for f in faults]
        lines.append(f"  {pc['outage_samples']} samples without a controller, "
                     f"{pc['estimates_missing']} without an estimate" if pc else "")
    if r.get("stopped"):
        lines.append(f"stopped early: {r['stopped']}")
    if r.get("missing_counters"):
        lines.append(f"counters missing from: {', '.join(r['missing_counters'])}")
    return "\n".join(lines)
