"""Issue 10: the headroom rule and the two regimes, the slot-lag diagnostic, fig 27's
quadrature part, the verdict rules on made-up numbers (each rule gives each of its
verdicts for some input) and ``robosquad reproduce sensitivity``."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from robosquad.cli import main as cli_main
from robosquad.experiments import reproduce, thesis
from robosquad.experiments import sensitivity as S
from robosquad.experiments.figure import load_setups
from robosquad.experiments.figures import REGISTRY, claims
from robosquad.experiments.figures.fig27 import quadrature_part
from robosquad.metrics import slot_lags


# --------------------------------------------------------------------------- the rule
def _all_scenarios(params):
    setups = load_setups()
    setups["parameters"] = params
    for fid, fig in REGISTRY.items():
        for g, sc in fig.plan(setups, True).scenarios.items():
            yield fid, g, sc


def test_required_speeds_by_hand():
    """The line of 3 on the "L" (left turn of radius 3 m at 0.4 m/s): the robot 1 m to the
    right drives a 4 m radius, 0.4 * 4/3 m/s, its outer wheel 0.15 m further out at the
    turn rate 0.4/3 rad/s. The column of fig 10 on its 2 m turn: the last robot, 2 m
    behind the leader, moves at 0.4 * sqrt(2^2 + 2^2) / 2 m/s."""
    sc = thesis.build_scenario("t", "line3", "L")
    got = thesis.required_speeds(sc)
    assert got["robot"] == pytest.approx(0.4 * 4 / 3, rel=1e-6)
    assert got["wheel"] == pytest.approx(0.4 * 4 / 3 + 0.4 / 3 * 0.15, rel=1e-6)
    col = thesis.build_scenario(
        "c", "column3", thesis.path_of("turn", before=8.0, angle=90.0, radius=2.0, after=12.0),
        {1: [0], 2: [1]})
    assert thesis.required_speeds(col)["robot"] == pytest.approx(0.4 * math.sqrt(8) / 2, rel=1e-6)
    # the default regime's cap is min(1 m/s wheels, 50 N * 0.1 s / 5 kg) = 1 m/s
    assert thesis.headroom_ratio(sc) == pytest.approx(got["wheel"] / 1.0)


def test_the_default_regime_is_the_first_candidate_that_satisfies_the_rule_everywhere():
    def ok(scale):
        return all(thesis.headroom_ratio(sc) <= thesis.HEADROOM
                   for _f, _g, sc in _all_scenarios(thesis.ParameterSet("c", scale)))

    verdict = {s: ok(s) for s in thesis.CANDIDATE_SCALES}
    first = next(s for s in thesis.CANDIDATE_SCALES if verdict[s])
    assert first == thesis.DEFAULT_SCALE == thesis.DEFAULT.scale
    assert not verdict[thesis.SATURATED.scale]  # the old set breaks the rule
    worst = max((thesis.headroom_ratio(sc), f, g) for f, g, sc in _all_scenarios(thesis.DEFAULT))
    assert worst[0] <= thesis.HEADROOM, worst


def test_regimes_keep_the_gain_and_k_c_and_move_only_the_caps():
    d, s = thesis.DEFAULT, thesis.SATURATED
    assert d.k_c == s.k_c == pytest.approx(2.0)
    for p in (d, s):
        c = p.base["controller"]
        assert c["max_force"] / c["controlled_radius"] == pytest.approx(25.0)
    assert (s.speed_cap, d.speed_cap) == pytest.approx((0.5, 1.0))
    assert s.base == thesis.SATURATED_BASE and d.base == thesis.BASE
    with pytest.raises(ValueError, match="unknown regime 'fast'"):
        thesis.regime("fast")


def test_saturated_regime_writes_the_old_set(tmp_path):
    reproduce(["fig10"], tmp_path, quick=True, workers=1, regime="saturated")
    s = json.loads((tmp_path / "fig10" / "summary.json").read_text())
    assert s["_meta"]["parameters"]["name"] == "saturated"
    assert s["_meta"]["parameters"]["speed_cap"] == pytest.approx(0.5)
    assert max(s["_meta"]["parameters"]["headroom"].values()) > thesis.HEADROOM
    assert set(s["slot_lag"]) == {"v0.2_without", "v0.2_with", "v0.4_without", "v0.4_with"}
    # without prediction robot 1 settles K_c v behind its slot and robot 2 K_c v behind
    # robot 1's, 2 K_c v behind its own: 1.5 K_c v (0.6 m at 0.2 m/s) on average once
    # settled, less while starting from rest; with prediction next to nothing
    lag = s["slot_lag"]["v0.2_without"]
    assert 0.3 < lag < 1.5 * 2.0 * 0.2 + 0.01
    assert abs(s["slot_lag"]["v0.2_with"]) < 0.05
    import yaml

    scs = yaml.safe_load((tmp_path / "fig10" / "scenarios.yaml").read_text())
    assert {sc["controller"]["max_force"] for sc in scs.values()} == {25.0}
    assert {sc["robot"]["max_wheel_speed"] for sc in scs.values()} == {0.5}


# --------------------------------------------------------------------------- diagnostics
def test_slot_lag_is_the_along_track_shortfall_behind_the_leader_referenced_slot():
    slots = np.array([[0.0, 0.0], [-1.0, 0.0], [-1.0, -1.0]])
    pose = np.zeros((2, 3, 3))
    th = math.pi / 2  # the leader heads +y
    pose[1, 0] = [5.0, 5.0, th]
    pose[1, 1] = [5.0, 5.0 - 1.3, th]  # 0.3 m behind its slot
    pose[1, 2] = [5.0 + 1.0 + 0.2, 5.0 - 1.0 + 0.1, th]  # 0.2 m off to the side, 0.1 m ahead
    lag = slot_lags(pose, slots, 0)
    assert lag[0] == pytest.approx([0.0, 0.3, -0.1])


def test_quadrature_part():
    assert quadrature_part(0.5, 0.3) == pytest.approx(0.4)  # 3-4-5
    assert quadrature_part(0.2, 0.3) == 0.0


# --------------------------------------------------------------------------- verdict rules
G3 = ("line3_L", "grid6_8", "pyramid10_1")


def _meta(fig, **extra):
    return {"_meta": {"setup": load_setups()[fig], **extra}}


def _surf(r2=0.95, slope=1.0, nf=0.1, top=0.3, curv=0.2, mean=0.2, vmax=0.1, breakdown=None):
    return {"linear_fit_r2": r2, "linear_fit": {"slope_distance": slope, "slope_angle": slope},
            "noise_free": nf, "at_max_noise": top, "diagonal_curvature": curv,
            "mean_over_grid": mean, "distance_variances": [0.0, vmax],
            "angle_variances": [0.0, vmax], "breakdown": breakdown,
            "leader_displacement_per_tick": 0.04}


def _fig(fig, per_group):
    return {**{g: per_group[k] for k, g in enumerate(G3)}, **_meta(fig)}


def s10(lag_wo, lag_w):
    return {"fig10": {"leader_speeds": [0.2, 0.4], "lag_without_prediction": lag_wo,
                      "lag_with_prediction": lag_w, "k_c": 2.0}}


def s17(before, peak, after):
    return {"fig29": {"disturbance": {"single": {"before": before, "inside_peak": peak,
                                                 "after": after}}}}


def s23(*r2):
    return {"fig23": _fig("fig23", [_surf(r2=x) for x in r2])}


def s24(ratios=(1, 1, 1), curv=(0.1, 0.1, 0.1), bd=(0.04, 0.04, 0.04)):
    f23 = _fig("fig23", [_surf(top=0.3) for _ in G3])
    f24 = _fig("fig24", [_surf(top=0.3 * r, curv=c, vmax=0.01,
                               breakdown=None if b is None else {
                                   "distance_variance": b * b, "angle_variance": 0.0,
                                   "position_error_sd": b})
                         for r, c, b in zip(ratios, curv, bd, strict=True)])
    f24["_meta"]["parameters"] = thesis.DEFAULT.describe()
    return {"fig23": f23, "fig24": f24}


def s25(f25_means, f24_means):
    return {"fig23": _fig("fig23", [_surf(mean=0.2) for _ in G3]),
            "fig24": _fig("fig24", [_surf(mean=m, vmax=0.01) for m in f24_means]),
            "fig25": _fig("fig25", [_surf(mean=m) for m in f25_means])}


def s27(single, two, complete):
    nf = {"single": 0.1, "two_leader": 0.08, "complete": 0.06}
    e = {"single": single, "two_leader": two, "complete": complete}
    f = {**e, "noise_free": nf,
         "reduction_two_leader_vs_single": 1 - two / single,
         "reduction_complete_vs_two_leader": 1 - complete / two,
         "reduction_noise_part_two_leader_vs_single": 1 - (two - 0.08) / (single - 0.1),
         "reduction_noise_part_complete_vs_two_leader": 1 - (complete - 0.06) / (two - 0.08),
         **_meta("fig27")}
    return {"fig27": f}


def s29(rough_single, rough_two):
    mk = lambda r: {"roughness": r, "average_formation_error": 0.1, "collisions": 0.0}  # noqa: E731
    return {"fig29": {"single": mk(rough_single), "two_leader": mk(rough_two)}}


def s31(e, r2=(0.95,) * 4):
    setup = load_setups()["fig31"]
    depth = {"A": 3, "B": 5, "C": 2, "D": 2}
    dist = {"A": 1.0, "B": 1.0, "C": 1.08, "D": 1.58}
    seq = {k: {"depth": depth[k], "mean_leader_distance": dist[k], "average_formation_error": v,
               "linear_fit_r2": r} for (k, v), r in zip(e.items(), r2, strict=True)}
    worst, best = max(e, key=e.get), min(e, key=e.get)
    return {"fig31": {"sequences": seq, "worst": worst, "best": best,
                      "worst_over_best": e[worst] / e[best], "_meta": {"setup": setup}}}


E31 = {"A": 0.3, "B": 0.5, "C": 0.35, "D": 0.4}  # B (deepest) worst, x1.67
CASES = [
    ("fig10-lag", s10([0.4, 0.8], [0, 0]), "holds"),
    ("fig10-lag", s10([0.4, 0.45], [0, 0]), "does not hold"),
    ("fig10-prediction", s10([0.4, 0.8], [1e-4, -1e-4]), "holds"),
    ("fig10-prediction", s10([0.4, 0.8], [0.1, 0.1]), "does not hold"),
    ("fig17-obstacles", s17(0.01, 0.5, 0.015), "holds"),
    ("fig17-obstacles", s17(0.01, 0.5, 0.4), "partly holds"),
    ("fig17-obstacles", s17(0.01, 0.015, 0.4), "does not hold"),
    ("fig23-linear", s23(0.95, 0.95, 0.95), "holds"),
    ("fig23-linear", s23(0.95, 0.5, 0.95), "partly holds"),
    ("fig23-linear", s23(0.5, 0.5, 0.5), "does not hold"),
    ("fig24-comparable", s24(ratios=(1, 2, 0.5)), "holds"),
    ("fig24-comparable", s24(ratios=(1, 7, 1)), "partly holds"),
    ("fig24-comparable", s24(ratios=(5, 7, 0.1)), "does not hold"),
    ("fig24-superlinear", s24(curv=(0.1, 0.2, 0.3)), "holds"),
    ("fig24-superlinear", s24(curv=(0.1, -0.2, 0.3)), "partly holds"),
    ("fig24-superlinear", s24(curv=(-0.1, -0.2, 0.0)), "does not hold"),
    ("fig24-collapse", s24(bd=(0.04, 0.1, 0.02)), "holds"),
    ("fig24-collapse", s24(bd=(0.04, None, 0.5)), "partly holds"),
    ("fig24-collapse", s24(bd=(0.001, None, 0.5)), "does not hold"),
    ("fig25-between", s25((0.21, 0.22, 0.23), (1.0, 1.0, 1.0)), "holds"),
    ("fig25-between", s25((0.19, 0.22, 0.23), (1.0, 1.0, 1.0)), "partly holds"),
    ("fig25-between", s25((0.19, 0.19, 0.19), (0.1, 0.1, 0.1)), "does not hold"),
    ("fig27-two-leader", s27(0.4, 0.3, 0.29), "holds"),
    ("fig27-two-leader", s27(0.4, 0.36, 0.35), "partly holds"),
    ("fig27-two-leader", s27(0.4, 0.39, 0.38), "does not hold"),
    ("fig27-complete", s27(0.4, 0.3, 0.29), "holds"),
    ("fig27-complete", s27(0.4, 0.3, 0.2), "partly holds"),
    ("fig27-complete", s27(0.4, 0.3, 0.4), "does not hold"),
    ("fig29-smooth", s29(4.0, 3.0), "holds"),
    ("fig29-smooth", s29(3.0, 4.0), "does not hold"),
    ("fig31-linear", s31(E31), "holds"),
    ("fig31-linear", s31(E31, (0.95, 0.5, 0.95, 0.95)), "partly holds"),
    ("fig31-linear", s31(E31, (0.5,) * 4), "does not hold"),
    ("fig31-worst", s31(E31), "holds"),
    ("fig31-worst", s31({"A": 0.3, "B": 0.35, "C": 0.31, "D": 0.32}), "partly holds"),
    ("fig31-worst", s31({"A": 0.3, "B": 0.35, "C": 0.31, "D": 2.0}), "does not hold"),
    ("fig31-shallow", s31(E31), "holds"),
    ("fig31-shallow", s31({"A": 0.3, "B": 0.5, "C": 0.35, "D": 0.2}), "does not hold"),
]
CHECKS = {c.id: c.check for _fig, c in claims()}
BINARY = {"fig10-lag", "fig10-prediction", "fig29-smooth", "fig31-shallow"}


@pytest.mark.parametrize(("cid", "summaries", "expected"), CASES,
                         ids=[f"{c}-{e}" for c, _s, e in CASES])
def test_each_rule_on_made_up_numbers(cid, summaries, expected):
    v = CHECKS[cid](summaries)
    assert v.verdict == expected, v
    assert v.measured and v.rule


def test_every_rule_is_shown_giving_each_of_its_verdicts():
    shown: dict[str, set[str]] = {}
    for cid, _s, e in CASES:
        shown.setdefault(cid, set()).add(e)
    assert set(shown) == set(CHECKS)
    for cid, vs in shown.items():
        want = {"holds", "does not hold"} | (set() if cid in BINARY else {"partly holds"})
        assert vs == want, cid


def test_fig27_reports_the_quadrature_part_beside_e_minus_e0():
    s = s27(0.4, 0.3, 0.29)
    f = s["fig27"]
    q = {g: quadrature_part(f[g], f["noise_free"][g]) for g in ("single", "two_leader")}
    f["reduction_quadrature_two_leader_vs_single"] = 1 - q["two_leader"] / q["single"]
    f["reduction_quadrature_complete_vs_two_leader"] = 0.0
    v = CHECKS["fig27-two-leader"](s)
    want = f"{100 * (1 - q['two_leader'] / q['single']):.1f}% lower"
    assert f"of the quadrature part sqrt(E^2 - E0^2), {want}" in v.measured


# --------------------------------------------------------------------------- the design
def test_every_setting_changes_exactly_one_choice_of_the_default():
    ref = S.SETTINGS[0]
    assert ref.factor == "default" and ref.params.scale == thesis.DEFAULT_SCALE
    assert not ref.params.overrides
    seen = {}
    for st in S.SETTINGS[1:]:
        changed = (st.params.scale != ref.params.scale) + len(st.params.overrides)
        assert changed == 1, st.name
        seen.setdefault(st.factor, set()).add(st.level)
    # levels per factor, the default's included: 3, 3, 3, 2, 2
    assert {f: len(v) + 1 for f, v in seen.items()} == {
        "headroom": 3, "turn_length": 3, "blind": 3, "window": 2, "range": 2}
    blind = {st.params.overrides.get("controller.blind") for st in S.SETTINGS
             if st.factor in ("blind", "default")}
    assert blind == {None, "hold-world", "dead-reckon"}  # None = the default, hold
    sat = next(st for st in S.SETTINGS if st.name == "headroom_x1")
    assert sat.params.base == thesis.SATURATED.base


def _cells(verdicts, keys=None):
    names = [st.name for st in S.SETTINGS]
    keys = keys or [0.1] * len(names)
    return {n: {"verdict": v, "key": k} for n, v, k in zip(names, verdicts, keys, strict=True)}


def test_robustness_lines_come_from_the_verdicts():
    n = len(S.SETTINGS)
    same = _cells(["holds"] * n, [0.1 * k for k in range(n)])
    assert S.robustness("x", same) == (
        f"robust: holds in all {n} settings that test it (key number 0.000 to 0.800)")
    mixed = ["holds"] * n
    mixed[[st.name for st in S.SETTINGS].index("blind_dead-reckon")] = "does not hold"
    mixed[[st.name for st in S.SETTINGS].index("range_1.5")] = "not checked"
    line = S.robustness("x", _cells(mixed))
    assert line.startswith("holds by default; decided by blind (dead-reckon: does not hold)")
    assert "not moved by headroom, turn_length, window" in line


def test_sensitivity_writes_its_table_and_json(tmp_path):
    """Two settings of the design on fig 10 alone (noise-free, four short runs each)."""
    sets = tuple(replace(st, figures=("fig10",)) for st in S.SETTINGS[:2])
    res = S.run_sensitivity(tmp_path, quick=True, workers=1, settings=sets)
    text = (tmp_path / "report.md").read_text()
    assert "| claim | default | headroom_x1 |" in text
    assert "| fig10-lag | holds (1.00) | holds (1.00) |" in text  # K_c v at both speeds
    assert "| fig23-linear | - | - |" in text
    got = json.loads((tmp_path / "sensitivity.json").read_text())
    assert got["claims"]["fig10-lag"]["default"]["verdict"] == "holds"
    assert res["readings"]["fig23-linear"] == "not checked in any setting"
    assert (tmp_path / "default" / "report.md").exists()


def test_cli_regime_and_sensitivity_errors(tmp_path, capsys):
    assert cli_main(["reproduce", "fig10", "--out", str(tmp_path), "--regime", "fast"]) == 2
    assert "--regime: unknown regime 'fast'" in capsys.readouterr().err
    assert cli_main(["reproduce", "sensitivity", "--out", str(tmp_path),
                     "--regime", "saturated"]) == 2
    assert not any(tmp_path.iterdir())


# --------------------------------------------------------------------------- merged runs
TINY = {"levels": 2, "seeds": 1}


def _tiny_design():
    """Three settings on fig 10 (noise-free) and fig 27 (noisy, 2 x 2 cells): the
    default, the saturated regime, and the default again under another name, whose
    runs are all the default's and must be simulated once."""
    figs = ("fig10", "fig27")
    d, sat = S.SETTINGS[0], S.SETTINGS[1]
    again = S.Setting("default_again", "turn_length", "0.15 m", thesis.ParameterSet(
        "default_again", thesis.DEFAULT_SCALE), figs)
    return (replace(d, figures=figs), replace(sat, figures=figs), again)


