# ruff: noqa: E501  (the report is prose; its sentences stay on one line)
"""``report.md``: each claim of THESIS-NOTES section 4 beside the measured numbers.

The claims and their rules live with their figures (:mod:`.figures`); every
verdict follows a rule fixed there before looking at any result (stated in the
report next to the verdict): "holds", "partly holds" or "does not hold". Every
sentence here that states a number computes it from the figures' numbers.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..fileio import atomic_write_text
from . import thesis
from .figure import Verdict, fmt
from .figures import claims

#: verdicts as the sensitivity table abbreviates them
SHORT = {"holds": "holds", "partly holds": "partly", "does not hold": "does not",
         "not checked": "n/a"}
#: where ``report.md`` looks for a sensitivity study when none is named: ``OUT/sensitivity``
SENSITIVITY_DIR = "sensitivity"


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


def sensitivity_table(cells_by_claim: dict[str, dict[str, dict[str, Any]]],
                      names: list[str]) -> list[str]:
    """The markdown table claim x setting -> verdict (key number); ``-`` where a
    setting did not rerun the claim's figures."""
    lines = ["| claim | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for cid, cells in cells_by_claim.items():
        row = []
        for n in names:
            c = cells.get(n, {"verdict": "not checked"})
            row.append("-" if c["verdict"] == "not checked"
                       else f"{SHORT[c['verdict']]} ({fmt(c['key'], 2)})")
        lines.append(f"| {cid} | " + " | ".join(row) + " |")
    return lines


class SensitivityFileError(ValueError):
    """A sensitivity study that ``report.md`` should include is missing or malformed."""


def find_sensitivity(out: str | Path, given: str | Path | None) -> dict[str, Any] | None:
    """The sensitivity study ``report.md`` includes: ``given`` (a folder written by
    ``reproduce sensitivity``, or its ``sensitivity.json``), else ``OUT/sensitivity``
    if that holds one, else None. Returns the study's numbers with ``path`` added;
    raises :class:`SensitivityFileError` naming the file and what is wrong with it."""
    if given is not None:
        path = Path(given)
        path = path / "sensitivity.json" if path.is_dir() else path
        if not path.is_file():
            raise SensitivityFileError(f"{path}: no sensitivity study there (expected the folder of "
                             "`robosquad reproduce sensitivity --out DIR` or its sensitivity.json)")
    else:
        path = Path(out) / SENSITIVITY_DIR / "sensitivity.json"
        if not path.is_file():
            return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SensitivityFileError(f"{path}: not readable as JSON ({exc})") from None
    if not isinstance(data, dict):
        raise SensitivityFileError(f"{path}: expected a JSON object written by reproduce sensitivity")
    for key, kind in (("settings", list), ("claims", dict), ("readings", dict),
                      ("size", dict), ("quick", bool)):
        if not isinstance(data.get(key), kind):
            raise SensitivityFileError(f"{path}: field {key!r}: expected a {kind.__name__} "
                             "(is this the sensitivity.json of reproduce sensitivity?)")
    for k, st in enumerate(data["settings"]):
        if not isinstance(st, dict) or not isinstance(st.get("name"), str):
            raise SensitivityFileError(f"{path}: field settings[{k}].name: expected a setting's name")
    names = [st["name"] for st in data["settings"]]
    for cid, cells in data["claims"].items():
        if not isinstance(cells, dict):
            raise SensitivityFileError(f"{path}: field claims.{cid}: expected setting -> verdict")
        for n, c in cells.items():
            if (n not in names or not isinstance(c, dict) or c.get("verdict") not in SHORT
                    or not (c.get("key") is None or isinstance(c.get("key"), int | float))):
                raise SensitivityFileError(f"{path}: field claims.{cid}.{n}: expected a setting of "
                                 "`settings` with a verdict and a key number")
    return {**data, "path": str(path)}


def _sensitivity_lines(sens: dict[str, Any], out: Path) -> list[str]:
    path = Path(sens["path"])
    try:
        shown = path.resolve().relative_to(out.resolve())
    except ValueError:
        shown = path
    size = sens["size"]
    names = [st["name"] for st in sens["settings"]]
    cells = {cid: c for cid, c in sens["claims"].items() if cid in CLAIMS}
    return [
        "## Sensitivity to the unreported choices",
        "",
        f"From `{shown}` (`robosquad reproduce sensitivity`, "
        f"{'--quick' if sens['quick'] else 'full'}: {size.get('levels')} x {size.get('levels')} "
        f"grid levels, {size.get('seeds')} seed{'' if size.get('seeds') == 1 else 's'} per cell, "
        "its own size). One "
        "factor at a time around the default regime; `default` is the default regime and "
        "`headroom_x1` the saturated one (the old regime), each at the study's size. Verdict "
        "(key number); `-` = not rerun in that setting. Each claim's own section below ends "
        "with its line.",
        "",
        *sensitivity_table(cells, names),
        "",
    ]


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
        f"chosen by the headroom rule (the fastest wheel's required speed at most "
        f"{100 * thesis.HEADROOM:g}% of the speed cap on every scenario, over the scales "
        f"{', '.join(f'x{c:g}' for c in thesis.CANDIDATE_SCALES)}), not blind: the fig 27 result "
        "under this set was known when the rule was written (`docs/reproduce.md`; "
        "`robosquad reproduce regime` maps every claim over the scale)"
        if params.name == "default"
        else "the parameter set of every reproduction before the headroom rule (--regime saturated)"
        if params.name == "saturated"
        else "a setting of the sensitivity study or a scale of the regime sweep"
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
    sensitivity: dict[str, Any] | None = None,
    timing_note: str = "",
) -> None:
    """``sensitivity``: a study's numbers as :func:`find_sensitivity` returns them; its
    table and each claim's robustness line go into the report."""
    vs = verdicts(summaries)
    tally = {v: sum(1 for x in vs.values() if x.verdict == v)
             for v in ("holds", "partly holds", "does not hold", "not checked")}
    counts = ", ".join(f"{v} {n}" for v, n in tally.items() if n)
    lines = [
        "# Tang (1995), chapter 5, reproduced with robosquad",
        "",
        f"Mode: {_mode(quick, summaries)}; "
        f"{runs} runs ({simulated if simulated is not None else runs} simulated: runs shared by "
        f"several figures are simulated once) in {seconds:.0f} s{timing_note}. One parameter set for every figure "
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
    if sensitivity is not None:
        lines += _sensitivity_lines(sensitivity, path.parent)
    readings = (sensitivity or {}).get("readings", {})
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
            *([f"- Sensitivity: {readings[cid]}."] if cid in readings else []),
            "",
        ]
    atomic_write_text(path, "\n".join(lines))
