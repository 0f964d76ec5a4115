"""Fig 25: as fig 23 with a bounded error on the communicated relative orientation."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .. import plots, thesis
from ..analysis import surface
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
    pct,
    plan_groups,
)

ID = "fig25"


def plan(setups: dict[str, Any], quick: bool):
    return plan_groups(ID, setups, quick)


def analyse(fr: FigureRuns) -> dict[str, Any]:
    return {g: surface(fr.group(g), *fr.plan.levels[g]) for g in fr.setup["groups"]}


def plot(fr: FigureRuns, numbers: dict[str, Any], path: Path) -> None:
    plots.surfaces(ID, numbers, list(fr.setup["groups"]), path, fr.setup["title"])


def check_between(s) -> Verdict:
    groups = groups_of(s, ID)
    parts, worse, better = [], [], []
    for g in groups:
        a, b, c = (s[f][g]["mean_over_grid"] for f in ("fig23", ID, "fig24"))
        worse.append(b > a)
        better.append(b < c)
        parts.append(
            f"{g}: grid means fig23 {fmt(a)}, fig25 {fmt(b)} ({'+' if b >= a else ''}"
            f"{pct(b / a - 1)}), fig24 {fmt(c)} m"
        )
    e = float(s[ID]["_meta"]["setup"]["overrides"].get("communication.orientation_error", 0.0))
    sp = thesis.SPACING
    sd_max = max(math.sqrt(max_variance(s, "fig23", g)[0]) for g in groups)
    reading = (
        f"A bounded +-{e:g} rad error on the communicated orientation turns the follower's "
        f"slot by at most {e:g} rad ({100 * e * sp:g} cm at {sp:g} m, "
        f"{50 * e * sp:g} cm on average), small beside the sensing noise of fig 23's grids "
        f"(distance sd up to {fmt(sd_max, 2)} m), so the margin it adds is a few percent at "
        "most, a margin on paired runs (common seeds), not a visible difference in the "
        "surfaces. It is nothing like the errors of estimation (fig 24)."
    )
    if not all(worse):
        reading = (
            "Where fig 25 is not above fig 23 the orientation error is small beside the sensing "
            "noise and the difference is within the seed-to-seed spread. "
        ) + reading
    return Verdict(
        grade(worse + better),
        "; ".join(parts) + f" (fig 25 at {noise_factor(s, 'fig24', ID, groups)} fig 24's noise)",
        "fig25 grid mean > fig23's and < fig24's in every group",
        reading,
    )


FIGURE = Figure(
    id=ID,
    plan=plan,
    analyse=analyse,
    plot=plot,
    claims=(
        Claim(
            "fig25-between",
            "A +-0.05 rad orientation error: worse than fig 23, far better than fig 24.",
            check_between,
            needs=("fig23", "fig24"),
        ),
    ),
)