def test_merged_settings_give_each_setting_its_own_runs_bit_for_bit(tmp_path, monkeypatch):
    """All settings' runs in one sweep (two workers, batches cut for the whole study)
    give every setting the same summaries, byte for byte, as reproducing it alone
    (one worker, its own batches); a setting asking for runs another asks for alike
    adds nothing to simulate."""
    monkeypatch.setitem(S.SIZES, "quick", TINY)
    sets = _tiny_design()
    merged = S.run_sensitivity(tmp_path / "m", quick=True, workers=2, settings=sets)
    alone = {}
    for st in sets:
        alone[st.name] = reproduce(list(st.figures), tmp_path / "a" / st.name, quick=True,
                                   workers=1, regime=st.params, sizes=TINY)
    per_setting = alone["default"]["simulated"]
    assert merged["simulated"] == 2 * per_setting  # default_again shares every run
    assert merged["runs"] == sum(a["runs"] for a in alone.values())
    for st in sets:
        for fig in st.figures:
            for name in ("summary.json", "scenarios.yaml"):
                got = (tmp_path / "m" / st.name / fig / name).read_bytes()
                want = (tmp_path / "a" / st.name / fig / name).read_bytes()
                assert got == want, (st.name, fig, name)
    # same verdicts and key numbers in the two settings that ran the same scenarios,
    # and the saturated regime really ran something else (fig 27 lags on the 8)
    c = merged["claims"]["fig27-two-leader"]
    assert c["default"] == c["default_again"]
    assert c["headroom_x1"]["key"] != c["default"]["key"]


