"""``robosquad reproduce regime``: every claim over a continuous scale of the caps.

The default regime scales F_max, the controlled radius r and the wheel bound of the
saturated set together by :data:`.thesis.DEFAULT_SCALE` (x2); the headroom rule that
picked it tried only x1, x2 and x3 (:data:`.thesis.CANDIDATE_SCALES`). This sweep
reruns every figure at each scale of :data:`SCALES` (x1 to x3 in steps of 0.25; the
gain F_max / r and K_c stay, only the caps move) at the sensitivity study's size
(:data:`.sensitivity.SIZES`), so a reader sees where each claim's verdict flips and
where, in that range, the default sits. Everything else is the default regime.

Written: ``OUT/x<scale>/`` (each scale's whole reproduction, with its ``report.md``),
``OUT/regime.json`` (per claim and scale: verdict, key number, measured sentence; per
scale the most demanding scenario's headroom), ``OUT/regime.png`` (each claim's key
number against the scale, coloured by verdict; for fig 27 and fig 31's worst/best also
the same number counted on the part of E_ave that noise adds) and ``OUT/report.md``.
"""

# ruff: noqa: E501  (the report is prose; its sentences stay on one line)

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..fileio import atomic_write_text
from . import thesis
from .analysis import jsonable
from .figure import Summaries, fmt
from .figures import FIGURES
from .figures.fig31 import noise_parts
from .plots import _plt, _save
from .report import SHORT, claim_table
from .sensitivity import KEYS, SIZES, Setting, run_settings

#: the cap scales swept, x1 (saturated) to x3 in steps of 0.25
SCALES: tuple[float, ...] = tuple(1.0 + 0.25 * k for k in range(9))


def _worst_over_best_noise(s: Summaries) -> float | None:
    n = noise_parts(s)
    if n is None:
        return None
    lo = min(n.values())
    return max(n.values()) / lo if lo > 0 else None


#: claim id -> (what it is, how to read it): the same comparison on the part of E_ave
#: that noise adds (E - E0), the thesis' mechanism, beside the key number on the totals
NOISE_KEYS: dict[str, tuple[str, Callable[[Summaries], float | None]]] = {
    "fig27-two-leader": ("reduction of E - E0", lambda s: s["fig27"]["reduction_noise_part_two_leader_vs_single"]),
    "fig27-complete": ("reduction of E - E0", lambda s: s["fig27"]["reduction_noise_part_complete_vs_two_leader"]),
    "fig31-worst": ("worst / best of E - E0", _worst_over_best_noise),
}


def scale_name(scale: float) -> str:
    return f"x{scale:g}"


def settings(scales: tuple[float, ...] = SCALES,
             figures: tuple[str, ...] = FIGURES) -> tuple[Setting, ...]:
    """One setting per scale: the default regime with its caps at ``scale``, running
    ``figures``."""
    if not scales:
        raise ValueError("scales: at least one")
    for sc in scales:
        if not (isinstance(sc, int | float) and math.isfinite(sc) and sc > 0):
            raise ValueError(f"scales: {sc!r} is not a positive number")
    out = []
    for sc in scales:
        name = scale_name(float(sc))
        params = thesis.ParameterSet(name, float(sc))
        out.append(Setting(name, "headroom", name, params, tuple(figures)))
    return tuple(out)


def headroom_at(planned, name: str) -> tuple[float, str]:
    """The largest headroom ratio (fastest required wheel speed / speed cap) over every
    scenario of a setting's plans, and which figure and group needs it."""
    best = (-1.0, "")
    for fig, p in planned[name].plans.items():
        for g, sc in p.scenarios.items():
            r = thesis.headroom_ratio(sc)
            if r > best[0]:
                best = (r, f"{fig} {g}")
    return best


def rule_choice(ratio_at_1: float, share: float, candidates=thesis.CANDIDATE_SCALES) -> float | None:
    """The scale the headroom rule picks among ``candidates`` for a share: the first
    whose headroom (ratio at x1 over the scale, as the caps grow with it) is within it."""
    for c in candidates:
        if ratio_at_1 / c <= share + 1e-12:
            return c
    return None


