"""Ranking by a short simulation: the design's ranking on a path that turns.

On the thesis' "8" no model of the turn ranked the good graphs (``docs/design.md``, three
rounds). This ranks them by the process itself at fewer seeds: each candidate's mean
E_ave over :data:`SIM_SEEDS` noisy runs of the design's path, with common seeds
(:func:`.validate.simulate_candidates`, through :func:`robosquad.api.simulate_batch`).
``robosquad design`` orders the noise model's best ``Options.sim_screen`` candidates by
it, and :func:`sim_study` scores it against a longer simulated truth.

The surrogate (the full path, 8 seeds) was chosen among shorter ones (fewer seeds, the
first loop of the "8" only) on development formations, by a rule written down before
their results were read (``docs/design.md``, "Ranking by a short simulation").
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .candidates import Formation, Graph

#: runs per candidate of the simulation ranking (the full path)
SIM_SEEDS = 8
#: how many of the noise model's best candidates ``robosquad design`` ranks by simulation
SIM_SCREEN = 40

#: the study (docs/design.md): the surrogate's seeds, the truth's (disjoint from them),
#: the path, and the three formations named, with the rule, before any of their runs
SIM_STUDY: dict[str, Any] = {
    "sim_seeds": list(range(2000, 2008)),
    "truth_seeds": list(range(900, 916)),
    "path": "8",
    "blind": {
        "j of 10": {"template": "j", "count": 10, "spacing": 1.0},
        "inverted v of 10": {"template": "inverted-v", "count": 10, "spacing": 1.0},
        "grid 5 x 2": {"template": "grid", "rows": 5, "cols": 2, "spacing": 1.0},
    },
    # the fourth round (docs/design.md), written before any of its runs: candidates in
    # this order, the first three whose truth's ceiling against the check seeds is at
    # least ``admit`` are the test set
    "fourth_round": {
        "v of 10": {"template": "v", "count": 10, "spacing": 1.0},
        "inverted j of 10": {"template": "inverted-j", "count": 10, "spacing": 1.0},
        "closed line of 11": {"template": "closed-line", "count": 11, "spacing": 1.0},
        "grid 6 x 2": {"template": "grid", "rows": 6, "cols": 2, "spacing": 1.0},
        "branched v of 12": {"template": "branched-v", "count": 12, "spacing": 1.0},
        "inverted v of 12": {"template": "inverted-v", "count": 12, "spacing": 1.0},
    },
    "check_seeds": list(range(916, 932)),
    "admit": 0.85,
}


def sim_seeds(base_seed: int, seeds: int, count: int = SIM_SEEDS) -> list[int]:
    """The simulation ranking's seeds in a design whose validation runs ``seeds`` seeds
    from ``base_seed``: the ``count`` that follow them, so the two never share one."""
    start = int(base_seed) + int(seeds)
    return list(range(start, start + int(count)))


def simulated_errors(form: Formation, graphs: Sequence[Graph], *, path: dict[str, Any],
                     noise: Mapping[str, float], seeds: Sequence[int],
                     steps: int | None = None,
                     progress: Callable[[int, int], None] | None = None) -> list[float]:
    """Each graph's mean E_ave (m) over ``seeds`` (common to every graph) on ``path``:
    the simulation ranking's score."""
    from .validate import simulate_candidates

    sims = simulate_candidates(form, graphs, path=path, noise=noise, seeds=seeds,
                               steps=steps, progress=progress)
    return [float(s["mean"]) for s in sims]


