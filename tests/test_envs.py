"""robosquad.envs: the Gymnasium and PettingZoo checkers, seeding, the vector env, the
thesis' controller as a policy (bit for bit against simulate) and the policy law."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import robosquad as rs
import robosquad.envs as envs
from robosquad.controllers import ControllerError, NeighborFollowing, context_of  # noqa: E402
from robosquad.envs.policy import FEATURES, save_policy  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
GRID = str(ROOT / "examples/groupB_grid6_eight.yaml")
OBSTACLES = str(ROOT / "examples/fig28_grid6_obstacles_single.yaml")
NOISY = {"sensing.robot.distance_variance": 0.01, "sensing.robot.angle_variance": 0.01,
         "sensing.obstacle.distance_variance": 0.001, "actuator.motion_error": 0.02}


def _quiet_check_env(env):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        # the observation holds raw measurements (noisy distances, angles): unbounded
        # on purpose, which the checker notes as a warning
        warnings.filterwarnings("ignore", message=".*Box observation space (minimum|maximum)")
        check_env(env, skip_render_check=True)


def test_gymnasium_checker_passes():
    env = envs.make(GRID, api="gymnasium", max_steps=20)
    _quiet_check_env(env)
    env.close()


def test_pettingzoo_parallel_api_and_seed_tests_pass():
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    parallel_api_test(envs.make(GRID, max_steps=25, overrides=NOISY), num_cycles=30)
    parallel_seed_test(lambda: envs.make(GRID, max_steps=25, overrides=NOISY))


def test_agents_spaces_and_bounds_follow_the_scenario():
    env = envs.make(GRID, max_steps=5)
    assert env.possible_agents == [f"robot_{i}" for i in range(1, 6)]  # 0 leads
    # m v_max / dt = 5 kg * 0.5 m/s / 0.1 s; laterally 2 m l v_max / (d dt) with l = d/2
    box = env.action_space("robot_3")
    np.testing.assert_allclose(box.high, [25.0, 25.0])
    # one follow record, four obstacle slots, five own numbers
    assert env.observation_space("robot_1").shape == (1 * 11 + 4 * 3 + 6,)
    assert env.observation_space("robot_1") is env.observation_space("robot_1")
    env.close()


def test_first_observation_is_the_geometry_of_the_start():
    # robot 1 starts at (0, -1) facing +x; its leader 0 at the origin: 1 m away, 90 deg left
    env = envs.make(GRID, max_steps=5)
    obs, _ = env.reset(seed=0)
    names = env.layout.names()
    row = dict(zip(names, obs["robot_1"], strict=True))
    assert row["leader0.visible"] == 1.0 and row["leader0.comm"] == 1.0
    assert row["leader0.d1"] == pytest.approx(1.0, abs=1e-12)
    assert row["leader0.alpha"] == pytest.approx(np.pi / 2, abs=1e-12)
    assert row["leader0.beta"] == pytest.approx(0.0, abs=1e-12)
    assert row["leader0.d2"] == pytest.approx(1.0) and row["leader0.gamma"] == pytest.approx(
        -np.pi / 2)
    assert row["v"] == 0.0 and row["odo_a"] == 0.0
    env.close()


def test_reward_is_minus_the_slot_error_and_the_penalties():
    env = envs.make(GRID, max_steps=5, effort_penalty=0.0, collision_penalty=0.0)
    env.reset(seed=0)
    zero = {a: np.zeros(2) for a in env.agents}
    _, rew, _, _, infos = env.step(zero)
    # every follower starts on its slot and stands still; in one tick (0.1 s) a leader
    # moves at most 0.3 m/s * 0.1 s = 3 cm and turns 0.006 rad (6 mm at 1 m)
    for a in env.possible_agents:
        assert rew[a] == pytest.approx(-infos[a]["slot_error"])
        assert 0.0 <= infos[a]["slot_error"] < 0.036
    env.close()
    env = envs.make(GRID, max_steps=5, effort_penalty=1.0, collision_penalty=0.0)
    env.reset(seed=0)
    _, _, _, _, infos = env.step({a: np.array([25.0, 0.0]) for a in env.agents})
    assert infos["robot_1"]["effort"] == pytest.approx(0.5)  # (1^2 + 0^2) / 2
    env.close()


def test_truncation_at_max_steps_and_termination_on_collision():
    env = envs.make(GRID, max_steps=3)
    env.reset(seed=0)
    for k in range(3):
        _, _, term, trunc, _ = env.step({a: np.zeros(2) for a in env.agents})
        assert not any(term.values())
        assert all(trunc.values()) == (k == 2)
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})
    env.close()
    # robot 4 (at (-2, 0)) driven full ahead into robot 2 (at (-1, 0)), which stands
    # still: 0.7 m between their discs, at most 0.5 m/s, so well within 40 ticks
    env = envs.make(GRID, max_steps=200, terminate_on_collision=True)
    env.reset(seed=0)
    for _ in range(40):
        acts = {a: np.zeros(2) for a in env.agents}
        acts["robot_4"] = np.array([25.0, 0.0])
        _, _, term, trunc, infos = env.step(acts)
        if any(term.values()):
            break
    assert all(term.values()) and not any(trunc.values())
    assert infos["robot_4"]["in_contact"] == 1.0 and infos["robot_2"]["in_contact"] == 1.0
    assert env.timestep >= 14  # 0.7 m at no more than 0.5 m/s takes 1.4 s
    env.close()


def _episode(env, seed, steps):
    obs, _ = env.reset(seed=seed)
    for a in env.possible_agents:
        env.action_space(a).seed(seed)
    out = [np.concatenate([obs[a] for a in env.possible_agents])]
    for _ in range(steps):
        acts = {a: env.action_space(a).sample() for a in env.agents}
        obs, rew, _, _, _ = env.step(acts)
        out.append(np.concatenate([obs[a] for a in env.possible_agents] +
                                  [np.array(list(rew.values()))]))
    return out


def test_same_seed_same_episode_other_seed_another():
    a = envs.make(GRID, max_steps=40, overrides=NOISY)
    b = envs.make(GRID, max_steps=40, overrides=NOISY)
    ea, eb = _episode(a, 7, 30), _episode(b, 7, 30)
    for x, y in zip(ea, eb, strict=True):
        np.testing.assert_array_equal(x, y)
    ec = _episode(a, 8, 30)
    assert any(not np.array_equal(x, y) for x, y in zip(ea, ec, strict=True))
    a.close()
    b.close()


def _thesis_policy_run(scenario, seed, steps, slots):
    """Drive the followers with Tang's neighbor following computed from the
    observations only; return the env's final poses."""
    from robosquad.engine import compile_team
    from robosquad.engine.model import pack
    from robosquad.scenario.model import SWITCH_NAMES

    env = envs.FormationEnv(scenario, max_steps=steps, obstacle_slots=slots)
    team = compile_team(env.task.scenario)
    ctx = context_of(team, pack(team))
    nf = NeighborFollowing(ctx, {})
    memory = nf.init_memory(1)
    switches = {n: env.task.driver.sim.switch(n) for n in SWITCH_NAMES}
    layout = env.layout
    obs, _ = env.reset(seed=seed)
    poses = [env.task.driver.pose()[0]]
    for k in range(steps):
        p = envs.percepts_from_observation(obs[None], ctx, layout, tick=k, time=k * ctx.dt)
        cmd = nf.command(p, memory, layout.agents, switches)
        memory = cmd.memory
        obs, _, _, trunc, _ = env.step(cmd.value[0, layout.agents])
        poses.append(env.task.driver.pose()[0])
    assert trunc
    env.close()
    return np.array(poses)