def test_sensitivity_rows_follow_the_design_order(tmp_path, monkeypatch):
    monkeypatch.setitem(S.SIZES, "quick", TINY)
    sets = tuple(replace(st, figures=("fig10",)) for st in reversed(S.SETTINGS[:3]))
    res = S.run_sensitivity(tmp_path, quick=True, workers=1, settings=sets)
    assert [st["name"] for st in res["settings"]] == [st.name for st in sets]
    assert list(res["claims"]["fig10-lag"]) == [st.name for st in sets]
    head = next(ln for ln in (tmp_path / "report.md").read_text().splitlines()
                if ln.startswith("| claim |"))
    assert head == "| claim | " + " | ".join(st.name for st in sets) + " |"
    with pytest.raises(ValueError, match="names must be unique"):
        S.run_sensitivity(tmp_path / "x", quick=True, workers=1, settings=sets[:1] * 2)


# --------------------------------------------------------------------------- report.md
def test_reproduce_report_includes_a_sensitivity_study_beside_it(tmp_path, monkeypatch):
    """`reproduce all`'s report.md shows the table and each claim's robustness line
    when OUT/sensitivity holds a study, or when one is named."""
    monkeypatch.setitem(S.SIZES, "quick", TINY)
    sets = tuple(replace(st, figures=("fig10",)) for st in S.SETTINGS[:2])
    res = S.run_sensitivity(tmp_path / "sensitivity", quick=True, workers=1, settings=sets)
    reproduce(["fig10"], tmp_path, quick=True, workers=1, report=True)
    text = (tmp_path / "report.md").read_text()
    assert "## Sensitivity to the unreported choices" in text
    assert "From `sensitivity/sensitivity.json`" in text
    assert "| fig10-lag | holds (1.00) | holds (1.00) |" in text
    assert f"- Sensitivity: {res['readings']['fig10-lag']}." in text
    # named explicitly, from anywhere
    other = tmp_path / "elsewhere"
    reproduce(["fig10"], other, quick=True, workers=1, report=True,
              sensitivity=tmp_path / "sensitivity")
    assert "| fig10-lag | holds (1.00) | holds (1.00) |" in (other / "report.md").read_text()
    # none found: no section
    bare = tmp_path / "bare"
    reproduce(["fig10"], bare, quick=True, workers=1, report=True)
    assert "Sensitivity" not in (bare / "report.md").read_text()


