"""Learning from the expert (robosquad.envs.imitation, numpy only): a short behaviour
cloning run on the column of 3 with noise beats the zero policy by a wide margin and
comes close to neighbor following; deterministic; and the cloned network runs as the
``policy`` law."""

from __future__ import annotations

import numpy as np

import robosquad as rs
from robosquad.envs import imitation, save_policy

TASK = "examples/learning/column3_eight_noise.yaml"
STEPS = 300  # the first 30 s of the "8": straight, then into the first loop


def test_behaviour_cloning_on_the_column_of_3_beats_the_zero_policy(tmp_path, monkeypatch):
    from pathlib import Path

    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    x, y, task = imitation.expert_data(TASK, [100, 101], STEPS, explore=0.2)
    assert x.shape == (2 * STEPS * 2, task.layout.size) and np.abs(y).max() <= 1.0
    params = imitation.clone(x, y, task.layout, hidden=16, iters=600, seed=0)
    again = imitation.clone(x, y, task.layout, hidden=16, iters=600, seed=0)
    for k in params:  # deterministic: the same data and seed give the same weights
        np.testing.assert_array_equal(params[k], again[k])
    held_out = [7, 8]
    bc = imitation.rollout(TASK, imitation.network_policy(params), held_out, STEPS)
    zero = imitation.rollout(TASK, imitation.zero_policy, held_out, STEPS)
    expert = imitation.rollout(TASK, imitation.expert_policy, held_out, STEPS)
    # standing still, the followers fall metres behind; the clone keeps its slot
    assert zero["slot_error"] > 1.0
    assert bc["slot_error"] < 0.1 * zero["slot_error"]
    assert bc["slot_error"] < 2.0 * expert["slot_error"]
    assert bc["return"] > 0.1 * zero["return"]  # returns are negative
    # the same weights as the policy law, in a scenario run: as good as in the env
    weights = tmp_path / "bc.npz"
    save_policy(weights, params, task.layout, action="velocity")
    data = rs.with_overrides(TASK, {"controller.law": "policy",
                                    "controller.laws.policy.weights": str(weights)})
    dumped = data.model_dump(mode="json", exclude_none=True)
    dumped["robots"][0]["law"] = "neighbor-following"
    res = rs.simulate(rs.load_scenario(dumped), seed=7, steps=STEPS)
    nf = rs.simulate(TASK, seed=7, steps=STEPS)
    assert res.metrics["collisions"]["total"] == 0
    assert res.metrics["average_formation_error"] < 2.0 * nf.metrics["average_formation_error"]
