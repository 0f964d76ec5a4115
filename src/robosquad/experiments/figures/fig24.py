"""Fig 24: as fig 23 without communication: the followers estimate their leaders'
heading and speed from two successive sensings (thesis 4.2.2)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .. import plots, thesis
from ..analysis import lists, lost_fraction, surface
from ..figure import (
    Claim,
    Figure,
    FigureRuns,
    Verdict,
    fmt,
    grade,
    groups_of,
    max_variance,
    noise_factor,
    plan_groups,
)

ID = "fig24"
COMPARABLE = 3.0  # "comparable": within this factor of fig 23's E_ave
#: "comparable to the displacement per tick": the breakdown's sd within this factor of it
NEAR_STEP = 4.0
LOST = 0.5  # a cell counts as lost when more than this share of its runs lost the formation


def plan(setups: dict[str, Any], quick: bool):
    return plan_groups(ID, setups, quick)


def breakdown(dl, al, lost) -> dict[str, float] | None:
    """The lowest-noise cell where most runs lost the formation (a follower blind for
    longer than ``lost_after``, or E_ave above one spacing); noise measured as the sd
    of the sensed leader position at one spacing, sqrt(var_d + spacing^2 var_a)."""
    best = None
    for i, d in enumerate(dl):
        for j, a in enumerate(al):
            if lost[i, j] > LOST:
                sd = math.sqrt(d + thesis.SPACING**2 * a)
                if best is None or sd < best["position_error_sd"]:
                    best = {"distance_variance": d, "angle_variance": a, "position_error_sd": sd}
    return best


def analyse(fr: FigureRuns) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for g in fr.setup["groups"]:
        dl, al = fr.plan.levels[g]
        entry = surface(fr.group(g), dl, al)
        lost = lost_fraction(fr.group(g), dl, al, thesis.SPACING)
        entry["lost_fraction"] = lists(lost)
        entry["breakdown"] = breakdown(dl, al, lost)
        sc = fr.plan.scenarios[g]
        entry["leader_displacement_per_tick"] = (
            float(sc["robots"][0]["path"]["segments"][0]["speed"]) * sc["simulation"]["dt"]
        )
        out[g] = entry
    return out


def plot(fr: FigureRuns, numbers: dict[str, Any], path: Path) -> None:
    plots.surfaces(ID, numbers, list(fr.setup["groups"]), path, fr.setup["title"])


def check_comparable(s) -> Verdict:
    parts, ratios = [], []
    for g in groups_of(s, ID):
        mine, theirs = s[ID][g]["at_max_noise"], s["fig23"][g]["at_max_noise"]
        r = mine / max(1e-12, theirs)
        ratios.append(r)
        parts.append(f"{g}: {fmt(mine)} m at its max vs {fmt(theirs)} m in fig 23 (x{fmt(r, 2)})")
    comparable = [1 / COMPARABLE <= r <= COMPARABLE for r in ratios]
    less = noise_factor(s, ID, "fig23", groups_of(s, ID))
    reading = (
        f"Estimation makes the group far more sensitive: {less} less sensing noise gives E_ave "
        "of the same order as fig 23."
    )
    if not all(comparable):
        par = s[ID].get("_meta", {}).get("parameters") or thesis.DEFAULT.describe()
        dt, kc = float(par["dt"]), float(par["k_c"])
        reading = (
            f"Where E_ave exceeds fig 23's by more than {COMPARABLE:g}x, the estimated speed "
            f"|B - A'|/dt carries the position noise divided by dt ({1 / dt:g}x at dt = {dt:g} s), "
            f"and prediction multiplies that by K_c = {kc:g} s: at these noise levels the "
            "formation already falls apart, which the thesis' surfaces (which stay bounded) do "
            "not show."
        )
    return Verdict(
        grade(comparable),
        "; ".join(parts),
        f"fig 24 E_ave at its max noise within 1/{COMPARABLE:g}-{COMPARABLE:g}x of fig 23's at "
        "its max",
        reading,
    )


def check_superlinear(s) -> Verdict:
    f = s[ID]
    parts, flags = [], []
    for g in groups_of(s, ID):
        c = f[g]["diagonal_curvature"]
        flags.append(c > 0)
        r2 = fmt(f[g]["linear_fit_r2"])
        parts.append(f"{g}: diagonal curvature {fmt(c, 2)}, linear R^2 {r2}")
    reading = (
        "Estimated speed errors feed the prediction shift, which moves the follower, which "
        "corrupts the next odometry-based estimate: errors compound."
    )
    if not all(flags):
        reading = (
            "Where the curve bends down, the formation has already collapsed at the low end of the "
            "grid: once followers wander off, E_ave saturates at the size of the wandering instead "
            "of growing."
        )
    return Verdict(
        grade(flags),
        "; ".join(parts),
        "rise over the upper half of the grid diagonal exceeds the rise over the lower half "
        "(curvature > 0)",
        reading,
    )


def check_collapse(s) -> Verdict:
    f = s[ID]
    groups = groups_of(s, ID)
    step = f[groups[0]]["leader_displacement_per_tick"]
    parts, flags = [], []
    for g in groups:
        b = f[g]["breakdown"]
        if b is None:
            parts.append(f"{g}: not lost anywhere on its grid")
            flags.append(False)
        else:
            parts.append(
                f"{g}: lost from var_d {b['distance_variance']}, var_a {b['angle_variance']} "
                f"(position sd {fmt(b['position_error_sd'])} m)"
            )
            flags.append(step / NEAR_STEP <= b["position_error_sd"] <= NEAR_STEP * step)
    reading = (
        "Once the sensed position error reaches the leader's displacement per tick, the "
        "difference of two measurements is mostly noise: the estimated heading turns random and "
        "the formation is lost."
    )
    if not all(flags):
        never = [g for g in groups if f[g]["breakdown"] is None]
        if never:
            spans = []
            for g in never:
                vd, va = max_variance(s, ID, g)
                sd = math.sqrt(vd + thesis.SPACING**2 * va)
                spans.append(
                    f"{g}: grid up to {vd:g} m^2 / {va:g} rad^2, a position sd of at most "
                    f"{fmt(sd, 3)} m"
                )
            reading += (
                f" Where it is never lost ({'; '.join(spans)}), the followers keep sight of their "
                "leaders though E_ave still grows."
            )
        reading += (
            " Where it is lost well below the displacement per tick, the speed error amplified by "
            "1/dt and K_c is enough."
        )
    return Verdict(
        grade(flags),
        f"leader displacement per tick {fmt(step, 3)} m; " + "; ".join(parts),
        f"breakdown position sd within 1/{NEAR_STEP:g}-{NEAR_STEP:g}x of the displacement per "
        "tick in every group",
        reading,
    )


FIGURE = Figure(
    id=ID,
    plan=plan,
    analyse=analyse,
    plot=plot,
    claims=(
        Claim(
            "fig24-comparable",
            "Estimating heading and speed: errors comparable to fig 23 at 10-100x less noise.",
            check_comparable,
            needs=("fig23",),
        ),
        Claim(
            "fig24-superlinear",
            "Estimating heading and speed: E_ave grows worse than linearly.",
            check_superlinear,
        ),
        Claim(
            "fig24-collapse",
            "The formation collapses once the sensed position error is comparable "
            "to the leader's displacement per tick.",
            check_collapse,
        ),
    ),
)
