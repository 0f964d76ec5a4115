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
    RISK_COST,
    effective_bounds,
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
    assert set(out["scores"]) == {"turn", "turn run", "defaults", "wide", "noise", "loop"}
