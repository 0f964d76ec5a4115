"""``robosquad design``: candidate graphs obey the follow-graph rules and the sensing
geometry, the model's simple cases match hand calculation, the command writes a
scenario that ``robosquad run`` accepts, and bad input exits 2 naming the field."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from robosquad.cli import main
from robosquad.design import (
    COEFFICIENTS,
    Options,
    check_graph,
    from_template,
    predicted_error,
    resolve,
    run_design,
    thesis_sequences,
    usable_leaders,
)
from robosquad.design.candidates import enumerate_graphs, sample_graphs
from robosquad.scenario import load_scenario, topological_order

NOISE = {"sensing.robot.distance_variance": 0.01, "sensing.robot.angle_variance": 0.01}
QUICK = {"top": 3, "random": 2, "seeds": 2, "steps": 80}


def _blocked(p, a, b, radius):
    """Own geometry: does the disc at p cut the segment a-b (closest point strictly inside)?"""
    p, a, b = (np.asarray(v, float) for v in (p, a, b))
    t = min(max(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0), 1.0)
    return math.dist(p, a + t * (b - a)) < radius


def _assert_usable(form, graph):
    leaders = {i: list(ls) for i, ls in enumerate(graph)}
    topological_order(leaders)  # raises on a cycle
    assert graph[form.leader] == ()
    for i, ls in enumerate(graph):
        if i != form.leader:
            assert ls, f"robot {i} has no leader"
        for j in ls:
            assert math.dist(form.slots[i], form.slots[j]) <= form.sensor_range + 1e-9
            for k in range(form.n):
                if k not in (i, j):
                    assert not _blocked(form.slots[k], form.slots[i], form.slots[j],
                                        form.diameter / 2)


def test_design_on_a_small_formation_returns_a_usable_acyclic_graph():
    form = from_template({"template": "grid", "rows": 3, "cols": 2, "spacing": 1.0},
                         sensor_range=2.0)
    res = run_design(form, Options(**QUICK))
    _assert_usable(form, res["best"].graph)
    for c in res["candidates"]:
        _assert_usable(form, c.graph)
    # 4 behind 2 behind 0 in one file: 2's disc sits on the line of sight from 4 to 0,
    # and the 2.24 m diagonal from 5 to 0 is beyond the 2 m range
    assert all(0 not in c.graph[4] and 0 not in c.graph[5] for c in res["candidates"])
    assert sum(c.picked in ("top", "random") for c in res["validated"]) == 5
    assert res["correlation"]["n"] == 5
    # fig 30's D uses the 2.24 m diagonal 5 -> 0: out of range here, so it is set aside
    assert "fig30 D" in res["rejected"] and "fig30 A" not in res["rejected"]


def test_occlusion_and_range_decide_the_usable_leaders():
    column = from_template({"template": "column", "count": 3})  # 0 ahead of 1 ahead of 2
    assert usable_leaders(column) == {1: [0, 2], 2: [1]}
    short = from_template({"template": "front", "count": 5}, sensor_range=1.5)
    for i, ls in usable_leaders(short).items():
        assert all(abs(short.slots[i][1] - short.slots[j][1]) <= 1.5 for j in ls)


def test_exhaustive_single_following_counts_the_spanning_trees():
    # 2 x 2 grid: every pair sees each other, so the single-following graphs rooted at the
    # leader are the spanning arborescences of the complete digraph: n^(n-2) = 16 (Cayley)
    form = from_template({"template": "grid", "rows": 2, "cols": 2})
    trees = list(enumerate_graphs(form, 1))
    assert len(trees) == 16 == len(set(trees))
    assert all(not check_graph(form, g) for g in trees)


def test_sampling_is_deterministic_and_valid():
    form = resolve("pyramid10")
    a = sample_graphs(form, 2, 200, np.random.default_rng(7))
    b = sample_graphs(form, 2, 200, np.random.default_rng(7))
    assert a == b and len(a) == 200
    assert all(not check_graph(form, g) for g in a)


def test_prediction_of_one_link_matches_hand_calculation():
    # two robots 1.5 m apart: the follower's aim error has variance var_d along the link
    # and L^2 var_a across it; measured from the centroid each robot carries half of it
    form = from_template({"template": "column", "count": 2, "spacing": 1.5})
    var_d, var_a = 0.01, 0.04
    e = predicted_error(form, ((), (0,)), {"sensing.robot.distance_variance": var_d,
                                           "sensing.robot.angle_variance": var_a})
    want = COEFFICIENTS.kappa * math.sqrt(var_d + 1.5**2 * var_a) / 2
    assert e == pytest.approx(want, rel=1e-12)


def test_two_leaders_average_their_noise():
    # front of 3 seen from a robot behind: following both front robots averages two
    # independent measurements, so the aim error must be below following either alone
    form = from_template({"template": "grid", "rows": 2, "cols": 2})
    one = predicted_error(form, ((), (0,), (0,), (1,)), NOISE)
    two = predicted_error(form, ((), (0,), (0,), (0, 1)), NOISE)
    assert two < one


def test_thesis_sequences_are_usable_on_the_grid_of_6():
    form = resolve("B")
    seqs = thesis_sequences(form)
    assert sorted(seqs) == ["fig30 A", "fig30 B", "fig30 C", "fig30 D"]
    for g in seqs.values():
        assert not check_graph(form, g)
        assert all(len(ls) <= 1 for ls in g)  # single following
    assert thesis_sequences(resolve("pyramid10")) == {}


def test_cli_writes_a_scenario_that_run_accepts(tmp_path, capsys):
    out = tmp_path / "d"
    rc = main(["design", "grid", "--param", "rows=2", "--param", "cols=2", "--out", str(out),
               "--top", "3", "--random", "2", "--seeds", "2", "--steps", "60", "--no-plot"])
    assert rc == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "Spearman" in text
    summary = json.loads((out / "design.json").read_text())
    assert summary["search"]["method"] == "exhaustive"
    assert len(summary["validated"]) == 5
    sc = load_scenario(out / "best.yaml")
    leaders = {str(r.id): [f.robot for f in r.follow] for r in sc.robots if r.follow}
    assert leaders == summary["best"]["leaders"]
    assert main(["run", str(out / "best.yaml"), "--out", str(tmp_path / "r"), "--steps", "20",
                 "--no-snapshot", "-q"]) == 0


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["nosuchshape"], "FORMATION"),
        (["grid", "--param", "rows=-1", "--param", "cols=2"], "formation.rows"),
        (["grid6", "--max-leaders", "0"], "--max-leaders"),
        (["grid6", "--range", "0.5"], "sensing.robot.range"),
        (["grid6", "--path", "Z"], "--path"),
        (["grid6", "--distance-variance", "0", "--angle-variance", "0"], "--distance-variance"),
        (["grid6", "--param", "oops"], "--param"),
        (["grid6", "--model", "best"], "--model"),
        (["grid6", "--screen", "0"], "--screen"),
    ],
)
def test_bad_input_exits_2_naming_the_field(args, field, tmp_path, capsys):
    rc = main(["design", *args, "--out", str(tmp_path / "x"), "--seeds", "1", "--top", "1",
               "--random", "0", "--steps", "5", "--no-plot"])
    err = capsys.readouterr().err
    assert rc == 2
    assert field in err and "Traceback" not in err


# --------------------------------------------------------------------------- turns and the top half
def test_turn_offsets_of_a_chain_by_hand():
    """A column of 3 in a chain (1 <- 0, 2 <- 1, 1 m apart), copy gain 1: a unit turn
    rate moves each slot 1 m x 1 rad/s across its link, so the chain's offsets are 0, 1
    and 2 m across the column; about their centroid 1, 0 and 1."""
    from dataclasses import replace

    from robosquad.design.predict import turn_offsets

    form = from_template({"template": "column", "count": 3, "spacing": 1.0})
    got = turn_offsets(form, ((), (0,), (1,)), replace(COEFFICIENTS, rho=1.0, rho_behind=1.0))
    np.testing.assert_allclose(got, [1.0, 0.0, 1.0], atol=1e-12)


def test_the_turn_term_is_zero_on_a_straight_path_and_adds_in_quadrature_on_a_turn():
    from dataclasses import replace

    from robosquad.design.predict import path_turn_rate, slot_variances, turn_offsets
    from robosquad.design.validate import leader_path

    form = from_template({"template": "grid", "rows": 3, "cols": 2, "spacing": 1.0})
    g = thesis_sequences(form)["fig30 A"]
    straight = leader_path(form, "1")
    assert path_turn_rate(straight) == 0.0
    c = replace(COEFFICIENTS, turn=2.0)
    assert predicted_error(form, g, NOISE, c, 0.0) == predicted_error(form, g, NOISE)
    # the "8": two circles of radius 5 m at 0.4 m/s (0.08 rad/s, 78.5 s each) between
    # 1 m lead-in and lead-out (2.5 s each)
    circle = 2 * math.pi * 5 / 0.4
    want = 0.08 * math.sqrt(2 * circle / (2 * circle + 5.0))
    w = path_turn_rate(leader_path(form, "8"))
    assert w == pytest.approx(want, rel=1e-6)
    v = slot_variances(form, g, NOISE, c).sum(axis=1)
    t = 2.0 * w * turn_offsets(form, g, c)
    assert predicted_error(form, g, NOISE, c, w) == pytest.approx(
        np.mean(np.sqrt(c.kappa**2 * v + t**2)), rel=1e-12)


def test_spearman_over_the_better_half():
    from types import SimpleNamespace

    from robosquad.design.core import spearman

    # simulated 1..6; predicted ranks the better half (1, 2, 3) backwards, the rest right
    pred = [3.0, 2.0, 1.0, 4.0, 5.0, 6.0]
    cands = [SimpleNamespace(predicted=p, simulated={"mean": float(k + 1)}, graph=(k,),
                             picked="top") for k, p in enumerate(pred)]
    half = spearman(cands, top_half=True)
    assert half["n"] == 3 and half["rho"] == pytest.approx(-1.0)
    assert spearman(cands)["rho"] == pytest.approx(1 - 6 * (4 + 0 + 4) / (6 * 35))


# --------------------------------------------------------------------------- the ranking model
def test_rank_features_of_a_small_graph_by_hand():
    """A column of 3 (1 m apart) with robot 2 following robots 0 and 1 and robot 1
    following 0: chains 0, 1 and mean(0 + 2, 1 + 1) = 2 m, so chain_L = 1 m; links
    1, 2 and 1 m long (L2_sum 6); a column has no lateral offsets."""
    from robosquad.design.predict import rank_features

    form = from_template({"template": "column", "count": 3, "spacing": 1.0})
    f = rank_features(form, ((), (0,), (0, 1)), NOISE)
    assert f["chain_L"] == pytest.approx(1.0)
    assert f["L2_sum"] == pytest.approx(6.0)
    assert f["lat_max"] == 0.0 and f["chain_lat"] == 0.0
    assert f["nlead"] == pytest.approx(1.5)
    assert f["logpred"] == pytest.approx(math.log(predicted_error(form, ((), (0,), (0, 1)),
                                                                  NOISE)))


def test_rank_features_count_lateral_lever_arms_down_a_chain():
    """A V of 3 (arms at 45 degrees, 1 m), both followers on the leader: each link is
    0.707 m across the direction of motion, so chain_lat is (0 + 2 x 0.707) / 3."""
    from robosquad.design.predict import rank_features

    form = from_template({"template": "v", "count": 3, "spacing": 1.0})
    f = rank_features(form, ((), (0,), (0,)), NOISE)
    s = math.sqrt(0.5)
    assert f["lat_max"] == pytest.approx(s)
    assert f["chain_lat"] == pytest.approx(2 * s / 3)
    assert f["chain_L"] == pytest.approx(2 / 3)


def test_ranked_error_uses_the_turning_weights_on_a_turning_path():
    from dataclasses import replace

    from robosquad.design.predict import RANK_MODEL, rank_features, ranked_error

    form = from_template({"template": "grid", "rows": 3, "cols": 2, "spacing": 1.0})
    g = thesis_sequences(form)["fig30 A"]
    f = rank_features(form, g, NOISE)
    for rate, w, off in [(0.0, RANK_MODEL.straight, RANK_MODEL.straight_offset),
                         (0.07, RANK_MODEL.turning, RANK_MODEL.turning_offset)]:
        want = math.exp(off + sum(v * f[k] for k, v in w.items()))
        assert ranked_error(form, g, NOISE, rate) == pytest.approx(want, rel=1e-12)
    # a model whose only weight is on the noise model ranks as the noise model does
    plain = replace(RANK_MODEL, straight={"logpred": 1.0}, straight_offset=0.0)
    assert ranked_error(form, g, NOISE, 0.0, plain) == pytest.approx(
        predicted_error(form, g, NOISE), rel=1e-12)


def test_the_design_ranks_by_the_ranking_model_when_asked():
    from robosquad.design.predict import RANK_MODEL, ranked_error

    form = from_template({"template": "grid", "rows": 3, "cols": 2, "spacing": 1.0},
                         sensor_range=2.0)
    res = run_design(form, Options(**QUICK, rank_model=RANK_MODEL))
    want = [ranked_error(form, c.graph, NOISE, 0.0) for c in res["candidates"]]
    assert [c.predicted for c in res["candidates"]] == pytest.approx(want, rel=1e-12)
    assert want == sorted(want)


# --------------------------------------------------------------------------- the lag term
def test_lag_offsets_of_a_column_by_hand():
    """A column of 3 (1.5 m apart) in a chain: each follower's link lies along the
    direction of motion, so its fresh aim noise is var_d along and L^2 var_a across and
    its own lag is -(lag_along var_d + lag_across L^2 var_a); a static offset passes
    down whole, so robot 2 lags twice as far as robot 1: offsets 0, -a, -2a, about their
    centroid a, 0, -a. Two leaders' averaged noise (the 2 x 2 grid's rear robot on both
    front ones, links of equal length) has half the variance, so half the own lag."""
    from dataclasses import replace

    from robosquad.design.predict import LAG_COEFFICIENTS, lag_offsets

    c = replace(LAG_COEFFICIENTS, lag_along=2.0, lag_across=1.0)
    var_d, var_a = 0.01, 0.04
    noise = {"sensing.robot.distance_variance": var_d, "sensing.robot.angle_variance": var_a}
    form = from_template({"template": "column", "count": 3, "spacing": 1.5})
    a = 2.0 * var_d + 1.0 * 1.5**2 * var_a
    np.testing.assert_allclose(lag_offsets(form, ((), (0,), (1,)), noise, c), [a, 0.0, -a],
                               atol=1e-12)
    grid = from_template({"template": "grid", "rows": 2, "cols": 2, "spacing": 1.0})
    one = lag_offsets(grid, ((), (0,), (0,), (0,)), noise, c)
    both = lag_offsets(grid, ((), (0,), (0,), (0, 1)), noise, c)
    # robot 3 is the diagonal one: with one leader (0, 1.41 m) vs two (0 and 1)
    assert one[3] < both[3]
    # without the coefficients the prediction is the noise model's, bit for bit
    g = ((), (0,), (1,))
    assert predicted_error(form, g, noise, replace(c, lag_along=0.0, lag_across=0.0)) == \
        predicted_error(form, g, noise, replace(COEFFICIENTS, kappa=c.kappa))


def test_noise_makes_a_simulated_follower_lag_as_the_term_says():
    """The premise of the lag term, checked on the engine: a follower behind its leader
    on the straight path keeps its slot on average without sensing noise and falls
    behind it with noise; the fitted term predicts a lag of the same sign and, within
    a factor of two, the same size."""
    from robosquad.design.predict import LAG_COEFFICIENTS, fresh_noise
    from robosquad.design.validate import along_track_bias, leader_path

    form = from_template({"template": "column", "count": 2, "spacing": 1.0})
    g = ((), (0,))
    path = leader_path(form, "1")
    quiet = {"sensing.robot.distance_variance": 0.0, "sensing.robot.angle_variance": 0.0}
    clean = along_track_bias(form, g, path=path, noise=quiet, seeds=[1], settle_steps=100)
    noisy = along_track_bias(form, g, path=path, noise=NOISE, seeds=[1, 2, 3],
                             settle_steps=100)
    assert abs(clean[1]) < 2e-3
    D = fresh_noise(form, g, NOISE)[1]
    want = -(LAG_COEFFICIENTS.lag_along * D[0] + LAG_COEFFICIENTS.lag_across * D[1])
    assert noisy[1] < 0 and want < 0
    assert 0.5 < noisy[1] / want < 2.0


def test_lag_regression_recovers_planted_coefficients():
    """Offsets made with known coefficients on sampled graphs give those coefficients back."""
    from dataclasses import replace

    from robosquad.design.predict import LAG_COEFFICIENTS, fresh_noise
    from robosquad.design.validate import lag_regression

    form = from_template({"template": "grid", "rows": 3, "cols": 3, "spacing": 1.0})
    c = replace(LAG_COEFFICIENTS, lag_along=3.0, lag_across=0.5)
    rows = []
    for g in sample_graphs(form, 2, 12, np.random.default_rng(3)):
        D = fresh_noise(form, g, NOISE, c)
        own = -(c.lag_along * D[:, 0] + c.lag_across * D[:, 1])
        A = np.zeros((form.n, form.n))
        for i, ls in enumerate(g):
            for j in ls:
                A[i, j] = 1.0 / len(ls)
        rows.append((form, g, np.linalg.solve(np.eye(form.n) - A, own)))
    assert lag_regression(rows, NOISE) == pytest.approx((3.0, 0.5), rel=1e-9)


def test_seed_reliability_and_spearman_brown():
    from robosquad.design.validate import seed_reliability, spearman_brown

    rng = np.random.default_rng(5)
    true = np.arange(20.0)
    sharp = seed_reliability(true[:, None] + 0.01 * rng.standard_normal((20, 16)), (4,), 20)
    assert sharp[4]["reliability"] == pytest.approx(1.0)
    assert sharp[4]["ceiling_top_half"] == pytest.approx(1.0)
    blind = seed_reliability(rng.standard_normal((20, 64)), (8,), 50)
    assert abs(blind[8]["reliability"]) < 0.2
    assert spearman_brown(0.5, 2) == pytest.approx(2 / 3)
    assert spearman_brown(0.6, 1) == pytest.approx(0.6)


def test_the_design_ranks_by_the_lag_model_when_asked():
    from robosquad.design import LAG_COEFFICIENTS

    form = from_template({"template": "grid", "rows": 3, "cols": 2, "spacing": 1.0},
                         sensor_range=2.0)
    res = run_design(form, Options(**QUICK, coefficients=LAG_COEFFICIENTS, model="noise"))
    want = [predicted_error(form, c.graph, NOISE, LAG_COEFFICIENTS) for c in res["candidates"]]
    assert [c.predicted for c in res["candidates"]] == pytest.approx(want, rel=1e-12)
    assert want == sorted(want)
    assert want != [predicted_error(form, c.graph, NOISE) for c in res["candidates"]]


# --------------------------------------------------------------------------- the closed-loop model
def _loop(form, path="1"):
    from robosquad.design.loop import loop_params
    from robosquad.design.validate import leader_path

    return loop_params(form, leader_path(form, path))


def test_loop_params_read_the_law_and_the_path():
    p = _loop(from_template({"template": "column", "count": 2, "spacing": 1.0}))
    # F_max 25 N, dt 0.1 s, m 5 kg, r 1 m: 0.5 m/s per m; K_c v0 = 2 s x 0.4 m/s
    assert p.gain == pytest.approx(0.5) and p.shift == pytest.approx(0.8)
    assert p.turn_length == pytest.approx(0.15) and p.max_wheel == pytest.approx(0.5)


def test_loop_variance_of_a_follower_of_the_group_leader_by_hand():
    """A follower straight behind the group leader (exact, no heading change): its error
    along the path is the AR(1) process e' = (1 - g dt) e + g dt n with n the distance
    noise, of variance (g dt)^2 var_d / (1 - (1 - g dt)^2)."""
    from robosquad.design.loop import linear_system, steady_covariance

    form = from_template({"template": "column", "count": 2, "spacing": 1.0})
    p = _loop(form)
    sys_ = linear_system(form, ((), (0,)), NOISE, p)
    S = steady_covariance(sys_["A"], sys_["B"])
    a = p.gain * p.dt
    assert S[5, 5] == pytest.approx(a**2 * 0.01 / (1 - (1 - a) ** 2), rel=1e-9)


def test_no_noise_no_lag_and_more_noise_more_lag():
    from robosquad.design.loop import own_lag, progress

    p = _loop(from_template({"template": "column", "count": 2, "spacing": 1.0}))
    zero = np.zeros((2, 2))
    assert progress(zero, np.array([0.0]), p)[0] == pytest.approx(p.speed, rel=1e-12)
    assert own_lag(zero, p)[0] == 0.0
    lags = [own_lag(np.diag([v, v]), p)[0] for v in (0.005, 0.02, 0.08)]
    assert 0.0 < lags[0] < lags[1] < lags[2]


def test_a_simulated_follower_lags_as_the_loop_model_says():
    """The wheel bound's lag, derived with no fitted number, against the engine: a
    follower 2 m straight behind the group leader (bearing noise 4x a 1 m link's). At
    1 m the lag is a quarter as large and the model gives 0.57 of it (docs/design.md)."""
    from robosquad.design.loop import loop_offsets
    from robosquad.design.validate import along_track_bias, leader_path

    form = from_template({"template": "column", "count": 2, "spacing": 2.0})
    g = ((), (0,))
    noisy = along_track_bias(form, g, path=leader_path(form, "1"), noise=NOISE,
                             seeds=[1, 2, 3, 4], settle_steps=100)
    want = loop_offsets(form, g, NOISE, _loop(form))
    got = noisy[1] - noisy[0]
    assert got < -0.01
    assert 0.75 < (want[1] - want[0]) / got < 1.33


def test_the_loop_model_orders_the_hardest_documented_pair_of_j_of_7():
    """docs/design.md: on J of 7 the noise model ordered the better half of the
    straight path at 0.26. Its best graph gives the hook robot (2) a second leader far
    down the other arm (robot 3, 2.24 m away), which the noise model penalises for the
    long link; the robot then lags with the arm, and the centroid metric rewards that.
    The engine (4 seeds, run here) and the closed-loop model put it ahead of a graph the
    noise model prefers; the noise model puts it behind."""
    from robosquad.design.loop import loop_error
    from robosquad.design.validate import leader_path, simulate_candidates

    form = from_template({"template": "j", "count": 7, "spacing": 1.0})
    hook = ((), (0,), (0, 3), (1,), (3,), (4,), (5,))
    other = ((), (0,), (0, 1), (1,), (2, 3), (2, 4), (5,))
    sims = simulate_candidates(form, [hook, other], path=leader_path(form, "1"),
                               noise=NOISE, seeds=[900, 901, 902, 903])
    assert sims[0]["mean"] < sims[1]["mean"]
    assert all(a < b for a, b in zip(sims[0]["per_seed"], sims[1]["per_seed"], strict=True))
    p = _loop(form)
    assert loop_error(form, hook, NOISE, p) < loop_error(form, other, NOISE, p)
    assert predicted_error(form, hook, NOISE) > predicted_error(form, other, NOISE)


def test_the_design_ranks_by_the_loop_model_on_a_straight_path():
    from robosquad.design.loop import loop_error

    form = from_template({"template": "grid", "rows": 3, "cols": 2, "spacing": 1.0},
                         sensor_range=2.0)
    res = run_design(form, Options(**QUICK, screen=20))
    assert res["model"] == "loop"
    p = res["loop_params"]
    head = res["candidates"][:20]
    want = [loop_error(form, c.graph, NOISE, p) for c in head]
    assert [c.predicted for c in head] == pytest.approx(want, rel=1e-12)
    assert want == sorted(want)
    for c in res["validated"]:  # every simulated graph is scored by the same model
        assert c.predicted == pytest.approx(loop_error(form, c.graph, NOISE, p), rel=1e-12)
    turning = run_design(form, Options(**QUICK, path="8"))
    assert turning["model"] == "noise" and turning["loop_params"] is None


def test_blind_risk_of_a_leader_behind_a_third_robot():
    """A follower whose one leader stands straight behind a third robot is hidden
    almost every tick; with its leader in the clear beside it, never."""
    from robosquad.design.loop import blind_risk, linear_system, steady_covariance

    form = from_template({"template": "column", "count": 3, "spacing": 1.0})
    p = _loop(form)
    for graph, low, high in ((((), (0,), (0,)), 0.99, 1.0), (((), (0,), (1,)), 0.0, 1e-9)):
        sys_ = linear_system(form, graph, NOISE, p)
        risk = blind_risk(form, graph, steady_covariance(sys_["A"], sys_["B"]))
        assert risk[0] == 0.0 and risk[1] == 0.0
        assert low <= risk[2] <= high


def test_a_lag_can_bring_a_third_robot_onto_a_line_of_sight():
    """Robot 2 sees its leader 0 past robot 1, 0.27 m off the line of sight; 0.5 m of
    lag moves robot 1 to 0.045 m off it, inside its 0.15 m radius."""
    from robosquad.design.candidates import Formation
    from robosquad.design.loop import blind_risk, linear_system, steady_covariance

    form = Formation("three", np.array([[0.0, 0.0], [-1.0, -0.8], [-2.0, -1.0]]), [0, 1, 2],
                     0, 0.3, 5.0)
    graph = ((), (0,), (0,))
    sys_ = linear_system(form, graph, NOISE, _loop(form))
    S = steady_covariance(sys_["A"], sys_["B"])
    assert blind_risk(form, graph, S)[2] < 0.05
    assert blind_risk(form, graph, S, np.array([0.0, -0.5, 0.0]))[2] > 0.5


def test_the_blind_risk_orders_a_held_apart_pair_of_the_closed_line_of_12():
    """docs/design.md: on the closed line of 12 (held apart for the blind-risk term) most
    graphs lose the formation in some seed. Of two good graphs the second loses it in some
    runs, where the steady lags move robots onto its lines of sight; the engine (4 seeds,
    run here) puts the first ahead, as the closed-loop model does with the term and not
    without it."""
    from robosquad.design.loop import loop_error
    from robosquad.design.validate import leader_path, simulate_candidates

    form = from_template({"template": "closed-line", "count": 12, "spacing": 1.0})
    keeps = ((), (3, 6), (0,), (4, 6), (0, 2), (3,), (0, 2), (4, 10), (3,), (1, 2), (6,),
             (9, 10))
    loses = ((), (2,), (0,), (2,), (0, 3), (3, 7), (2,), (0,), (1, 7), (8, 10), (0, 7), (10,))
    sims = simulate_candidates(form, [keeps, loses], path=leader_path(form, "1"),
                               noise=NOISE, seeds=[900, 901, 902, 903])
    assert all(a < b for a, b in zip(sims[0]["per_seed"], sims[1]["per_seed"], strict=True))
    p = _loop(form)
    assert loop_error(form, keeps, NOISE, p) < loop_error(form, loses, NOISE, p)
    assert (loop_error(form, keeps, NOISE, p, blind_cost=0.0)
            > loop_error(form, loses, NOISE, p, blind_cost=0.0))
