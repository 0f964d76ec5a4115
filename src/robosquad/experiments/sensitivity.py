"""``robosquad reproduce sensitivity``: which of the thesis' claims hinge on choices it
did not report.

The design is one factor at a time around the default regime (:data:`.thesis.DEFAULT`):
every other setting changes exactly one choice, so a verdict that differs from the
default's is caused by that choice alone (interactions between choices are not
explored). The factors and their levels (:data:`FACTORS`):

* speed headroom (3): F_max, r and the wheel bound scaled by 1 (= ``--regime
  saturated``), 2 (the default) and 3; K_c and the gain stay;
* ``controller.turn_length`` (3): 0.075 m, the model's default (half the diameter,
  0.15 m) and 0.3 m;
* ``controller.blind`` (3): ``hold``, ``hold-world``, ``dead-reckon``;
* ``controller.estimation.window`` (2): 1 (the thesis' two-point estimate) and 5; it
  acts only without communication, so only figs 23-25 are rerun (fig 24 estimates,
  23 and 25 are what fig 24's and 25's claims compare against);
* robot sensor range (2): 5 m and 1.5 m (neighbours and diagonals only); for fig 27's
  complete following, so only fig 27 is rerun.

That is 1 + 2 + 2 + 2 + 1 + 1 = 9 settings instead of the 108 of the full product.
Each is a whole reproduction at a reduced size (:data:`SIZES`); all are planned
first and their runs simulated as one merged sweep (:mod:`.runs`), then each is
analysed and written to
``OUT/<setting>/`` with its own ``report.md``; ``OUT/report.md`` has the table claim x
setting -> verdict and one line per claim saying whether it is robust or which
choice decides it, and ``OUT/sensitivity.json`` the numbers behind both.

The verdicts are those of the figures' fixed rules (:mod:`.figures`); each claim's
key number (:data:`KEYS`) is read from the same summaries.
"""

# ruff: noqa: E501  (the report is prose; its sentences stay on one line)

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..fileio import atomic_write_text
from . import thesis
from .analysis import jsonable
from .driver import plan, write
from .figure import Summaries, fmt
from .figures import FIGURES
from .report import claim_table, sensitivity_table, verdicts
from .runs import run_plan_sets

#: grid levels per axis and seeds per cell of every setting's reproduction
SIZES = {"full": {"levels": 5, "seeds": 4}, "quick": {"levels": 3, "seeds": 1}}


@dataclass(frozen=True)
class Setting:
    """One row of the design: a factor at one level, every other at its default."""

    name: str  # folder and column name
    factor: str  # "default" for the reference setting
    level: str
    params: thesis.ParameterSet
    figures: tuple[str, ...] = FIGURES
    overrides: dict[str, Any] = field(default_factory=dict)


def _set(name: str, factor: str, level: str, *, scale: float = thesis.DEFAULT_SCALE,
         figures: tuple[str, ...] = FIGURES, **overrides: Any) -> Setting:
    params = thesis.ParameterSet(name, scale, overrides=dict(overrides))
    return Setting(name, factor, level, params, figures, dict(overrides))


#: factor -> (its default level, the other levels): for the report's wording
FACTORS: dict[str, tuple[str, tuple[str, ...]]] = {
    "headroom": ("x2 (default)", ("x1 (saturated)", "x3")),
    "turn_length": ("0.15 m (default)", ("0.075 m", "0.3 m")),
    "blind": ("hold (default)", ("hold-world", "dead-reckon")),
    "window": ("1 (default)", ("5",)),
    "range": ("5 m (default)", ("1.5 m",)),
}

