"""The simulation ranking (``robosquad.design.simrank``, ``--model sim``): the design
orders the noise model's best candidates by the mean E_ave of a few noisy runs whose
seeds follow the validation's, and scores every validated graph the same way."""

from __future__ import annotations

import numpy as np
import pytest

from robosquad.api import simulate_batch
from robosquad.design import (
    COEFFICIENTS,
    DesignError,
    Options,
    from_template,
    predicted_error,
    run_design,
    summary,
)
from robosquad.design.predict import path_turn_rate
from robosquad.design.simrank import sim_seeds, sim_study
from robosquad.design.validate import candidate_scenario, leader_path

NOISE = {"sensing.robot.distance_variance": 0.01, "sensing.robot.angle_variance": 0.01}
GRID6 = {"template": "grid", "rows": 3, "cols": 2, "spacing": 1.0}


def _mean_error(form, graph, path, seeds, steps):
    """E_ave averaged over the seeds, straight from the public API."""
    sc = candidate_scenario(form, graph, path=path, noise=NOISE, steps=steps)
    runs = simulate_batch(sc, seeds=list(seeds))
    return float(np.mean([r.metrics["average_formation_error"] for r in runs]))


def test_the_ranking_seeds_follow_the_validation_seeds():
    assert sim_seeds(1995, 16, 8) == list(range(2011, 2019))
    assert not set(sim_seeds(7, 3, 5)) & set(range(7, 10))


def test_the_design_ranks_the_screen_by_a_short_simulation():
    form = from_template(GRID6, sensor_range=2.0)
    opts = Options(top=3, random=2, seeds=2, steps=60, path="8", model="sim",
                   sim_screen=6, sim_seeds=2, base_seed=40, max_leaders=1)
    res = run_design(form, opts)
    assert res["model"] == "sim" and res["ranking_seeds"] == [42, 43]
    assert not set(res["ranking_seeds"]) & set(res["seeds"])
    model = summary(res)["model"]  # what design.json records
    assert (model["ranking"], model["screen"], model["ranking_seeds"]) == ("sim", 6, [42, 43])
    lp = leader_path(form, "8")
    head = res["candidates"][:6]
    want = [_mean_error(form, c.graph, lp, [42, 43], 60) for c in head]
    assert [c.predicted for c in head] == pytest.approx(want, rel=1e-12)
    assert want == sorted(want)
    # what they were screened by, kept beside: the noise model
    rate = path_turn_rate(lp)
    for c in head:
        assert c.stats["screen"] == pytest.approx(
            predicted_error(form, c.graph, NOISE, COEFFICIENTS, rate), rel=1e-12)
    for c in res["validated"]:  # the random picks too
        assert c.predicted == pytest.approx(_mean_error(form, c.graph, lp, [42, 43], 60),
                                            rel=1e-12)
    # the rest keep the noise model's order after the simulated head
    rest = [c.predicted for c in res["candidates"][6:] if "screen" not in c.stats]
    assert rest == sorted(rest)


def test_a_bad_sim_option_is_named():
    with pytest.raises(DesignError, match="--sim-seeds"):
        Options(sim_seeds=0).check()


def test_sim_study_refuses_shared_seeds():
    with pytest.raises(ValueError, match="disjoint"):
        sim_study({}, truth_seeds=[1, 2], sim_seeds=[2, 3])


def test_sim_study_refuses_check_seeds_shared_with_the_truth_or_the_surrogate():
    with pytest.raises(ValueError, match="disjoint"):
        sim_study({}, truth_seeds=[1, 2], sim_seeds=[5], check_seeds=[2, 3])
    with pytest.raises(ValueError, match="disjoint"):
        sim_study({}, truth_seeds=[1, 2], sim_seeds=[5], check_seeds=[5, 6])


def _template_specs(obj):
    """Every formation spec (a mapping with a ``template``) anywhere inside ``obj``."""
    if isinstance(obj, dict):
        if "template" in obj:
            yield tuple(sorted(obj.items()))
        for v in obj.values():
            yield from _template_specs(v)
    elif isinstance(obj, list | tuple):
        for v in obj:
            yield from _template_specs(v)


def test_the_fourth_round_names_formations_no_earlier_study_used():
    # docs/design.md's pre-registration: none of its candidates was used before on any
    # path; the earlier studies' formations are all in these tables
    from robosquad.design.simrank import SIM_STUDY
    from robosquad.design.turn import TURN_STUDY
    from robosquad.design.validate import CALIBRATION, LAG_FIT, LOOP_STUDY, RANKING, TURN_FIT

    earlier = {s for table in (CALIBRATION, TURN_FIT, RANKING, LOOP_STUDY, LAG_FIT,
                               TURN_STUDY, {k: v for k, v in SIM_STUDY.items()
                                            if k != "fourth_round"})
               for s in _template_specs(table)}
    assert len(earlier) > 30
    fourth = list(_template_specs(SIM_STUDY["fourth_round"]))
    assert len(fourth) == len(set(fourth)) == 6
    assert not set(fourth) & earlier
    assert not set(SIM_STUDY["check_seeds"]) & (set(SIM_STUDY["truth_seeds"])
                                                | set(SIM_STUDY["sim_seeds"]))
