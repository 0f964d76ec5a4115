"""The drawings the figures share; every file is written atomically."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import atomic_write_with


def _plt():
    import matplotlib

    matplotlib.use("Agg")  # files only, never a window (also on machines without a display)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    plt = _plt()
    atomic_write_with(path, lambda tmp: fig.savefig(tmp, dpi=90, format="png"))
    plt.close(fig)


def variance_surfaces(name: str, cells: Sequence[tuple[str, dict[str, Any]]], path: Path,
                      title: str) -> None:
    """One heat map of E_ave over (distance, angle) variance per group; ``cells``:
    (label, entry with ``distance_variances``, ``angle_variances``, the 2-D ``grid``
    and ``linear_fit_r2``)."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(cells), figsize=(4.6 * len(cells), 4.0), squeeze=False)
    for ax, (g, s) in zip(axes[0], cells, strict=True):
        e = np.array(s["grid"], dtype=float)
        dl, al = s["distance_variances"], s["angle_variances"]
        im = ax.imshow(
            e, origin="lower", aspect="auto", cmap="viridis", extent=[al[0], al[-1], dl[0], dl[-1]]
        )
        ax.set_xlabel("angle variance (rad$^2$)")
        ax.set_ylabel("distance variance (m$^2$)")
        ax.set_title(f"{g}  (R$^2$ lin = {s['linear_fit_r2']:.2f})", fontsize=9)
        fig.colorbar(im, ax=ax, label="E_ave (m)")
    fig.suptitle(f"{name}: {title}", fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def cases(items, path: Path, title: str) -> None:
    """Bars of E_ave over the grid per case, beside each case's E_ave against the
    distance variance (averaged over the angle variance). ``items``: (label, grid
    mean, distance variances, 2-D E_ave grid)."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    a1.bar([c[0].split(" ")[0] for c in items], [c[1] for c in items],
           color=[f"C{k}" for k in range(len(items))])
    a1.set_ylabel("E_ave over the grid (m)")
    for label, _mean, dvar, grid in items:
        a2.plot(dvar, np.array(grid).mean(axis=1), "o-", label=label)
    a2.set_xlabel("distance variance (m$^2$), averaged over angle variance")
    a2.set_ylabel("E_ave (m)")
    a2.legend()
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def trajectories(panels, path: Path, title: str, obstacles=None) -> None:
    """panels: list of (label, run with ``trajectory``)."""
    plt = _plt()
    tr0 = panels[0][1].trajectory
    span = np.ptp(tr0[..., 0]) / max(1e-9, np.ptp(tr0[..., 1]))
    if span > 3:  # long and thin: one panel above the other
        fig, axes = plt.subplots(len(panels), 1, figsize=(11, 2.6 * len(panels)), squeeze=False)
        axes = axes[:, 0]
    else:
        fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4.5), squeeze=False)
        axes = axes[0]
    for ax, (label, res) in zip(axes, panels, strict=True):
        tr = res.trajectory
        n = tr.shape[0]
        for k in range(tr.shape[1]):
            ax.plot(tr[:, k, 0], tr[:, k, 1], lw=0.8)
        for frac in (0.0, 0.29, 0.59, 1.0):  # thesis snapshots 0, 172, 351, 598 of 600
            t = min(n - 1, int(round(frac * (n - 1))))
            ax.plot(tr[t, :, 0], tr[t, :, 1], "ko", ms=3)
            ax.plot(tr[t, 0, 0], tr[t, 0, 1], "r^", ms=5)
        for ob in obstacles or []:
            ng = ob["ngon"]
            ang = np.linspace(0, 2 * np.pi, ng["sides"] + 1)
            ax.fill(
                ng["center"][0] + ng["radius"] * np.cos(ang),
                ng["center"][1] + ng["radius"] * np.sin(ang),
                color="0.6",
            )
        ax.set_aspect("equal")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def surfaces(fig: str, numbers: dict[str, Any], groups: Sequence[str], path: Path,
             title: str) -> None:
    """``variance_surfaces`` of a figure whose summary has one surface entry per group."""
    cells = [(g, {**numbers[g], "grid": numbers[g]["average_formation_error"]}) for g in groups]
    variance_surfaces(fig, cells, path, title)
