"""A comparison's outputs, each written atomically: ``report.md`` (the spec, a table per
scenario, and a summary computed from the numbers), comparison.sqlite, the CSV tables
and the figures.

Every sentence that states a result is built here from the analysis (counts,
means, intervals); no text about a particular outcome is typed in by hand.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..fileio import atomic_write_text
from ..study import fmt, markdown_table, write_csv, write_tables
from .analysis import LOST, Analysis, pooled_mean
from .plan import Cell, ComparePlan
from .plots import write_plots

SQLITE = "comparison.sqlite"

E = "average_formation_error"

#: table headings of the metrics the sweep layer knows; others show their own name
LABELS = {
    "average_formation_error": "E_ave (m)",
    "max_formation_error": "max error (m)",
    "leader_referenced_error": "leader-ref. error (m)",
    "roughness": "roughness",
    "collisions.robot_robot": "robot-robot collisions",
    "collisions.robot_obstacle": "robot-obstacle collisions",
    "collisions.total": "collisions",
    "formation_lost": "lost",
    "formation_lost_time": "time lost (s)",
    "group_formation_error": "group error (m)",
    "settling_time": "settling time (s)",
    "min_surface_distance": "min gap (m)",
    "path_length": "path length (m)",
    "control_effort": "control effort (m/s)",
}


def label(metric: str) -> str:
    return LABELS.get(metric, metric)


def signed(x: float | None) -> str:
    return "-" if x is None else ("+" if x > 0 else "") + fmt(x)


def onoff(on: bool) -> str:
    return "on" if on else "off"


def _ci(row: dict[str, Any] | None) -> str:
    if row is None or row["mean"] is None:
        return "-"
    if row["lo"] is None:
        return f"{signed(row['mean'])} (one seed)"
    return f"{signed(row['mean'])} [{fmt(row['lo'])}, {fmt(row['hi'])}]"


# --------------------------------------------------------------------------- sentences
def _settings_all_ran(a: Analysis) -> list[tuple[str, float, bool]]:
    return [
        (s, x, on)
        for s in a.scenarios for x in a.noise for on in a.communication
        if all(Cell(c, s, x, on) in a.values for c in a.controllers)
    ]


def _common_mean(a: Analysis, c: str, settings: list[tuple[str, float, bool]]) -> float | None:
    vals = [a.summary_index[Cell(c, s, x, on)].get(f"{E}:mean") for s, x, on in settings]
    vals = [v for v in vals if v is not None]
    return sum(vals) / len(vals) if vals else None


def summary_sentences(plan: ComparePlan, a: Analysis) -> list[str]:
    out: list[str] = []
    settings = _settings_all_ran(a)
    if settings and len(a.controllers) > 1:
        ranked = sorted(
            (m, c) for c in a.controllers if (m := _common_mean(a, c, settings)) is not None
        )
        listing = ", ".join(f"{c} ({fmt(m)} m)" for m, c in ranked)
        out.append(
            f"Over the {len(settings)} settings (scenario x noise level x communication) that "
            f"every controller ran, the controllers rank by mean E_ave: {listing}."
        )
    pct = f"{100 * a.confidence:g} %"
    for c in a.controllers:
        if c == a.reference:
            continue
        rows = [r for r in a.differences if r["controller"] == c and r["metric"] == E]
        if not rows:
            continue
        n = len(rows)
        lower = sum(r["verdict"] == "lower" for r in rows)
        higher = sum(r["verdict"] == "higher" for r in rows)
        means = [r["mean"] for r in rows if r["mean"] is not None]
        avg = sum(means) / len(means) if means else None
        text = (
            f"{c} against {a.reference}: the {pct} interval of the E_ave difference lies "
            f"below zero (lower error) in {lower} of {n} settings, above zero in {higher}, and "
            f"contains zero in {n - lower - higher}; the mean difference is {signed(avg)} m."
        )
        if a.replicates < 2:
            text = (f"{c} against {a.reference}: with one seed there is no interval; the mean "
                    f"E_ave difference over {n} settings is {signed(avg)} m.")
        out.append(text)
    if len(a.noise) > 1:
        lo, hi = a.noise[0], a.noise[-1]
        parts = []
        for c in a.controllers:
            m0 = pooled_mean(a, E, controller=c, noise=lo)
            m1 = pooled_mean(a, E, controller=c, noise=hi)
            if m0 is not None and m1 is not None:
                parts.append(f"{c} {fmt(m0)} -> {fmt(m1)} m")
        if parts:
            out.append(f"From noise level {fmt(lo)} to {fmt(hi)}, mean E_ave goes: "
                       + "; ".join(parts) + ".")
    if len(a.communication) > 1:
        parts = []
        for c in a.controllers:
            on = pooled_mean(a, E, controller=c, communication=True)
            off = pooled_mean(a, E, controller=c, communication=False)
            if on is not None and off is not None:
                parts.append(f"{c} {fmt(on)} m with, {fmt(off)} m without")
        if parts:
            out.append("Mean E_ave with and without communication: " + "; ".join(parts) + ".")
    if "collisions.total" in a.metrics:
        parts = []
        for c in a.controllers:
            m = pooled_mean(a, "collisions.total", controller=c)
            if m:
                parts.append(f"{c} {fmt(m)}")
        out.append("Mean collisions per run: " + "; ".join(parts) + "." if parts
                   else "No run of any controller had a collision.")
    if LOST in a.metrics:
        parts = []
        for c in a.controllers:
            cells = [v[LOST] for cell, v in a.values.items() if cell.controller == c]
            n = sum(len(x) for x in cells)
            k = sum(int((x == x).sum()) for x in cells)  # NaN != NaN: never lost
            if k:
                parts.append(f"{c} in {k} of {n} runs")
        out.append("The formation was lost by " + "; ".join(parts) + "." if parts
                   else "No run of any controller lost the formation.")
    cells = len(a.scenarios) * len(a.communication)
    for c in a.controllers:
        mine = [s for s in plan.skipped if s.controller == c]
        if mine:
            scen = list(dict.fromkeys(s.scenario for s in mine))
            out.append(
                f"{c} could not run {len(mine)} of {cells} (scenario, communication) "
                f"combinations, on {', '.join(scen)} (see \"Not run\")."
            )
    return out


def scenario_sentence(a: Analysis, scenario: str) -> str | None:
    best: tuple[float, str, float, bool] | None = None
    worst: tuple[float, str, float, bool] | None = None
    for cell in a.values:
        if cell.scenario != scenario:
            continue
        m = a.summary_index[cell].get(f"{E}:mean")
        if m is None:
            continue
        item = (m, cell.controller, cell.noise, cell.communication)
        best = item if best is None or item < best else best
        worst = item if worst is None or item > worst else worst
    if best is None or worst is None:
        return None
    return (
        f"Lowest mean E_ave here: {best[1]} ({fmt(best[0])} m, noise {fmt(best[2])}, "
        f"communication {onoff(best[3])}); highest: {worst[1]} ({fmt(worst[0])} m, noise "
        f"{fmt(worst[2])}, communication {onoff(worst[3])})."
    )


# --------------------------------------------------------------------------- tables
def overview_tables(a: Analysis) -> list[str]:
    """Mean E_ave per controller and scenario, over the noise levels, per communication."""
    out: list[str] = []
    for on in a.communication:
        rows = []
        for c in a.controllers:
            cells = [fmt(pooled_mean(a, E, controller=c, scenario=s, communication=on))
                     for s in a.scenarios]
            rows.append([c, *cells])
        out.append(f"Mean E_ave (m) over the noise levels {', '.join(fmt(x) for x in a.noise)}, "
                   f"{a.replicates} seeds each, communication {onoff(on)}:")
        out.append("")
        out += markdown_table(["controller", *a.scenarios], rows)
        out.append("")
    return out


def scenario_table(a: Analysis, scenario: str) -> list[str]:
    others = [m for m in a.metrics if m not in (E, LOST)]
    head = ["controller", "communication", "noise", label(E), f"Δ E_ave vs {a.reference}",
            *(label(m) for m in others)]
    if LOST in a.metrics:
        head.append("lost")
    rows = []
    for c in a.controllers:
        for on in a.communication:
            for x in a.noise:
                cell = Cell(c, scenario, x, on)
                s = a.summary_index.get(cell)
                if s is None:
                    continue
                e = fmt(s[f"{E}:mean"])
                if s.get(f"{E}:sd") is not None:
                    e += f" ± {fmt(s[f'{E}:sd'], 2)}"
                diff = "(reference)" if c == a.reference else _ci(a.difference_index.get((cell, E)))
                row = [c, onoff(on), fmt(x), e, diff, *(fmt(s[f"{m}:mean"]) for m in others)]
                if LOST in a.metrics:
                    row.append(f"{100 * s['lost_share']:.0f} %")
                rows.append(row)
    return markdown_table(head, rows, right_from=2)


#: what each registered law reads, by the robot sensor and, where the radio is on, by
#: radio (docs/compare.md, "What each law reads"); a law not named here: its own docs
READS = {
    "neighbor-following": "sensor: its leaders; radio: their headings and speeds",
    "leader-referenced": "sensor: the group leader; radio: its heading and speed, and its "
                         "dead-reckoned position where it is not sensed",
    "leader-referenced/sensor": "sensor: the group leader; radio: its heading and speed",
    "neighbor-referenced": "sensor: its first leader; radio: its heading",
    "neighbor-referenced/ff": "sensor: its first leader; radio: its heading and speed",
    "unit-center": "sensor: the group robots in sight; radio: their headings and speeds",
    "local-center": "sensor: its k nearest group robots in sight; radio: their headings "
                    "and speeds",
    "consensus": "sensor: the group robots in sight; radio: their headings and speeds",
    "distance-rigid": "sensor: its rigid-graph neighbours in sight; radio: their headings "
                      "and speeds (feed-forward only)",
}


def reads(law: str, params: dict) -> str:
    """What a controller entry's law reads (:data:`READS`), given its parameters."""
    if law == "leader-referenced" and params.get("radio_position") is False:
        law = "leader-referenced/sensor"
    elif law == "neighbor-referenced" and params.get("feed_forward") is True:
        law = "neighbor-referenced/ff"
    return READS.get(law, "see the law's documentation")


