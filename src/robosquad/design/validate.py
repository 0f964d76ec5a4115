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
from .candidates import NOISE_A, NOISE_D, DesignError, Formation, Graph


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
    lost_times: bool = False,
) -> list[dict[str, Any]]:
    """Mean and standard error of ``E_ave`` (eq. 5.1) of each graph over ``seeds``, and
    each seed's (``per_seed``, in the order of ``seeds``); with ``lost_times`` also
    the time each seed's run loses the formation (``lost_at``, s; NaN where kept)."""
    out = []
    for k, g in enumerate(graphs):
        sc = candidate_scenario(form, g, path=path, noise=noise, steps=steps)
        runs = simulate_batch(sc, seeds=list(seeds))
        e = np.array([r.metrics["average_formation_error"] for r in runs], dtype=float)
        lost = sum(r.metrics["formation_lost"] is not None for r in runs)
        row: dict[str, Any] = {
            "mean": float(e.mean()),
            "sem": float(e.std(ddof=1) / math.sqrt(len(e))) if len(e) > 1 else 0.0,
            "formation_lost_runs": int(lost),
            "per_seed": [float(v) for v in e],
        }
        if lost_times:
            row["lost_at"] = [math.nan if r.metrics["formation_lost"] is None
                              else float(r.metrics["formation_lost"]) for r in runs]
        out.append(row)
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


def rank_scores(pred: Sequence[float], sim: Sequence[float]) -> dict[str, float]:
    """Spearman of ``pred`` against ``sim`` over all graphs (``"all"``) and over the
    better half by simulated E_ave (``"top_half"``): the two scores every ranking study
    of the design reports."""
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
        return rank_scores([predicted_error(form, g, cfg["noise"], c, w) for g in graphs], e)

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
                   "model": rank_scores(F @ w, np.exp(e)),
                   "noise_model": rank_scores(base, np.exp(e))}
            for name, (F, e, base) in rows.items()}
    return out


# --------------------------------------------------------------------------- the closed-loop model
#: the formations the closed-loop model (:mod:`.loop`, nothing fitted) was developed on
#: (every formation of the studies before it) and those held apart from it, named
#: before any of their runs (docs/design.md, "The closed-loop model"; score them with
#: :func:`lag_study`)
LOOP_STUDY: dict[str, Any] = {
    # held apart from the model (later development formations of the blind-risk term)
    "held_apart": {
        "inverted v of 9": {"template": "inverted-v", "count": 9, "spacing": 1.0},
        "j of 9": {"template": "j", "count": 9, "spacing": 1.0},
        "v of 11": {"template": "v", "count": 11, "spacing": 1.0},
        "pyramid of 10": {"template": "pyramid", "rows": 4, "spacing": 1.0},
    },
    # held apart from the blind-risk term at the slots (not adopted)
    "held_apart_slots": {
        "inverted v of 11": {"template": "inverted-v", "count": 11, "spacing": 1.0},
        "branched v of 11": {"template": "branched-v", "count": 11, "spacing": 1.0},
        "grid 3 x 5": {"template": "grid", "rows": 3, "cols": 5, "spacing": 1.0},
    },
    # held apart from the blind-risk term at the lagged positions (the default)
    "held_apart_blind": {
        "closed line of 12": {"template": "closed-line", "count": 12, "spacing": 1.0},
        "grid 2 x 6": {"template": "grid", "rows": 2, "cols": 6, "spacing": 1.0},
        "branched v of 13": {"template": "branched-v", "count": 13, "spacing": 1.0},
    },
}


