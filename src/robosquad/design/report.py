"""What ``robosquad design`` prints and writes: the ranking table, ``design.json``,
the best graph as a runnable scenario (``best.yaml``) and the picture."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..fileio import atomic_write_json, atomic_write_text
from ..scenario import load_scenario
from ..scenario.loader import dump_scenario
from .candidates import describe
from .core import Candidate
from .validate import candidate_scenario


def _row(res: dict[str, Any], c: Candidate) -> dict[str, Any]:
    form = res["formation"]
    out = {
        "graph": describe(form, c.graph),
        "leaders": {str(form.ids[i]): [form.ids[j] for j in ls]
                    for i, ls in enumerate(c.graph) if ls},
        "origin": c.origin,
        "labels": list(c.labels),
        "predicted_error": c.predicted,
        "predicted_rank": c.predicted_rank,
        **{k: v for k, v in c.stats.items()},
    }
    if c.simulated is not None:
        out.update(
            picked=c.picked,
            simulated_error=c.simulated["mean"],
            simulated_error_sem=c.simulated["sem"],
            formation_lost_runs=c.simulated["formation_lost_runs"],
            simulated_rank=c.simulated_rank,
        )
    return out


def summary(res: dict[str, Any], listed: int = 50) -> dict[str, Any]:
    """Plain data of a design run (``design.json``)."""
    form, opts = res["formation"], res["options"]
    return {
        "formation": {
            "name": form.name,
            "ids": form.ids,
            "slots": {str(i): [float(x), float(y)] for i, (x, y) in zip(form.ids, form.slots,
                                                                        strict=True)},
            "group_leader": form.ids[form.leader],
            "diameter": form.diameter,
            "sensor_range": form.sensor_range,
        },
        "search": {
            "method": res["method"],
            "max_leaders": opts.max_leaders,
            "assignments": res["search_space"],
            "candidates": len(res["candidates"]),
            "samples": opts.samples if res["method"] != "exhaustive" else None,
            "seed": opts.seed,
        },
        "model": {"ranking": res.get("model", "noise"),
                  "loop": None if res.get("loop_params") is None else vars(res["loop_params"]),
                  "screen": opts.screen if res.get("loop_params") is not None else
                  opts.sim_screen if res.get("ranking_seeds") is not None else None,
                  "ranking_seeds": res.get("ranking_seeds"),
                  "coefficients": vars(opts.coefficients), "noise": opts.noise,
                  "rank_model": None if opts.rank_model is None else {
                      k: dict(v) if isinstance(v, Mapping) else v
                      for k, v in vars(opts.rank_model).items()}},
        "validation": {
            "path": res["path"],
            "seeds": res["seeds"],
            "steps": opts.steps,
            "top": opts.top,
            "random": opts.random,
            "spearman": res["correlation"],
            "spearman_top_half": res["correlation_top_half"],
            "spearman_with_thesis_sequences": res["correlation_all"],
            "turn_rate_rms": res["turn_rate"],
        },
        "best": _row(res, res["best"]),
        "validated": [_row(res, c) for c in sorted(res["validated"],
                                                   key=lambda c: c.predicted_rank)],
        "ranking": [_row(res, c) for c in res["candidates"][:listed]],
    }


def table(res: dict[str, Any]) -> str:
    """Predicted against simulated ranks of the validated candidates."""
    lines = [
        f"{'pred':>5} {'sim':>4}  {'E_pred m':>8}  {'E_sim m':>14}  depth  mean L  "
        "lead/robot  picked  graph"
    ]
    for c in sorted(res["validated"], key=lambda c: c.predicted_rank):
        s = c.simulated or {}
        tag = ", ".join(c.labels)
        lines.append(
            f"{c.predicted_rank:>5} {c.simulated_rank:>4}  {c.predicted:8.4f}  "
            f"{s['mean']:7.4f} ±{s['sem']:.4f}  {c.stats['depth']:>5}  "
            f"{c.stats['mean_leader_distance']:6.2f}  {c.stats['leaders_per_robot']:10.2f}  "
            f"{c.picked:<6}  {describe(res['formation'], c.graph)}" + (f"  [{tag}]" if tag else "")
        )
    return "\n".join(lines)


def best_scenario_text(res: dict[str, Any]) -> str:
    """YAML of the best validated graph, checked by the scenario loader."""
    form, opts, best = res["formation"], res["options"], res["best"]
    data = candidate_scenario(
        form, best.graph, path=res["path"], noise=opts.noise, steps=opts.steps,
        name=f"{form.name}_design",
        description=(
            f"Best follow graph found by robosquad design for {form.name}: "
            f"{describe(form, best.graph)}"
        ),
    )
    sc = load_scenario(data)
    header = (
        f"robosquad design {form.name}: the best of {len(res['validated'])} simulated graphs\n"
        f"(E_ave {best.simulated['mean']:.4f} m over seeds {res['seeds'][0]}.."  # type: ignore[index]
        f"{res['seeds'][-1]}; predicted rank {best.predicted_rank} of "
        f"{len(res['candidates'])}). Run it with: robosquad run best.yaml --out DIR"
    )
    return dump_scenario(sc, header)


def write_outputs(res: dict[str, Any], out_dir: Path, picture: bool = True) -> list[Path]:
    """``best.yaml``, ``candidates.png`` and ``design.json`` (last), each atomically."""
    out_dir = Path(out_dir)
    paths = [atomic_write_text(out_dir / "best.yaml", best_scenario_text(res))]
    if picture:
        from .plot import plot_candidates

        paths.append(plot_candidates(res, out_dir / "candidates.png"))
    paths.append(atomic_write_json(out_dir / "design.json", summary(res)))
    return paths