def flips(cid: str, cells: dict[str, dict[str, Any]], sts: tuple[Setting, ...]) -> str:
    """One line: the verdict at each scale, and between which scales it changes."""
    seq = [(st.params.scale, cells[st.name]["verdict"]) for st in sts]
    checked = [(s, v) for s, v in seq if v != "not checked"]
    if not checked:
        return "not checked at any scale"
    changes = [f"{v0} at {scale_name(s0)} -> {v1} at {scale_name(s1)}"
               for (s0, v0), (s1, v1) in zip(checked, checked[1:], strict=False) if v0 != v1]
    if not changes:
        return f"{checked[0][1]} at every scale ({scale_name(checked[0][0])} to {scale_name(checked[-1][0])})"
    return "; ".join(changes)


def plot(result: dict[str, Any], path: Path) -> None:
    plt = _plt()
    cids = list(result["claims"])
    scales = [s["scale"] for s in result["settings"]]
    names = [s["name"] for s in result["settings"]]
    cols = 4
    rows = math.ceil(len(cids) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.9 * rows), squeeze=False)
    colour = {"holds": "tab:green", "partly holds": "tab:orange", "does not hold": "tab:red"}
    for ax, cid in zip(axes.ravel(), cids, strict=False):
        cells = result["claims"][cid]
        ys = [cells[n]["key"] for n in names]
        pts = [(x, y) for x, y in zip(scales, ys, strict=True) if y is not None]
        if pts:
            ax.plot(*zip(*pts, strict=True), color="0.6", lw=1)
        for x, n in zip(scales, names, strict=True):
            c = cells[n]
            if c["key"] is not None and c["verdict"] in colour:
                ax.scatter([x], [c["key"]], color=colour[c["verdict"]], zorder=3, s=22)
        if cid in result["noise_keys"]:
            nk = result["noise_keys"][cid]
            npts = [(x, nk[n]) for x, n in zip(scales, names, strict=True) if nk.get(n) is not None]
            if npts:
                ax.plot(*zip(*npts, strict=True), color="tab:blue", ls="--", lw=1,
                        label=NOISE_KEYS[cid][0])
                ax.legend(fontsize=6, loc="best")
        ax.axvline(thesis.DEFAULT_SCALE, color="k", ls=":", lw=1)
        for x in result["implied_scale"].values():
            ax.axvline(x, color="tab:purple", ls="--", lw=0.8, alpha=0.5)
        ax.set_title(f"{cid}\n{KEYS[cid][0] if cid in KEYS else ''}", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_xlabel("cap scale (x saturated)", fontsize=6)
    for ax in axes.ravel()[len(cids):]:
        ax.axis("off")
    fig.suptitle("every claim's key number against the cap scale (green holds, orange partly, "
                 "red does not; dotted: default x2; dashed purple: the scales the headroom "
                 "rule implies at 75% and 90%)", fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    _save(fig, path)


def write_report(path: Path, result: dict[str, Any]) -> None:
    claims = claim_table()
    names = [s["name"] for s in result["settings"]]
    h = result["headroom"]
    r1 = result["headroom_at_x1"]
    lines = [
        "# Every claim over the cap scale",
        "",
        f"Mode: {'--quick' if result['quick'] else 'full'}: each scale a whole reproduction at "
        f"{result['size']['levels']} x {result['size']['levels']} grid levels, "
        f"{result['size']['seeds']} seed{'' if result['size']['seeds'] == 1 else 's'} per cell; "
        f"{result['runs']} runs asked, {result['simulated']} simulated, in {result['seconds']:.0f} s. "
        "F_max, r and the wheel bound scaled together (the gain and K_c stay, the caps move); "
        "everything else is the default regime. Each scale's own report is in `xSCALE/report.md`.",
        "",
        f"The most demanding scenario ({r1[1]}) needs {100 * r1[0]:.0f}% of the cap at x1, so the "
        f"headroom rule's share s picks x2 among the candidates {', '.join(scale_name(c) for c in thesis.CANDIDATE_SCALES)} "
        f"for every s from {100 * r1[0] / 2:.0f}% to just under {100 * r1[0]:.0f}%; a continuous "
        "scale would be " + ", ".join(f"x{v:.2f} at {100 * float(k):g}%" for k, v in result["implied_scale"].items())
        + f" (the rule as written, {100 * thesis.HEADROOM:g}% over the candidates, picks "
        f"{scale_name(rule_choice(r1[0], thesis.HEADROOM) or float('nan'))}; the default is "
        f"{scale_name(thesis.DEFAULT_SCALE)}).",
        "",
        "| scale | " + " | ".join(names) + " |",
        "|---" * (len(names) + 1) + "|",
        "| headroom (most demanding) | " + " | ".join(f"{100 * h[n][0]:.0f}%" for n in names) + " |",
    ]
    for cid, cells in result["claims"].items():
        row = []
        for n in names:
            c = cells[n]
            row.append(SHORT[c["verdict"]] + (f" ({fmt(c['key'])})" if c["key"] is not None else ""))
        lines.append(f"| {cid} | " + " | ".join(row) + " |")
        if cid in result["noise_keys"]:
            nk = result["noise_keys"][cid]
            lines.append(f"| {cid}: {NOISE_KEYS[cid][0]} | " + " | ".join(fmt(nk.get(n)) for n in names) + " |")
    lines += [
        "",
        "Key numbers: " + "; ".join(f"{cid}: {KEYS[cid][0]}" for cid in result["claims"] if cid in KEYS) + ".",
        "",
        "## Where each verdict changes",
        "",
    ]
    for cid in result["claims"]:
        lines.append(f"- **{cid}** ({claims[cid][1]}): {result['flips'][cid]}.")
    lines.append("")
    atomic_write_text(path, "\n".join(lines))


def run_regime(
    out: str | Path,
    *,
    quick: bool = False,
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    scales: tuple[float, ...] = SCALES,
    figures: tuple[str, ...] = FIGURES,
) -> dict[str, Any]:
    """Reproduce every figure at each of ``scales`` into ``out/x<scale>/`` (all runs one
    merged sweep, as the sensitivity study) and write ``regime.json``, ``regime.png``
    and ``report.md``. ``figures``: those to run (default all)."""
    t0 = time.perf_counter()
    out = Path(out)
    sts = settings(scales, figures)
    size = SIZES["quick" if quick else "full"]
    done = run_settings(out, sts, quick=quick, size=size, workers=workers, executor=executor,
                        scheduler=scheduler, progress=progress, study="the regime sweep")
    cells = done["claims"]
    planned = done["planned"]
    head = {st.name: headroom_at(planned, st.name) for st in sts}
    # the ratio is required speed / cap and the cap grows with the scale: ratio(1) = ratio(s) s
    r1 = max((head[st.name][0] * st.params.scale, head[st.name][1]) for st in sts)
    noise_keys: dict[str, dict[str, float | None]] = {}
    for cid, (_label, fn) in NOISE_KEYS.items():
        noise_keys[cid] = {}
        for st in sts:
            try:
                v = fn(done["summaries"][st.name])
            except (KeyError, ZeroDivisionError, TypeError):
                v = None
            noise_keys[cid][st.name] = v if v is not None and math.isfinite(v) else None
    result = {
        "quick": quick,
        "size": size,
        "runs": done["runs"],
        "simulated": done["simulated"],
        "seconds": time.perf_counter() - t0,
        "settings": [{"name": st.name, "scale": st.params.scale} for st in sts],
        "headroom": head,
        "headroom_at_x1": list(r1),
        "implied_scale": {f"{s:g}": r1[0] / s for s in (thesis.HEADROOM, 0.9)},
        "claims": cells,
        "noise_keys": noise_keys,
        "flips": {cid: flips(cid, cells[cid], sts) for cid in cells},
    }
    atomic_write_text(out / "regime.json", json.dumps(jsonable(result), indent=1))
    plot(result, out / "regime.png")
    write_report(out / "report.md", result)
    return result
