"""`etc-cosim front`: every trigger kind swept over its own parameters, and the fronts they make.

Each kind runs over the product of its front axes (`etc_cosim.core.plugins.FrontAxis`: the ones
its class declares in `front`, or those given with `--axis KIND.AXIS=...`), both loops of every
joint on that kind, everything else as the scenario says. The runs go through the batch executor
like `compare`'s (stored in OUT/runs.csv as each completes; the same command again computes only
what is missing, and a changed axis only its new values). Per kind: the Pareto-optimal points of
gated messages against IAE, against max |tau| and against the total variation of tau; the fewest
messages each kind needs to reach given IAE levels (measured points only); and the reference kind
(the paper's trigger) against each other kind at equal messages and at equal IAE, reading the
other kind's IAE front in log space (`etc_cosim.outputs.fronts`). Outputs: tables (printed),
front.csv, levels.csv, versus.csv, front.json, front.png and front-torque.png.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import re
import typing
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from etc_cosim import config
from etc_cosim.config import ConfigError
from etc_cosim.core.plugins import FrontAxis
from etc_cosim.outputs import fronts
from etc_cosim.outputs.store import Store
from etc_cosim.registry import TRIGGERS, PluginError
from etc_cosim.shell import executor
from etc_cosim.shell.batch import Cell, fingerprint, make_cell
from etc_cosim.shell.sweep import setting_axis

REFERENCE = "paper"
LEVEL_FACTORS = (1.02, 1.05, 1.1, 1.25, 1.5, 2.0)   # default IAE levels: x the best IAE measured
COSTS = {"iae": ("iae", "IAE [rad s]"), "max_tau": ("max_tau", "max |tau| [N m]"),
         "tv_tau": ("tv_tau", "TV of tau [N m]")}


@dataclass(frozen=True)
class Kind:
    """One trigger kind of a front: its name and the axes it is swept over."""

    name: str
    axes: tuple[FrontAxis, ...]

    @property
    def settings(self) -> int:
        return math.prod(len(a.values) for a in self.axes)


def declared(name: str) -> tuple[FrontAxis, ...]:
    """The front axes the class of trigger `name` declares (none: ()), checked."""
    cls = _load(name, f"trigger {name!r}")
    axes = getattr(cls, "front", ())
    where = f"trigger {name!r}: its front"
    if not isinstance(axes, tuple) or not all(isinstance(a, FrontAxis) for a in axes):
        raise ConfigError(f"{where} = {axes!r}: expected a tuple of FrontAxis")
    for a in axes:
        _check_axis(name, a, f"{where} axis {a.name!r}")
    return axes


def _load(name: str, where: str) -> Any:
    try:
        return TRIGGERS.load(name)
    except PluginError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _keys(name: str) -> dict[str, Any]:
    """The parameter fields of trigger `name` by their table key, with their types."""
    params = _load(name, f"trigger {name!r}").Params
    hints = typing.get_type_hints(params)
    return {config.toml_key(f.name): hints[f.name] for f in fields(params)}


def _check_axis(kind: str, a: FrontAxis, where: str) -> None:
    if len(a.values) < 2:
        raise ConfigError(f"{where} = {list(a.values)!r}: a front axis needs at least two "
                          "values")
    bad = [v for v in a.values if isinstance(v, bool) or not isinstance(v, int | float)
           or not math.isfinite(v)]
    if bad:
        raise ConfigError(f"{where} = {list(a.values)!r}: {bad[0]!r} is not a finite number")
    if len(set(a.values)) != len(a.values):
        raise ConfigError(f"{where} = {list(a.values)!r}: a value is repeated")
    keys = _keys(kind)
    unknown = [f for f in a.sets if f not in keys]
    if unknown:
        raise ConfigError(f"{where}: sets {unknown[0]!r}, which is not a parameter of trigger "
                          f"{kind!r} (its parameters: {', '.join(keys) or 'none'})")


def parse_axis(text: str) -> tuple[str, FrontAxis]:
    """`KIND.AXIS=V1,V2,...` or `KIND.AXIS=START:STOP:COUNT`: the kind and its axis. AXIS is one
    of the kind's declared axes (its values replaced) or one of its parameters (set alone)."""
    name, sep, _ = text.partition("=")
    kind, dot, axis = name.strip().rpartition(".")
    if not sep or not dot or not kind or not axis:
        raise ConfigError(f"--axis {text!r}: expected KIND.AXIS=V1,V2,... or "
                          "KIND.AXIS=START:STOP:COUNT")
    kind = kind.strip('"')
    values = setting_axis(text).values
    where = f"--axis {kind}.{axis}"
    own = {a.name: a for a in declared(kind)}
    if axis in own:
        a = FrontAxis(axis, values, own[axis].fields, own[axis].scale)
    elif axis in _keys(kind):
        a = FrontAxis(axis, values)
    else:
        raise ConfigError(f"{where}: trigger {kind!r} has no front axis or parameter {axis!r} "
                          f"(its axes: {', '.join(own) or 'none'}; its parameters: "
                          f"{', '.join(_keys(kind)) or 'none'})")
    _check_axis(kind, a, where)
    return kind, a


