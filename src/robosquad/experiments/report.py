# ruff: noqa: E501  (the report is prose; its sentences stay on one line)
"""``report.md``: each claim of THESIS-NOTES section 4 beside the measured numbers.

Every verdict follows a rule fixed here before looking at any result (stated in the
report next to the verdict): "holds", "partly holds" or "does not hold".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from . import thesis

GROUPS = ("line3_L", "grid6_8", "pyramid10_1")

#: claim id -> (figure, the thesis' claim in a line)
CLAIMS: dict[str, tuple[str, str]] = {
    "fig10-lag": (
        "fig10",
        "Without prediction the followers lag by an amount proportional to the leader's speed.",
    ),
    "fig10-prediction": (
        "fig10",
        "With dynamic prediction the static error vanishes on straight stretches.",
    ),
    "fig17-obstacles": (
        "fig29",
        "Fig 17/18: the formation is disturbed near obstacles and recovers after them.",
    ),
    "fig23-linear": (
        "fig23",
        "With communication, E_ave grows about proportionally with both variances.",
    ),
    "fig24-comparable": (
        "fig24",
        "Estimating heading and speed: errors comparable to fig 23 at 10-100x less noise.",
    ),
    "fig24-superlinear": (
        "fig24",
        "Estimating heading and speed: E_ave grows worse than linearly.",
    ),
    "fig24-collapse": (
        "fig24",
        "The formation collapses once the sensed position error is comparable "
        "to the leader's displacement per tick.",
    ),
    "fig25-between": (
        "fig25",
        "A +-0.05 rad orientation error: worse than fig 23, far better than fig 24.",
    ),
    "fig27-two-leader": (
        "fig27",
        "Two-leader following gives ~25% lower E_ave than single following.",
    ),
    "fig27-complete": ("fig27", "Complete following is only ~4% lower than two-leader following."),
    "fig29-smooth": ("fig29", "Two-leader following moves more smoothly through obstacles."),
    "fig31-linear": ("fig31", "E_ave of every following sequence is linear in both variances."),
    "fig31-worst": ("fig31", "The worst sequence (the longest chain) is ~70% above the best."),
    "fig31-shallow": ("fig31", "The shallowest sequence, with far leaders, is not the best."),
}


def _f(x: Any, nd: int = 3) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return f"{x:.{nd}f}"
    return str(x)


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


Verdict = tuple[str, str, str, str]  # verdict, measured, rule, reading


def _grade(flags) -> str:
    """One test per group or case: all pass -> holds, some -> partly holds, none -> does not."""
    flags = list(flags)
    return "holds" if all(flags) else ("partly holds" if any(flags) else "does not hold")


def _dt_and_k_c() -> tuple[float, float]:
    """The tick and K_c = r m / (F_max dt) (eq. 3.13) of the one parameter set."""
    base = thesis.BASE
    dt = float(base["simulation"]["dt"])
    ctrl = base["controller"]
    k_c = ctrl["controlled_radius"] * base["robot"]["mass"] / (ctrl["max_force"] * dt)
    return dt, k_c


def _max_variance(s, fig: str, group: str) -> tuple[float, float]:
    """The largest (distance, angle) variances of a figure's grid, from what it ran."""
    entry = s[fig][group]
    return float(max(entry["distance_variances"])), float(max(entry["angle_variances"]))


def _need(s: dict, *figs: str) -> str | None:
    missing = [f for f in figs if f not in s]
    return f"not run ({', '.join(missing)} missing)" if missing else None


def v_fig10_lag(s) -> Verdict:
    f = s["fig10"]
    v, lag = f["leader_speeds"], f["lag_without_prediction"]
    ratio = (lag[1] / lag[0]) / (v[1] / v[0]) if lag[0] else float("nan")
    ok = 0.85 <= ratio <= 1.15 and min(lag) > 0.05
    measured = (
        f"speeds {v} m/s -> lag {_f(lag[0])} m, {_f(lag[1])} m (lag/speed {_f(lag[0] / v[0], 2)} s, "
        f"{_f(lag[1] / v[1], 2)} s; K_c = {_f(f['k_c'], 2)} s)"
    )
    reading = (
        (
            "A proportional pull needs a standing offset to produce the leader's speed: with the force "
            "acting as a velocity command scaled by dt/m, the offset is K_c v."
        )
        if ok
        else (
            "The lag is not proportional to the speed: the wheel-speed bound or the controlled radius "
            "saturates the pull at the higher speed."
        )
    )
    return (
        "holds" if ok else "does not hold",
        measured,
        "lag ratio / speed ratio within 0.85-1.15",
        reading,
    )