@pytest.mark.parametrize("case", ["grid_noise_estimation", "obstacles_noise"])
def test_thesis_controller_as_a_policy_reproduces_simulate_bit_for_bit(case):
    # Bit for bit, not to a tolerance: the observation copies the percepts' float64
    # numbers unchanged, the law's command goes to the actuator unchanged (no clipping),
    # and the group leader's neighbor following gives the same bits on the engine's
    # split path as on its fused one.
    if case == "grid_noise_estimation":
        sc = rs.with_overrides(GRID, {**NOISY, "communication.enabled": False})
        steps = 250
    else:
        sc = rs.with_overrides(OBSTACLES, NOISY)
        steps = 300
    env_poses = _thesis_policy_run(sc, seed=3, steps=steps, slots=16)
    ref = rs.simulate(sc, seed=3, steps=steps).trajectory
    np.testing.assert_array_equal(env_poses, ref)


def test_vector_env_replicas_equal_lone_envs_and_autoreset_next_step():
    R, T = 3, 12
    vec = envs.make(GRID, api="vector", num_envs=R, max_steps=T, overrides=NOISY)
    obs, info = vec.reset(seed=20)
    assert obs.shape == (R, 5, 29) and list(info["seed"]) == [20, 21, 22]
    rng = np.random.default_rng(0)
    actions = rng.uniform(-25, 25, size=(T, R, 5, 2))
    rows = [obs]
    for k in range(T):
        obs, rew, term, trunc, info = vec.step(actions[k])
        rows.append(obs)
        assert rew.shape == (R,) and info["agent_rewards"].shape == (R, 5)
        assert trunc.all() == (k == T - 1) and not term.any()
    # the step after the last resets every replica, ignores the actions, rewards 0
    again, rew, term, trunc, _ = vec.step(actions[0])
    assert (rew == 0).all() and not (term | trunc).any()
    vec.close()
    for r in (0, 2):
        single = envs.make(GRID, api="gymnasium", max_steps=T, overrides=NOISY)
        o, _ = single.reset(seed=20 + r)
        np.testing.assert_array_equal(o, rows[0][r])
        for k in range(T):
            o, *_ = single.step(actions[k, r])
            np.testing.assert_array_equal(o, rows[k + 1][r])
        single.close()