#: the design, the default setting first
SETTINGS: tuple[Setting, ...] = (
    _set("default", "default", "default"),
    _set("headroom_x1", "headroom", "x1 (saturated)", scale=1.0),
    _set("headroom_x3", "headroom", "x3", scale=3.0),
    _set("turn_0.075", "turn_length", "0.075 m", **{"controller.turn_length": 0.075}),
    _set("turn_0.3", "turn_length", "0.3 m", **{"controller.turn_length": 0.3}),
    _set("blind_hold-world", "blind", "hold-world", **{"controller.blind": "hold-world"}),
    _set("blind_dead-reckon", "blind", "dead-reckon", **{"controller.blind": "dead-reckon"}),
    _set("window_5", "window", "5", figures=("fig23", "fig24", "fig25"),
         **{"controller.estimation.window": 5}),
    _set("range_1.5", "range", "1.5 m", figures=("fig27",),
         **{"sensing.robot.range": 1.5}),
)


# --------------------------------------------------------------------------- key numbers
def _groups(s: Summaries, fig: str) -> list[str]:
    return list(s[fig]["_meta"]["setup"]["groups"])


def _min_r2(s: Summaries) -> float:
    return min(s["fig23"][g]["linear_fit_r2"] for g in _groups(s, "fig23"))


def _max_ratio_24(s: Summaries) -> float:
    return max(s["fig24"][g]["at_max_noise"] / max(1e-12, s["fig23"][g]["at_max_noise"])
               for g in _groups(s, "fig24"))


def _min_curv(s: Summaries) -> float:
    return min(s["fig24"][g]["diagonal_curvature"] for g in _groups(s, "fig24"))


def _breakdown(s: Summaries) -> float | None:
    sds = [s["fig24"][g]["breakdown"]["position_error_sd"] for g in _groups(s, "fig24")
           if s["fig24"][g]["breakdown"] is not None]
    return min(sds) if sds else None


def _fig25_margin(s: Summaries) -> float:
    return min(s["fig25"][g]["mean_over_grid"] / s["fig23"][g]["mean_over_grid"] - 1
               for g in _groups(s, "fig25"))


def _shallow(s: Summaries) -> float:
    seq = s["fig31"]["sequences"]
    shallow = min(seq, key=lambda k: (seq[k]["depth"], -seq[k]["mean_leader_distance"]))
    return seq[shallow]["average_formation_error"] / seq[s["fig31"]["best"]]["average_formation_error"]


#: claim id -> (what its key number is, how to read it from the summaries)
KEYS: dict[str, tuple[str, Callable[[Summaries], float | None]]] = {
    "fig10-lag": ("lag ratio / speed ratio", lambda s: (
        s["fig10"]["lag_without_prediction"][1] / s["fig10"]["lag_without_prediction"][0])
        / (s["fig10"]["leader_speeds"][1] / s["fig10"]["leader_speeds"][0])),
    "fig10-prediction": ("largest |lag| with prediction, m",
                         lambda s: max(abs(x) for x in s["fig10"]["lag_with_prediction"])),
    "fig17-obstacles": ("E_t over the last 5 s / before the posts",
                        lambda s: s["fig29"]["disturbance"]["single"]["after"]
                        / max(1e-12, s["fig29"]["disturbance"]["single"]["before"])),
    "fig23-linear": ("lowest R^2 over the groups", _min_r2),
    "fig24-comparable": ("largest fig 24 / fig 23 ratio at max noise", _max_ratio_24),
    "fig24-superlinear": ("lowest diagonal curvature", _min_curv),
    "fig24-collapse": ("lowest breakdown position sd, m", _breakdown),
    "fig25-between": ("lowest fig 25 / fig 23 - 1", _fig25_margin),
    "fig27-two-leader": ("reduction two-leader vs single",
                         lambda s: s["fig27"]["reduction_two_leader_vs_single"]),
    "fig27-complete": ("reduction complete vs two-leader",
                       lambda s: s["fig27"]["reduction_complete_vs_two_leader"]),
    "fig29-smooth": ("roughness two-leader / single", lambda s: (
        s["fig29"]["two_leader"]["roughness"] / s["fig29"]["single"]["roughness"])),
    "fig31-linear": ("lowest R^2 over the sequences",
                     lambda s: min(v["linear_fit_r2"] for v in s["fig31"]["sequences"].values())),
    "fig31-worst": ("worst / best", lambda s: s["fig31"]["worst_over_best"]),
    "fig31-shallow": ("E_ave shallowest / best", _shallow),
}