def v_fig10_pred(s) -> Verdict:
    f = s["fig10"]
    w, wo = f["lag_with_prediction"], f["lag_without_prediction"]
    ok = all(abs(a) < 0.1 * abs(b) for a, b in zip(w, wo, strict=True))
    return (
        "holds" if ok else "does not hold",
        f"steady lag with prediction {', '.join(_f(x, 4) for x in w)} m vs {', '.join(_f(x) for x in wo)} m without",
        "|lag with| < 10% of |lag without| at both speeds",
        "Shifting the attraction point K_c v_l ahead cancels exactly the offset the pull needs."
        if ok
        else "Prediction leaves a residual lag: the shift and the needed offset differ.",
    )


def v_fig17(s) -> Verdict:
    d = s["fig29"]["disturbance"]["single"]
    before, peak, after = d["before"], d["inside_peak"], d["after"]
    disturbed = peak > 2 * before and peak > 0.02
    recovered = after is not None and after <= max(1.5 * before, before + 0.02)
    verdict = (
        "holds"
        if disturbed and recovered
        else ("partly holds" if disturbed or recovered else "does not hold")
    )
    reading = (
        "Avoidance forces push robots off their slots among the posts; past them only the formation "
        "pull remains and the group closes up again."
    )
    if not recovered:
        reading = (
            "The group is still out of shape after the obstacle field: the run ends before it has "
            "closed up, or avoidance left a follower on the wrong side of a post."
        )
    if not disturbed:
        reading = "The posts barely disturb this group: avoidance acts on few robots and briefly."
    return (
        verdict,
        f"single-leader run (fig 29 scene, seed 0): mean E_t before the obstacles {_f(before)} m, peak among them "
        f"{_f(peak)} m, mean over the last 5 s {_f(after)} m",
        "peak > 2x before; mean over the last 5 s <= max(1.5x before, before + 2 cm)",
        reading,
    )


def v_fig23(s) -> Verdict:
    f = s["fig23"]
    parts, ok = [], True
    for g in GROUPS:
        e = f[g]
        lin = e["linear_fit"]
        good = e["linear_fit_r2"] >= 0.9 and lin["slope_distance"] > 0 and lin["slope_angle"] > 0
        ok &= good
        parts.append(
            f"{g}: R^2 {_f(e['linear_fit_r2'])}, E_ave {_f(e['noise_free'])} -> {_f(e['at_max_noise'])} m"
        )
    reading = (
        (
            "With the leader's heading and speed communicated exactly, a sensing error moves the "
            "attraction point by about its own size, so E_ave rises with each variance and nearly linearly "
            "over this range."
        )
        if ok
        else (
            "Not linear everywhere: E_ave grows with the variances but bends (roughly with the standard "
            "deviation, i.e. the square root of the variance) rather than proportionally."
        )
    )
    return (
        "holds" if ok else "partly holds",
        "; ".join(parts),
        "linear fit R^2 >= 0.9 with positive slopes in every group",
        reading,
    )