def kinds_of(kinds: list[str] | None, axes: list[str]) -> list[Kind]:
    """The kinds of a front and their axes: `kinds` (default: every registered trigger that
    declares a front, and every kind an --axis names), the paper's first. A kind's --axis options,
    when it has any, replace its declared axes."""
    given: dict[str, list[FrontAxis]] = {}
    for text in axes:
        kind, a = parse_axis(text)
        given.setdefault(kind, [])
        if any(b.name == a.name for b in given[kind]):
            raise ConfigError(f"--axis {kind}.{a.name}: given twice")
        given[kind].append(a)
    if kinds is None:
        names = [n for n in TRIGGERS.names() if declared(n)]
        names += [k for k in given if k not in names]
    else:
        names = list(dict.fromkeys(k.strip() for k in kinds))
        for n in names:
            if not n:
                raise ConfigError(f"--kinds {','.join(kinds)!r}: an empty kind")
            _load(n, f"--kinds {n}")
        stray = [k for k in given if k not in names]
        if stray:
            raise ConfigError(f"--axis {stray[0]}...: kind {stray[0]!r} is not among --kinds "
                              f"{','.join(names)}")
    names.sort(key=lambda n: n != REFERENCE)
    out = []
    for n in names:
        own = tuple(given.get(n, ())) or declared(n)
        if not own:
            raise ConfigError(f"--kinds {n}: trigger {n!r} declares no front axis; give one "
                              f"with --axis {n}.PARAMETER=V1,V2,...")
        out.append(Kind(n, own))
    if not out:
        raise ConfigError("front: no trigger kind declares a front axis; name one with --kinds "
                          "and --axis")
    return out


def _number(v: float) -> float:
    return float(f"{v:.12g}")            # 0.1 x 0.1 is 0.01, not 0.010000000000000002


def _table_key(kind: str) -> str:
    return kind if re.fullmatch(r"[A-Za-z0-9_-]+", kind) else json.dumps(kind)


def overrides(sc: config.Scenario, kind: Kind, point: dict[str, float]) -> list[str]:
    """The --set overrides of one point of `kind`'s front (axis name -> value) on scenario sc:
    both loops on that kind, each field of each axis at its value."""
    axes = {a.name: a for a in kind.axes}
    kind_name = kind.name
    current = sc.trigger.tables.get(kind_name) or _load(kind_name, kind_name).Params()
    by_key = {config.toml_key(f.name): f.name for f in fields(current)}
    types = _keys(kind_name)
    sets = [f"trigger.kind={json.dumps(kind_name)}", 'trigger.kind_p=""', 'trigger.kind_nu=""']
    for name, v in point.items():
        a = axes[name]
        for key in a.sets:
            base = getattr(current, by_key[key])
            if a.scale:
                value: Any = (tuple(_number(v * x) for x in base) if isinstance(base, tuple)
                              else _number(v * base))
                if types[key] is int:
                    value = round(value)
            elif types[key] is int and float(v).is_integer():
                value = int(v)
            else:
                value = v
            sets.append(f"trigger.{_table_key(kind_name)}.{key}={config.toml_value(value)}")
    return sets


def setting_label(point: dict[str, float]) -> str:
    return ", ".join(f"{k}={v:g}" for k, v in point.items())