def key_number(cid: str, s: Summaries) -> float | None:
    """A claim's key number, or None where its figures were not run or it is undefined."""
    if cid not in KEYS:
        return None
    try:
        v = KEYS[cid][1](s)
    except (KeyError, ZeroDivisionError, TypeError):
        return None
    return v if v is not None and math.isfinite(v) else None


# --------------------------------------------------------------------------- readings
def robustness(cid: str, cells: dict[str, dict[str, Any]],
               settings: tuple[Setting, ...] = SETTINGS) -> str:
    """One line: is the claim's verdict the same in every setting that checked it, and
    if not, which factors' levels change it from the default setting's verdict."""
    checked = [st for st in settings if cells[st.name]["verdict"] != "not checked"]
    if not checked:
        return "not checked in any setting"
    ref = cells[settings[0].name]["verdict"]
    nums = [cells[st.name]["key"] for st in checked if cells[st.name]["key"] is not None]
    span = f" (key number {fmt(min(nums))} to {fmt(max(nums))})" if nums else ""
    if ref == "not checked":
        return "the default setting did not check it"
    flips: dict[str, list[str]] = {}
    for st in checked:
        v = cells[st.name]["verdict"]
        if st.factor != "default" and v != ref:
            flips.setdefault(st.factor, []).append(f"{st.level}: {v}")
    if not flips:
        return f"robust: {ref} in all {len(checked)} settings that test it{span}"
    decided = "; ".join(f"{f} ({', '.join(lv)})" for f, lv in flips.items())
    stable = [f for f in FACTORS if f not in flips
              and any(st.factor == f and cells[st.name]["verdict"] != "not checked" for st in checked)]
    rest = f"; not moved by {', '.join(stable)}" if stable else ""
    return f"{ref} by default; decided by {decided}{rest}{span}"


def table(cells_by_claim: dict[str, dict[str, dict[str, Any]]],
          settings: tuple[Setting, ...] = SETTINGS) -> list[str]:
    """The markdown table claim x setting -> verdict (key number)."""
    return sensitivity_table(cells_by_claim, [st.name for st in settings])


def write_report(path: Path, result: dict[str, Any],
                 settings: tuple[Setting, ...] = SETTINGS) -> None:
    cells = result["claims"]
    claims = claim_table()
    lines = [
        "# Sensitivity of the thesis' claims to its unreported choices",
        "",
        f"Mode: {'--quick' if result['quick'] else 'full'}: each setting a whole reproduction at "
        f"{result['size']['levels']} x {result['size']['levels']} grid levels, "
        f"{result['size']['seeds']} seed{'' if result['size']['seeds'] == 1 else 's'} per cell; {result['runs']} runs asked, "
        f"{result['simulated']} simulated (the settings' runs are merged into one sweep: a run "
        f"asked alike by several figures or settings is simulated once), in "
        f"{result['seconds']:.0f} s. One factor at a time around the default regime: every setting "
        "but `default` changes one choice, so a verdict that differs from the default's is that "
        "choice's doing (interactions are not explored). Each setting's own report is in "
        "`SETTING/report.md`.",
        "",
        "| setting | factor | level | figures run |",
        "|---|---|---|---|",
    ]
    for st in settings:
        figs = "all" if st.figures == FIGURES else ", ".join(st.figures)
        lines.append(f"| {st.name} | {st.factor} | {st.level} | {figs} |")
    lines += [
        "",
        "Verdict per claim and setting (key number in brackets; `-` = not rerun in that setting):",
        "",
        *table(cells, settings),
        "",
        "Key numbers: " + "; ".join(f"{cid}: {KEYS[cid][0]}" for cid in cells if cid in KEYS) + ".",
        "",
        "## Per claim",
        "",
    ]
    for cid in cells:
        lines.append(f"- **{cid}** ({claims[cid][1]}): {result['readings'][cid]}.")
    lines.append("")
    if "frame_rule" in result:
        lines += frame_rule_lines(result["frame_rule"])
    atomic_write_text(path, "\n".join(lines))