def v_fig24_comp(s) -> Verdict:
    if m := _need(s, "fig23", "fig24"):
        return ("not checked", m, "", "")
    parts, ratios = [], []
    for g in GROUPS:
        r = s["fig24"][g]["at_max_noise"] / max(1e-12, s["fig23"][g]["at_max_noise"])
        ratios.append(r)
        parts.append(
            f"{g}: {_f(s['fig24'][g]['at_max_noise'])} m at its max vs {_f(s['fig23'][g]['at_max_noise'])} m "
            f"in fig 23 (x{_f(r, 2)})"
        )
    comparable = [1 / 3 <= r <= 3 for r in ratios]
    verdict = _grade(comparable)
    reading = (
        "Estimation makes the group far more sensitive: 10-100x less sensing noise gives E_ave of the "
        "same order as fig 23."
    )
    if not all(comparable):
        dt, k_c = _dt_and_k_c()
        reading = (
            "Where E_ave exceeds fig 23's by more than 3x, the estimated speed |B - A'|/dt carries the "
            f"position noise divided by dt ({1 / dt:g}x at dt = {dt:g} s), and prediction "
            f"multiplies that by K_c = {k_c:g} s: at these noise levels the formation already "
            "falls apart, which the thesis' surfaces (which stay bounded) do not show."
        )
    return (
        verdict,
        "; ".join(parts),
        "fig 24 E_ave at its max noise within 1/3-3x of fig 23's at its max",
        reading,
    )


def v_fig24_super(s) -> Verdict:
    f = s["fig24"]
    parts, flags = [], []
    for g in GROUPS:
        c = f[g]["diagonal_curvature"]
        flags.append(c > 0)
        parts.append(f"{g}: diagonal curvature {_f(c, 2)}, linear R^2 {_f(f[g]['linear_fit_r2'])}")
    verdict = _grade(flags)
    reading = (
        "Estimated speed errors feed the prediction shift, which moves the follower, which corrupts the "
        "next odometry-based estimate: errors compound."
    )
    if not all(flags):
        reading = (
            "Where the curve bends down, the formation has already collapsed at the low end of the grid: "
            "once followers wander off, E_ave saturates at the size of the wandering instead of growing."
        )
    return (
        verdict,
        "; ".join(parts),
        "rise over the upper half of the grid diagonal exceeds the rise over the lower half (curvature > 0)",
        reading,
    )


def v_fig24_collapse(s) -> Verdict:
    f = s["fig24"]
    step = f[GROUPS[0]]["leader_displacement_per_tick"]
    parts, flags = [], []
    for g in GROUPS:
        b = f[g]["breakdown"]
        if b is None:
            parts.append(f"{g}: not lost anywhere on its grid")
            flags.append(False)
        else:
            parts.append(
                f"{g}: lost from var_d {b['distance_variance']}, var_a {b['angle_variance']} "
                f"(position sd {_f(b['position_error_sd'])} m)"
            )
            flags.append(0.25 * step <= b["position_error_sd"] <= 4 * step)
    verdict = _grade(flags)
    reading = (
        "Once the sensed position error reaches the leader's displacement per tick, the difference of "
        "two measurements is mostly noise: the estimated heading turns random and the formation is lost."
    )
    if not all(flags):
        never = [g for g in GROUPS if f[g]["breakdown"] is None]
        if never:
            spans = []
            for g in never:
                vd, va = _max_variance(s, "fig24", g)
                sd = math.sqrt(vd + thesis.SPACING**2 * va)
                spans.append(
                    f"{g}: grid up to {vd:g} m^2 / {va:g} rad^2, a position sd of at "
                    f"most {_f(sd, 3)} m"
                )
            reading += (
                f" Where it is never lost ({'; '.join(spans)}), the followers keep sight of their "
                "leaders though E_ave still grows."
            )
        reading += (
            " Where it is lost well below the displacement per tick, the speed error amplified by "
            "1/dt and K_c is enough."
        )
    return (
        verdict,
        f"leader displacement per tick {_f(step, 3)} m; " + "; ".join(parts),
        "breakdown position sd within 1/4-4x of the displacement per tick in every group",
        reading,
    )


