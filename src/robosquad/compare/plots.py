"""Comparison figures (matplotlib, Agg): E_ave against noise, and box plots over seeds."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..fileio import atomic_write_with
from .analysis import Analysis
from .plan import Cell

E = "average_formation_error"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _grid(n: int) -> tuple[int, int]:
    cols = min(3, n)
    return math.ceil(n / cols), cols


def _save(fig, path: Path) -> Path:
    # no timestamp in the file, so the same numbers give the same bytes
    def write(tmp: Path) -> None:
        fig.savefig(tmp, format="png", dpi=110, metadata={"Software": None})

    atomic_write_with(path, write)
    _plt().close(fig)
    return path


def plot_noise(a: Analysis, path: Path) -> Path:
    """One panel per scenario: mean E_ave (with its interval over the seeds) against the
    noise level, a line per controller; dashed without communication."""
    plt = _plt()
    rows, cols = _grid(len(a.scenarios))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.3 * rows), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, s in enumerate(a.scenarios):
        ax = axes[k // cols][k % cols]
        for ci, c in enumerate(a.controllers):
            for on in a.communication:
                xs, ys, lo, hi = [], [], [], []
                for x in a.noise:
                    row = a.summary_index.get(Cell(c, s, x, on))
                    if row is None or row[f"{E}:mean"] is None:
                        continue
                    m = row[f"{E}:mean"]
                    xs.append(x)
                    ys.append(m)
                    lo.append(m - row[f"{E}:lo"] if row[f"{E}:lo"] is not None else 0.0)
                    hi.append(row[f"{E}:hi"] - m if row[f"{E}:hi"] is not None else 0.0)
                if not xs:
                    continue
                ax.errorbar(
                    xs, ys, yerr=[lo, hi], color=colors[ci % len(colors)],
                    linestyle="-" if on else "--", marker="o", markersize=3, capsize=2,
                    label=f"{c}" + ("" if len(a.communication) == 1 else
                                    (" (comm on)" if on else " (comm off)")),
                )
        ax.set_title(s, fontsize=9)
        ax.set_xlabel("noise level")
        ax.set_ylabel("E_ave (m)")
        ax.grid(alpha=0.3)
    for k in range(len(a.scenarios), rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    axes[0][0].legend(fontsize=7)  # one key for all panels: the lines are the same
    fig.tight_layout()
    return _save(fig, path)


def plot_boxes(a: Analysis, noise: float, path: Path) -> Path:
    """At one noise level: a panel per scenario and communication setting, a box of the
    E_ave of every seed per controller."""
    plt = _plt()
    n = len(a.scenarios) * len(a.communication)
    rows, cols = _grid(n)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    k = 0
    for on in a.communication:
        for s in a.scenarios:
            ax = axes[k // cols][k % cols]
            data, names = [], []
            for c in a.controllers:
                v = a.values.get(Cell(c, s, noise, on))
                if v is None:
                    continue
                x = v[E][np.isfinite(v[E])]
                if x.size:
                    data.append(x)
                    names.append(c)
            if data:
                ax.boxplot(data)
                ax.set_xticks(range(1, len(names) + 1), names, rotation=35, ha="right",
                              fontsize=7)
            ax.set_title(f"{s}, communication {'on' if on else 'off'}", fontsize=9)
            ax.set_ylabel("E_ave (m)")
            ax.grid(alpha=0.3, axis="y")
            k += 1
    for j in range(n, rows * cols):
        axes[j // cols][j % cols].set_visible(False)
    fig.suptitle(f"E_ave over {a.replicates} seeds at noise level {noise:g}", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def write_plots(a: Analysis, out: Path) -> list[Path]:
    files = [plot_noise(a, out / "eave_vs_noise.png")]
    for k, x in enumerate(a.noise):
        files.append(plot_boxes(a, x, out / f"boxplots_noise{k}.png"))
    return files