# --------------------------------------------------------------------------- the frame rule
#: the frame rules compared (``metrics.formation.travelling``'s ``stop_steps``): none but
#: ``STILL``, every slow step a stop (the rule before the window), the window (default)
FRAME_RULES: dict[str, int | None] = {"off": 0, "per step": 1, "window": None}


def frame_rule_sensitivity(seeds: int, figures: tuple[str, ...] = FIGURES) -> dict[str, Any]:
    """E_ave of every figure's default-regime scenarios under the three frame rules
    (:data:`FRAME_RULES`), noise-free and at the largest noise of the figure's grid (as
    its setup has it), mean over seeds 0..``seeds``-1. The metric is recomputed on the same
    trajectories, so the differences are the rule's alone. Figures without a noise grid
    (fig 10, fig 29) run with their own noise. ``figures``: those to run."""
    from ..api import simulate_batch
    from ..metrics.formation import STOP_STEPS, average_formation_error
    from .figure import A, D

    planned = plan(list(figures), quick=True, regime=thesis.DEFAULT)
    rows: list[dict[str, Any]] = []
    seen: dict[str, dict[str, Any]] = {}
    for fig, fp in planned.plans.items():
        for group, sc in fp.scenarios.items():
            levels = fp.levels.get(group)
            corners = ([("noise-free", {D: 0.0, A: 0.0}),
                        ("max noise", {D: levels[0][-1], A: levels[1][-1]})]
                       if levels else [("as set", {})])
            for label, noise in corners:
                body = {k: v for k, v in sc.items() if k != "name"}
                key = json.dumps([body, noise], sort_keys=True, default=str)
                if key not in seen:
                    res = simulate_batch(sc, seeds=list(range(seeds)),
                                         noise=[noise] * seeds if noise else None)
                    e = {rule: sum(average_formation_error(r.trajectory, r.formation,
                                                           stop_steps=k) for r in res) / seeds
                         for rule, k in FRAME_RULES.items()}
                    seen[key] = e
                e = seen[key]
                w = e["window"]
                rows.append({"figure": fig, "group": group, "noise": label, "e_ave": e,
                             "window_vs_per_step": w / e["per step"] - 1 if e["per step"] else 0.0,
                             "window_vs_off": w / e["off"] - 1 if e["off"] else 0.0})
    worst = max(rows, key=lambda r: abs(r["window_vs_per_step"]))
    return {"seeds": seeds, "stop_steps": STOP_STEPS, "rows": rows,
            "largest_window_vs_per_step": {k: worst[k] for k in ("figure", "group", "noise",
                                                                 "window_vs_per_step")}}


def _seeds(n: int) -> str:
    return "seed 0" if n == 1 else f"seeds 0-{n - 1}, mean"


