"""Simulating candidates through the public API, and fitting the model's coefficients.

Every candidate of one design runs with the same seeds, noise, path and steps (common
random numbers: replica r of every candidate draws from the same seed), so differences
in ``E_ave`` come from the graphs, not from luck.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..api import simulate_batch
from ..scenario.paths import THESIS_PATHS, expand_path, path_duration
from ..scenario.templates import TemplateError, build_robots
from .candidates import DesignError, Formation, Graph

NOISE_D = "sensing.robot.distance_variance"
NOISE_A = "sensing.robot.angle_variance"


def leader_path(form: Formation, path: str | None) -> dict[str, Any]:
    """The group leader's path: a thesis path by name ("1", "L", "8"), else the
    formation's own (a scenario file's), else the straight "1"."""
    if path is None and form.path is not None:
        return copy.deepcopy(form.path)
    name = "1" if path is None else str(path)
    if name not in THESIS_PATHS:
        raise DesignError(
            "--path", f"unknown path {name!r}; expected one of {', '.join(THESIS_PATHS)}"
        )
    try:
        return expand_path(THESIS_PATHS[name])
    except TemplateError as exc:  # pragma: no cover - the catalogue is valid
        raise DesignError("--path", str(exc)) from None


def candidate_scenario(
    form: Formation,
    graph: Graph,
    *,
    path: dict[str, Any],
    noise: Mapping[str, float],
    steps: int | None = None,
    name: str = "design",
    description: str = "",
) -> dict[str, Any]:
    """A plain scenario mapping: the formation's settings, every robot on its slot
    (the group leader at the origin heading +x), the graph's follow records, the path."""
    sc = copy.deepcopy(form.base)
    sc["schema_version"] = 1
    sc["name"] = name
    if description:
        sc["description"] = description
    robots = build_robots(form.slots, [list(ls) for ls in graph], ids=form.ids,
                          origin=(0.0, 0.0))
    # build_robots puts slot 0 at the origin; shift so that the group leader is there
    lx, ly = form.slots[form.leader] - form.slots[0]
    for r in robots:
        r["pose"] = [round(r["pose"][0] - lx, 9) + 0.0, round(r["pose"][1] - ly, 9) + 0.0,
                     r["pose"][2]]
        if not r["follow"]:
            del r["follow"]
    robots[form.leader]["path"] = copy.deepcopy(path)
    sc["robots"] = robots
    sim = sc.setdefault("simulation", {})
    dt = float(sim.get("dt", 0.1))
    if steps is None:
        steps = int(math.floor(path_duration(path, (0.0, 0.0, 0.0)) / dt + 1e-9))
    sim["steps"] = int(steps)
    sens = sc.setdefault("sensing", {}).setdefault("robot", {})
    sens["range"] = float(form.sensor_range)
    sens["distance_variance"] = float(noise.get(NOISE_D, 0.0))
    sens["angle_variance"] = float(noise.get(NOISE_A, 0.0))
    sc.setdefault("robot", {})["diameter"] = float(form.diameter)
    return sc


def simulate_candidates(
    form: Formation,
    graphs: Sequence[Graph],
    *,
    path: dict[str, Any],
    noise: Mapping[str, float],
    seeds: Sequence[int],
    steps: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, float]]:
    """Mean and standard error of ``E_ave`` (eq. 5.1) of each graph over ``seeds``."""
    out = []
    for k, g in enumerate(graphs):
        sc = candidate_scenario(form, g, path=path, noise=noise, steps=steps)
        runs = simulate_batch(sc, seeds=list(seeds))
        e = np.array([r.metrics["average_formation_error"] for r in runs], dtype=float)
        lost = sum(r.metrics["formation_lost"] is not None for r in runs)
        out.append({
            "mean": float(e.mean()),
            "sem": float(e.std(ddof=1) / math.sqrt(len(e))) if len(e) > 1 else 0.0,
            "formation_lost_runs": int(lost),
        })
        if progress is not None:
            progress(k + 1, len(graphs))
    return out


