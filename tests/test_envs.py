"""robosquad.envs: the Gymnasium and PettingZoo
checkers on every kind of shipped scenario, registration, spaces and units, the action
modes, the expert and the residual mode against the built-in law, the reward from the
engine's contacts, the vector env's autoreset, seeding and the policy law.
Stable-Baselines3's checker and PPO need the ``learn`` extra (torch): they are in
tests/learn/, which ``make test-learn`` runs."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import robosquad as rs
import robosquad.envs as envs
from robosquad.controllers import ControllerError, NeighborFollowing, context_of
from robosquad.envs.policy import FEATURES, save_policy

ROOT = Path(__file__).resolve().parents[1]
GRID = str(ROOT / "examples/groupB_grid6_eight.yaml")
COLUMN = str(ROOT / "examples/fig10_column_prediction.yaml")
OBSTACLES = str(ROOT / "examples/fig28_grid6_obstacles_single.yaml")
NOISY = {"sensing.robot.distance_variance": 0.01, "sensing.robot.angle_variance": 0.01,
         "sensing.obstacle.distance_variance": 0.001, "actuator.motion_error": 0.02}
#: one shipped scenario of each kind: column with prediction, grid on the "8", two
#: leaders and obstacles, events (a failure), a goal leader, no communication
KINDS = ["fig10_column_prediction", "groupB_grid6_eight", "fig29_grid6_obstacles_two_leader",
         "events_grid12_failure", "goal_wedge7_door", "estimation_no_communication"]


def _quiet_check_env(env):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the spaces are what the checker expects: no warning
        check_env(env, skip_render_check=True)


# ----------------------------------------------------------------------------- checkers
@pytest.mark.parametrize("name", KINDS)
def test_gymnasium_and_pettingzoo_checkers_pass_on_every_kind(name):
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    env = envs.make(name, api="gymnasium", max_steps=20)
    _quiet_check_env(env)
    env.close()
    parallel_api_test(envs.parallel_env(name, max_steps=15), num_cycles=20)
    parallel_seed_test(lambda: envs.parallel_env(name, max_steps=10))


# ----------------------------------------------------------------------------- registration
def test_registered_with_gymnasium_and_pettingzoo_entry_point():
    import gymnasium
    from gymnasium.vector import VectorEnv
    from pettingzoo import ParallelEnv

    env = gymnasium.make(envs.ENV_ID, scenario=COLUMN, max_steps=5)
    assert isinstance(env.unwrapped, envs.FormationEnv)
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    env.step(envs.expert_action(env))  # through gymnasium's wrappers
    env.close()
    vec = gymnasium.make_vec(envs.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                             scenario=COLUMN, max_steps=5)
    assert isinstance(vec, VectorEnv) and isinstance(vec.unwrapped, envs.FormationVectorEnv)
    assert vec.reset(seed=0)[0].shape == (3, 2 * 29)
    vec.close()
    par = envs.parallel_env(COLUMN, max_steps=5)
    assert isinstance(par, ParallelEnv) and par.possible_agents == ["robot_1", "robot_2"]


# ----------------------------------------------------------------------------- spaces, units
def test_spaces_are_what_learners_expect():
    env = envs.make(GRID, max_steps=30)
    assert env.possible_agents == [f"robot_{i}" for i in range(1, 6)]  # 0 leads
    box = env.action_space("robot_3")
    assert box.dtype == np.float32 and (box.low == -1).all() and (box.high == 1).all()
    ob = env.observation_space("robot_1")
    assert ob.dtype == np.float32 and ob.shape == (1 * 11 + 4 * 3 + 6,)
    assert np.isfinite(ob.low).all() and np.isfinite(ob.high).all()
    assert env.observation_space("robot_1") is env.observation_space("robot_1")
    obs, _ = env.reset(seed=0)
    for _ in range(30):
        obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
        assert all(ob.contains(o) for o in obs.values())
    env.close()
    # physical units: float64, the percepts' and the command's own units
    phys = envs.make(GRID, max_steps=5, units="physical")
    assert phys.observation_space("robot_1").dtype == np.float64
    # v_max = 0.5 m/s, omega up to 2 v_max / d with d = 0.3 m
    np.testing.assert_allclose(phys.action_space("robot_1").high, [0.5, 2 * 0.5 / 0.3])
    force = envs.make(GRID, max_steps=5, units="physical", action="force")
    # m v_max / dt = 5 kg * 0.5 m/s / 0.1 s; laterally 2 m l v_max / (d dt) with l = d/2
    np.testing.assert_allclose(force.action_space("robot_1").high, [25.0, 25.0])


def test_normalised_observation_is_the_physical_one_in_documented_scales():
    # robot 1 starts at (0, -1) facing +x; its leader 0 at the origin: 1 m away, 90 deg
    # left; the grid's spacing is 1 m, v_max 0.5 m/s
    phys = envs.make(GRID, max_steps=30, units="physical")
    norm = envs.make(GRID, max_steps=30)
    po, _ = phys.reset(seed=0)
    no, _ = norm.reset(seed=0)
    names = phys.layout.names()
    row = dict(zip(names, po["robot_1"], strict=True))
    assert row["leader0.visible"] == 1.0 and row["leader0.comm"] == 1.0
    assert row["leader0.d1"] == pytest.approx(1.0, abs=1e-12)
    assert row["leader0.alpha"] == pytest.approx(np.pi / 2, abs=1e-12)
    assert row["leader0.d2"] == pytest.approx(1.0) and row["leader0.gamma"] == pytest.approx(
        -np.pi / 2)
    nrow = dict(zip(names, no["robot_1"], strict=True))
    assert nrow["leader0.d1"] == pytest.approx(1.0, abs=1e-6)  # / spacing 1 m
    assert nrow["leader0.alpha"] == pytest.approx(0.5, abs=1e-6)  # / pi
    assert nrow["leader0.gamma"] == pytest.approx(-0.5, abs=1e-6)
    for _ in range(20):
        po, *_ = phys.step({a: np.array([0.25, 0.0]) for a in phys.agents})
        no, *_ = norm.step({a: np.array([0.5, 0.0], dtype=np.float32) for a in norm.agents})
    v = names.index("v")
    assert po["robot_1"][v] == pytest.approx(0.25)
    assert no["robot_1"][v] == pytest.approx(0.5)  # 0.25 m/s / v_max


# ----------------------------------------------------------------------------- action modes
def _speed_run(action, a, steps=40):
    env = envs.make(GRID, action=action, max_steps=steps)
    env.reset(seed=0)
    v = []
    for k in range(steps):
        act = np.array([a, 0.0] if k < 20 else [0.0, 0.0], dtype=np.float32)
        obs, *_ = env.step({r: act for r in env.agents})
        v.append(obs["robot_1"][env.layout.names().index("v")])
    env.close()
    return np.array(v)


def test_force_acts_through_the_dynamics_velocity_sets_the_velocity():
    vel = _speed_run("velocity", 0.4)
    force = _speed_run("force", 0.01)
    # velocity: 0.4 v_max = 0.2 m/s, reached within the wheels' acceleration limit
    # (2 m/s^2: 0.1 s), and a zero action stops the robot
    assert vel[19] == pytest.approx(0.4, abs=1e-6) and vel[-1] == 0.0
    # force: 1 % of the range adds 1 % of v_max each tick (0.1 m/s after 20 ticks) and
    # a zero force keeps the speed it has
    np.testing.assert_allclose(force[:20], 0.01 * np.arange(1, 21), atol=1e-6)
    np.testing.assert_allclose(force[20:], force[19], atol=1e-6)
    # the same actions move the robots differently in the two modes
    assert not np.allclose(_speed_run("force", 0.4), vel)


# ----------------------------------------------------------------------------- expert, residual
def _simulate_forces(sc, seed, steps):
    sim = rs.Simulation(sc, seed=seed)
    out = []
    for _ in range(steps):
        out.append(sim.step().total_force[0].copy())
    return np.array(out), sim


def test_expert_is_the_built_in_law_command_bit_for_bit():
    sc = rs.with_overrides(GRID, NOISY)
    steps = 120
    forces, _ = _simulate_forces(sc, 5, steps)
    env = envs.FormationEnv(sc, max_steps=steps, residual=True)
    vel = envs.FormationEnv(sc, max_steps=steps, units="physical")
    env.reset(seed=5)
    vel.reset(seed=5)
    agents = env.layout.agents
    gain = vel.task.actions.gain
    for k in range(steps):
        # the expert's command is the law's, bit for bit, at every tick of the run
        np.testing.assert_array_equal(env.task.driver.expert_force[0], forces[k][agents])
        assert not envs.expert_action(env).any()  # residual: the expert is a zero action
        # as a velocity command: the law's force in the actuator's units, u = F dt / m
        if k == 0:
            np.testing.assert_array_equal(envs.expert_action(vel).reshape(-1, 2),
                                          forces[k][agents] / gain)
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    env.close()
    vel.close()


@pytest.mark.parametrize("action", ["velocity", "force"])
def test_expert_actions_drive_the_team_as_the_law_does(action):
    sc = rs.with_overrides(GRID, NOISY)
    steps = 120
    forces, sim = _simulate_forces(sc, 5, steps)
    for units in ("physical", "normalised"):
        env = envs.FormationEnv(sc, max_steps=steps, action=action, units=units)
        env.reset(seed=5)
        for _ in range(steps):
            _, _, _, trunc, _ = env.step(envs.expert_action(env))
        assert trunc
        # to the rounding of the unit changes (F dt / m and back; float32 when normalised)
        tol = 1e-9 if units == "physical" else 1e-4
        np.testing.assert_allclose(env.task.driver.pose()[0], sim.pose, atol=tol)
        env.close()


@pytest.mark.parametrize("action", ["velocity", "force"])
def test_residual_with_a_zero_policy_is_neighbor_following(action):
    sc = rs.with_overrides(OBSTACLES, NOISY)
    steps = 300
    ref = rs.simulate(sc, seed=3, steps=steps).trajectory
    env = envs.FormationEnv(sc, max_steps=steps, action=action, residual=True)
    env.reset(seed=3)
    poses = [env.task.driver.pose()[0]]
    for _ in range(steps):
        _, _, _, trunc, _ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        poses.append(env.task.driver.pose()[0])
    assert trunc
    np.testing.assert_array_equal(np.array(poses), ref)
    env.close()


def test_thesis_controller_on_observations_only_reproduces_simulate():
    # The observation holds everything neighbor following reads: the law run on
    # percepts rebuilt from observations drives the team as in simulate (to the
    # rounding of the velocity command's unit change).
    sc = rs.with_overrides(GRID, {**NOISY, "communication.enabled": False})
    steps = 250
    from robosquad.engine import compile_team
    from robosquad.engine.model import pack
    from robosquad.scenario.model import SWITCH_NAMES

    env = envs.FormationEnv(sc, max_steps=steps, obstacle_slots=16, units="physical",
                            action="force", residual=True)
    team = compile_team(env.task.scenario)
    ctx = context_of(team, pack(team))
    nf = NeighborFollowing(ctx, {})
    memory = nf.init_memory(1)
    switches = {n: env.task.driver.sim.switch(n) for n in SWITCH_NAMES}
    layout = env.layout
    obs, _ = env.reset(seed=3)
    for k in range(steps):
        rows = obs.reshape(1, len(layout.agents), -1)
        p = envs.percepts_from_observation(rows, ctx, layout, tick=k, time=k * ctx.dt)
        cmd = nf.command(p, memory, layout.agents, switches)
        memory = cmd.memory
        # in residual force units: what the observed law commands less the expert's
        mine = cmd.value[0, layout.agents]
        np.testing.assert_array_equal(mine, env.task.driver.expert_force[0])
        obs, _, _, trunc, _ = env.step((mine - env.task.driver.expert_force[0]).ravel())
    assert trunc
    np.testing.assert_array_equal(env.task.driver.pose()[0],
                                  rs.simulate(sc, seed=3, steps=steps).trajectory[-1])
    env.close()


# ----------------------------------------------------------------------------- reward
def test_reward_is_minus_the_scaled_slot_error_and_the_penalties():
    env = envs.make(GRID, max_steps=5, effort_penalty=0.0, contact_penalty=0.0)
    env.reset(seed=0)
    zero = {a: np.zeros(2, dtype=np.float32) for a in env.agents}
    _, rew, _, _, infos = env.step(zero)
    # every follower starts on its slot and stands still; in one tick (0.1 s) a leader
    # moves at most 0.3 m/s * 0.1 s = 3 cm and turns 0.006 rad (6 mm at 1 m)
    for a in env.possible_agents:
        assert rew[a] == pytest.approx(-infos[a]["slot_error"])  # spacing 1 m
        assert 0.0 <= infos[a]["slot_error"] < 0.036
    env.close()
    # the spacing scales the slot error: the same grid at 2 m
    import yaml

    data = yaml.safe_load(Path(GRID).read_text(encoding="utf-8"))
    data["formation"]["spacing"] = 2.0
    wide = envs.make(data, max_steps=5, effort_penalty=0.0, contact_penalty=0.0)
    wide.reset(seed=0)
    _, rew, _, _, infos = wide.step(zero)
    for a in wide.possible_agents:
        assert rew[a] == pytest.approx(-infos[a]["slot_error"] / 2.0)
        assert infos[a]["slot_error_scaled"] == pytest.approx(infos[a]["slot_error"] / 2.0)
    env = envs.make(GRID, max_steps=5, effort_penalty=1.0, contact_penalty=0.0)
    env.reset(seed=0)
    _, _, _, _, infos = env.step({a: np.array([1.0, 0.0], dtype=np.float32)
                                  for a in env.agents})
    assert infos["robot_1"]["effort"] == pytest.approx(0.5)  # (1^2 + 0^2) / 2
    env.close()


def test_contacts_come_from_the_engine_and_end_the_episode_when_asked():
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
    env = envs.make(GRID, max_steps=200, terminate_on_collision=True, contact_penalty=3.0,
                    effort_penalty=0.0)
    env.reset(seed=0)
    for _ in range(40):
        acts = {a: np.zeros(2) for a in env.agents}
        acts["robot_4"] = np.array([1.0, 0.0])
        _, rew, term, trunc, infos = env.step(acts)
        if any(term.values()):
            break
    assert all(term.values()) and not any(trunc.values())
    assert infos["robot_4"]["contact"] == 1.0 and infos["robot_2"]["contact"] == 1.0
    assert infos["robot_1"]["contact"] == 0.0
    assert rew["robot_4"] == pytest.approx(-infos["robot_4"]["slot_error"] - 3.0)
    assert env.timestep >= 14  # 0.7 m at no more than 0.5 m/s takes 1.4 s
    # the engine counted the same contact
    assert env.task.driver.sim.last_info.contacts[0] >= 1
    env.close()


@pytest.mark.parametrize("mode", ["stop", "vanish"])
def test_contacts_count_only_robots_that_are_there(mode):
    # robot 2 fails at once; robot 4 then drives full ahead through robot 2's place. A
    # stopped robot is still there and is hit; a vanished one has left the world
    data = rs.load_scenario(GRID).model_dump(mode="json", exclude_none=True)
    data["events"] = [{"at": 0.1, "fail": {"robots": [2], "mode": mode}}]
    env = envs.make(data, max_steps=60, contact_penalty=1.0)
    env.reset(seed=0)
    hit = 0.0
    for _ in range(60):
        acts = {a: np.zeros(2) for a in env.agents}
        acts["robot_4"] = np.array([1.0, 0.0])
        _, _, _, _, infos = env.step(acts)
        hit = max(hit, infos["robot_4"]["contact"])
    assert hit == (1.0 if mode == "stop" else 0.0)
    env.close()


# ----------------------------------------------------------------------------- vector env
def test_vector_env_replicas_equal_lone_envs_and_autoreset_next_step():
    from gymnasium.vector import AutoresetMode, VectorEnv

    R, T = 3, 12
    vec = envs.make(GRID, api="vector", num_envs=R, max_steps=T, overrides=NOISY)
    assert isinstance(vec, VectorEnv)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = vec.reset(seed=20)
    assert obs.shape == (R, 5 * 29) and list(info["seed"]) == [20, 21, 22]
    assert vec.observation_space.contains(obs)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(T, R, 10)).astype(np.float32)
    rows = [obs]
    for k in range(T):
        obs, rew, term, trunc, info = vec.step(actions[k])
        rows.append(obs)
        assert rew.shape == (R,) and info["agent_rewards"].shape == (R, 5)
        assert info["_slot_error"].all()
        assert trunc.all() == (k == T - 1) and not term.any()
    # the step after the last resets every replica, ignores the actions, rewards 0
    again, rew, term, trunc, _ = vec.step(actions[0])
    assert (rew == 0).all() and not (term | trunc).any()
    names = vec.layout.names()
    assert (again.reshape(R, 5, -1)[..., names.index("v")] == 0).all()
    vec.close()
    for r in (0, 2):
        single = envs.make(GRID, api="gymnasium", max_steps=T, overrides=NOISY)
        o, _ = single.reset(seed=20 + r)
        np.testing.assert_array_equal(o, rows[0][r])
        for k in range(T):
            o, *_ = single.step(actions[k, r])
            np.testing.assert_array_equal(o, rows[k + 1][r])
        single.close()


def test_vector_env_same_step_autoreset():
    T = 4
    vec = envs.FormationVectorEnv(COLUMN, 2, max_steps=T, autoreset_mode="same_step")
    first, _ = vec.reset(seed=0)
    for _k in range(T):
        obs, rew, term, trunc, info = vec.step(vec.expert_action())
    assert trunc.all() and (rew != 0).all()
    assert info["_final_obs"].all() and info["final_obs"].shape == obs.shape
    assert not np.array_equal(info["final_obs"], obs)
    names = vec.layout.names()
    assert (obs.reshape(2, 2, -1)[..., names.index("v")] == 0).all()  # a new episode
    assert "slot_error" in info["final_info"]
    obs, rew, term, trunc, _ = vec.step(vec.expert_action())  # goes on, no empty step
    assert (rew != 0).all() and not trunc.any()
    with pytest.raises(ValueError, match="autoreset_mode"):
        envs.FormationVectorEnv(COLUMN, 2, autoreset_mode="disabled")


# ----------------------------------------------------------------------------- seeding
def _episode(env, seed, steps):
    obs, _ = env.reset(seed=seed)
    for a in env.possible_agents:
        env.action_space(a).seed(seed)
    out = [np.concatenate([obs[a] for a in env.possible_agents])]
    for _ in range(steps):
        acts = {a: env.action_space(a).sample() for a in env.agents}
        obs, rew, _, _, _ = env.step(acts)
        out.append(np.concatenate([obs[a] for a in env.possible_agents] +
                                  [np.array(list(rew.values()), dtype=np.float32)]))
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


def test_envs_run_no_thread():
    import threading

    before = threading.active_count()
    env = envs.make(GRID, max_steps=5)
    env.reset(seed=0)
    env.step({a: np.zeros(2) for a in env.agents})
    assert threading.active_count() == before
    env.close()
    src = (ROOT / "src/robosquad/envs").glob("*.py")
    for f in src:
        text = f.read_text(encoding="utf-8")
        assert "threading" not in text and "BaseException" not in text, f


# ----------------------------------------------------------------------------- policy law
def _weights(path, layout, hidden=4, seed=0, action="velocity"):
    rng = np.random.default_rng(seed)
    F = len(FEATURES)
    params = {"w1": rng.normal(0, 0.5, (F, hidden)), "b1": rng.normal(0, 0.1, hidden),
              "w2": rng.normal(0, 0.5, (hidden, 2)), "b2": np.zeros(2)}
    save_policy(path, params, layout, action=action)
    return params


@pytest.mark.parametrize("action", ["velocity", "force"])
def test_policy_law_in_simulate_equals_the_policy_in_the_env(tmp_path, action):
    from robosquad.envs.policy import PolicyLaw

    env = envs.FormationEnv(GRID, max_steps=60, overrides=NOISY, units="physical",
                            action=action)
    w = tmp_path / "p.npz"
    _weights(w, env.layout, action=action)
    data = rs.with_overrides(GRID, {**NOISY, "controller.law": "policy",
                                    "controller.laws.policy.weights": str(w)}).model_dump(
        mode="json", exclude_none=True)
    data["robots"][0]["law"] = "neighbor-following"  # the leader as in the environment
    sc = rs.load_scenario(data)
    law = PolicyLaw(env.task.driver.context, {"weights": str(w)})
    obs, _ = env.reset(seed=4)
    A = len(env.layout.agents)
    for _ in range(60):
        obs, *_ = env.step(law.act(obs.reshape(1, A, -1))[0].ravel())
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
    with pytest.raises(ValueError, match="units"):
        envs.make(GRID, units="imperial")
    with pytest.raises(TypeError, match="residual"):
        envs.make(GRID, residual="yes")
    with pytest.raises(ValueError, match="max_steps"):
        envs.make(GRID, max_steps=0)
    with pytest.raises(ValueError, match="effort_penalty"):
        envs.make(GRID, effort_penalty=-1)
    with pytest.raises(ValueError, match="render_mode"):
        envs.make(GRID, render_mode="video")
    with pytest.raises(ValueError, match="terminate_on_collision"):
        envs.make(GRID, api="vector", num_envs=2, terminate_on_collision=True)
    with pytest.raises(TypeError, match="not a robosquad"):
        envs.expert_action(object())
    env = envs.make(GRID, max_steps=2)
    with pytest.raises(ValueError, match="no action for agents"):
        env.reset(seed=0)
        env.step({"robot_1": np.zeros(2)})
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


@pytest.mark.slow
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
        if "stable_baselines3" in block:
            continue  # needs the learn extra: tests/learn/test_sb3.py runs it
        exec(compile(block, doc, "exec"), {})  # noqa: S102 - our own documentation


def test_shipped_policy_scenario_validates_from_another_folder(tmp_path, monkeypatch):
    """Its weights path names the shipped file even when robosquad runs elsewhere."""
    from robosquad.cli import main
    from robosquad.examples import examples_dir

    monkeypatch.chdir(tmp_path)
    path = examples_dir() / "learning" / "grid6_eight_policy.yaml"
    assert main(["validate", str(path)]) == 0
