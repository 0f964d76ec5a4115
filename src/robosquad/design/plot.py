"""The picture of a design: predicted against simulated error of the validated
candidates, and the best graphs drawn on the formation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import atomic_write_with
from .candidates import describe


def _draw_graph(ax, form, graph, title: str) -> None:
    from matplotlib.patches import Circle

    r = form.diameter / 2.0
    # formation frame: +x = direction of motion, drawn pointing up the page
    xy = np.column_stack([-form.slots[:, 1], form.slots[:, 0]])
    for i, ls in enumerate(graph):
        for j in ls:
            d = xy[j] - xy[i]
            L = float(np.hypot(*d))
            if L == 0:
                continue
            u = d / L
            a, b = xy[i] + u * r, xy[j] - u * r
            ax.annotate("", xy=b, xytext=a,
                        arrowprops={"arrowstyle": "->", "color": "tab:blue", "lw": 1.2})
    for k, (x, y) in enumerate(xy):
        lead = k == form.leader
        ax.add_patch(Circle((x, y), r, facecolor="tab:red" if lead else "white",
                            edgecolor="black", lw=1))
        ax.text(x, y, str(form.ids[k]), ha="center", va="center", fontsize=7,
                color="white" if lead else "black")
    pad = 2 * r
    ax.set_xlim(xy[:, 0].min() - pad, xy[:, 0].max() + pad)
    ax.set_ylim(xy[:, 1].min() - pad, xy[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=8)


def plot_candidates(res: dict[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    form = res["formation"]
    val = res["validated"]
    show = sorted(val, key=lambda c: c.simulated_rank)[:4]
    fig = plt.figure(figsize=(11, 6.5))
    grid = fig.add_gridspec(2, 4, height_ratios=[1.4, 1])
    ax = fig.add_subplot(grid[0, :2])
    colours = {"top": "tab:green", "random": "tab:gray", "thesis": "tab:purple"}
    for pick, colour in colours.items():
        cs = [c for c in val if c.picked == pick]
        if cs:
            ax.errorbar([c.predicted for c in cs], [c.simulated["mean"] for c in cs],
                        yerr=[c.simulated["sem"] for c in cs], fmt="o", ms=4, color=colour,
                        label=f"{pick} ({len(cs)})", lw=0.8)
    for c in val:
        for label in c.labels:
            if label.startswith("fig30"):
                ax.annotate(label.split()[-1], (c.predicted, c.simulated["mean"]),
                            textcoords="offset points", xytext=(4, 4), fontsize=8,
                            color="tab:purple")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("predicted E_ave (m)")
    ax.set_ylabel("simulated E_ave (m)")
    rho = res["correlation"]["rho"]
    ax.set_title(f"{form.name}: Spearman {rho:.3f} over {res['correlation']['n']} graphs"
                 if rho is not None else form.name, fontsize=9)
    ax.legend(fontsize=8)
    ax2 = fig.add_subplot(grid[0, 2:])
    cands = res["candidates"]
    ax2.scatter([c.stats["mean_depth"] for c in cands],
                [c.stats["mean_leader_distance"] for c in cands],
                c=np.log10([c.stats.get("screen", c.predicted) for c in cands]), s=6,
                cmap="viridis_r")
    ax2.set_xlabel("mean depth of a follower")
    ax2.set_ylabel("mean leader distance (m)")
    ax2.set_title(f"all {len(cands)} candidates, colour = log10 noise-model E_ave", fontsize=9)
    for k, c in enumerate(show):
        _draw_graph(fig.add_subplot(grid[1, k]), form, c.graph,
                    f"sim rank {c.simulated_rank}, pred rank {c.predicted_rank}\n"
                    f"E_ave {c.simulated['mean']:.4f} m\n{describe(form, c.graph)}")
    fig.tight_layout()

    def write(tmp: Path) -> None:
        fig.savefig(tmp, dpi=110, format="png")

    try:
        return atomic_write_with(Path(path), write)
    finally:
        plt.close(fig)