def controllers_table(plan: ComparePlan) -> list[str]:
    rows = []
    for name, e in plan.spec.controllers.items():
        params = json.dumps(e.params, sort_keys=True) if e.params else "-"
        ov = ", ".join(f"{k}={json.dumps(v)}" for k, v in e.overrides.items()) or "-"
        rows.append([name, e.law, f"`{params}`" if e.params else params,
                     f"`{ov}`" if e.overrides else ov, reads(e.law, dict(e.params))])
    return markdown_table(["controller", "law", "params", "overrides", "reads"], rows,
                          right_from=5)


def render(plan: ComparePlan, a: Analysis) -> str:
    spec = plan.spec
    how = ("Student t" if a.method == "t"
           else f"percentile bootstrap ({spec.bootstrap_samples} resamples)")
    seeds = ", ".join(str(s) for s in a.seeds[:3]) + (", ..." if len(a.seeds) > 3 else "")
    lines = [f"# Comparison: {spec.name}", ""]
    if spec.description:
        lines += [spec.description.strip(), ""]
    lines += [
        f"{plan.runs} runs: {len(a.controllers)} controllers x {len(a.scenarios)} scenarios x "
        f"{len(a.noise)} noise levels x {len(a.communication)} communication settings x "
        f"{a.replicates} seeds, less the combinations a law cannot run. Noise level x sets "
        f"{', '.join(spec.noise.fields)} to x. Every run with replicate r has the same seed "
        f"(common random numbers; seeds {seeds}). Differences are each controller minus "
        f"{a.reference}, paired by seed, with {100 * a.confidence:g} % {how} intervals.",
        "",
        "## Summary",
        "",
        *(f"- {s}" for s in summary_sentences(plan, a)),
        "",
        "## Controllers",
        "",
        *controllers_table(plan),
        "",
        "## Overview",
        "",
        *overview_tables(a),
    ]
    if plan.skipped:
        lines += ["## Not run", "", "What each law said when it refused a scenario:", ""]
        lines += markdown_table(
            ["controller", "scenario", "communication", "reason"],
            [[s.controller, s.scenario, onoff(s.communication), s.reason.replace("|", "/")]
             for s in plan.skipped],
            right_from=4,
        )
        lines.append("")
    for s in a.scenarios:
        lines += [f"## {s}", ""]
        sentence = scenario_sentence(a, s)
        if sentence:
            lines += [sentence, ""]
        lines += [*scenario_table(a, s), ""]
    lines += [
        "Columns: mean over the seeds (± standard deviation for E_ave); Δ: mean paired "
        "difference [interval]; lost: share of runs whose formation was lost."
        + (" A metric that can be empty (settling time: never settled) is averaged over "
           "the runs that have it." if "settling_time" in a.metrics else ""),
        "",
    ]
    return "\n".join(lines)


# --------------------------------------------------------------------------- files
def write_sqlite(plan: ComparePlan, a: Analysis, path: Path) -> Path:
    """Tables runs (one decoded row per run), summary (per cell), differences (paired,
    per cell and metric), skipped, meta (the spec)."""
    return write_tables(
        path,
        {"runs": a.runs, "summary": a.summary, "differences": a.differences,
         "skipped": [vars(s) for s in plan.skipped]},
        [("spec", json.dumps(plan.spec.model_dump(mode="json"), sort_keys=True)),
         ("source", plan.source),
         ("seeds", json.dumps(plan.seeds))],
    )


def write_outputs(plan: ComparePlan, a: Analysis, out: Path) -> list[Path]:
    """comparison.sqlite, the CSV tables, the figures and report.md, each atomically."""
    out = Path(out)
    files = [
        write_sqlite(plan, a, out / SQLITE),
        write_csv(a.runs, out / "comparison.csv"),
        write_csv(a.summary, out / "summary.csv"),
        write_csv(a.differences, out / "differences.csv"),
    ]
    files += write_plots(a, out)
    files.append(atomic_write_text(out / "report.md", render(plan, a)))
    return files
