"""``design``: enumerate or search follow graphs, rank them by the predicted error,
and check the ranking by simulating the top candidates and a few random ones."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scenario.templates import THESIS_GROUPS, TemplateError, follow_graph, shape_slots
from .candidates import (
    NOISE_A,
    NOISE_D,
    DesignError,
    Formation,
    Graph,
    check_graph,
    describe,
    enumerate_graphs,
    graph_from_leaders,
    graph_stats,
    improve,
    sample_graphs,
    search_space_size,
    usable_leaders,
)
from .loop import loop_error, loop_params
from .predict import (
    COEFFICIENTS,
    Coefficients,
    RankModel,
    path_turn_rate,
    predicted_error,
    ranked_error,
)
from .simrank import SIM_SCREEN, SIM_SEEDS, sim_seeds, simulated_errors
from .validate import leader_path, simulate_candidates

#: the ranking models ``Options.model`` names
MODELS = ("auto", "loop", "noise", "sim")

#: named graphs always considered when they are usable (scenario.templates)
TEMPLATE_GRAPHS = ("nearest", "two-leader", "chain", "complete")


@dataclass
class Options:
    """Knobs of a design run (the CLI's options; defaults documented in docs/design.md)."""

    max_leaders: int = 2
    exhaustive_limit: int = 300_000  # leader assignments; above it: sampling + local search
    samples: int = 3000
    local_starts: int = 5
    top: int = 10
    random: int = 14
    seeds: int = 16
    base_seed: int = 1995
    seed: int = 0  # of the sampling and of the random picks
    path: str | None = None
    steps: int | None = None
    distance_variance: float = 0.01
    angle_variance: float = 0.01
    coefficients: Coefficients = COEFFICIENTS
    #: None: rank by the noise model (``predict.predicted_error``, the default); a
    #: :class:`RankModel` (``predict.RANK_MODEL``): by it (docs/design.md says why not)
    rank_model: RankModel | None = None
    #: which model orders the candidates: "loop" (the closed-loop model,
    #: :mod:`.loop`), "noise" (``predicted_error``), "sim" (a short simulation of each,
    #: :mod:`.simrank`) or "auto": the closed-loop model on a path without turns, the
    #: noise model on one that turns (docs/design.md)
    model: str = "auto"
    #: the closed-loop model orders the noise model's best ``screen`` candidates (and
    #: every simulated one); the others follow in the noise model's order
    screen: int = 400
    #: the simulation ranking ("sim") orders the noise model's best ``sim_screen``
    #: candidates (and every validated one) by the mean E_ave of ``sim_seeds`` runs
    #: with the seeds after the validation's
    sim_screen: int = SIM_SCREEN
    sim_seeds: int = SIM_SEEDS

    def check(self) -> None:
        ints = {"max_leaders": 1, "exhaustive_limit": 0, "samples": 0, "local_starts": 0,
                "top": 1, "random": 0, "seeds": 1, "base_seed": 0, "seed": 0, "screen": 1,
                "sim_screen": 1, "sim_seeds": 1}
        for name, low in ints.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise DesignError(f"--{name.replace('_', '-')}",
                                  f"expected an integer >= {low}, got {v!r}")
        if self.steps is not None and (not isinstance(self.steps, int) or self.steps < 1):
            raise DesignError("--steps", f"expected an integer >= 1, got {self.steps!r}")
        for name in ("distance_variance", "angle_variance"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not np.isfinite(v) or v < 0:
                raise DesignError(f"--{name.replace('_', '-')}",
                                  f"expected a variance >= 0, got {v!r}")
        if self.model not in MODELS:
            raise DesignError("--model", f"expected one of {', '.join(MODELS)}, got "
                                         f"{self.model!r}")
        if self.distance_variance == 0 and self.angle_variance == 0:
            raise DesignError("--distance-variance",
                              "with no sensing noise every graph predicts zero error; "
                              "give --distance-variance or --angle-variance > 0")

    @property
    def noise(self) -> dict[str, float]:
        return {NOISE_D: float(self.distance_variance), NOISE_A: float(self.angle_variance)}


@dataclass
class Candidate:
    graph: Graph
    predicted: float
    stats: dict[str, float]
    origin: str  # "enumerated", "sampled", "local search", a template or thesis name
    predicted_rank: int = 0
    simulated: dict[str, float] | None = None
    simulated_rank: int | None = None
    picked: str = ""  # why it was simulated: "top", "random", "thesis"
    labels: list[str] = field(default_factory=list)


def thesis_sequences(form: Formation) -> dict[str, Graph]:
    """The four single-following sequences of fig. 30 (the reproduction's catalogue,
    ``robosquad reproduce`` fig31), when the formation is the thesis' grid of 6."""
    grid = THESIS_GROUPS["B"]
    spec = dict(grid)
    slots = shape_slots(spec.pop("template"), **spec)
    same = (
        form.n == len(slots)
        and form.leader == 0
        and np.allclose(form.slots - form.slots[0], slots - slots[0], atol=1e-9)
    )
    if not same:
        return {}
    groups = _fig31_groups()
    return {f"fig30 {k}": graph_from_leaders(form, g["graph"]) for k, g in groups.items()}


def _fig31_groups() -> dict[str, Any]:
    """fig 31's groups from the reproductions' data file (the one catalogue of the
    sequences; read as data, so the design does not depend on the experiments' code)."""
    from importlib import resources

    import yaml

    # through the top package: resources.files("robosquad.experiments") would import
    # the experiments package itself
    text = resources.files("robosquad").joinpath("experiments/data/figures.yaml").read_text()
    return yaml.safe_load(text)["fig31"]["groups"]


def _template_graphs(form: Formation, max_leaders: int) -> dict[str, Graph]:
    if form.leader != 0:
        return {}
    out = {}
    for name in TEMPLATE_GRAPHS:
        try:
            g = graph_from_leaders(form, dict(enumerate(follow_graph(name, form.slots))))
        except TemplateError:
            continue
        if max(len(ls) for ls in g) <= max_leaders and not check_graph(form, g):
            out[f"template {name}"] = g
    return out


def run_design(
    form: Formation,
    opts: Options | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict[str, Any]:
    """Search, rank and validate; returns everything the report and the plot need."""
    opts = opts or Options()
    opts.check()
    usable = usable_leaders(form)
    stranded = [form.ids[i] for i, ls in usable.items() if not ls]
    if stranded:
        raise DesignError(
            "sensing.robot.range",
            f"robots {stranded} have no robot within range {form.sensor_range:g} m and in "
            "sight at the start; no follow graph can include them",
        )
    noise, coeffs = opts.noise, opts.coefficients
    path = leader_path(form, opts.path)
    turn_rate = path_turn_rate(path)

    def score(g: Graph) -> float:
        if opts.rank_model is None:
            return predicted_error(form, g, noise, coeffs, turn_rate)
        return ranked_error(form, g, noise, turn_rate, opts.rank_model, coeffs)

    space = search_space_size(form, opts.max_leaders)
    found: dict[Graph, str] = {}
    if space <= opts.exhaustive_limit:
        method = "exhaustive"
        for g in enumerate_graphs(form, opts.max_leaders):
            found[g] = "enumerated"
    else:
        method = "sampled + local search"
        rng = np.random.default_rng(opts.seed)
        for g in sample_graphs(form, opts.max_leaders, opts.samples, rng):
            found.setdefault(g, "sampled")
    extra = {**_template_graphs(form, opts.max_leaders), **thesis_sequences(form)}
    # a thesis sequence may break this run's rules (a shorter --range): say so, skip it
    rejected = {label: check_graph(form, g) for label, g in extra.items()}
    rejected = {label: why for label, why in rejected.items() if why}
    extra = {label: g for label, g in extra.items() if label not in rejected}
    for label, g in extra.items():
        found.setdefault(g, label)
    if method != "exhaustive":
        starts = sorted(found, key=lambda g: (score(g), g))[: opts.local_starts]
        for s in starts:
            for g in improve(form, s, score, opts.max_leaders):
                found.setdefault(g, "local search")
    cands = [
        Candidate(g, score(g), graph_stats(form, g), origin) for g, origin in found.items()
    ]
    cands.sort(key=lambda c: (c.predicted, c.graph))
    model = "noise" if opts.rank_model is not None else opts.model
    if model == "auto":
        model = "noise" if turn_rate > 0.0 else "loop"
    params = loop_params(form, path) if model == "loop" else None
    ranking_seeds = (sim_seeds(opts.base_seed, opts.seeds, opts.sim_seeds)
                     if model == "sim" else None)

    def closed_loop(c: Candidate) -> None:
        if params is not None and "screen" not in c.stats:
            c.stats["screen"] = c.predicted
            c.predicted = loop_error(form, c.graph, noise, params)

    def by_simulation(group: list[Candidate]) -> None:
        todo = [c for c in group if "screen" not in c.stats]
        if ranking_seeds is None or not todo:
            return

        def tick(done: int, total: int) -> None:
            if progress is not None:
                progress("rank", done, total)

        errors = simulated_errors(form, [c.graph for c in todo], path=path, noise=noise,
                                  seeds=ranking_seeds, steps=opts.steps, progress=tick)
        for c, e in zip(todo, errors, strict=True):
            c.stats["screen"] = c.predicted
            c.predicted = e

    if params is not None or ranking_seeds is not None:
        depth = opts.screen if params is not None else opts.sim_screen
        head = cands[:depth]
        for c in head:
            closed_loop(c)
        by_simulation(head)
        cands = sorted(head, key=lambda c: (c.predicted, c.graph)) + cands[depth:]
    for r, c in enumerate(cands, 1):
        c.predicted_rank = r
    by_graph = {c.graph: c for c in cands}
    for label, g in extra.items():
        by_graph[g].labels.append(label)

    # the top of the ranking, then random others (uniform, fixed seed), then the thesis'
    top = cands[: opts.top]
    for c in top:
        c.picked = "top"
    rest = cands[opts.top:]
    rng = np.random.default_rng([opts.seed, 1])
    k = min(opts.random, len(rest))
    for idx in sorted(rng.choice(len(rest), size=k, replace=False).tolist()) if k else []:
        rest[idx].picked = "random"
    for label, g in extra.items():
        if label.startswith("fig30") and not by_graph[g].picked:
            by_graph[g].picked = "thesis"
    chosen = [c for c in cands if c.picked]
    for c in chosen:  # every simulated graph is scored by the same model
        closed_loop(c)
    by_simulation(chosen)
    seeds = list(range(opts.base_seed, opts.base_seed + opts.seeds))

    def tick(done: int, total: int) -> None:
        if progress is not None:
            progress("simulate", done, total)

    sims = simulate_candidates(
        form, [c.graph for c in chosen], path=path, noise=noise, seeds=seeds,
        steps=opts.steps, progress=tick,
    )
    for c, s in zip(chosen, sims, strict=True):
        c.simulated = s
    ranked = sorted(chosen, key=lambda c: (c.simulated["mean"], c.graph))  # type: ignore[index]
    for r, c in enumerate(ranked, 1):
        c.simulated_rank = r
    return {
        "formation": form,
        "options": opts,
        "method": method,
        "search_space": space,
        "rejected": rejected,
        "candidates": cands,
        "validated": chosen,
        "correlation": spearman(chosen, picks=("top", "random")),
        "correlation_top_half": spearman(chosen, picks=("top", "random"), top_half=True),
        "correlation_all": spearman(chosen),
        "turn_rate": turn_rate,
        "model": model,
        "loop_params": params,
        "ranking_seeds": ranking_seeds,
        "best": ranked[0],
        "path": path,
        "seeds": seeds,
        "describe": lambda g: describe(form, g),
    }


def spearman(cands: list[Candidate], picks: tuple[str, ...] | None = None, *,
             top_half: bool = False) -> dict[str, Any]:
    """Spearman rank correlation of predicted and simulated E_ave (scipy.stats.spearmanr);
    ``top_half``: over the better half by simulated E_ave only (how well the model ranks
    the good graphs, which a design picks from; ceil(n / 2) of them)."""
    from scipy.stats import spearmanr

    use = [c for c in cands if picks is None or c.picked in picks]
    if top_half:
        use = sorted(use, key=lambda c: (c.simulated["mean"], c.graph))[: (len(use) + 1) // 2]  # type: ignore[index]
    if len(use) < 3:
        return {"n": len(use), "rho": None, "p_value": None}
    res = spearmanr([c.predicted for c in use], [c.simulated["mean"] for c in use])
    return {"n": len(use), "rho": float(res.statistic), "p_value": float(res.pvalue)}


def noise_of(mapping: Mapping[str, float]) -> tuple[float, float]:
    return float(mapping.get(NOISE_D, 0.0)), float(mapping.get(NOISE_A, 0.0))
