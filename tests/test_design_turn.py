"""The turn simulation (``robosquad.design.turn``): noise lowers a follower's effective
wheel bound as its definition says, the blind probability matches hand geometry, and the
prediction is a deterministic noise-free run whose error grows when noise takes wheel
budget from robots that a turn saturates."""

from __future__ import annotations

import numpy as np
import pytest

from robosquad.design import from_template
from robosquad.design.loop import loop_params
from robosquad.design.turn import (
    FLOOR,
    LOSS_COST,
    RISK_COST,
    blind_mask,
    effective_bounds,
    first_loss,
    loss_draws,
    perturbations,
    sight_risk,
    turn_prediction,
)
from robosquad.design.validate import leader_path

NOISE = {"sensing.robot.distance_variance": 0.01, "sensing.robot.angle_variance": 0.01}
V3 = {"template": "v", "count": 3, "spacing": 1.0}


def _setup(spec, path="8"):
    form = from_template(spec)
    lp = leader_path(form, path)
    return form, lp, loop_params(form, lp)


def test_without_noise_every_robot_keeps_the_wheel_bound():
    form, _, p = _setup(V3)
    bound, sd = effective_bounds(form, ((), (0,), (1,)), {}, p)
    assert np.all(bound == p.max_wheel) and np.all(sd == 0.0)


def test_noise_lowers_the_bound_more_down_a_longer_noisier_chain():
    """Robot 1 follows the group leader 1 m away; robot 2 follows robot 1 1.41 m away,
    so it has more bearing noise (L^2) and its leader's jitter besides."""
    form, _, p = _setup(V3)
    g = ((), (0,), (1,))
    b1, _ = effective_bounds(form, g, NOISE, p, gamma=1.0)
    b2, _ = effective_bounds(form, g, NOISE, p, gamma=2.0)
    assert b1[0] == p.max_wheel
    assert FLOOR * p.max_wheel < b1[2] < b1[1] < p.max_wheel
    # the exponent acts on the fraction of the bound that the noise leaves
    assert b2[1:] / p.max_wheel == pytest.approx((b1[1:] / p.max_wheel) ** 2, rel=1e-12)


def test_sight_risk_by_hand():
    """Follower 0 at the origin, its leader 1 at (2, 0), a third robot 2 on the segment:
    hidden every tick; 1 m off the segment: never; its centre a radius off the line,
    with the positions nearly exact: half the time (the Gaussian's mass inside)."""
    radius, sd = 0.15, np.full(3, 1e-4)
    g = ((1,), (), ())

    def at(third):
        return np.tile(np.array([[0.0, 0.0], [2.0, 0.0], third]), (4, 1, 1))

    assert sight_risk(at([1.0, 0.0]), g, sd, radius) == pytest.approx(1.0)
    assert sight_risk(at([1.0, 1.0]), g, sd, radius) == pytest.approx(0.0, abs=1e-12)
    assert sight_risk(at([1.0, radius]), g, sd, radius) == pytest.approx(0.5, abs=1e-6)
    # a second leader in the clear: never blind
    two = np.tile(np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [0.0, 2.0]]), (4, 1, 1))
    assert sight_risk(two, ((1, 3), (), (), ()), np.full(4, 1e-4), radius) == 0.0


def test_the_prediction_is_a_noise_free_run_plus_the_risk_cost():
    form, lp, p = _setup(V3, "1")
    g = ((), (0,), (0,))
    a = turn_prediction(form, g, NOISE, lp, p, steps=150)
    assert a == turn_prediction(form, g, NOISE, lp, p, steps=150)  # no random numbers
    assert a["error"] == a["run"] + RISK_COST * a["risk"]
    # on a straight path, starting on the slots, the run keeps the formation closely
    assert a["run"] < 0.02 and a["lost"] == 0.0


def test_noise_costs_more_where_the_turn_saturates_the_outer_robots():
    """A V of 3 with 2 m spacing on the "8": its outer robots need more than the wheel
    bound on each loop; the noise lowers their bounds, so they fall further behind."""
    form, lp, p = _setup({"template": "v", "count": 3, "spacing": 2.0})
    g = ((), (0,), (0,))
    quiet = turn_prediction(form, g, {}, lp, p)
    noisy = turn_prediction(form, g, NOISE, lp, p)
    assert quiet["risk"] == 0.0
    assert noisy["run"] > quiet["run"] * 1.05


