"""``robosquad reproduce radio``: the thesis' communication-against-estimation question
(figs 23 and 24) asked of a real radio, and fig 27 with a limited field of view.

Every run uses the one parameter set of :mod:`.thesis` and a fixed robot-sensor noise
(:data:`NOISE`, variances of distance and bearing: small enough that estimation alone
keeps the formation, large enough that it costs something). For the grid of 6 on the
"8" and the pyramid of 10 on the "1" (fig 23's groups B and C, nearest-neighbour
following), E_ave (eq. 5.1) over seeds against:

* ``loss``: independent loss of each message, 0 - 90 %, with each fallback
  (``estimate``: estimate as without radio; ``last``: the last message heard);
* ``burst``: bursty loss at one long-run rate (:data:`BURST_RATE`) with mean bursts of
  1 - 20 ticks (a Gilbert-Elliott channel with ``loss_in_bad`` 1, so a burst is a stay
  in the bad state), with each fallback;
* ``latency``: 0 - 20 ticks, no loss;
* ``estimation``: no radio at all, estimation window 1 (the thesis' two-point form) and
  5, the level each curve is compared with.

``fov``: fig 27's single, two-leader and complete following of the grid of 6 on the
"8" (communication on, fig 27's setups) with the robot sensor all round (360 degrees,
the thesis) and with a 120-degree cone.

Outputs ``OUT/summary.json`` (every number), ``OUT/radio.png`` (one panel per axis and
group), ``OUT/fov.png`` and ``OUT/report.md``, whose sentences (where estimation
overtakes the radio, what the cone does to fig 27's ranking) are computed from the
numbers, not written in advance.
"""

# ruff: noqa: E501  (the report is prose; its sentences stay on one line)

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import atomic_write_text, atomic_write_with
from . import thesis
from .figure import load_setups

#: robot-sensor noise of every run: distance variance (m^2), bearing variance (rad^2)
NOISE = {"sensing.robot.distance_variance": 0.0005, "sensing.robot.angle_variance": 0.0005}
#: the groups: (name, formation, path)
GROUPS = (("grid6_8", "grid6", "8"), ("pyramid10_1", "pyramid10", "1"))
LOSSES = (0.0, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9)
LOSSES_QUICK = (0.0, 0.3, 0.9)
#: long-run loss rate of the burst axis, and its mean burst lengths (ticks)
BURST_RATE = 0.3
BURSTS = (1.0, 2.0, 5.0, 10.0, 20.0)
BURSTS_QUICK = (1.0, 5.0, 20.0)
LATENCIES = (0, 1, 2, 5, 10, 20)
LATENCIES_QUICK = (0, 5, 20)
FALLBACKS = ("estimate", "last")
WINDOWS = (1, 5)
FOVS = (360.0, 120.0)
SEEDS = {"full": 10, "quick": 2}
BASE_SEED = 2500


def burst_loss(mean_burst: float, rate: float = BURST_RATE) -> dict[str, Any]:
    """The Gilbert-Elliott channel with mean bad stay ``mean_burst`` ticks and long-run
    loss ``rate`` (loss_in_bad 1): p_bad_to_good = 1 / mean, and
    p_good_to_bad = rate p_bad_to_good / (1 - rate), so that g / (g + b) = rate."""
    b = 1.0 / mean_burst
    return {"model": "burst", "p_good_to_bad": rate * b / (1.0 - rate), "p_bad_to_good": b,
            "loss_in_bad": 1.0}


def _e_ave(scenario: dict[str, Any], seeds: list[int]) -> dict[str, Any]:
    from ..api import simulate_batch

    res = simulate_batch(scenario, seeds=seeds)
    vals = np.array([float(r.metrics["average_formation_error"]) for r in res])
    sd = float(vals.std(ddof=1)) if len(vals) > 1 else 0.0
    return {"mean": float(vals.mean()), "sd": sd, "sem": sd / float(np.sqrt(len(vals))),
            "values": vals.tolist()}


def _scenario(name: str, formation: str, path: str, graph: Any = "nearest",
              **overrides: Any) -> dict[str, Any]:
    return thesis.build_scenario(name, formation, path, graph,
                                 overrides={**NOISE, **overrides})