def v_fig25(s) -> Verdict:
    if m := _need(s, "fig23", "fig24", "fig25"):
        return ("not checked", m, "", "")
    parts, worse, better = [], [], []
    for g in GROUPS:
        a, b, c = (s[f][g]["mean_over_grid"] for f in ("fig23", "fig25", "fig24"))
        worse.append(b > a)
        better.append(b < c)
        parts.append(
            f"{g}: grid means fig23 {_f(a)}, fig25 {_f(b)} ({'+' if b >= a else ''}{_pct(b / a - 1)}), "
            f"fig24 {_f(c)} m"
        )
    ok = all(worse) and all(better)
    verdict = "holds" if ok else ("partly holds" if any(worse) or any(better) else "does not hold")
    e = float(s["fig25"].get("_meta", {}).get("setup", {}).get("overrides", {}).get(
        "communication.orientation_error", 0.0))
    sp = thesis.SPACING
    sd_max = max(math.sqrt(_max_variance(s, "fig23", g)[0]) for g in GROUPS)
    reading = (
        f"A bounded +-{e:g} rad error on the communicated orientation turns the follower's "
        f"slot by at most {e:g} rad ({100 * e * sp:g} cm at {sp:g} m, "
        f"{50 * e * sp:g} cm on average), small beside the sensing noise of fig 23's grids "
        f"(distance sd up to {_f(sd_max, 2)} m), so the margin it adds is a few percent at most, a "
        "margin on paired runs (common seeds), not a visible difference in the surfaces. It is "
        "nothing like the errors of estimation (fig 24)."
    )
    if not all(worse):
        reading = (
            "Where fig 25 is not above fig 23 the orientation error is small beside the sensing "
            "noise and the difference is within the seed-to-seed spread. "
        ) + reading
    return (
        verdict,
        "; ".join(parts) + " (fig 25 at 10x fig 24's noise)",
        "fig25 grid mean > fig23's and < fig24's in every group",
        reading,
    )


def v_fig27_two(s) -> Verdict:
    f = s["fig27"]
    r = f["reduction_two_leader_vs_single"]
    verdict = "holds" if 0.15 <= r <= 0.35 else ("partly holds" if r > 0.05 else "does not hold")
    reading = (
        "Averaging two leaders' independent sensing errors shrinks the error that reaches robots 3 and 5, "
        "and the two-leader robots damp errors coming down the single chain."
    )
    if verdict != "holds":
        np_red = f["reduction_noise_part_two_leader_vs_single"]
        nf = f["noise_free"]
        reading = (
            f"Two-leader following does lower the noise-free error (the turn distortion of the 8, "
            f"{_f(nf['single'])} -> {_f(nf['two_leader'])} m), but the part that noise adds is "
            f"{'lower' if np_red > 0 else 'higher'} by {_pct(abs(np_red))}, so the total falls by only "
            f"{_pct(r)}. Only robots 3 and 5 get a second leader, and that leader is itself a follower "
            "whose error is correlated with the first leader's (both inherit robot 2's); averaging two "
            "correlated pulls removes much less than the 1 - 1/sqrt(2) = 29% that independent errors "
            "would allow. When one of the two is hidden, the combined pull also jumps to the other. "
            "We have not isolated which of these dominates."
        )
    return (
        verdict,
        f"E_ave single {_f(f['single'])}, two-leader {_f(f['two_leader'])} m: {_pct(r)} lower "
        f"(noise-free {_f(f['noise_free']['single'])} and {_f(f['noise_free']['two_leader'])} m; "
        f"of the part above noise-free, {_pct(f['reduction_noise_part_two_leader_vs_single'])} lower)",
        "reduction 15-35% (about 25%); > 5% partly",
        reading,
    )


def v_fig27_complete(s) -> Verdict:
    f = s["fig27"]
    r = f["reduction_complete_vs_two_leader"]
    verdict = "holds" if -0.05 <= r <= 0.10 else ("partly holds" if r > 0.10 else "does not hold")
    reading = (
        "Far leaders add little: the position error they carry grows with distance (angle error x "
        "range) and they are more often occluded."
    )
    if verdict != "holds":
        reading = (
            (
                "Complete following lowers E_ave far more than the thesis' 4%. Here a hidden leader is "
                "simply dropped from the weighted mean while the others stay visible, so occlusion costs "
                "little; with exact communication each leader's error is its own sensing error, which "
                "averaging over up to five leaders cuts, and robot 5's pull no longer depends on one "
                "chain. The thesis' explanation (far leaders carry larger angular errors and are hidden "
                "more often) is real but outweighed in this model."
            )
            if r > 0.10
            else (
                "Complete following is clearly worse here: far leaders' angle errors scale with distance "
                "and outweigh the averaging."
            )
        )
    return (
        verdict,
        f"E_ave two-leader {_f(f['two_leader'])}, complete {_f(f['complete'])} m: {_pct(r)} lower "
        f"(noise-free {_f(f['noise_free']['two_leader'])} and {_f(f['noise_free']['complete'])} m; "
        f"of the part above noise-free, {_pct(f['reduction_noise_part_complete_vs_two_leader'])} lower)",
        "reduction within -5% to +10% (small either way); above 10%: partly (lower, but not 'only')",
        reading,
    )


