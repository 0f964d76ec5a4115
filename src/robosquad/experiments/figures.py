"""``robosquad reproduce``: run the figures' sweeps together, then analyse and plot each.

Every figure's runs are expanded with the sweep machinery (:mod:`robosquad.sweep`)
and all batches of all requested figures go to one executor, largest first, so the
workers stay busy from the first batch to the last. Runs of a figure use common
random numbers (``seed_scheme: common``): replicate r has the same seed in every
cell and every group of that figure, which makes surfaces and comparisons smoother
without favouring any setting.
"""

from __future__ import annotations

import copy
import json
import math
import time
from collections.abc import Callable, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..api import NOISE_FIELDS, with_overrides
from ..sweep import (
    MAX_BATCH_ELEMENTS,
    Batch,
    default_workers,
    expand,
    make_executor,
    parse_spec,
    split_params,
)
from . import thesis

TRAJECTORY_FIGURES = ("fig10", "fig29")  # their runs also return trajectories
FIGURES = ("fig10", "fig23", "fig24", "fig25", "fig27", "fig29", "fig31")
D = "sensing.robot.distance_variance"
A = "sensing.robot.angle_variance"
METRICS = [
    "average_formation_error",
    "max_formation_error",
    "roughness",
    "collisions.robot_robot",
    "collisions.robot_obstacle",
    "collisions.total",
    "formation_lost",
]


def load_setups() -> dict[str, Any]:
    text = resources.files("robosquad.experiments").joinpath("data/figures.yaml").read_text()
    return yaml.safe_load(text)


def levels(max_value: float, n: int) -> list[float]:
    if n == 1:
        return [0.0]
    return [float(f"{max_value * k / (n - 1):.12g}") for k in range(n)]


def _path(spec: Any, speed: float = thesis.LEADER_SPEED) -> Any:
    if isinstance(spec, dict):
        spec = dict(spec)
        builder = spec.pop("builder")
        return thesis.path_of(builder, speed, **spec)
    return thesis.path_of(str(spec), speed)


def group_scenario(
    fig: str, group: str, g: dict[str, Any], setup: dict[str, Any]
) -> dict[str, Any]:
    return thesis.build_scenario(
        f"{fig}_{group}",
        g["formation"],
        _path(g["path"]),
        g["graph"],
        overrides=setup.get("overrides") or {},
        obstacles=setup.get("obstacles"),
    )


# --------------------------------------------------------------------------- planning
class FigurePlan:
    def __init__(self, name: str, setup: dict[str, Any], quick: bool):
        self.name = name
        self.setup = setup
        self.quick = quick
        self.scenarios: dict[str, dict[str, Any]] = {}
        self.sweeps: dict[str, Any] = {}
        self.levels: dict[str, tuple[list[float], list[float]]] = {}

    @property
    def runs(self) -> int:
        return sum(len(s.runs) for s in self.sweeps.values())


def plan_figure(name: str, setups: dict[str, Any], quick: bool) -> FigurePlan:
    setup = setups[name]
    size = setups["quick" if quick else "full"]
    plan = FigurePlan(name, setup, quick)
    if name == "fig10":
        for v in setup["speeds"]:
            for pred in (False, True):
                group = f"v{v}_{'with' if pred else 'without'}"
                sc = thesis.build_scenario(
                    f"fig10_{group}",
                    setup["formation"],
                    _path(setup["path"], speed=v),
                    setup["graph"],
                    overrides={"controller.prediction": pred},
                )
                plan.scenarios[group] = sc
                spec = {
                    "name": f"fig10/{group}",
                    "bases": {group: sc},
                    "replicates": 1,
                    "base_seed": setups["base_seed"],
                    "seed_scheme": "common",
                    "metrics": METRICS,
                }
                plan.sweeps[group] = expand(
                    parse_spec(spec, f"fig10/{group}"), source=f"fig10/{group}"
                )
        return plan
    overrides = dict(setup.get("overrides") or {})
    noise_over = {k: v for k, v in overrides.items() if k in NOISE_FIELDS}
    setup = {**setup, "overrides": {k: v for k, v in overrides.items() if k not in NOISE_FIELDS}}
    for group, g in setup["groups"].items():
        sc = group_scenario(name, group, g, setup)
        plan.scenarios[group] = sc
        spec: dict[str, Any] = {
            "name": f"{name}/{group}",
            "bases": {group: sc},
            "replicates": size["seeds"],
            "base_seed": setups["base_seed"],
            "seed_scheme": "common",
            "metrics": METRICS,
        }
        if "max_variance" in g:
            dl = levels(g["max_variance"][0], size["levels"])
            al = levels(g["max_variance"][1], size["levels"])
            plan.levels[group] = (dl, al)
            spec["grid"] = {D: dl, A: al}
            if noise_over:
                spec["runs"] = [noise_over]
        else:
            spec["runs"] = [{**(setup.get("noise") or {}), **noise_over}]
        plan.sweeps[group] = expand(parse_spec(spec, f"{name}/{group}"), source=f"{name}/{group}")
    return plan