def test_turn_study_scores_against_the_simulated_means(monkeypatch):
    """The study on two graphs of a V of 3 on the straight "1" and 2 seeds (its
    candidates replaced by two graphs): its truth is the simulated mean over the seeds,
    and its scores are the Spearman correlations of the models against it."""
    from scipy.stats import spearmanr

    from robosquad.design import validate
    from robosquad.design.turn import turn_study

    graphs = [((), (0,), (0,)), ((), (0,), (1,)), ((), (2,), (0,))]
    monkeypatch.setattr(validate, "ranking_candidates", lambda form: graphs)
    out = turn_study({"v3": V3}, seeds=[3, 4], path="1",
                     variants={"defaults": {}, "wide": {"spread": 10.0}})["v3"]
    form, lp, p = _setup(V3, "1")
    sims = validate.simulate_candidates(form, graphs, path=lp, noise=NOISE, seeds=[3, 4])
    truth = [s["mean"] for s in sims]
    runs = [turn_prediction(form, g, NOISE, lp, p)["run"] for g in graphs]
    want = float(spearmanr(runs, truth).statistic)
    assert out["scores"]["turn run"]["2 seeds"]["all"] == pytest.approx(want)
    assert out["lost_graphs"] == sum(s["formation_lost_runs"] > 0 for s in sims)
    # a variant with the default keywords is the model itself
    assert out["scores"]["defaults"] == out["scores"]["turn"]
    assert set(out["scores"]) == {"turn", "turn run", "loss", "defaults", "wide", "noise",
                                  "loop"}
    losses = [turn_prediction(form, g, NOISE, lp, p, loss_cost=LOSS_COST)["loss_error"]
              for g in graphs]
    want = float(spearmanr(losses, truth).statistic)
    assert out["scores"]["loss"]["2 seeds"]["all"] == pytest.approx(want)
    assert out["ceiling_16"] is None


# ------------------------------------------------------------------ the loss model
def test_blind_mask_is_the_engines_rule_along_a_noisy_run():
    """On a closed line of 9 on the "8" with sensing noise some followers lose sight of
    their leaders behind other robots; the mask computed from the trajectory alone is
    the engine's own record of who sees none of its leaders."""
    from robosquad.api import simulate_batch
    from robosquad.design.validate import candidate_scenario

    form, lp, _ = _setup({"template": "closed-line", "count": 9, "spacing": 1.0})
    g = ((), (0, 4), (1,), (0, 4), (0,), (0, 3), (3, 4), (1, 3), (0, 4))
    res = simulate_batch(candidate_scenario(form, g, path=lp, noise=NOISE), seeds=[902])[0]
    mask = blind_mask(res.trajectory[:, :, :2], g, form.diameter / 2.0, form.sensor_range)
    assert (~res.sees_leader).any()  # the case is not empty
    # the engine senses before it moves: row k + 1 records what row k's positions show
    np.testing.assert_array_equal(mask[:-1], ~res.sees_leader[1:])
    assert not mask[0].any() and res.sees_leader[0].all()
    # and the loss, where there is one, is the metric's
    at = int(first_loss(mask[:, None, :], 5.0 / 0.1)[0])
    lost = res.metrics["formation_lost"]
    assert (at == len(mask)) if lost is None else lost == pytest.approx((at + 1) * 0.1)


def test_blind_mask_range_and_line_of_sight_by_hand():
    g = ((1,), (), ())
    P = np.array([[[0.0, 0.0], [2.0, 0.0], [1.0, 0.1]],     # a disc of radius 0.15 cuts it
                  [[0.0, 0.0], [2.0, 0.0], [1.0, 0.2]],     # clear
                  [[0.0, 0.0], [6.0, 0.0], [1.0, 3.0]],     # beyond the 5 m range
                  [[0.0, 0.0], [2.0, 0.0], [2.1, 0.0]]])    # beside the leader's far side
    m = blind_mask(P, g, 0.15, 5.0)
    assert m[:, 0].tolist() == [True, False, True, True]
    assert not m[:, 1:].any()  # robots without leaders are never blind


def test_first_loss_is_the_metrics_rule():
    from robosquad.metrics import formation_lost

    rng = np.random.default_rng(3)
    followers = np.array([False, True, True])
    for _ in range(50):
        # long blind stretches: each tick keeps the last one's state with prob. 0.95
        flips = rng.random((120, 3)) < 0.05
        blind = (np.cumsum(flips, axis=0) % 2 == 1) & followers
        at = int(first_loss(blind[:, None, :], 20.0)[0])
        # the engine's record: row 0 at the start, then row k + 1 from row k's positions
        sees = ~np.vstack([blind[:1], blind])
        want = formation_lost(sees, followers, 0.1, 2.0)
        assert (None if at == 120 else pytest.approx((at + 1) * 0.1)) == want