def test_a_bad_sensitivity_file_is_refused_before_any_run(tmp_path):
    bad = tmp_path / "sensitivity"
    bad.mkdir()
    (bad / "sensitivity.json").write_text('{"settings": [], "claims": [], "readings": {}}')
    with pytest.raises(ValueError, match=r"sensitivity\.json: field 'claims': expected a dict"):
        reproduce(["fig10"], tmp_path, quick=True, workers=1, report=True)
    assert not (tmp_path / "fig10").exists()
    with pytest.raises(ValueError, match="no sensitivity study there"):
        reproduce(["fig10"], tmp_path / "o", quick=True, workers=1, report=True,
                  sensitivity=tmp_path / "missing")


def test_cli_sensitivity_option_errors(tmp_path, capsys):
    """A bad or missing study is a user error (exit 2, the file named), found before
    any run; --sensitivity belongs to `reproduce all` only."""
    bad = tmp_path / "s"
    bad.mkdir()
    (bad / "sensitivity.json").write_text("{not json")
    out = tmp_path / "o"
    assert cli_main(["reproduce", "all", "--quick", "--out", str(out),
                     "--sensitivity", str(bad)]) == 2
    msg = capsys.readouterr().err
    assert "sensitivity.json: not readable as JSON" in msg and "Traceback" not in msg
    assert not out.exists() or not any(out.iterdir())
    assert cli_main(["reproduce", "fig10", "--out", str(out), "--sensitivity", str(bad)]) == 2
    assert "--sensitivity: only for `reproduce all`" in capsys.readouterr().err