def _weights(path, obs_size_layout, hidden=4, seed=0):
    rng = np.random.default_rng(seed)
    F = len(FEATURES)
    params = {"w1": rng.normal(0, 0.5, (F, hidden)), "b1": rng.normal(0, 0.1, hidden),
              "w2": rng.normal(0, 0.5, (hidden, 2)), "b2": np.zeros(2)}
    save_policy(path, params, obs_size_layout)
    return params


def test_policy_law_in_simulate_equals_the_policy_in_the_env(tmp_path):
    from robosquad.envs.policy import PolicyLaw

    env = envs.FormationEnv(GRID, max_steps=60, overrides=NOISY)
    w = tmp_path / "p.npz"
    _weights(w, env.layout)
    data = rs.with_overrides(GRID, {**NOISY, "controller.law": "policy",
                                    "controller.laws.policy.weights": str(w)}).model_dump(
        mode="json", exclude_none=True)
    data["robots"][0]["law"] = "neighbor-following"  # the leader as in the environment
    sc = rs.load_scenario(data)
    law = PolicyLaw(env.task.driver.context, {"weights": str(w)})
    obs, _ = env.reset(seed=4)
    for _ in range(60):
        obs, *_ = env.step(law.act(obs[None])[0])
    ref = rs.simulate(sc, seed=4, steps=60).trajectory[-1]
    np.testing.assert_array_equal(env.task.driver.pose()[0], ref)
    env.close()


