"""Stable-Baselines3 on the environments: its env checker, PPO on the SB3 vector
adapter without glue, the adapter's autoreset, and the docs' SB3 examples.

These need the ``learn`` extra (Stable-Baselines3 and CPU torch), which the ``test``
extra leaves out because of torch's size: ``make test-learn`` installs it and runs
this folder; ``make test`` does not collect it (``norecursedirs`` in pyproject.toml).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import robosquad.envs as envs

ROOT = Path(__file__).resolve().parents[2]
COLUMN = str(ROOT / "examples/fig10_column_prediction.yaml")
KINDS = ["fig10_column_prediction", "groupB_grid6_eight", "fig29_grid6_obstacles_two_leader"]


@pytest.mark.parametrize("name", KINDS)
def test_stable_baselines3_checker_and_ppo_accept_the_envs(name):
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        check_env(envs.FormationEnv(name, max_steps=20))
    vec = envs.FormationSB3VecEnv(name, replicas=2, max_steps=16)
    model = PPO("MlpPolicy", vec, n_steps=32, batch_size=64, n_epochs=1, device="cpu")
    model.learn(total_timesteps=64)
    assert model.num_timesteps >= 64


def test_sb3_vec_env_autoresets_with_terminal_observations():
    vec = envs.FormationSB3VecEnv(COLUMN, replicas=2, max_steps=3)
    obs = vec.reset()
    assert obs.shape == (4, 29) and obs.dtype == np.float32
    for k in range(3):
        vec.step_async(np.zeros((4, 2), dtype=np.float32))
        obs, rew, done, infos = vec.step_wait()
        assert done.all() == (k == 2)
    assert all(i["TimeLimit.truncated"] for i in infos)
    assert infos[0]["terminal_observation"].shape == (29,)
    # the returned observation begins the next episode: the followers stand at rest
    names = vec.task.layout.names()
    assert (obs[:, names.index("v")] == 0).all()



def test_docs_sb3_examples_run(monkeypatch):
    doc = "learning.md"
    text = (ROOT / "docs" / doc).read_text(encoding="utf-8")
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S)
              if "stable_baselines3" in b]
    assert blocks
    monkeypatch.chdir(ROOT)
    for block in blocks:
        exec(compile(block, doc, "exec"), {})  # noqa: S102 - our own documentation
