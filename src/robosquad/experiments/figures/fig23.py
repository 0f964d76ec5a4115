"""Fig 23: E_ave over the sensor's distance x angle variance, with communication."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .. import plots
from ..analysis import surface
from ..figure import Claim, Figure, FigureRuns, Verdict, fmt, grade, groups_of, plan_groups

ID = "fig23"
R2_MIN = 0.9  # "about proportional": a plane explains at least this share of the variance


def plan(setups: dict[str, Any], quick: bool):
    return plan_groups(ID, setups, quick)


def analyse(fr: FigureRuns) -> dict[str, Any]:
    return {g: surface(fr.group(g), *fr.plan.levels[g]) for g in fr.setup["groups"]}


def plot(fr: FigureRuns, numbers: dict[str, Any], path: Path) -> None:
    plots.surfaces(ID, numbers, list(fr.setup["groups"]), path, fr.setup["title"])


def check_linear(s) -> Verdict:
    f = s[ID]
    parts, flags = [], []
    for g in groups_of(s, ID):
        e = f[g]
        lin = e["linear_fit"]
        flags.append(
            e["linear_fit_r2"] >= R2_MIN and lin["slope_distance"] > 0 and lin["slope_angle"] > 0
        )
        parts.append(
            f"{g}: R^2 {fmt(e['linear_fit_r2'])}, E_ave {fmt(e['noise_free'])} -> "
            f"{fmt(e['at_max_noise'])} m"
        )
    ok = all(flags)
    reading = (
        "With the leader's heading and speed communicated exactly, a sensing error moves the "
        "attraction point by about its own size, so E_ave rises with each variance and nearly "
        "linearly over this range."
        if ok
        else "Not linear everywhere: E_ave grows with the variances but bends (roughly with the "
        "standard deviation, i.e. the square root of the variance) rather than proportionally."
    )
    return Verdict(
        grade(flags),
        "; ".join(parts),
        f"linear fit R^2 >= {R2_MIN:g} with positive slopes in every group",
        reading,
    )


FIGURE = Figure(
    id=ID,
    plan=plan,
    analyse=analyse,
    plot=plot,
    claims=(
        Claim(
            "fig23-linear",
            "With communication, E_ave grows about proportionally with both variances.",
            check_linear,
        ),
    ),
)