# --------------------------------------------------------------------------- calibration
#: the runs the coefficients of ``predict.COEFFICIENTS`` were fitted on: formations the
#: design does not report on (docs/design.md), their own seeds, the straight "1"
CALIBRATION = {
    "formations": [
        {"template": "grid", "rows": 4, "cols": 2, "spacing": 1.0},
        {"template": "v", "count": 7, "spacing": 1.0},
    ],
    "candidates": 60,
    "max_leaders": 2,
    "seeds": list(range(500, 516)),
    "noise": {NOISE_D: 0.01, NOISE_A: 0.01},
    "sample_seed": 0,
    "grid": {
        "rho": [0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0],
        "rho_behind": [0.8, 1.2, 1.6, 2.0, 2.4, 2.8, 3.2, 3.6],
        "noise_behind": [1.0, 2.0, 4.0, 8.0],
    },
}


def calibrate(progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Refit the coefficients on the :data:`CALIBRATION` runs.

    ``rho``, ``rho_behind`` and ``noise_behind`` maximise the mean Spearman correlation
    of predicted and simulated ``E_ave`` over the calibration formations (a grid search:
    the ranking is what the design uses, and a rank criterion is not pulled by the few
    candidates whose formation breaks up); ``kappa`` is then the median ratio of
    simulated to (unscaled) predicted error. Takes a few minutes on two cores.
    """
    from scipy.stats import spearmanr

    from .candidates import sample_graphs
    from .predict import Coefficients, predicted_error
    from .source import from_template

    cal = CALIBRATION
    sets = []
    for spec in cal["formations"]:
        form = from_template(spec)
        rng = np.random.default_rng(cal["sample_seed"])
        graphs = sample_graphs(form, cal["max_leaders"], cal["candidates"], rng)
        sims = simulate_candidates(
            form, graphs, path=leader_path(form, "1"), noise=cal["noise"], seeds=cal["seeds"],
            progress=progress,
        )
        sets.append((form, graphs, np.array([s["mean"] for s in sims])))
    best: tuple[float, Coefficients] | None = None
    g = cal["grid"]
    for rho in g["rho"]:
        for rb in g["rho_behind"]:
            for nb in g["noise_behind"]:
                c = Coefficients(1.0, rho, rb, nb)
                rs = []
                for form, graphs, e in sets:
                    p = [predicted_error(form, x, cal["noise"], c) for x in graphs]
                    rs.append(float(spearmanr(p, e).statistic))
                score = float(np.mean(rs))
                if best is None or score > best[0] + 1e-12:
                    best = (score, c)
    assert best is not None
    c = best[1]
    ratios = [
        e[k] / predicted_error(form, x, cal["noise"], c)
        for form, graphs, e in sets
        for k, x in enumerate(graphs)
    ]
    kappa = float(np.median(ratios))
    return {
        "coefficients": {"kappa": round(kappa, 3), "rho": c.rho, "rho_behind": c.rho_behind,
                         "noise_behind": c.noise_behind},
        "mean_spearman": best[0],
        "runs": len(ratios) * len(cal["seeds"]),
    }


# --------------------------------------------------------------------------- the turn term
#: the runs the turn gain was fitted on (the calibration formations, on the "8") and the
#: formations it is checked on, which neither its form nor its gain was chosen with
TURN_FIT = {
    "fit_formations": {
        "grid 4 x 2": {"template": "grid", "rows": 4, "cols": 2, "spacing": 1.0},
        "v of 7": {"template": "v", "count": 7, "spacing": 1.0},
    },
    "held_apart": {
        "grid 3 x 3": {"template": "grid", "rows": 3, "cols": 3, "spacing": 1.0},
        "grid 4 x 3": {"template": "grid", "rows": 4, "cols": 3, "spacing": 1.0},
        "j of 7": {"template": "j", "count": 7, "spacing": 1.0},
    },
    "candidates": 30,
    "max_leaders": 2,
    "sample_seed": 11,
    "seeds": list(range(700, 708)),
    "noise": {NOISE_D: 0.01, NOISE_A: 0.01},
    "path": "8",
    "grid": [0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0],
}


def _rank_scores(pred: Sequence[float], sim: Sequence[float]) -> dict[str, float]:
    """Spearman over all graphs and over the better half by simulated E_ave."""
    from scipy.stats import spearmanr

    p, e = np.asarray(pred, float), np.asarray(sim, float)
    half = np.argsort(e, kind="stable")[: (len(e) + 1) // 2]
    return {"all": float(spearmanr(p, e).statistic),
            "top_half": float(spearmanr(p[half], e[half]).statistic)}


def fit_turn(paths: Sequence[str] = ("8", "1"),
             progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Fit the turn gain of :func:`.predict.turn_offsets` and check it where it was not
    fitted. ``turn`` maximises the mean Spearman over all sampled graphs of the fit
    formations on :data:`TURN_FIT`'s path (the other coefficients as fitted before);
    then every formation, fit and held apart, is scored on each of ``paths`` with the
    fitted gain and with none (Spearman over all graphs and over the better half).
    Several minutes on two cores."""
    from dataclasses import replace

    from .candidates import sample_graphs
    from .predict import COEFFICIENTS, path_turn_rate, predicted_error
    from .source import from_template

    cfg = TURN_FIT
    forms = {**cfg["fit_formations"], **cfg["held_apart"]}
    sims: dict[tuple[str, str], tuple[Any, list[Graph], list[float], Any]] = {}
    for pname in dict.fromkeys([cfg["path"], *paths]):
        for name, spec in forms.items():
            form = from_template(spec)
            graphs = sample_graphs(form, cfg["max_leaders"], cfg["candidates"],
                                   np.random.default_rng(cfg["sample_seed"]))
            path = leader_path(form, pname)
            got = simulate_candidates(form, graphs, path=path, noise=cfg["noise"],
                                      seeds=cfg["seeds"], progress=progress)
            sims[(pname, name)] = (form, graphs, [s["mean"] for s in got], path)

    def scores(pname: str, name: str, turn: float) -> dict[str, float]:
        form, graphs, e, path = sims[(pname, name)]
        c = replace(COEFFICIENTS, turn=turn)
        w = path_turn_rate(path)
        return _rank_scores([predicted_error(form, g, cfg["noise"], c, w) for g in graphs], e)

    fit = {t: float(np.mean([scores(cfg["path"], n, t)["all"] for n in cfg["fit_formations"]]))
           for t in cfg["grid"]}
    turn = max(cfg["grid"], key=lambda t: (fit[t], -t))
    return {
        "turn": turn,
        "fit_mean_spearman": fit,
        "scores": {pname: {name: {"fitted": scores(pname, name, turn),
                                  "without": scores(pname, name, 0.0),
                                  "held_apart": name in cfg["held_apart"]}
                           for name in forms}
                   for pname in paths},
    }


# --------------------------------------------------------------------------- the ranking
#: the ranking study behind ``predict.RANK_MODEL``: formations to fit on, to choose the
#: model on, and held apart (not used to fit or choose; looked at once, at the end)
RANKING: dict[str, Any] = {
    "train": {
        "grid 4 x 2": {"template": "grid", "rows": 4, "cols": 2, "spacing": 1.0},
        "v of 7": {"template": "v", "count": 7, "spacing": 1.0},
        "inverted v of 7": {"template": "inverted-v", "count": 7, "spacing": 1.0},
        "branched v of 7": {"template": "branched-v", "count": 7, "spacing": 1.0},
    },
    "validation": {
        "grid 3 x 3": {"template": "grid", "rows": 3, "cols": 3, "spacing": 1.0},
        "grid 4 x 3": {"template": "grid", "rows": 4, "cols": 3, "spacing": 1.0},
        "j of 7": {"template": "j", "count": 7, "spacing": 1.0},
        "inverted j of 7": {"template": "inverted-j", "count": 7, "spacing": 1.0},
    },
    "held_apart": {
        "closed line of 8": {"template": "closed-line", "count": 8, "spacing": 1.0},
        "pyramid of 6": {"template": "pyramid", "rows": 3, "spacing": 1.0},
        "grid 3 x 4": {"template": "grid", "rows": 3, "cols": 4, "spacing": 1.0},
    },
    "pool": 600, "pool_seed": 41, "top": 16, "random": 24, "random_seed": 42,
    "max_leaders": 2, "seeds": list(range(900, 908)), "noise": {NOISE_D: 0.01, NOISE_A: 0.01},
    "paths": ["1", "8"], "ridge": 1.0,
    # chosen on the validation formations (docs/design.md): straight, turning path
    "features": {"1": ["logpred", "chain_L", "L2_sum", "logturn", "lat_max"],
                 "8": ["logpred", "nlead", "chain_L", "chain_lat"]},
}


def ranking_candidates(form: Formation) -> list[Graph]:
    """The graphs the ranking study simulates on a formation: the :data:`RANKING`
    ``top`` best of a pool of sampled graphs by the noise model alone, and ``random``
    others of the pool."""
    from .candidates import sample_graphs
    from .predict import predicted_error

    cfg = RANKING
    pool = sample_graphs(form, cfg["max_leaders"], cfg["pool"],
                         np.random.default_rng(cfg["pool_seed"]))
    pred = np.array([predicted_error(form, g, cfg["noise"]) for g in pool])
    order = np.argsort(pred, kind="stable")
    top = [pool[k] for k in order[: cfg["top"]]]
    rest = [pool[k] for k in order[cfg["top"]:]]
    pick = np.random.default_rng(cfg["random_seed"]).choice(
        len(rest), size=min(cfg["random"], len(rest)), replace=False)
    return top + [rest[int(k)] for k in sorted(pick)]


def ranking_study(progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Simulate :data:`RANKING`'s candidates on every formation and path, fit the
    ranking model's weights on the training formations (ridge regression of log E_ave
    on the chosen features, both centred per formation, every graph), and score the
    fitted model and the noise model alone on every formation: Spearman over all
    graphs and over the better half by simulated E_ave. About 25 minutes on two cores."""
    from .predict import path_turn_rate, predicted_error, rank_features
    from .source import from_template

    cfg = RANKING
    roles = {name: role for role in ("train", "validation", "held_apart")
             for name in cfg[role]}
    specs = {name: spec for role in ("train", "validation", "held_apart")
             for name, spec in cfg[role].items()}
    out: dict[str, Any] = {"weights": {}, "offset": {}, "scores": {}}
    for pname in cfg["paths"]:
        sel = cfg["features"][pname]
        rows = {}
        for name, spec in specs.items():
            form = from_template(spec)
            graphs = ranking_candidates(form)
            sims = simulate_candidates(form, graphs, path=leader_path(form, pname),
                                       noise=cfg["noise"], seeds=cfg["seeds"],
                                       progress=progress)
            F = np.array([[rank_features(form, g, cfg["noise"])[k] for k in sel]
                          for g in graphs])
            e = np.log([s["mean"] for s in sims])
            base = [predicted_error(form, g, cfg["noise"]) for g in graphs]
            rows[name] = (F, e, base)
        X = np.vstack([rows[n][0] - rows[n][0].mean(0) for n in cfg["train"]])
        y = np.concatenate([rows[n][1] - rows[n][1].mean() for n in cfg["train"]])
        w = np.linalg.solve(X.T @ X + cfg["ridge"] * np.eye(len(sel)), X.T @ y)
        off = float(np.median(np.concatenate([rows[n][1] - rows[n][0] @ w
                                              for n in cfg["train"]])))
        out["weights"][pname] = dict(zip(sel, (float(v) for v in w), strict=True))
        out["offset"][pname] = off
        out["turn_rate"] = {p: path_turn_rate(leader_path(from_template(
            next(iter(cfg["train"].values()))), p)) for p in cfg["paths"]}
        out["scores"][pname] = {
            name: {"role": roles[name],
                   "model": _rank_scores(F @ w, np.exp(e)),
                   "noise_model": _rank_scores(base, np.exp(e))}
            for name, (F, e, base) in rows.items()}
    return out