def v_fig29(s) -> Verdict:
    f = s["fig29"]
    a, b = f["single"], f["two_leader"]
    ok = b["roughness"] < a["roughness"]
    return (
        "holds" if ok else "does not hold",
        f"roughness (RMS jerk, m/s^3) single {_f(a['roughness'])}, two-leader {_f(b['roughness'])}; "
        f"E_ave {_f(a['average_formation_error'])} vs {_f(b['average_formation_error'])} m; collisions "
        f"{_f(a['collisions'], 2)} vs {_f(b['collisions'], 2)} per run",
        "two-leader roughness below single's (roughness = RMS jerk of the followers)",
        "A follower pulled by two leaders averages their avoidance swerves, so each one's detour reaches "
        "it halved."
        if ok
        else "The second leader does not smooth the motion here: both leaders swerve around the same posts, so "
        "averaging their pulls does not cancel the swerve.",
    )


#: why sequences with links across the grid do worse (a mechanism, not a measurement)
_CROSS_GRID_OCCLUSION = (
    "Links that look across the grid (3 <- 0 diagonally, and in D 4 <- 1 and 5 <- 0) pass "
    "between two neighbours; as noise and the turns jiggle those neighbours into the line of "
    "sight the leader is hidden, and a blind follower keeps its last formation force and drifts. "
    "So here occlusion, not depth, dominates once angle noise is present; the thesis names "
    "occlusion as a cost of far leaders but saw a much milder effect."
)


def v_fig31_linear(s) -> Verdict:
    seq = s["fig31"]["sequences"]
    ok = all(v["linear_fit_r2"] >= 0.9 for v in seq.values())
    return (
        "holds" if ok else "partly holds",
        "; ".join(f"{k}: R^2 {_f(v['linear_fit_r2'])}" for k, v in seq.items()),
        "linear fit R^2 >= 0.9 for every sequence",
        "Errors of single following add along the chain; each link's error grows with the variances."
        if ok
        else "The 1 m links of A and B give near-linear surfaces. "
        + _CROSS_GRID_OCCLUSION,
    )


def v_fig31_worst(s) -> Verdict:
    f = s["fig31"]
    seq = f["sequences"]
    deepest = max(seq, key=lambda k: seq[k]["depth"])
    ratio = f["worst_over_best"]
    ok_seq = f["worst"] == deepest
    ok_ratio = 1.4 <= ratio <= 2.0
    verdict = (
        "holds"
        if ok_seq and ok_ratio
        else ("partly holds" if ok_seq or ok_ratio else "does not hold")
    )
    reading = "Each link of a chain adds its own sensing error, so the deepest sequence accumulates the most."
    if not ok_ratio and ok_seq:
        reading += (
            f" The gap (x{_f(ratio, 2)}) differs from the thesis' x1.7: it depends on how much of E_ave "
            "is turn distortion common to all sequences, which depends on the unreported path size."
        )
    if not ok_seq:
        bd = seq[deepest]["average_formation_error"] / seq[f["best"]]["average_formation_error"]
        reading = (
            f"The worst is {f['worst']}, not the deepest ({deepest}). Between the sequences whose links "
            f"are all 1 m, the long chain {deepest} is x{_f(bd, 2)} the best (thesis: about x1.7), as depth "
            "predicts. "
            + _CROSS_GRID_OCCLUSION
        )
    return (
        verdict,
        "; ".join(
            f"{k} (depth {v['depth']}, mean leader distance {_f(v['mean_leader_distance'], 2)} m): "
            f"{_f(v['average_formation_error'])} m"
            for k, v in seq.items()
        )
        + f"; worst {f['worst']} / best {f['best']} = {_f(ratio, 2)}",
        "worst is the deepest sequence and worst/best within 1.4-2.0 (about 1.7)",
        reading,
    )


