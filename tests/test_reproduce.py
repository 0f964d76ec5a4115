"""``robosquad reproduce ... --quick``: every figure writes its files with finite numbers,
and ``report.md`` names every claim of THESIS-NOTES section 4."""

from __future__ import annotations

import json
import math
import re

import pytest

from robosquad.cli import main as cli_main
from robosquad.experiments import FIGURES, reproduce
from robosquad.experiments.report import CLAIMS
from robosquad.experiments.thesis import BASE, parameter_table

pytestmark = pytest.mark.slow  # `make test-fast` leaves these out

GROUPS = ("line3_L", "grid6_8", "pyramid10_1")


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("repro")
    info = reproduce(list(FIGURES), d, quick=True, report=True)
    assert info["runs"] > 0
    return d


def _numbers(x, path="$"):
    """Every number in a JSON value, with its path."""
    if isinstance(x, bool):
        return
    if isinstance(x, int | float):
        yield path, x
    elif isinstance(x, dict):
        for k, v in x.items():
            yield from _numbers(v, f"{path}.{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _numbers(v, f"{path}[{i}]")


def _summary(out, fig):
    return json.loads((out / fig / "summary.json").read_text())


@pytest.mark.parametrize("fig", FIGURES)
def test_each_figure_writes_summary_and_png_with_finite_numbers(out, fig):
    png = out / fig / f"{fig}.png"
    assert (
        png.exists() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
    )
    s = _summary(out, fig)
    nums = list(_numbers({k: v for k, v in s.items() if k != "_meta"}))
    assert nums, fig
    bad = [(p, v) for p, v in nums if not math.isfinite(v)]
    assert not bad, bad
    assert (out / fig / "scenarios.yaml").exists()
    assert s["_meta"]["quick"] is True


def test_fig10_keys_and_lag(out):
    s = _summary(out, "fig10")
    assert len(s["leader_speeds"]) == 2 and s["spacing"] == 1.0
    for key in ("lag_without_prediction", "lag_with_prediction"):
        assert len(s[key]) == 2
    # a pure proportional pull lags K_c * v; prediction removes that lag
    for v, lag in zip(s["leader_speeds"], s["lag_without_prediction"], strict=True):
        assert lag == pytest.approx(s["k_c"] * v, rel=0.1)
    assert max(abs(x) for x in s["lag_with_prediction"]) < 0.05


@pytest.mark.parametrize("fig", ["fig23", "fig24", "fig25"])
def test_variance_figures_keys(out, fig):
    s = _summary(out, fig)
    for g in GROUPS:
        e = s[g]
        n_d, n_a = len(e["distance_variances"]), len(e["angle_variances"])
        assert n_d == n_a == 3  # --quick
        grid = e["average_formation_error"]
        assert len(grid) == n_d and all(len(row) == n_a for row in grid)
        assert all(v >= 0 for row in grid for v in row)
        assert -1.0 <= e["linear_fit_r2"] <= 1.0 + 1e-9
        if fig == "fig24":
            assert "breakdown" in e
    if fig == "fig24":
        assert s["pyramid10_1"]["distance_variances"][-1] == pytest.approx(0.001)
        assert s["line3_L"]["distance_variances"][-1] == pytest.approx(0.01)
    else:
        assert s["grid6_8"]["angle_variances"][-1] == pytest.approx(0.1)


def test_fig27_fig29_fig31_keys(out):
    s27 = _summary(out, "fig27")
    for k in ("single", "two_leader", "complete"):
        assert s27[k] > 0
    assert s27["reduction_two_leader_vs_single"] == pytest.approx(
        1 - s27["two_leader"] / s27["single"]
    )
    assert s27["reduction_complete_vs_two_leader"] == pytest.approx(
        1 - s27["complete"] / s27["two_leader"]
    )
    s29 = _summary(out, "fig29")
    for k in ("single", "two_leader"):
        assert {"average_formation_error", "roughness", "collisions"} <= set(s29[k])
    s31 = _summary(out, "fig31")
    seqs = s31["sequences"]
    assert set(seqs) == {"A", "B", "C", "D"}
    for v in seqs.values():
        assert {"description", "depth", "mean_leader_distance", "average_formation_error"} <= set(v)
    assert seqs["B"]["depth"] == 5  # the long chain
    assert seqs["D"]["depth"] == min(v["depth"] for v in seqs.values())  # the shallowest ...
    assert seqs["D"]["mean_leader_distance"] == max(
        v["mean_leader_distance"] for v in seqs.values()
    )
    assert s31["worst_over_best"] >= 1.0


def test_shared_runs_are_consistent_across_figures(out):
    """The single-following grid of 6 on the 8 is fig 23's B, fig 27's single and fig 31's A:
    one parameter set, one seed derivation, so the same numbers."""
    g23 = _summary(out, "fig23")["grid6_8"]["average_formation_error"]
    g27 = _summary(out, "fig27")["grids"]["single"]["average_formation_error"]
    g31 = _summary(out, "fig31")["sequences"]["A"]["grid"]
    assert g23 == g27 == g31


def test_report_names_every_claim(out):
    text = (out / "report.md").read_text()
    for cid, (_fig, claim) in CLAIMS.items():
        assert f"## {cid} " in text
        assert claim in text
    found = dict(re.findall(r"## (\S+) \(fig\d+\).*?- Verdict: \*\*(.+?)\*\*", text, re.S))
    assert set(found) == set(CLAIMS)
    assert set(found.values()) <= {"holds", "partly holds", "does not hold"}
    # fig 10 runs without noise: the lag K_c v without prediction, and none with it,
    # follow from the model alone, so these two must hold at any size
    assert found["fig10-lag"] == "holds" and found["fig10-prediction"] == "holds"
    params = json.dumps(parameter_table())
    assert json.dumps(BASE["controller"]["max_force"]) in params
    assert (out / "parameters.yaml").exists()


def test_cli_reproduce_one_figure_and_bad_name(tmp_path):
    assert (
        cli_main(["reproduce", "fig29", "--out", str(tmp_path), "--quick", "--workers", "1"]) == 0
    )
    assert (tmp_path / "fig29" / "summary.json").exists()
    assert (tmp_path / "fig29" / "fig29.png").exists()
    assert not (tmp_path / "report.md").exists()
    assert cli_main(["reproduce", "fig99", "--out", str(tmp_path)]) == 2