def sim_study(formations: Mapping[str, Mapping[str, Any]] | None = None, *,
              truth_seeds: Sequence[int] = tuple(SIM_STUDY["truth_seeds"]),
              sim_seeds: Sequence[int] = tuple(SIM_STUDY["sim_seeds"]),
              sizes: Sequence[int] = (1, 2, 4, 8),
              lobe: Mapping[str, Any] | None = None,
              path: str = SIM_STUDY["path"],
              check_seeds: Sequence[int] | None = None,
              progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Score the simulation ranking on each formation (default: :data:`SIM_STUDY`'s
    three blind ones): the ranking study's candidates (:func:`.validate.ranking_candidates`)
    run with ``truth_seeds`` (the truth, their mean) and ``sim_seeds``; for each of
    ``sizes`` the mean over the first that many ``sim_seeds`` (``"sim k"``) and the noise
    model (``"noise"``), Spearman over all graphs and over the better half by the truth
    (:func:`.validate.rank_scores`). ``lobe`` (``{"steps": ticks, "sizes": [...]}``) adds
    the surrogate cut to its first ``steps`` ticks (``"lobe k"``). Also the graphs that
    lose the formation in some truth seed, the better half's lost runs, the truth's
    ceiling (:func:`.validate.seed_reliability` at half its seeds) and the CPU seconds of
    the surrogate's runs (``sim_cpu_s``, all of ``sim_seeds``). With ``check_seeds``
    (disjoint from both, as many as ``truth_seeds``), the truth's own ceiling from a
    second run of its process: ``check``, :func:`.validate.rank_scores` of their mean
    against the truth (``top_half``: over the truth's better half, the fourth round's
    admissibility), and ``check_splits``, :func:`.validate.seed_reliability` over the
    truth's and the check's seeds together at ``len(truth_seeds)``."""
    import time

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

    forms = dict(formations) if formations is not None else dict(SIM_STUDY["blind"])
    truth_seeds, sim_seeds = list(truth_seeds), list(sim_seeds)
    checks = [] if check_seeds is None else list(check_seeds)
    if (set(truth_seeds) & set(sim_seeds) or set(checks) & set(truth_seeds)
            or set(checks) & set(sim_seeds)):
        raise ValueError("the truth's, the check's and the surrogate's seeds must be disjoint")
    noise = RANKING["noise"]
    out: dict[str, Any] = {}
    for name, spec in forms.items():
        form = from_template(spec)
        graphs = ranking_candidates(form)
        lp = leader_path(form, path)
        truth_runs = simulate_candidates(form, graphs, path=lp, noise=noise,
                                         seeds=truth_seeds, progress=progress,
                                         lost_times=True)
        T = np.array([s["per_seed"] for s in truth_runs])
        truth = T.mean(axis=1)
        cpu = time.process_time()
        S = np.array([s["per_seed"] for s in simulate_candidates(
            form, graphs, path=lp, noise=noise, seeds=sim_seeds, progress=progress)])
        cpu = time.process_time() - cpu
        preds = {f"sim {k}": S[:, :k].mean(axis=1) for k in sizes if k <= len(sim_seeds)}
        if lobe is not None:
            L = np.array([s["per_seed"] for s in simulate_candidates(
                form, graphs, path=lp, noise=noise, seeds=sim_seeds,
                steps=int(lobe["steps"]), progress=progress)])
            preds.update({f"lobe {k}": L[:, :k].mean(axis=1)
                          for k in lobe.get("sizes", sizes) if k <= len(sim_seeds)})
        preds["noise"] = np.array([predicted_error(form, g, noise, COEFFICIENTS)
                                   for g in graphs])
        lost = np.isfinite(np.array([s["lost_at"] for s in truth_runs], float))
        half = np.argsort(truth, kind="stable")[: (len(graphs) + 1) // 2]
        ceiling = seed_reliability(T, sizes=(len(truth_seeds) // 2,)) \
            if len(truth_seeds) >= 4 else {}
        extra: dict[str, Any] = {}
        if checks:
            C = np.array([s["per_seed"] for s in simulate_candidates(
                form, graphs, path=lp, noise=noise, seeds=checks, progress=progress)])
            extra["check"] = rank_scores(C.mean(axis=1), truth)
            extra["check_splits"] = seed_reliability(
                np.hstack([T, C]), sizes=(len(truth_seeds),)).get(len(truth_seeds))
        out[name] = {
            **extra,
            "scores": {m: rank_scores(p, truth) for m, p in preds.items()},
            "lost_graphs": int(lost.any(axis=1).sum()),
            "lost_runs_better_half": int(lost[half].sum()),
            "ceiling": ceiling.get(len(truth_seeds) // 2),
            "sim_cpu_s": float(cpu),
        }
    return out


def fourth_round(progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """The fourth round (docs/design.md), as written before its runs: the candidates of
    ``SIM_STUDY["fourth_round"]`` one at a time in their order, each through
    :func:`sim_study` with the check seeds; a formation is admitted when its ``check``
    over the better half is at least ``SIM_STUDY["admit"]``, and the round stops after
    the third admitted. Returns each run formation's result with ``admitted``, the
    test set (``admitted``) and the verdict (``adopt``: the surrogate ``"sim 8"`` at 0.8
    or more over the better half on all three; False with fewer than three)."""
    cfg = SIM_STUDY
    runs: dict[str, Any] = {}
    test: list[str] = []
    for name, spec in cfg["fourth_round"].items():
        if len(test) == 3:
            break
        r = sim_study({name: spec}, check_seeds=cfg["check_seeds"], sizes=(8,),
                      progress=progress)[name]
        r["admitted"] = bool(r["check"]["top_half"] >= cfg["admit"])
        if r["admitted"]:
            test.append(name)
        runs[name] = r
    adopt = len(test) == 3 and all(runs[f]["scores"]["sim 8"]["top_half"] >= 0.8
                                   for f in test)
    return {"formations": runs, "admitted": test, "adopt": bool(adopt)}