# --------------------------------------------------------------------------- running
def _units(plans: Sequence[FigurePlan]) -> list[dict[str, Any]]:
    """Merge the runs of all figures by scenario structure (name aside).

    Runs of one unit differ only in seed and noise, so they can share engine batches
    across groups and figures; a (seed, noise) pair needed by several figures (the
    single-following grid of 6 on the 8 is fig 23's B, fig 27's single and fig 31's
    A) is simulated once and its metrics given to each.
    """
    units: dict[str, dict[str, Any]] = {}
    for p in plans:
        for group, sw in p.sweeps.items():
            base = sw.scenarios[group].model_dump(mode="json")
            for run in sw.runs:
                rest, noise = split_params(run.params)
                sc = with_overrides(base, rest).model_dump(mode="json") if rest else base
                key = json.dumps({k: v for k, v in sc.items() if k != "name"}, sort_keys=True)
                u = units.setdefault(key, {"scenario": sc, "jobs": {}, "trajectories": False})
                u["trajectories"] |= p.name in TRAJECTORY_FIGURES
                rk = (run.seed, json.dumps(noise, sort_keys=True))
                job = u["jobs"].setdefault(rk, {"seed": run.seed, "noise": noise, "consumers": []})
                job["consumers"].append((p.name, group, run))
    return list(units.values())


