"""Fig 9/10: a column of 3 turning, without and with dynamic prediction (thesis 3.3).

No noise: the steady lag of a follower follows from the controller alone, K_c v
without prediction (eq. 3.13) and none with it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .. import plots, thesis
from ..figure import (
    Claim,
    Figure,
    FigurePlan,
    FigureRuns,
    Traj,
    Verdict,
    fmt,
    path_spec,
    sweep_of,
)

ID = "fig10"
#: lag ratio / speed ratio band that counts as proportional, and the smallest lag that
#: counts as a lag at all (a few cm would be numerical noise, not a standing offset)
RATIO_BAND = (0.85, 1.15)
MIN_LAG = 0.05  # m
#: prediction removes the static error if what is left is below this share of it
RESIDUAL = 0.10


def _group(v: float, pred: bool) -> str:
    return f"v{v}_{'with' if pred else 'without'}"


def plan(setups: dict[str, Any], quick: bool) -> FigurePlan:
    setup = setups[ID]
    params = thesis.params_of(setups)
    p = FigurePlan(ID, setup, quick)
    for v in setup["speeds"]:
        for pred in (False, True):
            group = _group(v, pred)
            sc = thesis.build_scenario(
                f"{ID}_{group}",
                setup["formation"],
                path_spec(setup["path"], speed=v),
                setup["graph"],
                overrides={"controller.prediction": pred},
                params=params,
            )
            p.scenarios[group] = sc
            p.sweeps[group] = sweep_of(f"{ID}/{group}", sc, 1, setups["base_seed"])
    return p


def steady_lag(sc: dict[str, Any], res: Traj, window: float) -> float:
    """Mean distance (m) by which the followers trail their desired point along the
    leader's heading, over the last ``window`` seconds (the final straight)."""
    traj = res.trajectory
    k0 = max(1, traj.shape[0] - int(round(window / res.dt)))
    lead = traj[k0:, 0]
    ids = [r["id"] for r in sc["robots"]]
    lags = []
    for k, rb in enumerate(sc["robots"]):
        for f in rb.get("follow", []):
            ld = traj[k0:, ids.index(f["robot"])]
            g = math.radians(f["angle"])
            th = ld[:, 2]
            want_x = ld[:, 0] + f["distance"] * np.cos(th + g)
            want_y = ld[:, 1] + f["distance"] * np.sin(th + g)
            me = traj[k0:, k]
            lag = (want_x - me[:, 0]) * np.cos(lead[:, 2]) + (want_y - me[:, 1]) * np.sin(
                lead[:, 2]
            )
            lags.append(float(lag.mean()))
    return float(np.mean(lags))


def _runs(fr: FigureRuns) -> dict[tuple[float, bool], tuple[dict[str, Any], Traj]]:
    return {
        (v, pred): (fr.plan.scenarios[_group(v, pred)], fr.lone(_group(v, pred)))
        for v in fr.setup["speeds"]
        for pred in (False, True)
    }


def k_c(sc: dict[str, Any] | None = None) -> float:
    """K_c = r m / (F_max dt), eq. 3.13, of a scenario (default: the default regime's)."""
    base = thesis.BASE if sc is None else sc
    ctrl = base["controller"]
    return ctrl["controlled_radius"] * base["robot"]["mass"] / (
        ctrl["max_force"] * base["simulation"]["dt"]
    )


def analyse(fr: FigureRuns) -> dict[str, Any]:
    setup = fr.setup
    runs = _runs(fr)
    speeds = list(setup["speeds"])
    without = [steady_lag(*runs[(v, False)], setup["window"]) for v in speeds]
    with_ = [steady_lag(*runs[(v, True)], setup["window"]) for v in speeds]
    kc = k_c(next(iter(fr.plan.scenarios.values())))
    return {
        "leader_speeds": speeds,
        "lag_without_prediction": without,
        "lag_with_prediction": with_,
        "spacing": thesis.SPACING,
        "k_c": kc,
        "expected_lag_without_prediction": [kc * v for v in speeds],
        "lag_per_speed_without_prediction": [w / v for w, v in zip(without, speeds, strict=True)],
        "average_formation_error": {
            f"{v}_{'with' if p else 'without'}": runs[(v, p)][1].metrics["average_formation_error"]
            for v in speeds
            for p in (False, True)
        },
    }


def plot(fr: FigureRuns, numbers: dict[str, Any], path: Path) -> None:
    v = fr.setup["speeds"][-1]
    runs = _runs(fr)
    plots.trajectories(
        [
            (f"without prediction, v = {v} m/s", runs[(v, False)][1]),
            (f"with prediction, v = {v} m/s", runs[(v, True)][1]),
        ],
        path,
        f"{ID}: {fr.setup['title']}",
    )


def check_lag(s) -> Verdict:
    f = s[ID]
    v, lag = f["leader_speeds"], f["lag_without_prediction"]
    ratio = (lag[1] / lag[0]) / (v[1] / v[0]) if lag[0] else float("nan")
    lo, hi = RATIO_BAND
    ok = lo <= ratio <= hi and min(lag) > MIN_LAG
    measured = (
        f"speeds {v} m/s -> lag {fmt(lag[0])} m, {fmt(lag[1])} m "
        f"(lag/speed {fmt(lag[0] / v[0], 2)} s, "
        f"{fmt(lag[1] / v[1], 2)} s; K_c = {fmt(f['k_c'], 2)} s)"
    )
    reading = (
        "A proportional pull needs a standing offset to produce the leader's speed: with the force "
        "acting as a velocity command scaled by dt/m, the offset is K_c v."
        if ok
        else "The lag is not proportional to the speed: the wheel-speed bound or the controlled "
        "radius saturates the pull at the higher speed."
    )
    return Verdict(
        "holds" if ok else "does not hold",
        measured,
        f"lag ratio / speed ratio within {lo:g}-{hi:g}, both lags above {MIN_LAG:g} m",
        reading,
    )


def check_prediction(s) -> Verdict:
    f = s[ID]
    w, wo = f["lag_with_prediction"], f["lag_without_prediction"]
    ok = all(abs(a) < RESIDUAL * abs(b) for a, b in zip(w, wo, strict=True))
    return Verdict(
        "holds" if ok else "does not hold",
        f"steady lag with prediction {', '.join(fmt(x, 4) for x in w)} m vs "
        f"{', '.join(fmt(x) for x in wo)} m without",
        f"|lag with| < {100 * RESIDUAL:g}% of |lag without| at every speed",
        "Shifting the attraction point K_c v_l ahead cancels exactly the offset the pull needs."
        if ok
        else "Prediction leaves a residual lag: the shift and the needed offset differ.",
    )


FIGURE = Figure(
    id=ID,
    plan=plan,
    analyse=analyse,
    plot=plot,
    trajectories=True,
    claims=(
        Claim(
            "fig10-lag",
            "Without prediction the followers lag by an amount proportional to the leader's speed.",
            check_lag,
        ),
        Claim(
            "fig10-prediction",
            "With dynamic prediction the static error vanishes on straight stretches.",
            check_prediction,
        ),
    ),
)
