"""Fig 26/27: the grid of 6 on the 8 with single, two-leader and complete following."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .. import plots
from ..analysis import grid_means, linear_fit, lists
from ..figure import Claim, Figure, FigureRuns, Verdict, change, fmt, join_and, pct, plan_groups

ID = "fig27"
THESIS_TWO_LEADER, THESIS_COMPLETE = 0.25, 0.04  # the thesis' reductions
TWO_LEADER_BAND = (0.15, 0.35)  # "~25% lower"
TWO_LEADER_PARTLY = 0.05  # lower by more than this, but outside the band: partly
COMPLETE_BAND = (-0.05, 0.10)  # "only ~4% lower": small either way


def plan(setups: dict[str, Any], quick: bool):
    return plan_groups(ID, setups, quick)


def analyse(fr: FigureRuns) -> dict[str, Any]:
    means: dict[str, float] = {}
    detail: dict[str, dict[str, Any]] = {}
    for group in fr.setup["groups"]:
        dl, al = fr.plan.levels[group]
        e = grid_means(fr.group(group), dl, al, "average_formation_error")
        means[group] = float(e.mean())
        detail[group] = {
            "distance_variances": dl,
            "angle_variances": al,
            "average_formation_error": lists(e),
            "linear_fit_r2": linear_fit(dl, al, e)["r2"],
        }
    base0 = {g: detail[g]["average_formation_error"][0][0] for g in detail}
    noise_part = {g: means[g] - base0[g] for g in means}
    quad = {g: quadrature_part(means[g], base0[g]) for g in means}
    return {
        "noise_free": base0,
        "quadrature_noise_part": quad,
        "reduction_quadrature_two_leader_vs_single": 1.0 - quad["two_leader"] / quad["single"],
        "reduction_quadrature_complete_vs_two_leader": 1.0 - quad["complete"] / quad["two_leader"],
        "reduction_noise_part_two_leader_vs_single": 1.0
        - noise_part["two_leader"] / noise_part["single"],
        "reduction_noise_part_complete_vs_two_leader": 1.0
        - noise_part["complete"] / noise_part["two_leader"],
        "single": means["single"],
        "two_leader": means["two_leader"],
        "complete": means["complete"],
        "reduction_two_leader_vs_single": 1.0 - means["two_leader"] / means["single"],
        "reduction_complete_vs_two_leader": 1.0 - means["complete"] / means["two_leader"],
        "grids": detail,
    }


def quadrature_part(e: float, e0: float) -> float:
    """sqrt(E^2 - E0^2): the part of E_ave that noise adds if it is independent of the
    noise-free error (independent errors add in quadrature, not linearly); 0 when E is
    not above E0."""
    return math.sqrt(max(e * e - e0 * e0, 0.0))


def plot(fr: FigureRuns, numbers: dict[str, Any], path: Path) -> None:
    g = numbers["grids"]
    items = [(n, numbers[n], g[n]["distance_variances"], g[n]["average_formation_error"])
             for n in ("single", "two_leader", "complete")]
    plots.cases(items, path, f"{ID}: {fr.setup['title']}")


def _second_leaders(s) -> list[int]:
    """The robots that two-leader following gives a second leader (from the setup)."""
    groups = s[ID]["_meta"]["setup"]["groups"]
    one = {int(k): v for k, v in groups["single"]["graph"].items()}
    two = {int(k): v for k, v in groups["two_leader"]["graph"].items()}
    return sorted(k for k, ls in two.items() if len(ls) > len(one.get(k, [])))


def _quad(f, key: str) -> str:
    """", of the quadrature part sqrt(E^2 - E0^2), x% lower" when the summary has it."""
    return f", of the quadrature part sqrt(E^2 - E0^2), {change(f[key])}" if key in f else ""


def check_two_leader(s) -> Verdict:
    f = s[ID]
    r = f["reduction_two_leader_vs_single"]
    lo, hi = TWO_LEADER_BAND
    verdict = (
        "holds" if lo <= r <= hi else ("partly holds" if r > TWO_LEADER_PARTLY else "does not hold")
    )
    robots = _second_leaders(s)
    who = f"robot{'s' if len(robots) > 1 else ''} {join_and(robots)}"
    reading = (
        f"Averaging two leaders' independent sensing errors shrinks the error that reaches {who}, "
        "and the two-leader robots damp errors coming down the single chain."
    )
    if verdict != "holds":
        np_red = f["reduction_noise_part_two_leader_vs_single"]
        nf = f["noise_free"]
        reading = (
            f"Two-leader following does lower the noise-free error (the turn distortion of the 8, "
            f"{fmt(nf['single'])} -> {fmt(nf['two_leader'])} m), but the part that noise adds is "
            f"{'lower' if np_red >= 0 else 'higher'} by {pct(abs(np_red))}, so the total falls by "
            f"only {pct(r)}. Only {who} get a second leader, and that leader is itself a follower "
            "whose error is correlated with the first leader's (both descend from the same "
            "leaders); averaging two correlated pulls removes much less than the "
            f"1 - 1/sqrt(2) = {1 - 1 / math.sqrt(2):.0%} that independent errors would allow. "
            "When one of the two is hidden, the combined pull also jumps to the other. "
            "We have not isolated which of these dominates."
        )
    return Verdict(
        verdict,
        f"E_ave single {fmt(f['single'])}, two-leader {fmt(f['two_leader'])} m: {pct(r)} lower "
        f"(noise-free {fmt(f['noise_free']['single'])} and {fmt(f['noise_free']['two_leader'])} m; "
        f"of the part above noise-free E - E0, "
        f"{change(f['reduction_noise_part_two_leader_vs_single'])}"
        f"{_quad(f, 'reduction_quadrature_two_leader_vs_single')})",
        f"reduction {100 * lo:g}-{100 * hi:g}% (about {100 * THESIS_TWO_LEADER:g}%); "
        f"> {100 * TWO_LEADER_PARTLY:g}% partly",
        reading,
    )


def check_complete(s) -> Verdict:
    f = s[ID]
    r = f["reduction_complete_vs_two_leader"]
    lo, hi = COMPLETE_BAND
    verdict = "holds" if lo <= r <= hi else ("partly holds" if r > hi else "does not hold")
    reading = (
        "Far leaders add little: the position error they carry grows with distance (angle error x "
        "range) and they are more often occluded."
    )
    if verdict != "holds":
        reading = (
            f"Complete following lowers E_ave far more than the thesis' "
            f"{100 * THESIS_COMPLETE:g}% ({pct(r)} here). Here a "
            "hidden leader is simply dropped from the weighted mean while the others stay "
            "visible, so occlusion costs little; with exact communication each leader's error is "
            "its own sensing error, which averaging over several leaders cuts, and no follower's "
            "pull depends on one chain any more. The thesis' explanation (far leaders carry "
            "larger angular errors and are hidden more often) is real but outweighed in this "
            "model."
            if r > hi
            else "Complete following is clearly worse here: far leaders' angle errors scale with "
            "distance and outweigh the averaging."
        )
    return Verdict(
        verdict,
        f"E_ave two-leader {fmt(f['two_leader'])}, complete {fmt(f['complete'])} m: {pct(r)} lower "
        f"(noise-free {fmt(f['noise_free']['two_leader'])} and {fmt(f['noise_free']['complete'])} "
        f"m; of the part above noise-free E - E0, "
        f"{change(f['reduction_noise_part_complete_vs_two_leader'])}"
        f"{_quad(f, 'reduction_quadrature_complete_vs_two_leader')})",
        f"reduction within {100 * lo:g}% to +{100 * hi:g}% (small either way); above "
        f"{100 * hi:g}%: partly (lower, but not 'only')",
        reading,
    )


FIGURE = Figure(
    id=ID,
    plan=plan,
    analyse=analyse,
    plot=plot,
    claims=(
        Claim(
            "fig27-two-leader",
            "Two-leader following gives ~25% lower E_ave than single following.",
            check_two_leader,
        ),
        Claim(
            "fig27-complete",
            "Complete following is only ~4% lower than two-leader following.",
            check_complete,
        ),
    ),
)
