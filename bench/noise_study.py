"""Messages and tracking error of each trigger kind against the sensors' noise level.

    python bench/noise_study.py [--levels 0,1e-6,1e-5,1e-4,1e-3] [--ratio 10] [--out docs/noise]

One `etc-cosim compare` over the trigger kinds of scenarios/compare.toml per noise level sigma:
`sensor.q_noise = sigma` [rad] and `sensor.qd_noise = ratio * sigma` [rad/s] (the two scale
together, so one level is one setting of both), run on the batch executor and stored in
OUT/sigma=<level>/, so that a study started again computes only what is missing. Writes
OUT/noise.csv (a row per kind and level), OUT/noise.md (the table the docs show) and
OUT/noise.png (gated messages and IAE of e_p against sigma, a line per kind). The IAE is that of
the true error: the trace keeps the truth, the triggers and the controller see the readings.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from etc_cosim.outputs.plots import _pyplot
from etc_cosim.shell import compare

SCENARIO = str(Path(__file__).parents[1] / "scenarios" / "compare.toml")
KIND = "trigger.kind"


def study(levels: list[float], ratio: float, out: Path, workers: int | None,
          extra: list[str]) -> list[dict]:
    rows = []
    for sigma in levels:
        base = [f"sensor.q_noise={sigma!r}", f"sensor.qd_noise={ratio * sigma!r}", *extra]
        axes = compare.variant_axes(SCENARIO, base)
        folder = out / f"sigma={sigma:g}"
        folder.mkdir(parents=True, exist_ok=True)
        got, computed = compare.run(SCENARIO, base, axes, "memory", folder, workers, None,
                                    progress=False)
        print(f"sigma = {sigma:g} rad: {len(got)} kinds, {computed} computed now", flush=True)
        rows += [{"kind": r[KIND], "q_noise_rad": sigma, "qd_noise_rad_s": ratio * sigma,
                  "gated_messages": r["gated_messages"], "iae_e_p_total": r["iae_e_p_total"],
                  "final_abs_e_p_max": max(r["final_abs_e_p"]) if not r["error"] else None,
                  "max_abs_tau": max(r["max_abs_tau"]) if not r["error"] else None,
                  "error": r["error"]} for r in got]
    return rows


def write(rows: list[dict], levels: list[float], out: Path) -> None:
    with open(out / "noise.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    kinds = list(dict.fromkeys(r["kind"] for r in rows))
    cell = {(r["kind"], r["q_noise_rad"]): r for r in rows}
    head = "| kind | " + " | ".join(f"sigma = {s:g}" for s in levels) + " |"
    lines = ["Gated messages (sample + command links) / IAE of e_p [rad s], summed over joints:",
             "", head, "| --- |" + " --- |" * len(levels)]
    for k in kinds:
        cells = []
        for s in levels:
            r = cell.get((k, s))
            cells.append("-" if r is None or r["error"] else
                         f"{r['gated_messages']:,} / {r['iae_e_p_total']:.3g}")
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    (out / "noise.md").write_text("\n".join(lines) + "\n")

    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    floor = min(s for s in levels if s > 0) / 10 if any(s > 0 for s in levels) else 1.0
    xs = [s if s > 0 else floor for s in levels]
    for i, k in enumerate(kinds):
        for ax, key in zip(axes, ("gated_messages", "iae_e_p_total"), strict=True):
            ys = [cell[k, s][key] if (k, s) in cell and not cell[k, s]["error"] else float("nan")
                  for s in levels]
            ax.plot(xs, ys, "o-", color=f"C{i % 10}", label=k, ms=5)
    for ax, label in zip(axes, ("gated messages sent (sample + command links)",
                                "IAE of the true e_p, summed over joints [rad s]"), strict=True):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(xs, [f"{s:g}" for s in levels])
        ax.set_xlabel("sensor noise sigma: q [rad] (q' noise is ratio x sigma [rad/s])")
        ax.set_ylabel(label)
        ax.grid(True, which="both", lw=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("each trigger kind against the sensors' noise (the paper's scenario, 40 s)")
    fig.tight_layout()
    fig.savefig(out / "noise.png", dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--levels", default="0,1e-6,1e-5,1e-4,1e-3",
                    help="q noise levels sigma [rad], comma-separated")
    ap.add_argument("--ratio", type=float, default=10.0,
                    help="q' noise per unit of q noise [1/s] (default 10)")
    ap.add_argument("--out", type=Path, default=Path("out/noise"))
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="any other setting, for every run")
    args = ap.parse_args()
    levels = [float(v) for v in args.levels.split(",")]
    args.out.mkdir(parents=True, exist_ok=True)
    rows = study(levels, args.ratio, args.out, args.workers, args.set)
    write(rows, levels, args.out)
    print((args.out / "noise.md").read_text())


if __name__ == "__main__":
    main()