def cells(scenario: str | None, base: list[str], kinds: list[Kind],
          transport: str) -> list[Cell]:
    """Every run of the front, resolved now: a bad value fails before any run starts."""
    sc = config.load(scenario, base)
    if not sc.trigger.etc:
        raise ConfigError("trigger.etc = false: every sample would be sent whatever the kind; "
                          "a front needs trigger.etc = true")
    out = []
    for k in kinds:
        for values in itertools.product(*(a.values for a in k.axes)):
            point = {a.name: v for a, v in zip(k.axes, values, strict=True)}
            label = setting_label(point)
            try:
                cell = make_cell({"kind": k.name, "setting": label, "point": point}, scenario,
                                 [*base, *overrides(sc, k, point)], transport, "front")
            except ConfigError as exc:
                raise ConfigError(f"front of {k.name}, {label}: {exc}") from None
            out.append(cell)
    return out


def run(scenario: str | None, base: list[str], kinds: list[Kind], transport: str,
        out_dir: Path, workers: int | None, scheduler: str | None, fresh: bool = False,
        progress: bool = True, levels: list[float] | None = None,
        reference: str | None = None) -> tuple[dict[str, Any], int]:
    """Run every point the store lacks, write the outputs; the analysis and how many ran now."""
    grid = cells(scenario, base, kinds, transport)
    study = {"command": "front", "transport": transport,
             "fingerprint": fingerprint(config.load(scenario, base).to_dict())}
    store = Store(out_dir, study)
    rows, computed = executor.compute(grid, store, scheduler, workers, fresh, progress)
    sc = config.load(scenario, base)
    result = analyse(rows, kinds, levels, reference, at_scenario(sc, kinds))
    write(result, out_dir)
    return result, computed


def at_scenario(sc: config.Scenario, kinds: list[Kind]) -> dict[str, dict[str, float]]:
    """Per kind, the point of its axes that is the scenario's own setting (a scale of 1, or the
    value every field has in the scenario), when there is one."""
    out = {}
    for k in kinds:
        current = sc.trigger.tables.get(k.name) or _load(k.name, k.name).Params()
        by_key = {config.toml_key(f.name): f.name for f in fields(current)}
        point: dict[str, float] = {}
        for a in k.axes:
            own = {getattr(current, by_key[key]) for key in a.sets}
            v = 1.0 if a.scale else (own.pop() if len(own) == 1 else None)
            if v is None or isinstance(v, tuple) or v not in a.values:
                break
            point[a.name] = v
        else:
            out[k.name] = point
    return out


def _costs(r: dict[str, Any]) -> dict[str, float]:
    def num(v: Any) -> float:
        return float("nan") if v is None or r["error"] else float(v)

    def count(v: Any) -> float:
        x = num(v)
        return int(x) if math.isfinite(x) else x

    def worst(v: Any) -> float:   # of the joints; NaN if any is (no sample after settling)
        if not isinstance(v, list) or any(x != x for x in v):
            return float("nan")
        return num(max(v))

    return {"messages": count(r["gated_messages"]), "iae": num(r["iae_e_p_total"]),
            "sample_messages": count(r["sample_messages"]),
            "max_tau": worst(r["max_abs_tau"]),
            "tv_tau": num(sum(r["tv_tau"])) if isinstance(r["tv_tau"], list) else float("nan"),
            "final_e_p": worst(r["final_abs_e_p"]),
            "worst_e_p_after_settle": worst(r["worst_abs_e_p_after_settle"])}


