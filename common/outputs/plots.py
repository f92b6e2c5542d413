"""Figures as PNG files: the only matplotlib user (an optional extra: pip install .[plot])."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np


def _pyplot():
    try:
        import matplotlib
    except ImportError as exc:
        raise SystemExit("figures need matplotlib: pip install 'etc-cosim[plot]'") from exc
    matplotlib.use("Agg")   # files only, never a window
    import matplotlib.pyplot as plt

    return plt


def _label(v: Any) -> str:
    return f"{v:g}" if isinstance(v, int | float) else str(v)


def heat_map(grid: np.ndarray, losses: list[Any], delays: list[Any], title: str,
             path: Path, row_label: str = "loss probability on each gated link",
             col_label: str = "delay on each gated link [ms]") -> None:
    """grid[i, j] at row value losses[i] and column value delays[j], annotated."""
    plt = _pyplot()
    annotate = max(grid.shape) <= 12          # beyond that the numbers crowd each other out
    fig, ax = plt.subplots(figsize=(min(1.1 * len(delays) + 2.5, 10.0),
                                    min(0.7 * len(losses) + 2.0, 8.5)))
    positive = np.isfinite(grid) & (grid > 0)
    use_log = bool(positive.all()) and grid[positive].max() / grid[positive].min() > 100
    shown = np.log10(grid) if use_log else grid
    im = ax.imshow(shown, origin="lower", aspect="auto", cmap="viridis")
    cstep, rstep = -(-len(delays) // 11), -(-len(losses) // 11)
    ax.set_xticks(range(0, len(delays), cstep), [_label(d) for d in delays[::cstep]])
    ax.set_yticks(range(0, len(losses), rstep), [_label(lo) for lo in losses[::rstep]])
    ax.set_xlabel(col_label)
    ax.set_ylabel(row_label)
    ax.set_title(title + (" (colour: log10)" if use_log else "")
                 + ("\nblank: NaN" if not np.isfinite(grid).all() else ""))
    for i in range(len(losses) if annotate else 0):
        for j in range(len(delays)):
            v = grid[i, j]
            ax.text(j, i, f"{v:.2g}" if abs(v) < 1e4 else f"{v:.0f}", ha="center", va="center",
                    color="w", fontsize=8)
    fig.colorbar(im, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def paper_figures(trace: dict[str, np.ndarray], out_dir: Path) -> list[Path]:
    """The paper's figures from a trace (`--trace`): one PNG each, returned in order."""
    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    t, n = trace["t"], trace["q"].shape[1]
    h = float(t[1] - t[0]) if len(t) > 1 else 1e-3
    written = []

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        path = out_dir / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    fig, axes = plt.subplots(n, 2, figsize=(11, 2.6 * n), squeeze=False)
    for j in range(n):
        axes[j, 0].plot(t, trace["x_d"][:, j], "k--", lw=1, label=f"x_d{j + 1}")
        axes[j, 0].plot(t, trace["q"][:, j], lw=1, label=f"q{j + 1}")
        axes[j, 0].set_ylabel("[rad]")
        axes[j, 0].legend(loc="upper right")
        axes[j, 1].semilogy(t, np.abs(trace["e_p"][:, j]) + 1e-16, lw=0.8)
        axes[j, 1].set_ylabel(f"|e_p{j + 1}| [rad]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("trajectory tracking (Figs. 3-4)")
    save(fig, "tracking.png")

    fig, axes = plt.subplots(n, 1, figsize=(11, 2.4 * n), squeeze=False)
    for j in range(n):
        axes[j, 0].plot(t, trace["tau"][:, j], lw=0.6)
        axes[j, 0].set_ylabel(f"tau{j + 1} [N m]")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle("control torque (Fig. 5)")
    save(fig, "torque.png")

    fig, axes = plt.subplots(n, 2, figsize=(11, 2.6 * n), squeeze=False)
    for j in range(n):
        axes[j, 0].plot(t, trace["w"][:, j], "k--", lw=1, label=f"w{j + 1}")
        axes[j, 0].plot(t, trace["w_hat"][:, j], lw=0.8, label=f"w_hat{j + 1}")
        axes[j, 0].set_ylabel("[N m]")
        axes[j, 0].legend(loc="upper right")
        axes[j, 1].semilogy(t, np.abs(trace["w"][:, j] - trace["w_hat"][:, j]) + 1e-16, lw=0.6)
        axes[j, 1].set_ylabel(f"|w{j + 1} - w_hat{j + 1}| [N m]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("disturbance estimation (Figs. 6-7)")
    save(fig, "observer.png")

    fig, axes = plt.subplots(2, n, figsize=(11, 5.2), squeeze=False)
    for row, name in enumerate(("etm_p", "etm_nu")):
        for j in range(n):
            k = np.flatnonzero(trace[name][:, j])
            ax = axes[row, j]
            if len(k) > 1:
                ax.stem(t[k[1:]], np.diff(k) * h, markerfmt=".", basefmt=" ")
            ax.set_title(f"{name.replace('etm_', 'ETM-')} joint {j + 1}: {len(k)} events")
            ax.set_ylabel("inter-event time [s]")
            ax.set_xlabel("event time [s]")
    fig.suptitle("inter-event intervals (Figs. 8-9)")
    save(fig, "events.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    fired = trace["etm_p"] | trace["etm_nu"]
    ax.plot(t, np.arange(1, len(t) + 1) * n, "k--", label="periodic: every sample")
    ax.plot(t, np.cumsum(fired.sum(axis=1)), label="event-triggered (sample link)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("messages sent (cumulative)")
    ax.set_yscale("log")
    ax.legend()
    ax.set_title("transmissions against periodic sampling (Fig. 10)")
    save(fig, "messages.png")
    return written


def pareto_front(points: list[tuple[str, float, float]]) -> list[tuple[float, float]]:
    """The (messages, IAE) points of the Pareto front, by messages: of the points a log-log plot
    can show (not NaN, > 0), those no other is at or below on both axes; equal points once."""
    shown = [(x, y) for _, x, y in points if x == x and y == y and x > 0 and y > 0]
    return sorted({(x, y) for x, y in shown
                   if not any(x2 <= x and y2 <= y and (x2, y2) != (x, y) for x2, y2 in shown)})


def pareto(points: list[tuple[str, float, float]], path: Path,
           xlabel: str = "gated messages sent (sample + command links)",
           ylabel: str = "IAE of e_p, summed over joints [rad s]") -> None:
    """One point per variant (label, messages, IAE), log-log; the variants no other beats on
    both (fewer messages and a smaller IAE) are joined: the Pareto front."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 5.5))
    shown = [(lb, x, y) for lb, x, y in points if x == x and y == y and x > 0 and y > 0]
    front = pareto_front(points)
    if front:
        ax.step([x for x, _ in front], [y for _, y in front], "k--", lw=0.8, where="post",
                label="Pareto front")
    placed: list[tuple[float, float]] = []
    for i, (lb, x, y) in enumerate(shown):
        ax.plot(x, y, "o", ms=7, color=f"C{i % 10}")
        # points may (nearly) coincide, e.g. at the same budget: stack their labels
        near = sum(abs(np.log10(x / x2)) < 0.03 and abs(np.log10(y / y2)) < 0.03
                   for x2, y2 in placed)
        placed.append((x, y))
        ax.annotate(lb, (x, y), textcoords="offset points", xytext=(6, 4 - 11 * near),
                    fontsize=8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.margins(0.12)                          # room for the labels at the edges
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    left_out = len(points) - len(shown)
    ax.set_title("messages against tracking error, one point per variant"
                 + (f" ({left_out} failed or empty, not shown)" if left_out else ""))
    ax.grid(True, which="both", lw=0.3)
    if front:
        ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def overlay(series: list[tuple[str, dict[str, np.ndarray]]], column: str, path: Path,
            ylabel: str, title: str, log: bool = False) -> None:
    """One subplot per joint, one line per variant: `column` of each variant's series
    (label, {"t": ..., column: ...}) against t."""
    plt = _pyplot()
    n = max(s[column].shape[1] for _, s in series)
    fig, axes = plt.subplots(n, 1, figsize=(11, 2.8 * n), squeeze=False, sharex=True)
    for i, (label, s) in enumerate(series):
        for j in range(s[column].shape[1]):
            y = np.abs(s[column][:, j]) + 1e-16 if log else s[column][:, j]
            axes[j, 0].plot(s["t"], y, lw=0.6, alpha=0.85, color=f"C{i % 10}", label=label)
    for j in range(n):
        axes[j, 0].set_ylabel(ylabel.format(j=j + 1))
        if log:
            axes[j, 0].set_yscale("log")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def capacity(policy: str, points: list[tuple[int, dict[str, Any]]], max_error: float,
             max_p99_ms: float, largest: int, capped: bool, network: dict[str, Any],
             path: Path) -> None:
    """One policy's capacity search: the fleet size N against the worst |e_p| after settling,
    the busiest medium's utilisation and the p99 latency, each run a point (hollow: it failed a
    bound, overflowed or stopped), the bounds dashed and the largest passing N marked."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    ns = [n for n, _ in points]
    panels = [("worst_abs_e_p", "worst |e_p| after settling [rad]", max_error, True),
              ("utilisation_max", "busiest medium's utilisation", 1.0, False),
              ("p99_latency_ms", "p99 latency, worst arm and link [ms]", max_p99_ms, True)]
    ok = [not (r.get("error") or r["stopped_arms"] or r["overflow"]
               or not r["worst_abs_e_p"] <= max_error or not r["p99_latency_ms"] <= max_p99_ms)
          for _, r in points]
    for ax, (key, label, bound, log) in zip(axes, panels, strict=True):
        ys = [float(r[key]) if r.get(key) == r.get(key) else float("nan") for _, r in points]
        ax.plot(ns, ys, "-", color="0.6", lw=0.8)
        for n, y, good in zip(ns, ys, ok, strict=True):
            ax.plot(n, y, "o", ms=6, color="C0", mfc="C0" if good else "none")
        ax.axhline(bound, color="C3", ls="--", lw=0.8)
        if largest:
            ax.axvline(largest, color="C2", ls=":", lw=1.0)
        if log and all(y > 0 for y in ys if y == y):
            ax.set_yscale("log")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, which="both", lw=0.3)
    axes[-1].set_xscale("log", base=2)
    # powers of two and the answer: the search's points crowd near the answer
    ticks = {n for n in ns if n & (n - 1) == 0} | ({largest} if largest else set())
    ticks = {n for n in ticks if n == largest or not 0 < abs(n - largest) < 0.15 * largest}
    axes[-1].set_xticks(sorted(ticks), [str(n) for n in sorted(ticks)], fontsize=7)
    axes[-1].minorticks_off()
    axes[-1].set_xlabel("arms sharing the network (N)")
    rate = network.get("bit_rate")
    where = f"{network['model']}" + ("" if not rate else f" {rate / 1e6:g} Mbit/s"
                                     if rate >= 1e6 else f" {rate / 1e3:g} kbit/s")
    axes[0].set_title(f"{policy} on {where}: largest N {'>= ' if capped else ''}{largest} "
                      "(filled: within every bound)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


FrontPoint = tuple[float, float, float, float, bool]   # messages, IAE, max |tau|, TV, own


def fronts(curves: dict[str, list[FrontPoint]], path: Path, torque_path: Path) -> None:
    """`etc-cosim front`'s figures: per kind, every setting (open markers) and its Pareto front
    (a line through filled markers), log-log; a star on each kind's own scenario setting.
    `path`: messages against IAE; `torque_path`: against max |tau| and the TV of tau."""
    from etc_cosim.outputs.fronts import front

    plt = _pyplot()

    def draw(ax: Any, cost: int, ylabel: str) -> None:
        for i, (kind, pts) in enumerate(curves.items()):
            ok = [p for p in pts if all(math.isfinite(v) and v > 0 for v in (p[0], p[cost]))]
            colour = f"C{i % 10}"
            ax.plot([p[0] for p in ok], [p[cost] for p in ok], "o", mfc="none", ms=6,
                    color=colour, alpha=0.6)
            line = [ok[j] for j in front([(p[0], p[cost]) for p in ok])]
            ax.plot([p[0] for p in line], [p[cost] for p in line], "o-", ms=5, lw=1.4,
                    color=colour, label=f"{kind} ({len(line)} of {len(pts)} on its front)")
            for p in ok:
                if p[4]:
                    ax.plot(p[0], p[cost], "*", ms=14, color=colour, mec="k", mew=0.6)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("gated messages sent (sample + command links)")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", lw=0.3)

    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(14, 6))
    draw(ax, 1, "IAE of e_p, summed over joints [rad s]")
    ax.set_title("messages against tracking error: each trigger over its own parameters\n"
                 "(open: every setting; line: its Pareto front; star: the scenario's setting)",
                 fontsize=10)
    ax.legend(fontsize=8)
    draw(zoom, 1, "IAE of e_p, summed over joints [rad s]")
    iae = [p[1] for pts in curves.values() for p in pts if math.isfinite(p[1]) and p[1] > 0]
    if iae:
        lo, hi = min(iae) * 0.97, min(iae) * 2.0
        near = [p[0] for pts in curves.values() for p in pts
                if math.isfinite(p[1]) and lo <= p[1] <= hi and p[0] > 0]
        zoom.set_ylim(lo, hi)
        if near:
            zoom.set_xlim(min(near) / 1.3, max(near) * 1.3)
        zoom.set_title("the same, IAE within 2x of the best measured", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5))
    draw(axes[0], 2, "max |tau|, worst joint [N m]")
    draw(axes[1], 3, "total variation of tau, summed over joints [N m]")
    axes[0].set_title("messages against peak torque", fontsize=10)
    axes[1].set_title("messages against torque chattering", fontsize=10)
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(torque_path, dpi=110)
    plt.close(fig)