def test_perturbations_have_the_stated_spread_and_correlation():
    x = perturbations(400, 2000, 1, spread=1.0, bias=0.0, corr_ticks=20.0, seed=5)
    assert np.std(x) == pytest.approx(1.0, rel=0.02)
    lag = float(np.mean(x[20:] * x[:-20]) / np.mean(x * x))
    assert lag == pytest.approx(np.exp(-1.0), abs=0.02)
    b = perturbations(50, 2000, 1, spread=0.0, bias=2.0, corr_ticks=20.0, seed=5)
    assert np.all(b == b[:1])  # the offset is constant over the run
    assert np.std(b[0]) == pytest.approx(2.0, rel=0.05)
    both = perturbations(50, 4000, 1, spread=1.0, bias=2.0, corr_ticks=20.0, seed=5)
    assert np.std(both) == pytest.approx(np.sqrt(5.0), rel=0.03)


def test_loss_draws_without_perturbation_are_the_runs_own_loss():
    rng = np.random.default_rng(0)
    P = np.cumsum(rng.normal(0.0, 0.05, (200, 4, 2)), axis=0) + np.array(
        [[0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    g = ((1,), (), (), (0, 2))
    kw = {"radius": 0.15, "sensor_range": 5.0, "lost_ticks": 20.0}
    at = loss_draws(P, g, np.zeros(4), spread=0.0, bias=0.0, draws=8, **kw)
    want = first_loss(blind_mask(P, g, 0.15, 5.0)[:, None, :], 20.0)[0]
    assert np.all(at == want)
    # a pure function of its arguments
    sd = np.full(4, 0.05)
    np.testing.assert_array_equal(loss_draws(P, g, sd, **kw), loss_draws(P, g, sd, **kw))


def test_loss_probability_of_a_blocker_offset_by_a_gaussian():
    """Follower 0 at the origin, its leader 1 at (2, 0), a third robot at (1, 0.2),
    still for 60 ticks: with only the third robot moved, by a constant offset of
    0.1 m per axis, the copies that lose the formation are those where its disc
    (radius 0.15) reaches the line: P(|0.2 + 0.1 z| < 0.15)."""
    from scipy.stats import norm

    P = np.tile(np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 0.2]]), (60, 1, 1))
    at = loss_draws(P, ((1,), (), ()), np.array([0.0, 0.0, 0.1]), radius=0.15,
                    sensor_range=5.0, lost_ticks=50.0, spread=0.0, bias=1.0, draws=4000)
    want = norm.cdf(-0.5) - norm.cdf(-3.5)
    assert np.mean(at < 60) == pytest.approx(want, abs=0.03)
    assert set(at[at < 60].tolist()) == {50}  # blind for more than 50 ticks: rows 0-50


def test_the_loss_model_scales_the_run_by_the_share_lost():
    form, lp, p = _setup(V3, "1")
    g = ((), (0,), (0,))
    a = turn_prediction(form, g, NOISE, lp, p, steps=150, loss_cost=LOSS_COST)
    # two followers of the group leader with nothing between them: never blind
    assert a["lost_fraction"] == 0.0 and a["lost_probability"] == 0.0
    assert a["loss_error"] == a["run"]
    assert "loss_error" not in turn_prediction(form, g, NOISE, lp, p, steps=150)
    # on the "8", where this graph's followers lose sight of their leaders, the share is
    # positive, below the share of copies that lose the formation, and scales the run
    form8, lp8, p8 = _setup({"template": "closed-line", "count": 9, "spacing": 1.0})
    g8 = ((), (0, 4), (1,), (0, 4), (0,), (0, 3), (3, 4), (1, 3), (0, 4))
    b = turn_prediction(form8, g8, NOISE, lp8, p8, loss_cost=2.0)
    assert 0.0 < b["lost_fraction"] <= b["lost_probability"] <= 1.0
    assert b["loss_error"] == pytest.approx(b["run"] * (1.0 + 2.0 * b["lost_fraction"]))


def test_scatter_about_the_run_splits_into_scatter_and_a_steady_part():
    """The seeds' mean square distance from the noise-free run is their scatter about
    their own mean plus the mean's distance from the run (per robot), so the distance
    from the run is never below the scatter; one seed has no scatter."""
    from robosquad.design.turn import scatter_about_run

    form, lp, p = _setup(V3, "1")
    g = ((), (0,), (1,))
    a = scatter_about_run(form, g, NOISE, lp, p, seeds=[1, 2, 3])
    assert 0.0 < a["scatter"] <= a["from_run"]
    assert 1 <= a["corr_ticks"] <= 800 and a["lost"] == 0.0
    one = scatter_about_run(form, g, NOISE, lp, p, seeds=[1])
    assert one["scatter"] == 0.0 and one["corr_ticks"] == 0.0 and one["from_run"] > 0.0