# --------------------------------------------------------------------------- the regime sweep
def test_regime_scales_run_from_x1_to_x3_in_quarters_keeping_the_gain():
    from robosquad.experiments import regime as R

    sts = R.settings()
    assert [st.params.scale for st in sts] == [1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0]
    assert [st.name for st in sts][:3] == ["x1", "x1.25", "x1.5"]
    for st in sts:
        c = st.params.base["controller"]
        assert c["max_force"] / c["controlled_radius"] == pytest.approx(25.0)
        assert st.params.k_c == pytest.approx(2.0)
        assert st.params.speed_cap == pytest.approx(0.5 * st.params.scale)
    with pytest.raises(ValueError, match="not a positive number"):
        R.settings((1.0, -2.0))


def test_the_rule_picks_x2_for_any_share_from_half_to_all_of_the_x1_need():
    """Fig 10's last robot needs 0.4 sqrt(2^2 + 2^2) / 2 + 0.2 x 0.15 = 0.5957 m/s, 119%
    of the 0.5 m/s cap at x1: x2 is chosen for every share in [59.6%, 119.1%)."""
    from robosquad.experiments import regime as R

    need = (0.4 * math.hypot(2, 2) / 2 + 0.4 / 2 * 0.15) / 0.5
    assert R.rule_choice(need, 0.75) == 2.0
    assert R.rule_choice(need, 0.60) == 2.0
    assert R.rule_choice(need, 1.19) == 2.0
    assert R.rule_choice(need, 0.59) == 3.0
    assert R.rule_choice(need, 1.20) == 1.0
    assert R.rule_choice(need, 0.30) is None


