"""Fig 30/31: four single-following sequences of the grid of 6 on the 8."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .. import plots, thesis
from ..analysis import grid_means, linear_fit, lists
from ..figure import Claim, Figure, FigureRuns, Verdict, fmt, grade, join_and, plan_groups

ID = "fig31"
R2_MIN = 0.9  # as fig 23: "linear" = a plane explains this share of the variance
WORST_BAND = (1.4, 2.0)  # "~70% above the best"
THESIS_WORST = 1.7


def plan(setups: dict[str, Any], quick: bool):
    return plan_groups(ID, setups, quick)


def analyse(fr: FigureRuns) -> dict[str, Any]:
    seqs = {}
    for group, g in fr.setup["groups"].items():
        dl, al = fr.plan.levels[group]
        e = grid_means(fr.group(group), dl, al, "average_formation_error")
        st = thesis.graph_stats(fr.plan.scenarios[group])
        seqs[group] = {
            "description": g.get("description", ""),
            "depth": st["depth"],
            "mean_leader_distance": st["mean_leader_distance"],
            "average_formation_error": float(e.mean()),
            "linear_fit_r2": linear_fit(dl, al, e)["r2"],
            "grid": lists(e),
            "distance_variances": dl,
            "angle_variances": al,
        }
    vals = {k: v["average_formation_error"] for k, v in seqs.items()}
    worst = max(vals, key=lambda k: vals[k])
    best = min(vals, key=lambda k: vals[k])
    return {
        "sequences": seqs,
        "worst": worst,
        "best": best,
        "worst_over_best": vals[worst] / vals[best],
    }


def plot(fr: FigureRuns, numbers: dict[str, Any], path: Path) -> None:
    items = [(f"{k} (depth {s['depth']})", s["average_formation_error"], s["distance_variances"],
              s["grid"]) for k, s in numbers["sequences"].items()]
    plots.cases(items, path, f"{ID}: {fr.setup['title']}")


def long_links(s) -> dict[str, list[tuple[int, int]]]:
    """Per sequence, its (follower, leader) links longer than one spacing: those look
    across the grid, past the neighbours (from the setup's graphs and slots)."""
    out = {}
    for name, g in s[ID]["_meta"]["setup"]["groups"].items():
        slots = thesis.formation_slots(g["formation"])
        links = [
            (int(k), int(leader))
            for k, leaders in g["graph"].items()
            for leader in leaders
            if np.hypot(*(slots[int(k)] - slots[int(leader)])) > thesis.SPACING * (1 + 1e-9)
        ]
        out[name] = sorted(links)
    return out


def _occlusion(s) -> str:
    """Why sequences with links across the grid do worse (a mechanism, not a measurement)."""
    across = "; ".join(
        f"{k}: {', '.join(f'{a} <- {b}' for a, b in links)}"
        for k, links in long_links(s).items()
        if links
    )
    return (
        f"Links that look across the grid ({across}) pass between two neighbours; as noise and "
        "the turns jiggle those neighbours into the line of sight the leader is hidden, and a "
        "blind follower keeps its last formation force and drifts. So here occlusion, not depth, "
        "dominates once angle noise is present; the thesis names occlusion as a cost of far "
        "leaders but saw a much milder effect."
    )


def _near_only(s) -> list[str]:
    """The sequences whose links are all one spacing long."""
    return [k for k, links in long_links(s).items() if not links]


def check_linear(s) -> Verdict:
    seq = s[ID]["sequences"]
    flags = [v["linear_fit_r2"] >= R2_MIN for v in seq.values()]
    if all(flags):
        reading = (
            "Errors of single following add along the chain; each link's error grows with the "
            "variances."
        )
    else:
        near = _near_only(s)
        reading = (
            f"The sequences with only {thesis.SPACING:g} m links ({join_and(near)}) have R^2 "
            f"{', '.join(fmt(seq[k]['linear_fit_r2']) for k in near)}. " + _occlusion(s)
        )
    return Verdict(
        grade(flags),
        "; ".join(f"{k}: R^2 {fmt(v['linear_fit_r2'])}" for k, v in seq.items()),
        f"linear fit R^2 >= {R2_MIN:g} for every sequence",
        reading,
    )


def noise_parts(s) -> dict[str, float] | None:
    """Per sequence, the part of E_ave that noise adds: the grid mean minus the grid's
    noise-free cell (E - E0); None when the summary has no grids."""
    seq = s[ID]["sequences"]
    if not all("grid" in v for v in seq.values()):
        return None
    return {k: v["average_formation_error"] - v["grid"][0][0] for k, v in seq.items()}


def _noise_sentence(s, deepest: str) -> str:
    """What the ordering is when only the part noise adds counts (empty without grids)."""
    n = noise_parts(s)
    if n is None:
        return ""
    worst, best = max(n, key=lambda k: n[k]), min(n, key=lambda k: n[k])
    ratio = n[worst] / n[best] if n[best] > 0 else float("inf")
    others = [k for k in _near_only(s) if k != deepest]
    near = ""
    if deepest in _near_only(s) and others:
        b = min(others, key=lambda k: n[k])
        if n[b] > 0:
            near = (f"; the deepest ({deepest}) is x{fmt(n[deepest] / n[b], 2)} the best other "
                    f"sequence with only {thesis.SPACING:g} m links ({b})")
    return (f"Counting only what noise adds (E - E0, the thesis' mechanism: each link adds its "
            f"own sensing error), the worst is {worst}, x{fmt(ratio, 2)} the best ({best})"
            f"{near}. ")


def check_worst(s) -> Verdict:
    f = s[ID]
    seq = f["sequences"]
    deepest = max(seq, key=lambda k: seq[k]["depth"])
    ratio = f["worst_over_best"]
    lo, hi = WORST_BAND
    ok_seq = f["worst"] == deepest
    ok_ratio = lo <= ratio <= hi
    lead = _noise_sentence(s, deepest)
    reading = lead + (
        "Each link of a chain adds its own sensing error, so the deepest sequence accumulates "
        "the most."
    )
    if not ok_ratio and ok_seq:
        reading += (
            f" The gap (x{fmt(ratio, 2)}) differs from the thesis' x{THESIS_WORST:g}: it depends "
            "on how much of E_ave is turn distortion common to all sequences, which depends on "
            "the unreported path size."
        )
    if not ok_seq:
        near = [k for k in _near_only(s) if k != deepest]
        if deepest in _near_only(s) and near:
            best_near = min(near, key=lambda k: seq[k]["average_formation_error"])
            bd = seq[deepest]["average_formation_error"] / seq[best_near]["average_formation_error"]
            depth = (
                f"Between the sequences whose links are all {thesis.SPACING:g} m, the long chain "
                f"{deepest} is x{fmt(bd, 2)} the best of the others ({best_near}; thesis: about "
                f"x{THESIS_WORST:g}), "
                + ("as depth predicts. " if bd > 1 else "in total not above it, as depth would "
                   "predict. ")
            )
        else:
            depth = ""
        reading = (
            lead + f"In total, the worst is {f['worst']}, not the deepest ({deepest}). " + depth
            + _occlusion(s)
        )
    n = noise_parts(s)
    noise = ("the part noise adds (E - E0): " + ", ".join(f"{k} {fmt(v)}" for k, v in n.items())
             + " m; in total: ") if n is not None else ""
    return Verdict(
        grade([ok_seq, ok_ratio]),
        noise + "; ".join(
            f"{k} (depth {v['depth']}, mean leader distance "
            f"{fmt(v['mean_leader_distance'], 2)} m): {fmt(v['average_formation_error'])} m"
            for k, v in seq.items()
        )
        + f"; worst {f['worst']} / best {f['best']} = {fmt(ratio, 2)}",
        f"worst is the deepest sequence and worst/best within {lo:.1f}-{hi:.1f} "
        f"(about {THESIS_WORST:g})",
        reading,
    )


def check_shallow(s) -> Verdict:
    f = s[ID]
    seq = f["sequences"]
    shallow = min(seq, key=lambda k: (seq[k]["depth"], -seq[k]["mean_leader_distance"]))
    ok = f["best"] != shallow
    return Verdict(
        "holds" if ok else "does not hold",
        f"shallowest {shallow} (depth {seq[shallow]['depth']}, mean leader distance "
        f"{fmt(seq[shallow]['mean_leader_distance'], 2)} m): "
        f"{fmt(seq[shallow]['average_formation_error'])} m; best {f['best']}",
        "the shallowest sequence is not the one with the lowest E_ave",
        "Far leaders cost: a fixed angle error displaces the sensed leader in proportion to its "
        "distance, and links across the grid are hidden by neighbours more often."
        if ok
        else "Here shallowness wins: the distance penalty of far leaders is smaller than the depth "
        "penalty of chains.",
    )


FIGURE = Figure(
    id=ID,
    plan=plan,
    analyse=analyse,
    plot=plot,
    claims=(
        Claim(
            "fig31-linear",
            "E_ave of every following sequence is linear in both variances.",
            check_linear,
        ),
        Claim(
            "fig31-worst",
            "The worst sequence (the longest chain) is ~70% above the best.",
            check_worst,
        ),
        Claim(
            "fig31-shallow",
            "The shallowest sequence, with far leaders, is not the best.",
            check_shallow,
        ),
    ),
)
