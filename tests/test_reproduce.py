"""``robosquad reproduce ... --quick``: every figure writes its files with finite numbers,
and ``report.md`` names every claim of THESIS-NOTES section 4; the figure registry, the
merging of shared runs and the generated report sentences (fast, without the full run)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from robosquad.cli import main as cli_main
from robosquad.experiments import FIGURES, REGISTRY, reproduce
from robosquad.experiments import runs as runs_module
from robosquad.experiments.figure import (
    Claim,
    Figure,
    FigurePlan,
    Verdict,
    grade,
    load_setups,
    sweep_of,
)
from robosquad.experiments.figures import claims, fig25, fig27, fig31
from robosquad.experiments.report import CLAIMS, verdicts
from robosquad.experiments.runs import merge
from robosquad.experiments.thesis import BASE, build_scenario, parameter_table
from robosquad.sweep import make_batches, run_batch

slow = pytest.mark.slow  # `make test-fast` leaves these out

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


@slow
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


@slow
def test_fig10_keys_and_lag(out):
    s = _summary(out, "fig10")
    assert len(s["leader_speeds"]) == 2 and s["spacing"] == 1.0
    for key in ("lag_without_prediction", "lag_with_prediction"):
        assert len(s[key]) == 2
    # a pure proportional pull lags K_c * v; prediction removes that lag
    for v, lag in zip(s["leader_speeds"], s["lag_without_prediction"], strict=True):
        assert lag == pytest.approx(s["k_c"] * v, rel=0.1)
    assert max(abs(x) for x in s["lag_with_prediction"]) < 0.05


@slow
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


@slow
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


@slow
def test_shared_runs_are_consistent_across_figures(out):
    """The single-following grid of 6 on the 8 is fig 23's B, fig 27's single and fig 31's A:
    one parameter set, one seed derivation, so the same numbers."""
    g23 = _summary(out, "fig23")["grid6_8"]["average_formation_error"]
    g27 = _summary(out, "fig27")["grids"]["single"]["average_formation_error"]
    g31 = _summary(out, "fig31")["sequences"]["A"]["grid"]
    assert g23 == g27 == g31


@slow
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


@slow
def test_cli_reproduce_one_figure_and_bad_name(tmp_path):
    assert (
        cli_main(["reproduce", "fig29", "--out", str(tmp_path), "--quick", "--workers", "1"]) == 0
    )
    assert (tmp_path / "fig29" / "summary.json").exists()
    assert (tmp_path / "fig29" / "fig29.png").exists()
    assert not (tmp_path / "report.md").exists()
    assert cli_main(["reproduce", "fig99", "--out", str(tmp_path)]) == 2


# --------------------------------------------------------------------------- fast: structure
def test_registry_is_the_one_list_of_figures_and_claims():
    assert FIGURES == tuple(REGISTRY) == tuple(k for k in load_setups() if k.startswith("fig"))
    ids = [c.id for _fig, c in claims()]
    assert len(ids) == len(set(ids)) == len(CLAIMS)
    for fid, f in REGISTRY.items():
        assert f.id == fid and f.title == load_setups()[fid]["title"]
        for c in f.claims:
            assert set(c.needs) <= set(REGISTRY) - {fid}, c.id
    # the report lists claims in the order of the thesis figures they are about
    numbers = [int(cid.split("-")[0][3:]) for cid in CLAIMS]
    assert numbers == sorted(numbers)
    assert CLAIMS["fig17-obstacles"][0] == "fig29"  # read on fig 29's runs


def _quick_plans(*names):
    setups = load_setups()
    return [REGISTRY[n].plan(setups, True) for n in names]


def test_shared_runs_are_merged_before_batching():
    """fig 23's grid of 6 on the 8 (nearest neighbours), fig 27's single following and
    fig 31's A are one graph (1, 2 <- 0; 3, 4 <- 2; 5 <- 4) on the same path and grid,
    so their 3 x 3 cells x 2 seeds are simulated once and given to all three."""
    plans = _quick_plans("fig23", "fig27", "fig31")
    asked = sum(p.runs for p in plans)
    assert asked == (3 + 3 + 4) * 3 * 3 * 2
    sweep, consumers, with_traj = merge(plans, trajectories=set())
    shared = 3 * 3 * 2
    assert len(sweep.runs) == asked - 2 * shared
    wanted = [{fig for fig, _g, _r in consumers[r.run_id]} for r in sweep.runs]
    assert sum(w == {"fig23", "fig27", "fig31"} for w in wanted) == shared
    assert sum(len(c) for c in consumers.values()) == asked
    assert with_traj == set()
    # the sweep layer batches the merged runs: each run once, one scenario per batch
    batches = make_batches(sweep, workers=2)
    got = [r["run_id"] for b in batches for r in b.runs]
    assert sorted(got) == sorted(r.run_id for r in sweep.runs)
    assert all(len({r["base"] for r in b.runs}) == 1 for b in batches)


def test_trajectory_figures_mark_their_units():
    plans = _quick_plans("fig10", "fig23")
    _sweep, _consumers, with_traj = merge(plans, trajectories={"fig10"})
    assert len(with_traj) == 4  # two speeds x with and without prediction, no noise


def test_a_registered_figure_runs_without_any_code_naming_it(tmp_path, monkeypatch):
    """The driver and the report iterate the registry: a new figure needs no branch."""
    seen = {}

    def plan(setups, quick):
        p = FigurePlan("figX", {"title": "a toy", "groups": {"a": {}}}, quick)
        sc = build_scenario("figX_a", "line3", "1")
        sc["simulation"]["steps"] = 20
        p.scenarios["a"] = sc
        p.sweeps["a"] = sweep_of("figX/a", sc, 2, setups["base_seed"])
        return p

    def analyse(fr):
        rows = fr.group("a")
        seen["replicates"] = [r["replicate"] for r in rows]
        return {"mean": sum(r["average_formation_error"] for r in rows) / len(rows)}

    def plot(fr, numbers, path):
        path.write_bytes(b"not a png, but written by the figure")

    def check(s):
        return Verdict("holds", f"mean {s['figX']['mean']:.3f} m", "always", "")

    class Backwards:
        """An executor that finishes the batches, and the rows in each, in reverse."""

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return None

        def run(self, batches):
            for b in reversed(batches):
                yield b, list(reversed(run_batch(b)))

    fig = Figure("figX", plan, analyse, plot, claims=(Claim("fig99-toy", "A toy claim.", check),))
    monkeypatch.setitem(REGISTRY, "figX", fig)
    monkeypatch.setattr(runs_module, "make_executor", lambda *a, **k: Backwards())
    info = reproduce(["figX"], tmp_path, quick=True, workers=1, executor="local", report=True)
    assert info["runs"] == info["simulated"] == 2
    assert seen["replicates"] == [0, 1]  # plan order, whatever order the batches finished in
    s = json.loads((tmp_path / "figX" / "summary.json").read_text())
    assert s["_meta"]["runs"] == 2 and s["_meta"]["setup"]["title"] == "a toy"
    text = (tmp_path / "report.md").read_text()
    assert "## fig99-toy (figX)" in text and "**holds**" in text
    assert "## fig10-lag (fig10)" in text and "not run (fig10 missing)" in text


# --------------------------------------------------------------------------- fast: the report
def test_grade_is_all_some_none():
    assert grade([True, True]) == "holds"
    assert grade([True, False]) == "partly holds"
    assert grade([False, False]) == "does not hold"


def _surface(max_var, mean):
    return {"distance_variances": [0.0, max_var], "angle_variances": [0.0, max_var],
            "mean_over_grid": mean}


def test_fig25_sentence_states_the_noise_ratio_it_ran():
    """Fig 25 runs fig 23's grids, fig 24 10x (line, grid) and 100x (pyramid) smaller ones:
    the sentence must say so from the grids, whatever they are."""
    groups = {"g1": {}, "g2": {}}
    s = {
        "fig23": {"g1": _surface(0.1, 0.20), "g2": _surface(0.1, 0.30)},
        "fig24": {"g1": _surface(0.01, 1.0), "g2": _surface(0.001, 2.0)},
        "fig25": {"g1": _surface(0.1, 0.21), "g2": _surface(0.1, 0.29),
                  "_meta": {"setup": {"groups": groups,
                                      "overrides": {"communication.orientation_error": 0.05}}}},
    }
    v = fig25.check_between(s)
    assert "(fig 25 at 10-100x fig 24's noise)" in v.measured
    assert v.verdict == "partly holds"  # above fig 23 in g1 only; below fig 24 in both
    assert "+5.0%" in v.measured and "-3.3%" in v.measured
    assert "+-0.05 rad" in v.reading and "(5 cm at 1 m, 2.5 cm on average)" in v.reading
    s["fig24"]["g2"] = _surface(0.01, 2.0)
    assert "(fig 25 at 10x fig 24's noise)" in fig25.check_between(s).measured


def test_fig27_reduction_that_is_an_increase_reads_higher():
    base = {"distance_variances": [0.0], "angle_variances": [0.0]}
    f = {
        "single": 0.4, "two_leader": 0.38, "complete": 0.2,
        "noise_free": {"single": 0.2, "two_leader": 0.16, "complete": 0.1},
        "reduction_two_leader_vs_single": 0.05, "reduction_complete_vs_two_leader": 1 - 0.2 / 0.38,
        "reduction_noise_part_two_leader_vs_single": 1 - 0.22 / 0.2,
        "reduction_noise_part_complete_vs_two_leader": 1 - 0.1 / 0.22,
        "grids": {"single": base, "two_leader": base, "complete": base},
        "_meta": {"setup": load_setups()["fig27"]},
    }
    v = fig27.check_two_leader({"fig27": f})
    assert v.measured.startswith(
        "the part noise adds (E - E0): single -> two-leader 0.200 -> 0.220 m, 10.0% higher; "
        "in total: E_ave 0.400 -> 0.380 m, 5.0% lower")
    assert "Only robots 3 and 5 get a second leader" in v.reading  # fig 26's erratum graph
    assert v.verdict == "does not hold"  # 5% is not more than 5%


def test_fig27_total_that_holds_on_the_turn_distortion_says_so():
    """Made-up numbers shaped like the default regime's: the total falls 28%, almost all
    of it the noise-free error (0.124 -> 0.084 m); the part noise adds falls 4.5%."""
    base = {"distance_variances": [0.0], "angle_variances": [0.0]}
    f = {
        "single": 0.146, "two_leader": 0.105, "complete": 0.073,
        "noise_free": {"single": 0.124, "two_leader": 0.084, "complete": 0.05},
        "reduction_two_leader_vs_single": 1 - 0.105 / 0.146,
        "reduction_complete_vs_two_leader": 1 - 0.073 / 0.105,
        "reduction_noise_part_two_leader_vs_single": 1 - 0.021 / 0.022,
        "reduction_noise_part_complete_vs_two_leader": 1 - 0.023 / 0.021,
        "grids": {"single": base, "two_leader": base, "complete": base},
        "_meta": {"setup": load_setups()["fig27"]},
    }
    v = fig27.check_two_leader({"fig27": f})
    assert v.verdict == "holds"  # the rule reads the total, as fixed before the runs
    assert v.measured.startswith("the part noise adds (E - E0): single -> two-leader "
                                 "0.022 -> 0.021 m, 4.5% lower; in total:")
    assert v.reading.startswith("The part that noise adds, which the thesis' mechanism")
    assert "97.6% of the total's fall is the noise-free turn distortion" in v.reading
    assert "holds on the total, but not for the thesis' reason" in v.reading
    c = fig27.check_complete({"fig27": f})
    assert c.reading.startswith("The part that noise adds is 9.5% higher with complete following.")


def test_fig31_worst_leads_with_the_part_noise_adds():
    """E - E0 from each sequence's grid: the grid mean minus its noise-free cell."""
    setup = load_setups()["fig31"]
    tot = {"A": 0.146, "B": 0.139, "C": 0.087, "D": 0.123}
    free = {"A": 0.124, "B": 0.107, "C": 0.053, "D": 0.049}
    depth = {"A": 3, "B": 5, "C": 2, "D": 2}
    seq = {k: {"depth": depth[k], "mean_leader_distance": 1.0, "average_formation_error": tot[k],
               "linear_fit_r2": 0.95, "grid": [[free[k], 0.0], [0.0, 0.0]]} for k in tot}
    s = {"fig31": {"sequences": seq, "worst": "A", "best": "C", "worst_over_best": 0.146 / 0.087,
                   "_meta": {"setup": setup}}}
    v = fig31.check_worst(s)
    assert v.measured.startswith(
        "the part noise adds (E - E0): A 0.022, B 0.032, C 0.034, D 0.074 m; in total: A (depth 3")
    assert v.reading.startswith("Counting only what noise adds (E - E0, the thesis' mechanism")
    assert "the worst is D, x3.36 the best (A)" in v.reading
    assert "the deepest (B) is x1.45 the best other sequence with only 1 m links (A)" in v.reading
    assert "In total, the worst is A, not the deepest (B)." in v.reading
    assert ("B is x0.95 the best of the others (A; thesis: about x1.7), in total not above it"
            in v.reading)
    assert v.verdict == "partly holds"  # the totals: x1.68 in the band, the wrong worst


def test_fig31_links_across_the_grid_come_from_the_graphs():
    """Ids row by row in 3 ranks x 2 files (0 1 / 2 3 / 4 5, 1 m apart): 3 <- 0 and 4 <- 1
    are diagonals, 5 <- 0 spans two ranks; every other link of fig 30 is 1 m."""
    s = {"fig31": {"_meta": {"setup": load_setups()["fig31"]}}}
    assert fig31.long_links(s) == {"A": [], "B": [], "C": [(3, 0)], "D": [(3, 0), (4, 1), (5, 0)]}


def test_claims_of_figures_not_run_are_not_checked():
    v = verdicts({})
    assert set(v) == set(CLAIMS)
    assert v["fig25-between"].verdict == "not checked"
    assert "fig23" in v["fig25-between"].measured and "fig25" in v["fig25-between"].measured


def test_docs_python_example_runs(capsys):
    """docs/reproduce.md's listing of the registry runs as written and names every figure."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "reproduce.md").read_text("utf-8")
    (block,) = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    exec(compile(block, "docs/reproduce.md", "exec"), {})  # noqa: S102 - our own documentation
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(FIGURES)
    assert "fig17-obstacles" in lines[FIGURES.index("fig29")]
