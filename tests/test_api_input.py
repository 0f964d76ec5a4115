"""The Python API's arguments as input: checked by name before anything changes, a
refused one leaves the simulation usable, example names accepted like the CLI's."""

from __future__ import annotations

import numpy as np
import pytest

import robosquad as rs

from .bounded import API_SCENARIO


@pytest.mark.parametrize(
    "call, error, words",
    [
        (lambda api: api.simulate(API_SCENARIO, steps=-5), ValueError, "steps"),
        (lambda api: api.simulate(API_SCENARIO, steps=2.7), TypeError, "steps"),
        (lambda api: api.simulate(API_SCENARIO, steps=True), TypeError, "steps"),
        (lambda api: api.simulate(API_SCENARIO, steps=10**9), ValueError, "steps"),
        (lambda api: api.simulate(API_SCENARIO, seed=1.9), TypeError, "seed"),
        (lambda api: api.simulate(API_SCENARIO, seed=-1), ValueError, "seed"),
        (lambda api: api.simulate(API_SCENARIO, threads=0), ValueError, "threads"),
        (lambda api: api.simulate_batch(API_SCENARIO, seeds="12"), TypeError, "seeds"),
        (lambda api: api.simulate_batch(API_SCENARIO, seeds=[1, "2"]), TypeError, "seeds[1]"),
        (lambda api: api.simulate_batch(API_SCENARIO, seeds=[]), ValueError, "seeds"),
        (lambda api: api.Simulation(API_SCENARIO, seed=2**64), ValueError, "seed"),
    ],
)
def test_api_arguments_are_checked_by_name(call, error, words):
    import robosquad.api as api

    with pytest.raises(error, match=words.replace("[", r"\[").replace("]", r"\]")):
        call(api)


def test_a_refused_argument_leaves_the_simulation_usable():
    import numpy as np

    from robosquad.api import Simulation

    sim = Simulation(API_SCENARIO, seed=3)
    start = sim.pose.copy()
    with pytest.raises(ValueError, match="seed"):
        sim.reset(seed=-1)
    assert sim.seed == 3
    np.testing.assert_array_equal(sim.reset(), start)  # reset() works as before
    with pytest.raises(TypeError, match="on: expected True or False"):
        sim.set_switch("avoid", "no")
    assert sim.switch("avoid").all()  # unchanged: the string did not turn it on or off
    with pytest.raises(ValueError, match="n: expected an integer >= 1"):
        sim.step(0)
    with pytest.raises(TypeError, match="n: expected an integer"):
        sim.step(1.5)
    with pytest.raises(KeyError, match="unknown robot id 99"):
        sim.set_switch("avoid", False, robots=[0, 99])
    assert sim.switch("avoid").all()  # robot 0 was not switched before the bad id
    sim.set_switch("avoid", False, robots=[0])
    assert not sim.switch("avoid")[0]
    sim.step(2)
    assert sim.steps_done == 2


# --------------------------------------------------------------------------- api
def test_simulate_accepts_example_names_like_the_cli():
    from robosquad.examples import example_path

    by_name = rs.simulate("fig10_column_prediction", steps=5)
    path = example_path("fig10_column_prediction")
    by_path = rs.simulate(str(path), steps=5)
    assert np.array_equal(by_name.trajectory, by_path.trajectory)
    assert rs.Simulation("fig10_column_prediction").scenario.name == "fig10_column_prediction"
