"""Figures as PNG files: the only matplotlib user (an optional extra: pip install .[plot])."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    try:
        import matplotlib
    except ImportError as exc:
        raise SystemExit("figures need matplotlib: pip install 'etc-cosim[plot]'") from exc
    matplotlib.use("Agg")   # files only, never a window
    import matplotlib.pyplot as plt

    return plt


def heat_map(grid: np.ndarray, losses: list[float], delays: list[float], title: str,
             path: Path) -> None:
    """grid[i, j] at loss losses[i] (rows) and delay delays[j] (columns), annotated."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(1.1 * len(delays) + 2.5, 0.7 * len(losses) + 2.0))
    positive = np.isfinite(grid) & (grid > 0)
    use_log = bool(positive.all()) and grid[positive].max() / grid[positive].min() > 100
    shown = np.log10(grid) if use_log else grid
    im = ax.imshow(shown, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(delays)), [f"{d:g}" for d in delays])
    ax.set_yticks(range(len(losses)), [f"{lo:g}" for lo in losses])
    ax.set_xlabel("delay on each gated link [ms]")
    ax.set_ylabel("loss probability on each gated link")
    ax.set_title(title + (" (colour: log10)" if use_log else ""))
    for i in range(len(losses)):
        for j in range(len(delays)):
            v = grid[i, j]
            ax.text(j, i, f"{v:.2g}" if abs(v) < 1e4 else f"{v:.0f}", ha="center", va="center",
                    color="w", fontsize=8)
    fig.colorbar(im, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