# --------------------------------------------------------------------------- the lag term
#: the runs the lag term of ``predict.LAG_COEFFICIENTS`` is fitted on (the ranking
#: study's training formations and candidates, the straight "1") and the formations
#: named before it was scored: RANKING's held-apart three and three more
LAG_FIT: dict[str, Any] = {
    "bias_seeds": list(range(900, 904)), "settle_steps": 100, "path": "1",
    "kappa_grid": [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
    "held_apart_new": {
        "grid 2 x 5": {"template": "grid", "rows": 2, "cols": 5, "spacing": 1.0},
        "closed line of 6": {"template": "closed-line", "count": 6, "spacing": 1.0},
        "branched v of 9": {"template": "branched-v", "count": 9, "spacing": 1.0},
    },
}


def along_track_bias(form: Formation, graph: Graph, *, path: dict[str, Any],
                     noise: Mapping[str, float], seeds: Sequence[int],
                     settle_steps: int = 100) -> np.ndarray:
    """``(n,)`` each robot's mean offset from its slot along the group leader's heading
    (m, negative = behind), in the leader's frame, over ``seeds`` and every step after
    the first ``settle_steps``."""
    sc = candidate_scenario(form, graph, path=path, noise=noise)
    runs = simulate_batch(sc, seeds=list(seeds))
    lead = form.leader
    out = np.zeros(form.n)
    for r in runs:
        p = r.trajectory[1 + settle_steps:]
        th = p[:, lead, 2][:, None]
        dx = p[:, :, 0] - p[:, lead:lead + 1, 0]
        dy = p[:, :, 1] - p[:, lead:lead + 1, 1]
        along = np.cos(th) * dx + np.sin(th) * dy
        rel = np.asarray(r.formation, float)
        out += (along - (rel[:, 0] - rel[lead, 0])[None, :]).mean(axis=0)
    result: np.ndarray = out / len(runs)
    return result


def lag_regression(rows: Sequence[tuple[Formation, Graph, np.ndarray]],
                   noise: Mapping[str, float]) -> tuple[float, float]:
    """``(lag_along, lag_across)``: least squares (no intercept) of each follower's own
    along-track lag, its offset minus its leaders' mean (:func:`along_track_bias`), on
    ``-D_along`` and ``-D_across``, its fresh aim-point noise (``predict.fresh_noise``)."""
    from .predict import fresh_noise

    X, y = [], []
    for form, graph, bias in rows:
        D = fresh_noise(form, graph, noise)
        for i, leaders in enumerate(graph):
            if leaders:
                X.append(-D[i])
                y.append(bias[i] - np.mean([bias[j] for j in leaders]))
    w = np.linalg.lstsq(np.asarray(X), np.asarray(y), rcond=None)[0]
    return float(w[0]), float(w[1])


def fit_lag(progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Fit the lag term on :data:`RANKING`'s training formations, on the "1".

    ``lag_along`` and ``lag_across`` by :func:`lag_regression` on the measured
    along-track offsets of the better half of each formation's candidates
    (:func:`ranking_candidates`; better by the mean E_ave over :data:`LAG_FIT`'s
    ``bias_seeds``: the others lose the formation and their offsets are not lags);
    then ``kappa`` (the noise part's scale beside the lag) from ``kappa_grid``,
    maximising the mean Spearman over the better half of the same formations against
    :data:`RANKING`'s seeds. A minute or two on two cores."""
    from dataclasses import replace

    from .predict import COEFFICIENTS, predicted_error
    from .source import from_template

    cfg, rk = LAG_FIT, RANKING
    rows, sets = [], []
    for spec in rk["train"].values():
        form = from_template(spec)
        graphs = ranking_candidates(form)
        path = leader_path(form, cfg["path"])
        sims = simulate_candidates(form, graphs, path=path, noise=rk["noise"],
                                   seeds=rk["seeds"], progress=progress)
        e = np.array([s["mean"] for s in sims])
        e_bias = np.array([np.mean([s["per_seed"][rk["seeds"].index(k)]
                                    for k in cfg["bias_seeds"]]) for s in sims])
        better = np.argsort(e_bias, kind="stable")[: (len(graphs) + 1) // 2]
        for k in sorted(better):
            rows.append((form, graphs[k], along_track_bias(
                form, graphs[k], path=path, noise=rk["noise"], seeds=cfg["bias_seeds"],
                settle_steps=cfg["settle_steps"])))
        sets.append((form, graphs, e))
    la, lc = lag_regression(rows, rk["noise"])
    fit = {}
    for kappa in cfg["kappa_grid"]:
        c = replace(COEFFICIENTS, kappa=kappa, lag_along=round(la, 2), lag_across=round(lc, 2))
        fit[kappa] = float(np.mean([
            rank_scores([predicted_error(f, g, rk["noise"], c) for g in gs], e)["top_half"]
            for f, gs, e in sets]))
    kappa = max(cfg["kappa_grid"], key=lambda k: (fit[k], -k))
    return {"lag_along": round(la, 2), "lag_across": round(lc, 2), "kappa": kappa,
            "fit_mean_top_half": fit, "followers": sum(
                sum(1 for ls in g if ls) for _, g, _ in rows)}


def seed_reliability(per_seed: np.ndarray, sizes: Sequence[int] = (4, 8, 16, 32),
                     draws: int = 200, seed: int = 0) -> dict[int, dict[str, float]]:
    """How well an ``N``-seed mean of E_ave ranks the graphs, from ``per_seed`` (graphs x
    seeds), for each ``N`` in ``sizes`` (at most half the seeds): over ``draws`` random
    splits, the Spearman between two disjoint ``N``-seed means over all graphs and over
    the better half by the first (``reliability``, ``reliability_top_half``), and the
    Spearman over that better half between the ``N``-seed mean and the mean of every
    other seed (``ceiling_top_half``: what a model that knew the true mean would score
    against an ``N``-seed truth; ``ceiling_top_half_p10`` its 10th percentile)."""
    E = np.asarray(per_seed, float)
    rng = np.random.default_rng(seed)
    out: dict[int, dict[str, float]] = {}
    for n in sizes:
        if 2 * n > E.shape[1]:
            continue
        ra, rt, ce = [], [], []
        for _ in range(draws):
            p = rng.permutation(E.shape[1])
            a, b, rest = E[:, p[:n]].mean(1), E[:, p[n:2 * n]].mean(1), E[:, p[n:]].mean(1)
            s = rank_scores(b, a)
            ra.append(s["all"])
            rt.append(s["top_half"])
            ce.append(rank_scores(rest, a)["top_half"])
        out[n] = {"reliability": float(np.mean(ra)), "reliability_top_half": float(np.mean(rt)),
                  "ceiling_top_half": float(np.mean(ce)),
                  "ceiling_top_half_p10": float(np.percentile(ce, 10))}
    return out


def spearman_brown(r: float, factor: float) -> float:
    """The reliability of a mean over ``factor`` times as many seeds as one of
    reliability ``r`` (the Spearman-Brown formula)."""
    return float(factor * r / (1.0 + (factor - 1.0) * r))


def lag_study(formations: Mapping[str, Mapping[str, Any]] | None = None,
              seeds: Sequence[int] | None = None, paths: Sequence[str] = ("1", "8"),
              progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Score the noise model, the noise model with the lag term
    (``predict.LAG_COEFFICIENTS``), the ranking model, the sum of the ranks the lag
    and the ranking model give (``"lag + ranking"``) and the closed-loop model
    (``"loop"``, :mod:`.loop`) on each formation
    (default: :data:`RANKING`'s held-apart three and :data:`LAG_FIT`'s three new ones)
    and path: Spearman over all of :func:`ranking_candidates` and over the better half
    by simulated E_ave (the mean over the first 8 of ``seeds``, the study's truth, and
    over all of them), and the truth's own reliability (:func:`seed_reliability`; and the
    study's 8 seeds split 4 + 4 over their better half, ``split_half_8``, lifted to 8 by
    :func:`spearman_brown`).
    ``seeds`` default: 900-963. About 10 minutes on two cores for the default six."""
    from scipy.stats import rankdata

    from .loop import loop_error, loop_params
    from .predict import (
        COEFFICIENTS,
        LAG_COEFFICIENTS,
        path_turn_rate,
        predicted_error,
        ranked_error,
    )
    from .source import from_template

    forms = dict(formations) if formations is not None else {
        **RANKING["held_apart"], **LAG_FIT["held_apart_new"]}
    seeds = list(range(900, 964)) if seeds is None else list(seeds)
    noise = RANKING["noise"]
    out: dict[str, Any] = {}
    for pname in paths:
        for name, spec in forms.items():
            form = from_template(spec)
            graphs = ranking_candidates(form)
            path = leader_path(form, pname)
            w = path_turn_rate(path)
            sims = simulate_candidates(form, graphs, path=path, noise=noise, seeds=seeds,
                                       progress=progress)
            E = np.array([s["per_seed"] for s in sims])
            preds = {
                "noise": [predicted_error(form, g, noise, COEFFICIENTS) for g in graphs],
                "lag": [predicted_error(form, g, noise, LAG_COEFFICIENTS, w) for g in graphs],
                "ranking": [ranked_error(form, g, noise, w) for g in graphs],
            }
            lp = loop_params(form, path)
            preds["loop"] = [loop_error(form, g, noise, lp) for g in graphs]
            # the lag and the ranking model together: the sum of the ranks they give
            preds["lag + ranking"] = list(rankdata(preds["lag"]) + rankdata(preds["ranking"]))
            truth = {"8 seeds": E[:, :8].mean(1), f"{len(seeds)} seeds": E.mean(1)}
            # the study's own 8 seeds split 4 + 4, over the better half by their mean
            half = np.argsort(truth["8 seeds"], kind="stable")[: (len(graphs) + 1) // 2]
            split = rank_scores(E[half, 4:8].mean(1), E[half, :4].mean(1))["all"]
            out.setdefault(pname, {})[name] = {
                "scores": {m: {t: rank_scores(p, e) for t, e in truth.items()}
                           for m, p in preds.items()},
                "reliability": seed_reliability(E),
                "split_half_8": split,
                "spearman_brown_8": spearman_brown(split, 2),
                "lost_graphs": int(sum(s["formation_lost_runs"] > 0 for s in sims)),
            }
    return out