def plan(quick: bool) -> list[tuple[str, dict[str, Any], dict[str, Any]]]:
    """Every cell of the study: (key, what it varies, the scenario)."""
    losses = LOSSES_QUICK if quick else LOSSES
    bursts = BURSTS_QUICK if quick else BURSTS
    lats = LATENCIES_QUICK if quick else LATENCIES
    cells = []
    for g, form, path in GROUPS:
        for w in WINDOWS:
            cells.append((f"{g}/estimation/window{w}", {"group": g, "axis": "estimation",
                                                         "window": w},
                          _scenario(g, form, path, **{"communication.enabled": False,
                                                      "controller.estimation.window": w})))
        for fb in FALLBACKS:
            for p in losses:
                cells.append((f"{g}/loss/{fb}/{p:g}", {"group": g, "axis": "loss",
                                                        "fallback": fb, "level": p},
                              _scenario(g, form, path, **{"communication.loss": p,
                                                          "communication.fallback": fb})))
            for m in bursts:
                cells.append((f"{g}/burst/{fb}/{m:g}", {"group": g, "axis": "burst",
                                                         "fallback": fb, "level": m},
                              _scenario(g, form, path,
                                        **{"communication.loss": burst_loss(m),
                                           "communication.fallback": fb})))
        for L in lats:
            cells.append((f"{g}/latency/{L}", {"group": g, "axis": "latency", "level": L},
                          _scenario(g, form, path, **{"communication.latency": L})))
    fig27 = load_setups()["fig27"]["groups"]
    for fov in FOVS:
        for gname, spec in fig27.items():
            sc = _scenario(f"fig27_{gname}", spec["formation"], spec["path"], spec["graph"],
                           **{"sensing.robot.field_of_view": fov})
            cells.append((f"fov/{fov:g}/{gname}", {"axis": "fov", "fov": fov,
                                                    "graph": gname}, sc))
    return cells