def run_plans(
    plans: Sequence[FigurePlan],
    *,
    workers: int | None,
    executor: str,
    scheduler: str | None,
    progress: Callable[[int, int], None] | None,
) -> tuple[dict[tuple[str, str], list[dict[str, Any]]], int]:
    """Run every figure's runs; (rows by (figure, group), runs actually simulated)."""
    nw = workers or default_workers()
    units = _units(plans)
    n_jobs = sum(len(u["jobs"]) for u in units)
    fair = max(32, math.ceil(n_jobs / (3 * nw)))
    batches: list[Batch] = []
    consumers: dict[str, list] = {}
    for ui, u in enumerate(units):
        sc = u["scenario"]
        size = len(sc["robots"]) * (sc["simulation"]["steps"] + 1)
        cap = max(1, min(128, MAX_BATCH_ELEMENTS // size, fair))
        jobs = list(u["jobs"].values())
        n_chunks = math.ceil(len(jobs) / cap)
        per = math.ceil(len(jobs) / n_chunks)
        for c in range(n_chunks):
            b = Batch(
                key=f"u{ui}#{c}",
                scenario=sc,
                steps=None,
                metrics=list(METRICS),
                trajectories=u["trajectories"],
            )
            for j, job in enumerate(jobs[c * per : (c + 1) * per]):
                rid = f"u{ui}:{c}:{j}"
                consumers[rid] = job["consumers"]
                b.runs.append(
                    {
                        "run_id": rid,
                        "base": "",
                        "replicate": 0,
                        "seed": job["seed"],
                        "params": "{}",
                        "noise": job["noise"],
                    }
                )
            batches.append(b)

    def cost(b: Batch) -> float:
        return len(b) * len(b.scenario["robots"]) * b.scenario["simulation"]["steps"]

    batches.sort(key=cost, reverse=True)
    total = sum(len(b) for b in batches)
    rows: dict[tuple[str, str], list[dict[str, Any]]] = {}
    done = 0
    if progress:
        progress(0, total)
    if not batches:
        return rows, 0
    ex = make_executor(executor, nw if executor == "dask" else workers, scheduler)
    with ex:
        for _b, got in ex.run(batches):
            for row in got:
                for fig, group, run in consumers[row["run_id"]]:
                    r = dict(row)
                    r.update(
                        run_id=run.run_id,
                        base=run.base,
                        replicate=run.replicate,
                        seed=run.seed,
                        params=run.params_json,
                    )
                    rows.setdefault((fig, group), []).append(r)
            done += len(got)
            if progress:
                progress(done, total)
    return rows, total


# --------------------------------------------------------------------------- analysis helpers
def _grid_means(
    rows: list[dict[str, Any]], dl: list[float], al: list[float], col: str
) -> np.ndarray:
    acc = np.zeros((len(dl), len(al)))
    cnt = np.zeros((len(dl), len(al)))
    di = {v: i for i, v in enumerate(dl)}
    ai = {v: i for i, v in enumerate(al)}
    for r in rows:
        p = json.loads(r["params"])
        i, j = di[float(p[D])], ai[float(p[A])]
        v = r[col]
        if v is None:
            continue
        acc[i, j] += v
        cnt[i, j] += 1
    return acc / np.maximum(cnt, 1)


def _lost_fraction(rows, dl, al, spacing: float) -> np.ndarray:
    lost = np.zeros((len(dl), len(al)))
    cnt = np.zeros((len(dl), len(al)))
    di = {v: i for i, v in enumerate(dl)}
    ai = {v: i for i, v in enumerate(al)}
    for r in rows:
        p = json.loads(r["params"])
        i, j = di[float(p[D])], ai[float(p[A])]
        bad = r["formation_lost"] is not None or r["average_formation_error"] > spacing
        lost[i, j] += bad
        cnt[i, j] += 1
    return lost / np.maximum(cnt, 1)


def linear_fit(dl: list[float], al: list[float], e: np.ndarray) -> dict[str, float]:
    """Least squares E = c0 + c_d * var_d + c_a * var_a over the cells; R^2."""
    x, y = np.meshgrid(dl, al, indexing="ij")
    X = np.column_stack([np.ones(x.size), x.ravel(), y.ravel()])
    z = e.ravel()
    coef, *_ = np.linalg.lstsq(X, z, rcond=None)
    resid = z - X @ coef
    ss_tot = float(((z - z.mean()) ** 2).sum())
    r2 = 1.0 - float((resid**2).sum()) / ss_tot if ss_tot > 0 else 1.0
    return {
        "r2": r2,
        "intercept": float(coef[0]),
        "slope_distance": float(coef[1]),
        "slope_angle": float(coef[2]),
    }


def diagonal_curvature(e: np.ndarray) -> float:
    """(upper-half rise - lower-half rise) / total rise along the diagonal of the grid:
    > 0 grows faster than linearly, < 0 slower (saturating), 0 linear."""
    n = min(e.shape)
    d = np.array([e[k, k] for k in range(n)])
    mid = (n - 1) / 2
    lo = np.interp(mid, np.arange(n), d) - d[0]
    hi = d[-1] - np.interp(mid, np.arange(n), d)
    total = d[-1] - d[0]
    return float((hi - lo) / total) if total != 0 else 0.0


def _finite(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _lists(a: np.ndarray) -> list:
    return [[_finite(float(v)) for v in row] for row in a]


# --------------------------------------------------------------------------- figures
def analyse_variance_figure(plan: FigurePlan, rows) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for group in plan.setup["groups"]:
        dl, al = plan.levels[group]
        rr = rows.get((plan.name, group), [])
        e = _grid_means(rr, dl, al, "average_formation_error")
        fit = linear_fit(dl, al, e)
        entry = {
            "distance_variances": dl,
            "angle_variances": al,
            "average_formation_error": _lists(e),
            "linear_fit_r2": fit["r2"],
            "linear_fit": fit,
            "diagonal_curvature": diagonal_curvature(e),
            "mean_over_grid": float(e.mean()),
            "noise_free": float(e[0, 0]),
            "at_max_noise": float(e[-1, -1]),
            "seeds_per_cell": len(rr) // max(1, e.size),
        }
        if plan.name == "fig24":
            lost = _lost_fraction(rr, dl, al, thesis.SPACING)
            entry["lost_fraction"] = _lists(lost)
            entry["breakdown"] = _breakdown(dl, al, lost)
            entry["leader_displacement_per_tick"] = (
                thesis.LEADER_SPEED * thesis.BASE["simulation"]["dt"]
            )
        out[group] = entry
    return out


def _breakdown(dl, al, lost) -> dict[str, float] | None:
    """The lowest-noise cell where most runs lost the formation (a follower blind for
    longer than ``lost_after``, or E_ave above one spacing); noise measured as the sd
    of the sensed leader position at one spacing, sqrt(var_d + spacing^2 var_a)."""
    best = None
    for i, d in enumerate(dl):
        for j, a in enumerate(al):
            if lost[i, j] > 0.5:
                sd = math.sqrt(d + thesis.SPACING**2 * a)
                if best is None or sd < best["position_error_sd"]:
                    best = {"distance_variance": d, "angle_variance": a, "position_error_sd": sd}
    return best


def analyse_fig27(plan: FigurePlan, rows) -> dict[str, Any]:
    means = {}
    detail = {}
    for group in plan.setup["groups"]:
        dl, al = plan.levels[group]
        e = _grid_means(rows.get((plan.name, group), []), dl, al, "average_formation_error")
        means[group] = float(e.mean())
        detail[group] = {
            "distance_variances": dl,
            "angle_variances": al,
            "average_formation_error": _lists(e),
            "linear_fit_r2": linear_fit(dl, al, e)["r2"],
        }
    base0 = {g: detail[g]["average_formation_error"][0][0] for g in detail}
    noise_part = {g: means[g] - base0[g] for g in means}
    return {
        "noise_free": base0,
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


def analyse_fig29(plan: FigurePlan, rows) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for group in plan.setup["groups"]:
        rr = rows.get((plan.name, group), [])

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
    out["noise"] = plan.setup.get("noise") or {}
    return out


def analyse_fig31(plan: FigurePlan, rows) -> dict[str, Any]:
    seqs = {}
    for group, g in plan.setup["groups"].items():
        dl, al = plan.levels[group]
        e = _grid_means(rows.get((plan.name, group), []), dl, al, "average_formation_error")
        st = thesis.graph_stats(plan.scenarios[group])
        seqs[group] = {
            "description": g.get("description", ""),
            "depth": st["depth"],
            "mean_leader_distance": st["mean_leader_distance"],
            "average_formation_error": float(e.mean()),
            "linear_fit_r2": linear_fit(dl, al, e)["r2"],
            "grid": _lists(e),
            "distance_variances": dl,
            "angle_variances": al,
        }
    vals = {k: v["average_formation_error"] for k, v in seqs.items()}
    worst, best = max(vals, key=vals.get), min(vals, key=vals.get)
    return {
        "sequences": seqs,
        "worst": worst,
        "best": best,
        "worst_over_best": vals[worst] / vals[best],
    }


# --------------------------------------------------------------------------- fig 10 (lone runs)
class Traj:
    """The parts of a run a figure needs: trajectory, formation slots, dt, metrics."""

    def __init__(self, row: dict[str, Any], dt: float):
        self.trajectory = row["trajectory"]
        self.formation = row["formation"]
        self.dt = dt
        self.metrics = {"average_formation_error": row["average_formation_error"]}


def lone(plan: FigurePlan, rows, group: str, replicate: int = 0) -> Traj:
    rr = [r for r in rows.get((plan.name, group), []) if r["replicate"] == replicate]
    return Traj(rr[0], plan.scenarios[group]["simulation"]["dt"])


def fig10_runs(plan: FigurePlan, rows) -> dict:
    return {
        (v, pred): (plan.scenarios[g], lone(plan, rows, g))
        for v in plan.setup["speeds"]
        for pred in (False, True)
        for g in [f"v{v}_{'with' if pred else 'without'}"]
    }


def steady_lag(sc: dict[str, Any], res, window: float) -> float:
    """Mean distance (m) by which the followers trail their desired point along the
    leader's heading, over the last ``window`` seconds (the final straight)."""
    traj = res.trajectory
    k0 = max(1, traj.shape[0] - int(round(window / res.dt)))
    lead = traj[k0:, 0]
    lags = []
    for k, rb in enumerate(sc["robots"]):
        for f in rb.get("follow", []):
            li = [r["id"] for r in sc["robots"]].index(f["robot"])
            ld = traj[k0:, li]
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


def analyse_fig10(setup: dict[str, Any], runs) -> dict[str, Any]:
    speeds = list(setup["speeds"])
    without = [steady_lag(*runs[(v, False)], setup["window"]) for v in speeds]
    with_ = [steady_lag(*runs[(v, True)], setup["window"]) for v in speeds]
    kc = (
        thesis.BASE["controller"]["controlled_radius"]
        * thesis.BASE["robot"]["mass"]
        / (thesis.BASE["controller"]["max_force"] * thesis.BASE["simulation"]["dt"])
    )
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


def disturbance_and_recovery(res, zone: Sequence[float]) -> dict[str, float]:
    """Fig 17/18 reading on a fig 29 run: formation error before and inside the obstacle
    field (by the group centroid's x) and over the run's last 5 s."""
    from ..metrics import instantaneous_errors

    e = instantaneous_errors(res.trajectory, res.formation).mean(axis=1)
    cx = res.trajectory[1:, :, 0].mean(axis=1)
    before = e[(cx < zone[0]) & (cx > 1.0)]
    inside = e[(cx >= zone[0]) & (cx <= zone[1])]
    after = e[-int(round(5.0 / res.dt)) :]  # the last 5 s of the run, well past the field
    return {
        "before": float(before.mean()) if before.size else 0.0,
        "inside_mean": float(inside.mean()) if inside.size else 0.0,
        "inside_peak": float(inside.max()) if inside.size else 0.0,
        "after": float(after.mean()) if after.size else float("nan"),
    }


# --------------------------------------------------------------------------- plots
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_variance(
    name: str, summary: dict[str, Any], path: Path, groups: Sequence[str], title: str
) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, len(groups), figsize=(4.6 * len(groups), 4.0), squeeze=False)
    for ax, g in zip(axes[0], groups, strict=True):
        s = summary[g] if g in summary else summary["grids"][g]
        e = np.array(s["average_formation_error"] if "grid" not in s else s["grid"], dtype=float)
        dl, al = s["distance_variances"], s["angle_variances"]
        im = ax.imshow(
            e, origin="lower", aspect="auto", cmap="viridis", extent=[al[0], al[-1], dl[0], dl[-1]]
        )
        ax.set_xlabel("angle variance (rad$^2$)")
        ax.set_ylabel("distance variance (m$^2$)")
        ax.set_title(f"{g}  (R$^2$ lin = {s['linear_fit_r2']:.2f})", fontsize=9)
        fig.colorbar(im, ax=ax, label="E_ave (m)")
    fig.suptitle(f"{name}: {title}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _plot_cases(cases, path: Path, title: str) -> None:
    """Bars of E_ave over the grid per case, beside each case's E_ave against the
    distance variance (averaged over the angle variance). ``cases``: (label, grid
    mean, distance variances, 2-D E_ave grid)."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    a1.bar([c[0].split(" ")[0] for c in cases], [c[1] for c in cases],
           color=[f"C{k}" for k in range(len(cases))])
    a1.set_ylabel("E_ave over the grid (m)")
    for label, _mean, dvar, grid in cases:
        a2.plot(dvar, np.array(grid).mean(axis=1), "o-", label=label)
    a2.set_xlabel("distance variance (m$^2$), averaged over angle variance")
    a2.set_ylabel("E_ave (m)")
    a2.legend()
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_fig27(summary, path: Path, title: str) -> None:
    g = summary["grids"]
    cases = [(n, summary[n], g[n]["distance_variances"], g[n]["average_formation_error"])
             for n in ("single", "two_leader", "complete")]
    _plot_cases(cases, path, f"fig27: {title}")


def plot_fig31(summary, path: Path, title: str) -> None:
    cases = [(f"{k} (depth {s['depth']})", s["average_formation_error"], s["distance_variances"],
              s["grid"]) for k, s in summary["sequences"].items()]
    _plot_cases(cases, path, f"fig31: {title}")


def plot_trajectories(panels, path: Path, title: str, obstacles=None) -> None:
    """panels: list of (label, Result)."""
    plt = _plt()
    tr0 = panels[0][1].trajectory
    span = np.ptp(tr0[..., 0]) / max(1e-9, np.ptp(tr0[..., 1]))
    if span > 3:  # long and thin: one panel above the other
        fig, axes = plt.subplots(len(panels), 1, figsize=(11, 2.6 * len(panels)), squeeze=False)
        axes = axes[:, 0]
    else:
        fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4.5), squeeze=False)
        axes = axes[0]
    for ax, (label, res) in zip(axes, panels, strict=True):
        tr = res.trajectory
        n = tr.shape[0]
        for k in range(tr.shape[1]):
            ax.plot(tr[:, k, 0], tr[:, k, 1], lw=0.8)
        for frac in (0.0, 0.29, 0.59, 1.0):  # thesis snapshots 0, 172, 351, 598 of 600
            t = min(n - 1, int(round(frac * (n - 1))))
            ax.plot(tr[t, :, 0], tr[t, :, 1], "ko", ms=3)
            ax.plot(tr[t, 0, 0], tr[t, 0, 1], "r^", ms=5)
        for ob in obstacles or []:
            ng = ob["ngon"]
            ang = np.linspace(0, 2 * np.pi, ng["sides"] + 1)
            ax.fill(
                ng["center"][0] + ng["radius"] * np.cos(ang),
                ng["center"][1] + ng["radius"] * np.sin(ang),
                color="0.6",
            )
        ax.set_aspect("equal")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# --------------------------------------------------------------------------- driver
def reproduce(
    names: Sequence[str],
    out: str | Path,
    *,
    quick: bool = False,
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    report: bool = False,
) -> dict[str, Any]:
    """Reproduce the named figures into ``out/<fig>/``; with ``report``, ``out/report.md``."""
    for n in names:
        if n not in FIGURES:
            raise ValueError(f"unknown figure {n!r}; expected one of {', '.join(FIGURES)}")
    t0 = time.perf_counter()
    out = Path(out)
    setups = load_setups()
    plans = {n: plan_figure(n, setups, quick) for n in names}
    rows, simulated = run_plans(
        list(plans.values()),
        workers=workers,
        executor=executor,
        scheduler=scheduler,
        progress=progress,
    )
    t_runs = time.perf_counter() - t0
    summaries: dict[str, Any] = {}
    extra: dict[str, Any] = {}
    for n in names:
        plan = plans[n]
        d = out / n
        d.mkdir(parents=True, exist_ok=True)
        setup = setups[n]
        png = d / f"{n}.png"
        if n == "fig10":
            runs = fig10_runs(plan, rows)
            s = analyse_fig10(setup, runs)
            v = setup["speeds"][-1]
            plot_trajectories(
                [
                    (f"without prediction, v = {v} m/s", runs[(v, False)][1]),
                    (f"with prediction, v = {v} m/s", runs[(v, True)][1]),
                ],
                png,
                f"fig10: {setup['title']}",
            )
            scen = plan.scenarios
        elif n in ("fig23", "fig24", "fig25"):
            s = analyse_variance_figure(plan, rows)
            plot_variance(n, s, png, list(setup["groups"]), setup["title"])
            scen = plan.scenarios
        elif n == "fig27":
            s = analyse_fig27(plan, rows)
            plot_fig27(s, png, setup["title"])
            scen = plan.scenarios
        elif n == "fig29":
            s = analyse_fig29(plan, rows)
            runs = {g: (plan.scenarios[g], lone(plan, rows, g)) for g in setup["groups"]}
            s["disturbance"] = {
                g: disturbance_and_recovery(r, setup["obstacle_zone"]) for g, (_, r) in runs.items()
            }
            plot_trajectories(
                [(g, r) for g, (_, r) in runs.items()],
                png,
                f"fig29: {setup['title']}",
                obstacles=setup.get("obstacles"),
            )
            scen = plan.scenarios
        else:
            s = analyse_fig31(plan, rows)
            plot_fig31(s, png, setup["title"])
            scen = plan.scenarios
        s = _jsonable(s)
        s["_meta"] = {"quick": quick, "runs": plan.runs, "setup": setup}
        (d / "summary.json").write_text(json.dumps(s, indent=1, sort_keys=False))
        (d / "scenarios.yaml").write_text(
            yaml.safe_dump(_jsonable(copy.deepcopy(scen)), sort_keys=False)
        )
        summaries[n] = s
    (out / "parameters.yaml").parent.mkdir(parents=True, exist_ok=True)
    (out / "parameters.yaml").write_text(
        yaml.safe_dump(_jsonable(thesis.parameter_table()), sort_keys=False)
    )
    elapsed = time.perf_counter() - t0
    total_runs = sum(p.runs for p in plans.values())
    if report:
        from .report import write_report

        write_report(
            out / "report.md",
            summaries,
            quick=quick,
            seconds=elapsed,
            runs=total_runs,
            simulated=simulated,
        )
    extra["runs"] = total_runs
    extra["simulated"] = simulated
    extra["seconds"] = elapsed
    extra["seconds_simulating"] = t_runs
    extra["summaries"] = summaries
    return extra


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return _jsonable(x.item())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
