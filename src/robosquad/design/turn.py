"""The turn simulation: a model of a follow graph's E_ave on a path that turns.

On the thesis' "8" with the default robot most of a graph's E_ave comes from the wheel
bound, not from the linear turn distortion: the robots outside a loop need more speed than
the wheels give, fall behind, and their followers copy the lag. Sensing noise makes this
worse, because noisy commands spend part of the wheels' budget on turning and the heading
jitters (``docs/design.md``, "The turn simulation"). The model:

* each follower's *effective wheel bound*: the wheel bound times the fraction of its mean
  forward progress that the closed-loop model's aim-vector noise leaves it when its aim
  lies far ahead (:func:`.loop.progress` over :func:`.loop.loop_state`'s covariance),
  raised to :data:`GAMMA`;
* one **noise-free** run of the graph on the path (:func:`robosquad.api.simulate_batch`),
  each robot with its effective bound (a per-robot ``physics.max_wheel_speed``): its E_ave
  is the deterministic part;
* plus :data:`RISK_COST` times the worst follower's time mean of the per-tick probability
  that every one of its leaders is hidden along that run (:func:`sight_risk`).

The loss model (the third round, not adopted) keeps the run and asks how often and how
early the formation is lost about it: :func:`loss_draws` moves copies of the run as the
noisy runs scatter about it and applies the engine's rule of losing the formation to
each; the run's error times ``1 + LOSS_COST`` times the share of the run after the loss
(:func:`turn_prediction` with ``loss_cost``).

It draws no random numbers: the prediction is a pure function of the formation, the graph,
the noise and the path (the loss model's draws come from a fixed seed). ``GAMMA`` and
``RISK_COST`` were chosen on development formations, the loss model's constants measured
or chosen on them (``docs/design.md``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .candidates import Formation, Graph
from .loop import _EX, _EY, _K, _TH, LoopParams, loop_state, progress

#: the exponent on the fraction of progress the noise leaves a saturated follower
GAMMA = 2.0
#: metres of predicted E_ave per unit of the worst follower's mean blind probability
RISK_COST = 3.0
#: the factor on the closed-loop model's standard deviations that :func:`sight_risk`
#: spreads the robots by (1: as on a straight march)
SPREAD = 1.0
#: the lowest effective wheel bound, as a fraction of the robot's (a follower whose noise
#: would leave it no progress at all still moves)
FLOOR = 0.4
#: the perturbed copies of the run :func:`loss_draws` looks for losses in, and the seed
#: of their draws
LOSS_DRAWS = 64
LOSS_SEED = 20261221
#: how many standard deviations (of the perturbations, per robot and axis, summed over
#: the robots concerned) :func:`loss_draws` looks for a hidden leader within
LOSS_REACH = 4.0
#: the perturbations of :func:`loss_draws`, in units of the closed-loop model's standard
#: deviation: measured on the development formations (docs/design.md) as the noisy
#: runs' scatter about their mean (``spread``, with its correlation time in ticks) and
#: their mean's distance from the noise-free run (``bias``)
LOSS_SPREAD = 1.0
LOSS_BIAS = 3.7
LOSS_CORR_TICKS = 54.0
#: the loss model's factor: a run that loses the formation has ``1 + LOSS_COST`` times
#: the turn simulation's error for the rest of the run (chosen on the development
#: formations, docs/design.md, "A third round")
LOSS_COST = 1.0


def effective_bounds(form: Formation, graph: Graph, noise: Mapping[str, float],
                     p: LoopParams, gamma: float = GAMMA) -> tuple[np.ndarray, np.ndarray]:
    """``(n,)`` each robot's effective wheel bound (m/s; the group leader keeps the
    robot's) and ``(n,)`` its position's standard deviation per axis in the closed-loop
    model (m)."""
    st = loop_state(form, graph, noise, p)
    S, links = st["S"], st["system"]["links"]
    bound = np.full(form.n, p.max_wheel)
    far = np.array([2.0 * p.controlled_radius])
    for i, leaders in enumerate(graph):
        if not leaders:
            continue
        F = np.vstack([links[(i, j)][0] for j in leaders])
        G = np.vstack([links[(i, j)][1] for j in leaders])
        cov = F @ S @ F.T + G @ G.T
        noisy = float(progress(cov, far, p, float(S[_K * i + _TH, _K * i + _TH]))[0])
        clean = float(progress(np.zeros_like(cov), far, p)[0])
        frac = max(noisy / clean, 0.0) ** gamma if clean > 0 else 1.0
        bound[i] = p.max_wheel * max(frac, FLOOR)
    sd = np.sqrt(np.array([S[_K * i + _EX, _K * i + _EX] + S[_K * i + _EY, _K * i + _EY]
                           for i in range(form.n)]) / 2.0)
    return bound, sd


def sight_risk(positions: np.ndarray, graph: Graph, sd: np.ndarray, radius: float) -> float:
    """The worst follower's time mean of the probability, per tick, that every one of its
    leaders is hidden: a third robot's disc (``radius``) on the line of sight, with each
    robot's position Gaussian about ``positions`` (``(ticks, n, 2)``) with ``sd`` per axis;
    the robots and the leaders taken as independent (as :func:`.loop.blind_risk`)."""
    from scipy.stats import norm

    P = np.asarray(positions, float)
    ticks, n = P.shape[0], P.shape[1]
    worst = 0.0
    for i, leaders in enumerate(graph):
        if not leaders:
            continue
        hidden_all = np.ones(ticks)
        for j in leaders:
            ab = P[:, j] - P[:, i]
            l2 = np.maximum((ab ** 2).sum(axis=1), 1e-12)
            seen = np.ones(ticks)
            for k in range(n):
                if k in (i, j):
                    continue
                ak = P[:, k] - P[:, i]
                t = (ak * ab).sum(axis=1) / l2
                gap = np.abs(ak[:, 0] * ab[:, 1] - ak[:, 1] * ab[:, 0]) / np.sqrt(l2)
                s = float(np.sqrt((sd[i] ** 2 + sd[j] ** 2 + sd[k] ** 2) / 2.0)) + 1e-6
                cover = norm.cdf((radius - gap) / s) - norm.cdf((-radius - gap) / s)
                seen *= np.where((t > 0.0) & (t < 1.0), 1.0 - cover, 1.0)
            hidden_all *= 1.0 - seen
        worst = max(worst, float(hidden_all.mean()))
    return worst


def disc_cuts(ab: np.ndarray, ak: np.ndarray, radius: float) -> np.ndarray:
    """Whether a disc of ``radius`` centred at ``ak`` reaches within its radius of the
    segment from the origin to ``ab`` (both ``(..., 2)``, from the follower): the
    engine's rule of a third robot hiding a leader, strict as in
    :func:`.candidates.link_problem`. :func:`blind_mask` and :func:`loss_draws` test
    their lines of sight by it."""
    l2 = np.maximum((ab ** 2).sum(axis=-1), 1e-18)
    t = np.clip((ak * ab).sum(axis=-1) / l2, 0.0, 1.0)
    gap2 = ((ak - t[..., None] * ab) ** 2).sum(axis=-1)
    out: np.ndarray = gap2 < (radius - 1e-9) ** 2
    return out


def blind_mask(positions: np.ndarray, graph: Graph, radius: float,
               sensor_range: float) -> np.ndarray:
    """``(ticks, ..., n)`` True where a follower, at these positions, sees none of its
    leaders (the engine's ``sees_leader`` one row later, :func:`first_loss`): each leader
    beyond ``sensor_range`` or behind a third robot's disc (``radius``) that reaches
    within its radius of the segment between the two centres (the engine's rule, strict
    as in :func:`.candidates.link_problem`). ``positions`` is ``(ticks, ..., n, 2)``;
    the group leader and robots without leaders are never blind."""
    P = np.asarray(positions, float)
    n = P.shape[-2]
    out = np.zeros(P.shape[:-1], dtype=bool)
    for i, leaders in enumerate(graph):
        if not leaders:
            continue
        hidden_all = np.ones(P.shape[:-2], dtype=bool)
        for j in leaders:
            ab = P[..., j, :] - P[..., i, :]
            l2 = (ab ** 2).sum(axis=-1)
            hidden = l2 > sensor_range ** 2
            for k in range(n):
                if k in (i, j):
                    continue
                ak = P[..., k, :] - P[..., i, :]
                hidden |= disc_cuts(ab, ak, radius)
            hidden_all &= hidden
        out[..., i] = hidden_all
    return out


def first_loss(blind: np.ndarray, lost_ticks: float) -> np.ndarray:
    """``(...)`` the first row of ``blind`` (``(ticks, ..., n)``, :func:`blind_mask` of
    the positions at each tick) at which some follower has been blind for more than
    ``lost_ticks`` ticks in a row, or ``ticks`` where none is: the metric's rule
    (:func:`robosquad.metrics.formation_lost`). The engine senses before it moves, so
    it records what the positions of row k show in its row k + 1, and the metric's
    time of the loss is that row plus one, times ``dt``."""
    B = np.asarray(blind, bool)
    ticks = B.shape[0]
    run = np.zeros(B.shape[1:])
    out = np.full(B.shape[1:-1], ticks)
    for t in range(ticks):
        run = (run + 1.0) * B[t]
        over = (run > lost_ticks + 1e-9).any(axis=-1) & (out == ticks)
        out[over] = t
    return out


def perturbations(ticks: int, draws: int, n: int, *, spread: float = LOSS_SPREAD,
                  bias: float = LOSS_BIAS, corr_ticks: float = LOSS_CORR_TICKS,
                  seed: int = LOSS_SEED) -> np.ndarray:
    """``(ticks, draws, n, 2)`` unit-scaled moves of each robot on each axis: a
    stationary Gaussian AR(1) process of standard deviation ``spread`` and correlation
    time ``corr_ticks`` (its autocorrelation ``exp(-lag / corr_ticks)``) plus an offset
    constant over the run of standard deviation ``bias``, drawn from
    ``default_rng(seed)``."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(seed)
    z = rng.standard_normal((ticks, draws, n, 2))
    z0 = rng.standard_normal((1, draws, n, 2))
    zb = rng.standard_normal((1, draws, n, 2))
    a = float(np.exp(-1.0 / max(corr_ticks, 1e-9)))
    x = lfilter([np.sqrt(1.0 - a * a)], [1.0, -a], z, axis=0, zi=a * z0)[0]
    out: np.ndarray = spread * x + bias * zb
    return out


def loss_draws(positions: np.ndarray, graph: Graph, sd: np.ndarray, *, radius: float,
               sensor_range: float, lost_ticks: float, spread: float = LOSS_SPREAD,
               bias: float = LOSS_BIAS, corr_ticks: float = LOSS_CORR_TICKS,
               draws: int = LOSS_DRAWS, seed: int = LOSS_SEED) -> np.ndarray:
    """``(draws,)`` the tick at which the formation is lost (:func:`first_loss`) in each
    of ``draws`` perturbed copies of the run ``positions`` (``(ticks, n, 2)``), or
    ``ticks`` where it is kept: each robot moved by :func:`perturbations` times its
    ``sd`` (``(n,)``, m), a run's scatter about its mean (``spread``, correlated over
    ``corr_ticks``) and its mean's distance from the noise-free run (``bias``). The
    result is a pure function of the arguments. Lines of sight are tested as
    :func:`blind_mask` does, on the ticks where the unperturbed robots come within
    :data:`LOSS_REACH` standard deviations of hiding a leader (a perturbation that far
    is taken not to happen)."""
    P = np.asarray(positions, float)
    ticks, n = P.shape[0], P.shape[1]
    sd = np.asarray(sd, float)
    M = P[:, None, :, :] + perturbations(ticks, draws, n, spread=spread, bias=bias,
                                         corr_ticks=corr_ticks, seed=seed) * sd[None, None, :, None]
    sig = np.hypot(spread, bias) * sd
    blind = np.zeros((ticks, draws, n), dtype=bool)
    for i, leaders in enumerate(graph):
        if not leaders:
            continue
        hidden_all = np.ones((ticks, draws), dtype=bool)
        for j in leaders:
            hidden = np.zeros((ticks, draws), dtype=bool)
            reach_ij = LOSS_REACH * float(np.hypot(sig[i], sig[j]))
            d0 = np.hypot(*(P[:, j] - P[:, i]).T)
            near = np.flatnonzero(d0 > sensor_range - 2.0 * reach_ij)
            if len(near):
                ab = M[near, :, j] - M[near, :, i]
                hidden[near] |= (ab ** 2).sum(axis=-1) > sensor_range ** 2
            for k in range(n):
                if k in (i, j):
                    continue
                reach = LOSS_REACH * float(np.sqrt(sig[i] ** 2 + sig[j] ** 2 + sig[k] ** 2))
                ab0, ak0 = P[:, j] - P[:, i], P[:, k] - P[:, i]
                t0 = np.clip((ak0 * ab0).sum(-1) / np.maximum((ab0 ** 2).sum(-1), 1e-18), 0, 1)
                gap0 = np.hypot(*(ak0 - t0[:, None] * ab0).T)
                near = np.flatnonzero(gap0 < radius + 2.0 * reach)
                if not len(near):
                    continue
                ab, ak = M[near, :, j] - M[near, :, i], M[near, :, k] - M[near, :, i]
                hidden[near] |= disc_cuts(ab, ak, radius)
            hidden_all &= hidden
        blind[:, :, i] = hidden_all
    return first_loss(blind, lost_ticks)


def turn_run(form: Formation, graph: Graph, noise: Mapping[str, float],
             path: dict[str, Any], p: LoopParams, *, gamma: float = GAMMA,
             steps: int | None = None) -> tuple[Any, np.ndarray]:
    """The noise-free run of the graph on ``path`` with each robot's effective wheel
    bound (:func:`effective_bounds`): its :class:`robosquad.api.Result` and each robot's
    standard deviation per axis in the closed-loop model (m)."""
    from ..api import simulate_batch
    from .validate import candidate_scenario

    bound, sd = effective_bounds(form, graph, noise, p, gamma)
    sc = candidate_scenario(form, graph, path=path, noise={}, steps=steps)
    for k, robot in enumerate(sc["robots"]):
        robot.setdefault("physics", {})["max_wheel_speed"] = float(bound[k])
    return simulate_batch(sc, seeds=[0])[0], sd


def turn_prediction(form: Formation, graph: Graph, noise: Mapping[str, float],
                    path: dict[str, Any], p: LoopParams, *, gamma: float = GAMMA,
                    risk_cost: float = RISK_COST, spread: float = SPREAD,
                    steps: int | None = None,
                    loss_cost: float | None = None) -> dict[str, float]:
    """The turn simulation of one graph: ``run`` (E_ave of the noise-free run with the
    effective bounds, m), ``lost`` (1 if that run loses the formation), ``risk``
    (:func:`sight_risk` along it, the standard deviations times ``spread``) and
    ``error`` = ``run + risk_cost * risk`` (the first model). With ``loss_cost`` (the
    loss model's is :data:`LOSS_COST`) also the loss model: ``lost_fraction``, the mean
    over :func:`loss_draws`' copies of the share of the run after the formation is lost
    there, ``lost_probability``, the share of the copies that lose it, and
    ``loss_error`` = ``run * (1 + loss_cost * lost_fraction)`` (a lost run taken to
    have ``1 + loss_cost`` times the run's error for the rest of it)."""
    res, sd = turn_run(form, graph, noise, path, p, gamma=gamma, steps=steps)
    P = res.trajectory[:, :, :2]
    risk = sight_risk(P, graph, spread * sd, form.diameter / 2.0)
    run = float(res.metrics["average_formation_error"])
    out = {"run": run, "lost": float(res.metrics["formation_lost"] is not None),
           "risk": risk, "error": run + risk_cost * risk}
    if loss_cost is not None:
        lost_after = float(form.base.get("metrics", {}).get("lost_after", 5.0))
        at = loss_draws(P, graph, sd, radius=form.diameter / 2.0,
                        sensor_range=form.sensor_range, lost_ticks=lost_after / p.dt)
        ticks = P.shape[0]
        f = float(np.mean((ticks - at) / ticks))
        out.update({"lost_fraction": f, "lost_probability": float(np.mean(at < ticks)),
                    "loss_error": run * (1.0 + loss_cost * f)})
    return out


def turn_error(form: Formation, graph: Graph, noise: Mapping[str, float],
               path: dict[str, Any], p: LoopParams, **kw: Any) -> float:
    """Predicted E_ave (m) of the graph on a turning path (:func:`turn_prediction`)."""
    return turn_prediction(form, graph, noise, path, p, **kw)["error"]


def scatter_about_run(form: Formation, graph: Graph, noise: Mapping[str, float],
                      path: dict[str, Any], p: LoopParams,
                      seeds: Sequence[int]) -> dict[str, float]:
    """How the noisy runs of a graph lie about its turn-simulation run
    (:func:`turn_run`), up to the first tick any of them loses the formation, per
    follower in units of its closed-loop standard deviation, the median over the
    followers: ``scatter`` (the seeds' RMS distance per axis from their mean),
    ``from_run`` (their RMS distance per axis from the noise-free run) and
    ``corr_ticks`` (the lag at which the scatter's autocorrelation first falls below
    1/e, at most 800 ticks; 0 without scatter); ``lost`` the seeds that lose it. What
    :data:`LOSS_SPREAD`, :data:`LOSS_BIAS` and :data:`LOSS_CORR_TICKS` were measured from
    (:func:`measure_scatter`)."""
    from ..api import simulate_batch
    from .validate import candidate_scenario

    res, sd = turn_run(form, graph, noise, path, p)
    runs = simulate_batch(candidate_scenario(form, graph, path=path, noise=noise),
                          seeds=list(seeds))
    X = np.array([r.trajectory[:, :, :2] for r in runs])
    lost = [r.metrics["formation_lost"] for r in runs]
    T = min([X.shape[1]] + [int(t / p.dt) for t in lost if t is not None])
    X = X[:, :T]
    dev = X - X.mean(axis=0)
    fol = np.flatnonzero(sd > 0)
    scatter = np.sqrt((dev ** 2).mean(axis=(0, 1, 3)))[fol] / sd[fol]
    from_run = np.sqrt(((X - res.trajectory[None, :T, :, :2]) ** 2).mean(axis=(0, 1, 3)))
    corr = []
    for i in fol:
        d = dev[:, :, i, :]
        v = float((d ** 2).mean())
        if v == 0.0:  # one seed: no scatter to correlate
            corr.append(0)
            continue
        lag = 1
        for lag in range(1, min(T - 1, 800)):
            if float((d[:, lag:] * d[:, :-lag]).mean()) / v < np.exp(-1.0):
                break
        corr.append(lag)
    return {"scatter": float(np.median(scatter)),
            "from_run": float(np.median(from_run[fol] / sd[fol])),
            "corr_ticks": float(np.median(corr)), "lost": float(sum(t is not None for t in lost))}


def development_formations() -> dict[str, Any]:
    """The fourteen development formations of the third round: :data:`.validate.RANKING`'s
    training and validation formations and the six of the first two rounds."""
    from .validate import RANKING

    return {**RANKING["train"], **RANKING["validation"], **TURN_STUDY["held_apart"],
            **TURN_STUDY["second_round"]}


def measure_scatter(formations: Mapping[str, Mapping[str, Any]] | None = None,
                    seeds: Sequence[int] = tuple(range(800, 808)),
                    graphs: Sequence[int] = (0, 8), path: str = "8") -> dict[str, Any]:
    """:func:`scatter_about_run` for the ``graphs`` (indices into
    :func:`.validate.ranking_candidates`) of each formation (default:
    :func:`development_formations`),
    and the medians over them (``median``): the scatter, the distance from the run, the
    correlation time, and the steady part of the distance,
    ``sqrt(from_run^2 - scatter^2)``. About 2 minutes on two cores."""
    from .loop import loop_params
    from .source import from_template
    from .validate import RANKING, leader_path, ranking_candidates

    forms = dict(formations) if formations is not None else development_formations()
    rows: dict[str, Any] = {}
    for name, spec in forms.items():
        form = from_template(spec)
        cands = ranking_candidates(form)
        lp = leader_path(form, path)
        params = loop_params(form, lp)
        for k in graphs:
            rows[f"{name} #{k}"] = scatter_about_run(form, cands[k], RANKING["noise"], lp,
                                                     params, seeds)
    med = {key: float(np.median([r[key] for r in rows.values()]))
           for key in ("scatter", "from_run", "corr_ticks")}
    med["steady"] = float(np.sqrt(max(med["from_run"] ** 2 - med["scatter"] ** 2, 0.0)))
    return {"graphs": rows, "median": med}


# --------------------------------------------------------------------------- the study
#: the turn simulation's study (docs/design.md, "The turn simulation"): its exponent and
#: risk cost were chosen on :data:`.validate.RANKING`'s training and validation
#: formations; these three were named, with the rule for adopting it, before any of their
#: runs
TURN_STUDY: dict[str, Any] = {
    "held_apart": {
        "grid 2 x 4": {"template": "grid", "rows": 2, "cols": 4, "spacing": 1.0},
        "closed line of 7": {"template": "closed-line", "count": 7, "spacing": 1.0},
        "branched v of 8": {"template": "branched-v", "count": 8, "spacing": 1.0},
    },
    # the second round, named before its runs after the first three were scored; the
    # variant chosen for it on the eleven development formations
    "second_round": {
        "j of 8": {"template": "j", "count": 8, "spacing": 1.0},
        "closed line of 9": {"template": "closed-line", "count": 9, "spacing": 1.0},
        "inverted v of 8": {"template": "inverted-v", "count": 8, "spacing": 1.0},
    },
    "second_round_variant": {"spread": 10.0, "risk_cost": 1.0},
    # the third round (the loss model), named before its runs with a 16-seed truth
    # (900-915; 916-931 only for that truth's ceiling)
    "third_round": {
        "v of 8": {"template": "v", "count": 8, "spacing": 1.0},
        "inverted j of 8": {"template": "inverted-j", "count": 8, "spacing": 1.0},
        "branched v of 10": {"template": "branched-v", "count": 10, "spacing": 1.0},
    },
    "third_round_seeds": list(range(900, 932)),
    "path": "8",
}


def turn_study(formations: Mapping[str, Mapping[str, Any]] | None = None,
               seeds: Sequence[int] | None = None, path: str = TURN_STUDY["path"],
               variants: Mapping[str, Mapping[str, float]] | None = None,
               progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Score the turn simulation (:func:`turn_prediction`: ``"turn"``, and its noise-free
    run alone, ``"turn run"``), the loss model (``"loss"``, its ``loss_error`` with
    :data:`LOSS_COST`), each of ``variants`` (a label and the keywords of
    :func:`turn_prediction` it scores with), the noise model and the closed-loop model on
    each formation (default: :data:`TURN_STUDY`'s held-apart three) and ``path``:
    Spearman over all of :func:`.validate.ranking_candidates` and over the better half
    by simulated E_ave, against the mean over the first 8 of ``seeds`` (default 900-915),
    the first 16 where there are as many, and all of them; the graphs that lose the
    formation in some seed, the better half's lost runs (all seeds; and both over the
    first 16 seeds, the better half by their mean: ``lost_graphs_16``,
    ``lost_runs_better_half_16``), and the truth's ceiling at 8 and 16 seeds
    (:func:`.validate.seed_reliability`, ``None`` below twice as many seeds). About 4
    minutes for the default three on two cores."""
    from .loop import loop_error, loop_params
    from .predict import COEFFICIENTS, predicted_error
    from .source import from_template
    from .validate import (
        RANKING,
        leader_path,
        rank_scores,
        ranking_candidates,
        seed_reliability,
        simulate_candidates,
    )

    forms = dict(formations) if formations is not None else dict(TURN_STUDY["held_apart"])
    seeds = list(range(900, 916)) if seeds is None else list(seeds)
    noise = RANKING["noise"]
    out: dict[str, Any] = {}
    for name, spec in forms.items():
        form = from_template(spec)
        graphs = ranking_candidates(form)
        lp = leader_path(form, path)
        sims = simulate_candidates(form, graphs, path=lp, noise=noise, seeds=seeds,
                                   progress=progress, lost_times=True)
        E = np.array([s["per_seed"] for s in sims])
        params = loop_params(form, lp)
        turn = [turn_prediction(form, g, noise, lp, params, loss_cost=LOSS_COST)
                for g in graphs]
        preds = {"turn": [t["error"] for t in turn], "turn run": [t["run"] for t in turn],
                 "loss": [t["loss_error"] for t in turn],
                 **{label: [turn_error(form, g, noise, lp, params, **kw) for g in graphs]
                    for label, kw in (variants or {}).items()},
                 "noise": [predicted_error(form, g, noise, COEFFICIENTS) for g in graphs],
                 "loop": [loop_error(form, g, noise, params) for g in graphs]}
        truth = {f"{k} seeds": E[:, :k].mean(1) for k in (8, 16) if k <= len(seeds)}
        truth = {"8 seeds": E[:, :8].mean(1), **truth, f"{len(seeds)} seeds": E.mean(1)}
        half = np.argsort(truth["8 seeds"], kind="stable")[: (len(graphs) + 1) // 2]
        half16 = np.argsort(E[:, :16].mean(1), kind="stable")[: (len(graphs) + 1) // 2]
        ceiling = seed_reliability(E, sizes=(8, 16))
        out[name] = {
            "scores": {m: {t: rank_scores(p, e) for t, e in truth.items()}
                       for m, p in preds.items()},
            "lost_graphs": int(sum(s["formation_lost_runs"] > 0 for s in sims)),
            "lost_runs_better_half": int(sum(sims[k]["formation_lost_runs"] for k in half)),
            "lost_graphs_16": int(sum(bool(np.isfinite(s["lost_at"][:16]).any())
                                     for s in sims)),
            "lost_runs_better_half_16": int(sum(int(np.isfinite(sims[k]["lost_at"][:16]).sum())
                                                for k in half16)),
            "ceiling_8": ceiling.get(8),
            "ceiling_16": ceiling.get(16),
        }
    return out