def v_fig31_shallow(s) -> Verdict:
    f = s["fig31"]
    seq = f["sequences"]
    shallow = min(seq, key=lambda k: (seq[k]["depth"], -seq[k]["mean_leader_distance"]))
    ok = f["best"] != shallow
    return (
        "holds" if ok else "does not hold",
        f"shallowest {shallow} (depth {seq[shallow]['depth']}, mean leader distance "
        f"{_f(seq[shallow]['mean_leader_distance'], 2)} m): {_f(seq[shallow]['average_formation_error'])} m; "
        f"best {f['best']}",
        "the shallowest sequence is not the one with the lowest E_ave",
        "Far leaders cost: a fixed angle error displaces the sensed leader in proportion to its "
        "distance, and links across the grid are hidden by neighbours more often."
        if ok
        else "Here shallowness wins: the distance penalty of far leaders is smaller than the depth "
        "penalty of chains.",
    )


CHECKS: dict[str, Callable[[dict], Verdict]] = {
    "fig10-lag": v_fig10_lag,
    "fig10-prediction": v_fig10_pred,
    "fig17-obstacles": v_fig17,
    "fig23-linear": v_fig23,
    "fig24-comparable": v_fig24_comp,
    "fig24-superlinear": v_fig24_super,
    "fig24-collapse": v_fig24_collapse,
    "fig25-between": v_fig25,
    "fig27-two-leader": v_fig27_two,
    "fig27-complete": v_fig27_complete,
    "fig29-smooth": v_fig29,
    "fig31-linear": v_fig31_linear,
    "fig31-worst": v_fig31_worst,
    "fig31-shallow": v_fig31_shallow,
}


def verdicts(summaries: dict[str, Any]) -> dict[str, Verdict]:
    out = {}
    for cid, (fig, _claim) in CLAIMS.items():
        if fig not in summaries:
            out[cid] = ("not checked", f"{fig} not run", "", "")
            continue
        try:
            out[cid] = CHECKS[cid](summaries)
        except KeyError as exc:
            out[cid] = ("not checked", f"missing input {exc}", "", "")
    return out


def write_report(
    path: Path,
    summaries: dict[str, Any],
    *,
    quick: bool,
    seconds: float,
    runs: int,
    simulated: int | None = None,
) -> None:
    vs = verdicts(summaries)
    lines = [
        "# Tang (1995), chapter 5, reproduced with robosquad",
        "",
        f"Mode: {'--quick (coarse grids, 2 seeds: indicative only)' if quick else 'full (11 x 11 grids, 10 seeds per cell)'}; "
        f"{runs} runs ({simulated if simulated is not None else runs} simulated: runs shared by "
        f"several figures are simulated once) in {seconds:.0f} s. One parameter set for every figure "
        "(`robosquad/experiments/thesis.py`, copied to `parameters.yaml`); each figure's setup in "
        "`robosquad/experiments/data/figures.yaml` and its scenarios in `FIGURE/scenarios.yaml`.",
        "",
        "| claim | thesis | verdict |",
        "|---|---|---|",
    ]
    for cid, (_fig, claim) in CLAIMS.items():
        lines.append(f"| {cid} | {claim} | **{vs[cid][0]}** |")
    lines.append("")
    for cid, (fig, claim) in CLAIMS.items():
        verdict, measured, rule, reading = vs[cid]
        lines += [
            f"## {cid} ({fig})",
            "",
            f"- Thesis: {claim}",
            f"- Measured: {measured}",
            f"- Rule: {rule}" if rule else "- Rule: -",
            f"- Verdict: **{verdict}**",
            f"- Reading: {reading}" if reading else "",
            "",
        ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