def test_policy_of_another_observation_size_is_refused(tmp_path):
    # trained where every follower has one leader (29 numbers); the two-leader grid's
    # followers have up to two follow records (40 numbers)
    env = envs.FormationEnv(GRID, max_steps=5)
    w = tmp_path / "one_leader.npz"
    _weights(w, env.layout)
    env.close()
    two = str(ROOT / "examples/fig29_grid6_obstacles_two_leader.yaml")
    sc = {"controller.law": "policy", "controller.laws.policy.weights": str(w)}
    with pytest.raises(ControllerError) as err:
        rs.simulate(rs.with_overrides(two, sc), steps=1)
    assert err.value.field_path == "controller.laws.policy.weights"
    assert "29 numbers" in str(err.value) and "40 numbers" in str(err.value)
    # the command line: file, field and reason, exit status 2, no traceback
    text = Path(two).read_text(encoding="utf-8")
    assert "\ncontroller:" not in text
    bad = tmp_path / "bad_policy.yaml"
    bad.write_text(text + f"controller: {{law: policy, laws: {{policy: {{weights: '{w}'}}}}}}\n",
                   encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "robosquad.cli", "validate", str(bad)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "bad_policy.yaml" in proc.stderr
    assert "controller.laws.policy.weights" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_policy_law_errors_name_the_field(tmp_path):
    for params, match in [({}, "weights"), ({"weights": str(tmp_path / "none.npz")},
                                            "no such file"),
                          ({"weights": "x.npz", "gain": 1}, "unknown parameters")]:
        sc = rs.with_overrides(GRID, {"controller.law": "policy",
                                      "controller.laws.policy": params})
        with pytest.raises(ControllerError, match=match) as err:
            rs.simulate(sc, steps=1)
        assert err.value.field_path.startswith("controller.laws.policy")


def test_make_and_options_refuse_bad_values():
    with pytest.raises(ValueError, match="api"):
        envs.make(GRID, api="atari")
    with pytest.raises(ValueError, match="action"):
        envs.make(GRID, action="torque")
    with pytest.raises(ValueError, match="max_steps"):
        envs.make(GRID, max_steps=0)
    with pytest.raises(ValueError, match="effort_penalty"):
        envs.make(GRID, effort_penalty=-1)
    with pytest.raises(ValueError, match="render_mode"):
        envs.make(GRID, render_mode="video")
    with pytest.raises(ValueError, match="terminate_on_collision"):
        envs.make(GRID, api="vector", num_envs=2, terminate_on_collision=True)
    env = envs.make(GRID, max_steps=2)
    with pytest.raises(ValueError, match="no action for agents"):
        env.reset(seed=0)
        env.step({"robot_1": np.zeros(2)})
    env.close()


def test_velocity_actions_move_the_robot_at_that_velocity():
    env = envs.make(GRID, action="velocity", max_steps=30)
    np.testing.assert_allclose(env.action_space("robot_1").high, [0.5, 2 * 0.5 / 0.3])
    env.reset(seed=0)
    for _ in range(30):
        obs, *_ = env.step({a: np.array([0.2, 0.0]) for a in env.agents})
    # the wheels reach 0.2 m/s within the acceleration limit (2 m/s^2: 0.1 s)
    assert obs["robot_1"][env.layout.names().index("v")] == pytest.approx(0.2, abs=1e-12)
    env.close()


def test_rgb_array_frames_have_fixed_bounds_and_human_needs_a_display():
    env = envs.make(GRID, render_mode="rgb_array", max_steps=400)
    env.reset(seed=0)
    first = env.render()
    bounds = env._renderer.bounds
    for _ in range(50):
        env.step({a: np.zeros(2) for a in env.agents})
    later = env.render()
    assert first.shape == later.shape == (480, 480, 3) and first.dtype == np.uint8
    assert env._renderer.bounds == bounds
    assert not np.array_equal(first, later)
    # the view holds the whole "8" (two loops of radius 5 m side by side)
    x0, x1, y0, y1 = bounds
    assert x1 - x0 >= 20.0 and y1 - y0 >= 20.0
    env.close()
    import matplotlib

    if matplotlib.get_backend().lower() == "agg":
        with pytest.raises(RuntimeError, match="rgb_array"):
            envs.make(GRID, render_mode="human")


def test_training_example_quick_run(tmp_path):
    out = tmp_path / "policy.npz"
    proc = subprocess.run([sys.executable, str(ROOT / "examples/learning/train.py"), "--quick",
                           "--out", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert out.exists() and out.with_suffix(".json").exists()
    assert "neighbor-following" in proc.stdout and "policy" in proc.stdout


@pytest.mark.parametrize("doc", ["envs.md", "learning.md"])
def test_docs_python_examples_run(doc, monkeypatch):
    import re

    text = (ROOT / "docs" / doc).read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks
    monkeypatch.chdir(ROOT)
    for block in blocks:
        exec(compile(block, doc, "exec"), {})  # noqa: S102 - our own documentation


def test_shipped_policy_scenario_validates_from_another_folder(tmp_path, monkeypatch):
    """Its weights path names the shipped file even when robosquad runs elsewhere."""
    from robosquad.cli import main
    from robosquad.examples import examples_dir

    monkeypatch.chdir(tmp_path)
    path = examples_dir() / "learning" / "grid6_eight_policy.yaml"
    assert main(["validate", str(path)]) == 0