def frame_rule_lines(fr: dict[str, Any]) -> list[str]:
    """The report's section on the frame rule: a table per figure, group and noise."""
    lines = [
        "## E_ave under the frame rule",
        "",
        "E_ave (m) of every figure's default-regime scenarios recomputed on the same "
        f"trajectories ({_seeds(fr['seeds'])}) under three rules for when the "
        "formation frame keeps its direction (`docs/model.md`): `off` only below 0.1 mm a "
        "step; `per step` every displacement below a fifth of the cruise one (the rule "
        f"before the window); `window` (the default) only slow runs of at least "
        f"{fr['stop_steps']} steps or to the end of the run.",
        "",
        "| figure | group | noise | off | per step | window | window / per step - 1 | window / off - 1 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in fr["rows"]:
        e = r["e_ave"]
        lines.append(f"| {r['figure']} | {r['group']} | {r['noise']} | {fmt(e['off'])} | "
                     f"{fmt(e['per step'])} | {fmt(e['window'])} | "
                     f"{100 * r['window_vs_per_step']:+.2f}% | {100 * r['window_vs_off']:+.2f}% |")
    w = fr["largest_window_vs_per_step"]
    lines += ["", f"Largest change of the window against the rule before it: "
              f"{100 * w['window_vs_per_step']:+.2f}% ({w['figure']} {w['group']}, {w['noise']}).", ""]
    return lines


# --------------------------------------------------------------------------- the study
def run_settings(
    out: Path,
    settings: tuple[Setting, ...],
    *,
    quick: bool,
    size: dict[str, int],
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    study: str = "the sensitivity study",
) -> dict[str, Any]:
    """Plan every setting's reproduction at ``size``, simulate all their runs as one
    merged sweep, and write each into ``out/<setting>/`` with its report; returns the
    verdict, key number and measured sentence per claim and setting (``claims``), the
    plans (``planned``) and the run counts. Shared by the sensitivity study and the
    regime sweep (:mod:`.regime`)."""
    t0 = time.perf_counter()
    names = [st.name for st in settings]
    if len(set(names)) != len(names):
        raise ValueError(f"settings: names must be unique (got {', '.join(names)})")
    planned = {st.name: plan(list(st.figures), quick=quick, regime=st.params, sizes=size)
               for st in settings}
    results, simulated, per_setting = run_plan_sets(
        {k: p.plans.values() for k, p in planned.items()},
        trajectories={k: p.trajectories for k, p in planned.items()},
        workers=workers, executor=executor, scheduler=scheduler, progress=progress)
    t_runs = time.perf_counter() - t0
    claims = claim_table()
    cells: dict[str, dict[str, dict[str, Any]]] = {cid: {} for cid in claims}
    summaries: dict[str, Any] = {}
    # a setting's own time is not separable once its runs share batches with the others'
    note = (f" (counted from the start of {study}, whose settings' runs were "
            f"simulated together: {simulated} for {sum(p.runs for p in planned.values())} "
            "asked)")
    for st in settings:
        info = write(planned[st.name], results[st.name], out / st.name, t0=t0,
                     t_runs=t_runs, simulated=per_setting[st.name], report=True,
                     timing_note=note)
        summ = info["summaries"]
        summaries[st.name] = summ
        for cid, v in verdicts(summ).items():
            cells[cid][st.name] = {"verdict": v.verdict, "key": key_number(cid, summ),
                                   "measured": v.measured}
    return {"planned": planned, "summaries": summaries, "claims": cells,
            "runs": sum(p.runs for p in planned.values()), "simulated": simulated,
            "seconds_simulating": t_runs}


def run_sensitivity(
    out: str | Path,
    *,
    quick: bool = False,
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    settings: tuple[Setting, ...] = SETTINGS,
) -> dict[str, Any]:
    """Run every setting's reproduction into ``out/<setting>/`` and write
    ``out/sensitivity.json`` and ``out/report.md``.

    All settings are planned first and their runs merged into one sweep
    (:func:`.runs.run_plan_sets`): one worker pool, the largest batches first over the
    whole study, and a run that several settings ask for alike (same scenario, seed and
    noise) simulated once. Each setting then gets exactly the rows it would get run
    alone, in its own plan order. ``progress`` is called with (runs done, runs to
    simulate)."""
    t0 = time.perf_counter()
    out = Path(out)
    size = SIZES["quick" if quick else "full"]
    done = run_settings(out, settings, quick=quick, size=size, workers=workers,
                        executor=executor, scheduler=scheduler, progress=progress)
    cells = done["claims"]
    result = {
        "quick": quick,
        "size": size,
        "runs": done["runs"],
        "simulated": done["simulated"],
        "seconds": time.perf_counter() - t0,
        "seconds_simulating": done["seconds_simulating"],
        "settings": [{"name": st.name, "factor": st.factor, "level": st.level,
                      "figures": list(st.figures), "overrides": st.overrides,
                      "scale": st.params.scale} for st in settings],
        "claims": cells,
        "readings": {cid: robustness(cid, cells[cid], settings) for cid in cells},
        # on the default setting's figures, in the default regime
        "frame_rule": frame_rule_sensitivity(size["seeds"], settings[0].figures),
    }
    atomic_write_text(out / "sensitivity.json", json.dumps(jsonable(result), indent=1))
    write_report(out / "report.md", result, settings)
    return result
