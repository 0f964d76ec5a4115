"""Fig 28/29: the grid of 6 through obstacles, single vs two-leader following; also
the fig 17/18 reading (disturbed among obstacles, recovers after) on its single run."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...metrics import instantaneous_errors
from .. import plots
from ..figure import Claim, Figure, FigureRuns, Verdict, fmt, grade, plan_groups

ID = "fig29"
TAIL = 5.0  # s at the end of the run over which "after" is read
#: disturbed: the peak among the posts exceeds both this multiple of the error before
#: them and this absolute error (m); recovered: the tail is within this multiple of
#: "before" or this margin (m) above it
PEAK_FACTOR, PEAK_MIN = 2.0, 0.02
RECOVER_FACTOR, RECOVER_MARGIN = 1.5, 0.02


def plan(setups: dict[str, Any], quick: bool):
    return plan_groups(ID, setups, quick)


def disturbance_and_recovery(res, zone: Sequence[float]) -> dict[str, float]:
    """Fig 17/18 reading on a fig 29 run: formation error before and inside the obstacle
    field (by the group centroid's x) and over the run's last ``TAIL`` seconds."""
    e = instantaneous_errors(res.trajectory, res.formation).mean(axis=1)
    cx = res.trajectory[1:, :, 0].mean(axis=1)
    before = e[(cx < zone[0]) & (cx > 1.0)]
    inside = e[(cx >= zone[0]) & (cx <= zone[1])]
    after = e[-int(round(TAIL / res.dt)) :]
    return {
        "before": float(before.mean()) if before.size else 0.0,
        "inside_mean": float(inside.mean()) if inside.size else 0.0,
        "inside_peak": float(inside.max()) if inside.size else 0.0,
        "after": float(after.mean()) if after.size else float("nan"),
    }


def analyse(fr: FigureRuns) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for group in fr.setup["groups"]:
        rr = fr.group(group)

        def mean(c, rr=rr):
            v = [r[c] for r in rr if r[c] is not None]
            return float(np.mean(v)) if v else 0.0

        out[group] = {
            "average_formation_error": mean("average_formation_error"),
            "roughness": mean("roughness"),
            "collisions": mean("collisions_total"),
            "collisions_robot_robot": mean("collisions_robot_robot"),
            "collisions_robot_obstacle": mean("collisions_robot_obstacle"),
            "max_formation_error": mean("max_formation_error"),
            "seeds": len(rr),
        }
    out["noise"] = fr.setup.get("noise") or {}
    out["disturbance"] = {
        g: disturbance_and_recovery(fr.lone(g), fr.setup["obstacle_zone"])
        for g in fr.setup["groups"]
    }
    return out


def plot(fr: FigureRuns, numbers: dict[str, Any], path: Path) -> None:
    plots.trajectories(
        [(g, fr.lone(g)) for g in fr.setup["groups"]],
        path,
        f"{ID}: {fr.setup['title']}",
        obstacles=fr.setup.get("obstacles"),
    )


def check_obstacles(s) -> Verdict:
    d = s[ID]["disturbance"]["single"]
    before, peak, after = d["before"], d["inside_peak"], d["after"]
    disturbed = peak > PEAK_FACTOR * before and peak > PEAK_MIN
    recovered = after is not None and after <= max(RECOVER_FACTOR * before,
                                                   before + RECOVER_MARGIN)
    reading = (
        "Avoidance forces push robots off their slots among the posts; past them only the "
        "formation pull remains and the group closes up again."
    )
    if not recovered:
        reading = (
            "The group is still out of shape after the obstacle field: the run ends before it has "
            "closed up, or avoidance left a follower on the wrong side of a post."
        )
    if not disturbed:
        reading = "The posts barely disturb this group: avoidance acts on few robots and briefly."
    return Verdict(
        grade([disturbed, recovered]),
        f"single-leader run (fig 29 scene, seed 0): mean E_t before the obstacles {fmt(before)} m, "
        f"peak among them {fmt(peak)} m, mean over the last {TAIL:g} s {fmt(after)} m",
        f"peak > {PEAK_FACTOR:g}x before and > {100 * PEAK_MIN:g} cm; mean over the last "
        f"{TAIL:g} s <= max({RECOVER_FACTOR:g}x before, before + {100 * RECOVER_MARGIN:g} cm)",
        reading,
    )


def check_smooth(s) -> Verdict:
    f = s[ID]
    a, b = f["single"], f["two_leader"]
    ok = b["roughness"] < a["roughness"]
    return Verdict(
        "holds" if ok else "does not hold",
        f"roughness (RMS jerk, m/s^3) single {fmt(a['roughness'])}, two-leader "
        f"{fmt(b['roughness'])}; E_ave {fmt(a['average_formation_error'])} vs "
        f"{fmt(b['average_formation_error'])} m; collisions {fmt(a['collisions'], 2)} vs "
        f"{fmt(b['collisions'], 2)} per run",
        "two-leader roughness below single's (roughness = RMS jerk of the followers)",
        "A follower pulled by two leaders averages their avoidance swerves, so each one's detour "
        "reaches it halved."
        if ok
        else "The second leader does not smooth the motion here: both leaders swerve around the "
        "same posts, so averaging their pulls does not cancel the swerve.",
    )


FIGURE = Figure(
    id=ID,
    plan=plan,
    analyse=analyse,
    plot=plot,
    trajectories=True,
    claims=(
        Claim(
            "fig17-obstacles",
            "Fig 17/18: the formation is disturbed near obstacles and recovers after them.",
            check_obstacles,
        ),
        Claim(
            "fig29-smooth",
            "Two-leader following moves more smoothly through obstacles.",
            check_smooth,
        ),
    ),
)
