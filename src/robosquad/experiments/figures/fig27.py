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


def _noise_parts(f) -> dict[str, float]:
    """Per case, the part of E_ave that noise adds: the grid mean minus the noise-free
    cell (E - E0), the thesis' mechanism (averaging sensing errors) acts on this part."""
    return {g: f[g] - f["noise_free"][g] for g in ("single", "two_leader", "complete")}


def _led_by_noise(f, a: str, b: str, label: str, total: str) -> str:
    """The measured sentence: the part noise adds first, then the totals."""
    n = _noise_parts(f)
    nf = f["noise_free"]
    return (
        f"the part noise adds (E - E0): {label} {fmt(n[a])} -> {fmt(n[b])} m, "
        f"{change(f[f'reduction_noise_part_{total}'])}; in total: E_ave {fmt(f[a])} -> "
        f"{fmt(f[b])} m, {change(f[f'reduction_{total}'])} (noise-free {fmt(nf[a])} and "
        f"{fmt(nf[b])} m{_quad(f, f'reduction_quadrature_{total}')})"
    )


def _free_share(f, a: str, b: str) -> float | None:
    """The share of the total drop from ``a`` to ``b`` that the noise-free error's drop
    makes up (None when the totals do not differ)."""
    drop = f[a] - f[b]
    return (f["noise_free"][a] - f["noise_free"][b]) / drop if drop != 0 else None


def check_two_leader(s) -> Verdict:
    f = s[ID]
    r = f["reduction_two_leader_vs_single"]
    lo, hi = TWO_LEADER_BAND
    verdict = (
        "holds" if lo <= r <= hi else ("partly holds" if r > TWO_LEADER_PARTLY else "does not hold")
    )
    robots = _second_leaders(s)
    who = f"robot{'s' if len(robots) > 1 else ''} {join_and(robots)}"
    np_red = f["reduction_noise_part_two_leader_vs_single"]
    nf = f["noise_free"]
    share = _free_share(f, "single", "two_leader")
    if lo <= np_red <= hi:
        reading = (
            f"The part that noise adds falls by {pct(np_red)}, as the thesis' mechanism predicts: "
            f"averaging two leaders' independent sensing errors shrinks the error that reaches "
            f"{who}, and the two-leader robots damp errors coming down the single chain."
        )
    else:
        lead = (
            f"The part that noise adds, which the thesis' mechanism (averaging two leaders' "
            f"sensing errors) acts on, is {change(np_red)}; "
        )
        if share is not None and share > 0.5 and r > 0:
            lead += (
                f"{pct(share)} of the total's fall is the noise-free turn distortion of the 8 "
                f"shrinking ({fmt(nf['single'])} -> {fmt(nf['two_leader'])} m). "
            )
        else:
            lead += (
                f"the noise-free error (the turn distortion of the 8) goes "
                f"{fmt(nf['single'])} -> {fmt(nf['two_leader'])} m. "
            )
        verdict_note = (
            f"The total falls by {pct(r)}, so the claim holds on the total, but not for the "
            "thesis' reason. " if verdict == "holds" else f"The total falls by {pct(r)}. "
        )
        reading = (
            lead + verdict_note
            + f"Only {who} get a second leader, and that leader is itself a follower whose error "
            "is correlated with the first leader's (both descend from the same leaders); "
            "averaging two correlated pulls removes much less than the "
            f"1 - 1/sqrt(2) = {1 - 1 / math.sqrt(2):.0%} that independent errors would allow. "
            "When one of the two is hidden, the combined pull also jumps to the other. "
            "We have not isolated which of these dominates."
        )
    return Verdict(
        verdict,
        _led_by_noise(f, "single", "two_leader", "single -> two-leader", "two_leader_vs_single"),
        f"reduction of the total {100 * lo:g}-{100 * hi:g}% (about {100 * THESIS_TWO_LEADER:g}%); "
        f"> {100 * TWO_LEADER_PARTLY:g}% partly",
        reading,
    )


def check_complete(s) -> Verdict:
    f = s[ID]
    r = f["reduction_complete_vs_two_leader"]
    lo, hi = COMPLETE_BAND
    verdict = "holds" if lo <= r <= hi else ("partly holds" if r > hi else "does not hold")
    np_red = f["reduction_noise_part_complete_vs_two_leader"]
    lead = f"The part that noise adds is {change(np_red)} with complete following. "
    reading = lead + (
        "Far leaders add little: the position error they carry grows with distance (angle error x "
        "range) and they are more often occluded."
    )
    if verdict != "holds":
        reading = lead + (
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
        _led_by_noise(f, "two_leader", "complete", "two-leader -> complete",
                      "complete_vs_two_leader"),
        f"reduction of the total within {100 * lo:g}% to +{100 * hi:g}% (small either way); above "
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