def analyse(rows: list[dict[str, Any]], kinds: list[Kind], levels: list[float] | None = None,
            reference: str | None = None,
            own: dict[str, dict[str, float]] | None = None) -> dict[str, Any]:
    """The fronts, the levels table and the reference against each other kind, from the rows."""
    own = own or {}
    by_kind: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        c = _costs(r)
        point = {"kind": r["kind"], "setting": r["setting"], "point": r["point"], **c,
                 "error": r["error"],
                 "scenario_setting": own.get(r["kind"]) == r["point"]}
        by_kind.setdefault(r["kind"], []).append(point)
    for pts in by_kind.values():
        for cost in COSTS:
            flags = fronts.pareto([(p["messages"], p[cost]) for p in pts])
            for p, f in zip(pts, flags, strict=True):
                p[f"pareto_{cost}"] = f
    measured = [p["iae"] for pts in by_kind.values() for p in pts if math.isfinite(p["iae"])]
    if levels is None:
        best = min(measured) if measured else float("nan")
        levels = [float(f"{best * f:.3g}") for f in LEVEL_FACTORS] if measured else []
    fewest = {k.name: {lv: fronts.fewest_to_reach(
        [(p["messages"], p["iae"]) for p in by_kind.get(k.name, [])], lv) for lv in levels}
        for k in kinds}
    names = [k.name for k in kinds]
    ref = reference or (REFERENCE if REFERENCE in names else names[0])
    versus = []
    ref_pts = by_kind.get(ref, [])
    for i in fronts.front([(p["messages"], p["iae"]) for p in ref_pts]):
        p = ref_pts[i]
        for k in names:
            if k == ref:
                continue
            other = [(q["messages"], q["iae"]) for q in by_kind.get(k, [])]
            iae = fronts.read(other, p["messages"])
            msgs = fronts.read_inverse(other, p["iae"])
            row = {"reference": ref, "setting": p["setting"],
                   "scenario_setting": p["scenario_setting"], "messages": p["messages"],
                   "iae": p["iae"], "max_tau": p["max_tau"], "tv_tau": p["tv_tau"], "kind": k,
                   "iae_at_equal_messages": iae,
                   "iae_ratio": None if iae is None else iae / p["iae"],
                   "messages_at_equal_iae": msgs,
                   "messages_ratio": None if msgs is None else msgs / p["messages"]}
            for cost in ("max_tau", "tv_tau"):   # along the other kind's front in that cost
                at = fronts.read([(q["messages"], q[cost]) for q in by_kind.get(k, [])],
                                 p["messages"])
                row[f"{cost}_at_equal_messages"] = at
                row[f"{cost}_ratio"] = None if at is None else at / p[cost]
            versus.append(row)
    return {"reference": ref, "levels": levels,
            "kinds": {k.name: {"axes": [{"name": a.name, "values": list(a.values),
                                         "fields": list(a.sets), "scale": a.scale}
                                        for a in k.axes],
                               "points": by_kind.get(k.name, [])} for k in kinds},
            "fewest_messages": fewest, "versus": versus}


def _plain(v: Any) -> Any:
    return "" if v is None else v