def test_regime_flips_name_the_scales_between_which_a_verdict_changes():
    from robosquad.experiments import regime as R

    sts = R.settings((1.0, 1.5, 2.0, 2.5))
    verdicts = ["does not hold", "partly holds", "partly holds", "holds"]
    cells = {st.name: {"verdict": v, "key": None} for st, v in zip(sts, verdicts, strict=True)}
    assert R.flips("c", cells, sts) == ("does not hold at x1 -> partly holds at x1.5; "
                                        "partly holds at x2 -> holds at x2.5")
    same = {st.name: {"verdict": "holds", "key": 1.0} for st in sts}
    assert R.flips("c", same, sts) == "holds at every scale (x1 to x2.5)"


def test_regime_sweep_writes_its_table_plot_and_json(tmp_path, monkeypatch):
    """Two scales on fig 10 alone (four short noise-free runs each): the headroom row
    is the fig 10 need over each cap, by hand 119% and 60%."""
    from robosquad.experiments import regime as R

    monkeypatch.setitem(S.SIZES, "quick", TINY)
    res = R.run_regime(tmp_path, quick=True, workers=1, scales=(1.0, 2.0), figures=("fig10",))
    text = (tmp_path / "report.md").read_text()
    assert "| headroom (most demanding) | 119% | 60% |" in text
    assert "| fig10-lag | holds (1.000) | holds (1.000) |" in text
    assert "x1.59 at 75%, x1.32 at 90%" in text
    assert "- **fig10-lag** (" in text and "holds at every scale (x1 to x2)" in text
    got = json.loads((tmp_path / "regime.json").read_text())
    assert got["claims"]["fig10-prediction"]["x2"]["verdict"] == "holds"
    assert got["headroom_at_x1"][1].startswith("fig10 v0.4")
    assert res["implied_scale"]["0.75"] == pytest.approx(got["headroom_at_x1"][0] / 0.75)
    assert (tmp_path / "regime.png").stat().st_size > 1000
    assert (tmp_path / "x1" / "report.md").exists() and (tmp_path / "x2" / "fig10").is_dir()


def test_cli_regime_refuses_a_regime(tmp_path, capsys):
    assert cli_main(["reproduce", "regime", "--out", str(tmp_path), "--regime", "saturated"]) == 2
    assert "the regime study varies the regime itself" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


# --------------------------------------------------------------------------- the frame rule
def test_frame_rule_study_recomputes_e_ave_under_the_three_rules():
    """On fig 10 (the column's runs end with the leader's path, no stop): the window
    equals no stop rule on every run, and the rows carry all three numbers."""
    fr = S.frame_rule_sensitivity(1, ("fig10",))
    assert [r["group"] for r in fr["rows"]] == ["v0.2_without", "v0.2_with", "v0.4_without",
                                                 "v0.4_with"]  # 2 speeds x prediction off, on
    for r in fr["rows"]:
        assert set(r["e_ave"]) == set(S.FRAME_RULES)
        assert r["e_ave"]["window"] == r["e_ave"]["off"]
        assert r["window_vs_off"] == 0.0
    lines = S.frame_rule_lines(fr)
    assert lines[0] == "## E_ave under the frame rule"
    assert sum(ln.startswith("| fig10 |") for ln in lines) == len(fr["rows"])
