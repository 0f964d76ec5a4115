# ruff: noqa: E501  (the report is prose; its sentences stay on one line)
"""``report.md``: each claim of THESIS-NOTES section 4 beside the measured numbers.

The claims and their rules live with their figures (:mod:`.figures`); every
verdict follows a rule fixed there before looking at any result (stated in the
report next to the verdict): "holds", "partly holds" or "does not hold". Every
sentence here that states a number computes it from the figures' numbers.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..fileio import atomic_write_text
from . import thesis
from .figure import Verdict
from .figures import claims


def claim_table() -> dict[str, tuple[str, str]]:
    """Claim id -> (figure, the thesis' claim in a line), in the report's order."""
    return {c.id: (fig, c.thesis) for fig, c in claims()}


#: the registry's claims when this module was imported (see :func:`claim_table`)
CLAIMS = claim_table()


def verdicts(summaries: dict[str, Any]) -> dict[str, Verdict]:
    """Each claim's verdict; "not checked" where a figure it reads was not run."""
    out = {}
    for fig, c in claims():
        missing = [f for f in (fig, *c.needs) if f not in summaries]
        if missing:
            out[c.id] = Verdict("not checked", f"not run ({', '.join(missing)} missing)", "", "")
            continue
        try:
            out[c.id] = c.check(summaries)
        except KeyError as exc:
            out[c.id] = Verdict("not checked", f"missing input {exc}", "", "")
    return out


def _mode(quick: bool, summaries: dict[str, Any]) -> str:
    """The run size, from what the figures ran (grid levels and seeds per cell)."""
    sizes = sorted(
        {
            (len(e["distance_variances"]), len(e["angle_variances"]), e["seeds_per_cell"])
            for s in summaries.values()
            for e in s.values()
            if isinstance(e, dict) and "seeds_per_cell" in e
        }
    )
    grid = ", ".join(f"{d} x {a} grids, {n} seeds per cell" for d, a, n in sizes)
    if quick:
        return f"--quick ({grid or 'coarse grids'}: indicative only)"
    return f"full ({grid})" if grid else "full"


def _regime_line(params: thesis.ParameterSet, summaries: dict[str, Any]) -> str:
    """Which parameter set ran, how it was chosen, and how close it came to its caps."""
    worst = max(
        (r for s in summaries.values()
         for r in s.get("_meta", {}).get("parameters", {}).get("headroom", {}).values()),
        default=None,
    )
    b = params.base
    sets = (
        f"F_max {b['controller']['max_force']:g} N, r {b['controller']['controlled_radius']:g} m, "
        f"wheels <= {b['robot']['max_wheel_speed']:g} m/s (K_c {params.k_c:g} s, speed cap "
        f"{params.speed_cap:g} m/s), leader {params.leader_speed:g} m/s"
    )
    why = (
        f"chosen by the headroom rule stated before its first run (the fastest wheel's required "
        f"speed at most {100 * thesis.HEADROOM:g}% of the speed cap on every scenario)"
        if params.name == "default"
        else "the parameter set of every reproduction before the headroom rule (--regime saturated)"
        if params.name == "saturated"
        else "a setting of the sensitivity study"
    )
    need = (
        f"; the most demanding scenario needs {100 * worst:.0f}% of the cap"
        if worst is not None
        else ""
    )
    return f"Regime: **{params.name}**, {why}: {sets}{need}."


def write_report(
    path: Path,
    summaries: dict[str, Any],
    *,
    quick: bool,
    seconds: float,
    runs: int,
    simulated: int | None = None,
    params: thesis.ParameterSet = thesis.DEFAULT,
) -> None:
    vs = verdicts(summaries)
    tally = {v: sum(1 for x in vs.values() if x.verdict == v)
             for v in ("holds", "partly holds", "does not hold", "not checked")}
    counts = ", ".join(f"{v} {n}" for v, n in tally.items() if n)
    lines = [
        "# Tang (1995), chapter 5, reproduced with robosquad",
        "",
        f"Mode: {_mode(quick, summaries)}; "
        f"{runs} runs ({simulated if simulated is not None else runs} simulated: runs shared by "
        f"several figures are simulated once) in {seconds:.0f} s. One parameter set for every figure "
        "(`robosquad/experiments/thesis.py`, copied to `parameters.yaml`); each figure's setup in "
        "`robosquad/experiments/data/figures.yaml` and its scenarios in `FIGURE/scenarios.yaml`.",
        "",
        _regime_line(params, summaries),
        "",
        f"Verdicts over the {len(vs)} claims: {counts}.",
        "",
        "| claim | thesis | verdict |",
        "|---|---|---|",
    ]
    table = claim_table()
    for cid, (_fig, claim) in table.items():
        lines.append(f"| {cid} | {claim} | **{vs[cid].verdict}** |")
    lines.append("")
    for cid, (fig, claim) in table.items():
        verdict, measured, rule, reading = vs[cid]
        lines += [
            f"## {cid} ({fig})",
            "",
            f"- Thesis: {claim}",
            f"- Measured: {measured}",
            f"- Rule: {rule}" if rule else "- Rule: -",
            f"- Verdict: **{verdict}**",
            f"- Reading: {reading}" if reading else "",
            "",
        ]
    atomic_write_text(path, "\n".join(lines))