def run_radio(out_dir: Path, quick: bool = False,
              progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Run the study into ``out_dir``; returns ``{"runs": n, "seconds": s}``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    seeds = [BASE_SEED + k for k in range(SEEDS["quick" if quick else "full"])]
    cells = plan(quick)
    t0 = time.perf_counter()
    results: dict[str, Any] = {}
    for k, (key, what, sc) in enumerate(cells):
        results[key] = {**what, **_e_ave(sc, seeds)}
        if progress is not None:
            progress(k + 1, len(cells))
    summary = {"_meta": {"quick": quick, "seeds": seeds, "noise": NOISE,
                         "burst_rate": BURST_RATE, "runs": len(cells) * len(seeds),
                         "parameters": thesis.DEFAULT.describe()},
               "cells": results, "findings": findings(results)}
    atomic_write_text(out_dir / "summary.json", json.dumps(summary, indent=1, sort_keys=True))
    plot(results, out_dir / "radio.png", out_dir / "fov.png")
    atomic_write_text(out_dir / "report.md", report(summary))
    return {"runs": len(cells) * len(seeds), "seconds": time.perf_counter() - t0}


# --------------------------------------------------------------------------- reading
def _curve(results: dict[str, Any], group: str, axis: str, fallback: str | None = None
           ) -> list[tuple[float, float, float]]:
    """(level, mean E_ave, sem) of one axis, by level."""
    rows = [(float(c["level"]), c["mean"], c["sem"]) for c in results.values()
            if c.get("group") == group and c["axis"] == axis
            and (fallback is None or c.get("fallback") == fallback)]
    return sorted(rows)


def _estimation(results: dict[str, Any], group: str) -> dict[int, float]:
    return {int(c["window"]): c["mean"] for c in results.values()
            if c.get("group") == group and c["axis"] == "estimation"}


def overtake(curve: list[tuple[float, float, float]], level: float) -> float | None:
    """The first level of the curve whose E_ave is above ``level`` (estimation alone),
    interpolated linearly between the two levels around the crossing; None if the
    radio stays better over the whole axis."""
    for (x0, y0, _), (x1, y1, _) in zip(curve, curve[1:], strict=False):
        if y0 > level:
            return x0
        if y1 > level:
            return x0 + (level - y0) / (y1 - y0) * (x1 - x0)
    if curve and curve[0][1] > level:
        return curve[0][0]
    return None


def findings(results: dict[str, Any]) -> dict[str, Any]:
    """Where estimation alone overtakes the radio, per group, axis, fallback and window;
    and fig 27's ratios with and without the cone."""
    out: dict[str, Any] = {}
    for g, _, _ in GROUPS:
        est = _estimation(results, g)
        row: dict[str, Any] = {"estimation": est}
        for axis, fbs in (("loss", FALLBACKS), ("burst", FALLBACKS), ("latency", (None,))):
            for fb in fbs:
                curve = _curve(results, g, axis, fb)
                name = axis if fb is None else f"{axis}/{fb}"
                row[name] = {f"window{w}": overtake(curve, est[w]) for w in WINDOWS}
        out[g] = row
    fov: dict[str, Any] = {}
    for f in FOVS:
        e = {c["graph"]: c["mean"] for c in results.values()
             if c["axis"] == "fov" and c["fov"] == f}
        if e:
            fov[f"{f:g}"] = {**e, "two_leader_vs_single": e["two_leader"] / e["single"] - 1.0,
                             "complete_vs_two_leader": e["complete"] / e["two_leader"] - 1.0}
    out["fov"] = fov
    return out


def _where(x: float | None, unit: str, top: str, first: float) -> str:
    if x is None:
        return f"beyond the axis (radio better up to {top})"
    if x == first:
        return f"already at the axis' first level ({x:.3g}{unit})"
    return f"at {x:.3g}{unit}"


def report(summary: dict[str, Any]) -> str:
    f = summary["findings"]
    meta = summary["_meta"]
    lines = ["# Radio against estimation, and fig 27 with a 120-degree field of view", "",
             f"Robot-sensor noise: distance variance {meta['noise']['sensing.robot.distance_variance']:g} m^2, "
             f"bearing variance {meta['noise']['sensing.robot.angle_variance']:g} rad^2; "
             f"{len(meta['seeds'])} seeds per cell{' (quick)' if meta['quick'] else ''}; "
             "E_ave of eq. 5.1 in metres, mean over seeds.", "",
             "## Where estimation alone overtakes the radio", "",
             "The radio's E_ave crosses that of estimation without radio (window 1 = the thesis' two-point form, window 5 = a line through the last six sightings), interpolated linearly between the levels around the crossing. With the radio the estimation window is 1, so fallback `estimate` falls back on the two-point estimate:", ""]
    top = {"loss": f"{max(LOSSES):.0%} loss", "burst": f"{max(BURSTS):g}-tick bursts",
           "latency": f"{max(LATENCIES)} ticks"}
    unit = {"loss": " loss", "burst": "-tick mean bursts", "latency": " ticks of latency"}
    for g, _, _ in GROUPS:
        est = f[g]["estimation"]
        lines.append(f"- **{g}** (estimation alone: {est[1]:.4f} m with window 1, "
                     f"{est[5]:.4f} m with window 5):")
        for name, vals in f[g].items():
            if name == "estimation":
                continue
            axis = name.split("/")[0]
            fb = name.split("/")[1] if "/" in name else None
            label = (f"{axis} with fallback `{fb}`" if fb else axis)
            if axis == "burst":
                label += f" ({BURST_RATE:.0%} long-run loss)"
            first = {"loss": LOSSES[0], "burst": BURSTS[0], "latency": LATENCIES[0]}[axis]
            lines.append(f"  - {label}: window 1 {_where(vals['window1'], unit[axis], top[axis], first)}; "
                         f"window 5 {_where(vals['window5'], unit[axis], top[axis], first)}")
    lines += ["", "## Fig 27 (single, two-leader, complete following) with a limited field of view", ""]
    for fov, e in f["fov"].items():
        lines.append(f"- {fov} degrees: single {e['single']:.4f} m, two-leader {e['two_leader']:.4f} m, "
                     f"complete {e['complete']:.4f} m; two-leader {e['two_leader_vs_single']:+.0%} "
                     f"against single (thesis: about -25 %), complete {e['complete_vs_two_leader']:+.0%} "
                     "against two-leader (thesis: about -4 %)")
    lines += ["", "Plots: `radio.png` (E_ave against each axis, the estimation levels as lines), `fov.png`.", ""]
    return "\n".join(lines)


# --------------------------------------------------------------------------- plots
def plot(results: dict[str, Any], path: Path, fov_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axes_spec = (("loss", "independent loss"), ("burst", f"mean burst, ticks ({BURST_RATE:.0%} loss)"),
                 ("latency", "latency, ticks"))
    fig, axes = plt.subplots(len(GROUPS), 3, figsize=(13, 4 * len(GROUPS)), squeeze=False)
    for row, (g, _, _) in zip(axes, GROUPS, strict=True):
        est = _estimation(results, g)
        for ax, (axis, label) in zip(row, axes_spec, strict=True):
            fbs = (None,) if axis == "latency" else FALLBACKS
            for fb in fbs:
                c = np.array(_curve(results, g, axis, fb))
                if len(c):
                    ax.errorbar(c[:, 0], c[:, 1], yerr=c[:, 2], marker="o", capsize=3,
                                label="radio" if fb is None else f"radio, fallback {fb}")
            for w, style in zip(WINDOWS, ("--", ":"), strict=True):
                ax.axhline(est[w], color="k", linestyle=style, label=f"estimation, window {w}")
            ax.set_xlabel(label)
            ax.set_ylabel("E_ave, m")
            ax.set_title(g)
            if axis == "burst":
                ax.set_xscale("log")
            ax.legend(fontsize=7)
    fig.tight_layout()
    atomic_write_with(path, lambda tmp: fig.savefig(tmp, dpi=90, format="png"))
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    graphs = ("single", "two_leader", "complete")
    width = 0.35
    for k, f in enumerate(FOVS):
        vals = [next((c["mean"] for c in results.values() if c["axis"] == "fov"
                      and c["fov"] == f and c["graph"] == gr), np.nan) for gr in graphs]
        ax.bar(np.arange(3) + k * width, vals, width, label=f"{f:g} degrees")
    ax.set_xticks(np.arange(3) + width / 2, graphs)
    ax.set_ylabel("E_ave, m")
    ax.set_title("fig 27, grid of 6 on the 8: field of view")
    ax.legend()
    fig.tight_layout()
    atomic_write_with(fov_path, lambda tmp: fig.savefig(tmp, dpi=90, format="png"))
    plt.close(fig)
