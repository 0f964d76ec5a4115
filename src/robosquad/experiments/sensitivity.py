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
Each is a whole reproduction at a reduced size (:data:`SIZES`), written to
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
from .driver import reproduce
from .figure import Summaries, fmt
from .figures import FIGURES
from .report import claim_table, verdicts

#: grid levels per axis and seeds per cell of every setting's reproduction
SIZES = {"full": {"levels": 5, "seeds": 4}, "quick": {"levels": 3, "seeds": 1}}
SHORT = {"holds": "holds", "partly holds": "partly", "does not hold": "does not",
         "not checked": "n/a"}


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
    head = "| claim | " + " | ".join(st.name for st in settings) + " |"
    lines = [head, "|---" * (len(settings) + 1) + "|"]
    for cid, cells in cells_by_claim.items():
        row = []
        for st in settings:
            c = cells[st.name]
            if c["verdict"] == "not checked":
                row.append("-")
            else:
                row.append(f"{SHORT[c['verdict']]} ({fmt(c['key'], 2)})")
        lines.append(f"| {cid} | " + " | ".join(row) + " |")
    return lines


def write_report(path: Path, result: dict[str, Any],
                 settings: tuple[Setting, ...] = SETTINGS) -> None:
    cells = result["claims"]
    claims = claim_table()
    lines = [
        "# Sensitivity of the thesis' claims to its unreported choices",
        "",
        f"Mode: {'--quick' if result['quick'] else 'full'}: each setting a whole reproduction at "
        f"{result['size']['levels']} x {result['size']['levels']} grid levels, "
        f"{result['size']['seeds']} seeds per cell; {result['runs']} runs in "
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
    atomic_write_text(path, "\n".join(lines))


# --------------------------------------------------------------------------- the study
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
    ``out/sensitivity.json`` and ``out/report.md``."""
    t0 = time.perf_counter()
    out = Path(out)
    size = SIZES["quick" if quick else "full"]
    claims = claim_table()
    cells: dict[str, dict[str, dict[str, Any]]] = {cid: {} for cid in claims}
    runs = 0
    for k, st in enumerate(settings):
        info = reproduce(list(st.figures), out / st.name, quick=quick, workers=workers,
                         executor=executor, scheduler=scheduler, report=True,
                         regime=st.params, sizes=size)
        runs += info["runs"]
        summ = info["summaries"]
        for cid, v in verdicts(summ).items():
            cells[cid][st.name] = {"verdict": v.verdict, "key": key_number(cid, summ),
                                   "measured": v.measured}
        if progress:
            progress(k + 1, len(settings))
    result = {
        "quick": quick,
        "size": size,
        "runs": runs,
        "seconds": time.perf_counter() - t0,
        "settings": [{"name": st.name, "factor": st.factor, "level": st.level,
                      "figures": list(st.figures), "overrides": st.overrides,
                      "scale": st.params.scale} for st in settings],
        "claims": cells,
        "readings": {cid: robustness(cid, cells[cid], settings) for cid in cells},
    }
    atomic_write_text(out / "sensitivity.json", json.dumps(jsonable(result), indent=1))
    write_report(out / "report.md", result, settings)
    return result