def write(result: dict[str, Any], out_dir: Path) -> list[Path]:
    """front.csv (a row per run), levels.csv, versus.csv, front.json and the two figures."""
    from etc_cosim.outputs import plots

    out_dir.mkdir(parents=True, exist_ok=True)
    axis_names = list(dict.fromkeys(a["name"] for k in result["kinds"].values()
                                    for a in k["axes"]))
    points = [p for k in result["kinds"].values() for p in k["points"]]
    cols = ["kind", "setting", *[f"axis.{n}" for n in axis_names], "messages",
            "sample_messages", "iae", "max_tau", "tv_tau", "final_e_p", "worst_e_p_after_settle",
            "pareto_iae", "pareto_max_tau",
            "pareto_tv_tau", "scenario_setting", "error"]
    with open(out_dir / "front.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for p in points:
            w.writerow({**p, **{f"axis.{n}": v for n, v in p["point"].items()}})
    with open(out_dir / "levels.csv", "w", newline="") as fh:
        w2 = csv.writer(fh)
        w2.writerow(["iae_level", *result["kinds"]])
        for lv in result["levels"]:
            w2.writerow([lv, *[_reach(result["fewest_messages"][k][lv])
                               for k in result["kinds"]]])
    vcols = ["reference", "setting", "messages", "iae", "max_tau", "tv_tau", "kind",
             "iae_at_equal_messages", "iae_ratio", "messages_at_equal_iae", "messages_ratio",
             "max_tau_at_equal_messages", "max_tau_ratio", "tv_tau_at_equal_messages",
             "tv_tau_ratio", "scenario_setting"]
    with open(out_dir / "versus.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=vcols, extrasaction="ignore")
        w.writeheader()
        w.writerows({k: _plain(v) for k, v in row.items()} for row in result["versus"])
    doc = {**result, "fewest_messages": {k: [{"iae_level": lv, "messages": m}
                                             for lv, m in v.items()]
                                         for k, v in result["fewest_messages"].items()}}
    (out_dir / "front.json").write_text(json.dumps(doc, indent=1, allow_nan=True) + "\n")
    curves = {k: [(p["messages"], p["iae"], p["max_tau"], p["tv_tau"], p["scenario_setting"])
                  for p in v["points"]] for k, v in result["kinds"].items()}
    plots.fronts(curves, out_dir / "front.png", out_dir / "front-torque.png")
    return [out_dir / n for n in ("front.csv", "levels.csv", "versus.csv", "front.json",
                                  "front.png", "front-torque.png")]


def _reach(m: float | None) -> str:
    return "never" if m is None else f"{m:.0f}"


def _g(v: float | None, fmt: str) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def format_tables(result: dict[str, Any]) -> str:
    """Each kind's points with their fronts, the fewest messages per IAE level, and the
    reference kind against each other kind."""
    lines: list[str] = []
    for name, k in result["kinds"].items():
        axes = ", ".join(f"{a['name']} ({'x ' if a['scale'] else ''}{'+'.join(a['fields'])})"
                         for a in k["axes"])
        lines.append(f"{name}: {len(k['points'])} settings over {axes}")
        lines.append(f"  {'setting':28}{'messages':>10}{'IAE [rad s]':>13}{'max|tau|':>10}"
                     f"{'TV tau':>10}  front")
        for p in sorted(k["points"], key=lambda p: (p["messages"] != p["messages"],
                                                    p["messages"])):
            if p["error"]:
                lines.append(f"  {p['setting']:28}  failed: {p['error']}")
                continue
            marks = "".join(m for m, c in (("I", "iae"), ("T", "max_tau"), ("V", "tv_tau"))
                            if p[f"pareto_{c}"])
            star = " *" if p["scenario_setting"] else ""
            lines.append(f"  {p['setting']:28}{p['messages']:>10.0f}{p['iae']:>13.5f}"
                         f"{p['max_tau']:>10.2f}{p['tv_tau']:>10.1f}  {marks}{star}")
        lines.append("")
    lines.append("(gated messages: sample + command links; IAE and TV summed over joints, max "
                 "|tau| of the worst joint; front: Pareto-optimal in messages against I = IAE, "
                 "T = max |tau|, V = TV of tau; * the scenario's own setting)")
    lines.append("")
    names = list(result["kinds"])
    width = max([len(n) for n in names] + [8]) + 2
    lines.append("fewest gated messages to reach IAE <= level (measured points only):")
    lines.append(f"  {'IAE level':>10}" + "".join(f"{n:>{width}}" for n in names))
    for lv in result["levels"]:
        lines.append(f"  {lv:>10.4g}" + "".join(
            f"{_reach(result['fewest_messages'][n][lv]):>{width}}" for n in names))
    ref = result["reference"]
    if result["versus"]:
        others = list(dict.fromkeys(v["kind"] for v in result["versus"]))
        cells = {(v["setting"], v["kind"]): v for v in result["versus"]}
        settings = list(dict.fromkeys(v["setting"] for v in result["versus"]))
        starred = {v["setting"]: v["scenario_setting"] for v in result["versus"]}
        w = max([len(n) for n in others] + [16]) + 2
        for title, value, ratio, own, fmt in (
                (f"IAE [rad s] of each kind at {ref}'s messages (x {ref}'s IAE)",
                 "iae_at_equal_messages", "iae_ratio", ("iae", "IAE", ".4f"), ".4f"),
                (f"messages each kind needs for {ref}'s IAE (x {ref}'s messages)",
                 "messages_at_equal_iae", "messages_ratio", ("iae", "IAE", ".4f"), ".0f"),
                (f"max |tau| [N m] of each kind at {ref}'s messages (x {ref}'s)",
                 "max_tau_at_equal_messages", "max_tau_ratio", ("max_tau", "max|tau|", ".1f"),
                 ".1f"),
                (f"TV of tau [N m] of each kind at {ref}'s messages (x {ref}'s)",
                 "tv_tau_at_equal_messages", "tv_tau_ratio", ("tv_tau", "TV tau", ".0f"),
                 ".0f")):
            lines += ["", title + ":"]
            lines.append(f"  {ref + ' setting':26}{'messages':>9}{own[1]:>9}"
                         + "".join(f"{n:>{w}}" for n in others))
            for st in settings:
                v0 = cells[st, others[0]]
                row = f"  {st + (' *' if starred[st] else ''):26}{v0['messages']:>9.0f}" \
                      f"{format(v0[own[0]], own[2]):>9}"
                for n in others:
                    v = cells[st, n]
                    text = ("-" if v[value] is None
                            else f"{format(v[value], fmt)} ({v[ratio]:.3g}x)")
                    row += f"{text:>{w}}"
                lines.append(row)
        lines.append(f"(each kind's front in that figure read at {ref}'s point, linearly in log "
                     "messages and log figure between the two front points around it; '-': "
                     "outside that front's measured range)")
    return "\n".join(lines)
