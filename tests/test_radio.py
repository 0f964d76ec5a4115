"""The radio (range, latency, loss, fallback) and the fields of view.

The channel's statistics are checked against their closed forms over many ticks:
the loss rate within a binomial (independent loss) or Markov-chain (bursts)
confidence bound, the mean burst length within the bound of its geometric law.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from robosquad.engine import radio
from robosquad.engine.rng import seed_key
from robosquad.reference import radio as ref_radio
from robosquad.reference import rng as ref_rng

Z = 4.5  # two-sided bound: a correct model fails one check in ~150 000


def _run(seed, edge, ticks, loss):
    key = np.array(seed_key(seed), dtype=np.uint64)
    tg, tb, lb = radio.channel_parameters(loss)
    return radio.channel_run(key, edge, ticks, tg, tb, lb, np.zeros(ticks, dtype=np.bool_))


def _bursts(lost):
    """Lengths of the runs of consecutive losses."""
    x = np.concatenate([[0], lost.astype(np.int8), [0]])
    d = np.diff(x)
    return np.flatnonzero(d == -1) - np.flatnonzero(d == 1)


@pytest.mark.parametrize("p", [0.05, 0.3, 0.9])
def test_independent_loss_rate(p):
    n = 200_000
    lost = _run(7, 3, n, p)
    k = int(lost.sum())
    assert stats.binomtest(k, n, p).pvalue > 1e-5, (k / n, p)
    # independent: the mean run of losses is that of a geometric law, 1 / (1 - p)
    b = _bursts(lost)
    sd = math.sqrt(p) / (1 - p)  # of one run length
    assert abs(b.mean() - 1 / (1 - p)) < Z * sd / math.sqrt(len(b))


@pytest.mark.parametrize(("gb", "bg", "lb"), [(0.02, 0.2, 1.0), (0.1, 0.5, 1.0),
                                              (0.05, 0.1, 0.6)])
def test_burst_loss_rate_and_burst_length(gb, bg, lb):
    n = 400_000
    lost = _run(11, 0, n, {"p_good_to_bad": gb, "p_bad_to_good": bg, "loss_in_bad": lb})
    pi_bad = gb / (gb + bg)  # the chain's stationary share of bad ticks
    rate = lb * pi_bad
    # the variance of the bad-tick share of a two-state chain: pi (1 - pi) (1 + l) / (1 - l)
    # with l = 1 - gb - bg its second eigenvalue, over n ticks; plus the binomial part
    # of losing a bad tick's message with probability lb
    lam = 1.0 - gb - bg
    var = (lb * lb * pi_bad * (1 - pi_bad) * (1 + lam) / (1 - lam)
           + pi_bad * lb * (1 - lb)) / n
    assert abs(lost.mean() - rate) < Z * math.sqrt(var), (lost.mean(), rate)
    if lb == 1.0:
        # every bad tick loses its message: a burst is a stay in the bad state, a
        # geometric number of ticks with mean 1 / p_bad_to_good
        b = _bursts(lost)
        sd = math.sqrt(1 - bg) / bg
        assert abs(b.mean() - 1 / bg) < Z * sd / math.sqrt(len(b)), (b.mean(), 1 / bg)


def test_no_loss_draws_nothing_and_loses_nothing():
    assert not _run(1, 0, 1000, 0.0).any()
    assert _run(1, 0, 1000, 1.0).all()
    burst = {"p_good_to_bad": 1.0, "p_bad_to_good": 1.0, "loss_in_bad": 1.0}
    # good -> bad at once, then back: every other tick is lost
    assert (_run(1, 0, 100, burst) == (np.arange(100) % 2 == 0)).all()


@pytest.mark.parametrize("loss", [0.25, {"p_good_to_bad": 0.1, "p_bad_to_good": 0.3,
                                         "loss_in_bad": 0.8}])
def test_engine_channel_is_the_reference_channel(loss):
    ch = ref_radio.Channel.of(loss)
    for seed, edge in [(0, 0), (5, 7), (123456789, 2**20)]:
        got = _run(seed, edge, 3000, loss)
        key = ref_rng.key_of(seed)
        bad = False
        want = []
        for t in range(3000):
            bad, lost = ch.step(bad, key, t, edge)
            want.append(lost)
        assert (got == np.array(want)).all()


def test_channels_of_links_and_seeds_differ():
    a = _run(3, 0, 5000, 0.5)
    assert (a != _run(3, 1, 5000, 0.5)).any()
    assert (a != _run(4, 0, 5000, 0.5)).any()
    assert (a == _run(3, 0, 5000, 0.5)).all()


# ------------------------------------------------------------------ field of view
@pytest.mark.parametrize("fov", [1.0, 90.0, 120.0, 359.0])
def test_field_of_view_edges(fov):
    half = math.radians(fov) / 2.0
    for side in (1.0, -1.0):
        edge = side * half
        assert radio.in_view(edge, half) and ref_radio.in_view(edge, fov)
        out = side * math.nextafter(half, math.inf)
        assert not radio.in_view(out, half) and not ref_radio.in_view(out, fov)
        inside = side * math.nextafter(half, 0.0)
        assert radio.in_view(inside, half) and ref_radio.in_view(inside, fov)
    assert not radio.in_view(math.pi, half)
    assert radio.in_view(0.0, half)


def test_all_round_sees_everything():
    half = math.radians(360.0) / 2.0
    for b in (-math.pi, -3.0, 0.0, 3.0, math.pi):
        assert radio.in_view(b, half) and ref_radio.in_view(b, 360.0)


# ------------------------------------------------------------------ the rules, in the reference
def _turning_column(comm=None, n=2, steps=60, **extra):
    """Leader 0 drives a left arc; robot 1 follows 1 m behind (tests.helpers.column)."""
    from tests.helpers import column

    sc = column(n=n, steps=steps, **extra)
    sc["robots"][0]["path"] = {"mode": "speed-time",
                               "segments": [{"speed": 0.2, "turn_rate": 8.0, "duration": 1e5}]}
    sc["communication"] = {"enabled": True, **(comm or {})}
    sc["sensing"]["robot"]["occlusion"] = False
    return sc


def _reference_run(sc, steps):
    from robosquad.reference import ReferenceSimulation

    sim = ReferenceSimulation(sc)
    poses, speeds, infos = [sim.pose()], [[r.v for r in sim.robots]], []
    for _ in range(steps):
        infos.append(sim.step())
        poses.append(sim.pose())
        speeds.append([r.v for r in sim.robots])
    return np.array(poses), np.array(speeds), infos


@pytest.mark.parametrize("latency", [0, 1, 7])
def test_latency_is_exact(latency):
    from robosquad.reference.geometry import wrap_angle

    steps = 40
    poses, speeds, infos = _reference_run(_turning_column({"latency": latency}), steps)
    for t, info in enumerate(infos):
        if t < latency:  # nothing sent yet: the follower estimates
            assert math.isnan(info.message_age[0])
            continue
        assert info.message_age[0] == latency
        # the leader's heading and speed as they were `latency` ticks ago, against the
        # follower's heading now (no noise: the compass is the pose)
        want = wrap_angle(poses[t - latency, 0, 2] - poses[t, 1, 2])
        assert info.leader_beta[0] == pytest.approx(want, abs=1e-12)
        assert info.leader_speed[0] == speeds[t - latency][0]


def test_range_and_loss_silence_the_radio():
    _, _, far = _reference_run(_turning_column({"range": 0.5}), 5)
    assert all(math.isnan(i.message_age[0]) for i in far)  # 1 m apart, 0.5 m of radio
    _, _, near = _reference_run(_turning_column({"range": 1.5}), 5)
    assert all(i.message_age[0] == 0 for i in near)
    _, _, lost = _reference_run(_turning_column({"loss": 1.0}), 5)
    assert all(math.isnan(i.message_age[0]) for i in lost)


def test_fallback_last_ages_the_last_message():
    # the channel: good -> bad at once, back after one tick: every other message lost
    burst = {"model": "burst", "p_good_to_bad": 1.0, "p_bad_to_good": 1.0}
    _, _, est = _reference_run(_turning_column({"loss": burst}), 8)
    _, _, last = _reference_run(_turning_column({"loss": burst, "fallback": "last"}), 8)
    for t in range(8):
        if t % 2 == 0:  # lost
            assert math.isnan(est[t].message_age[0])
            if t > 0:
                assert last[t].message_age[0] == 1.0
        else:
            assert est[t].message_age[0] == 0 and last[t].message_age[0] == 0
    assert math.isnan(last[0].message_age[0])  # nothing heard before: estimate


def test_radio_occlusion_needs_the_line_of_sight():
    sc = _turning_column({"occlusion": True}, n=3)
    # robot 2 follows robot 0 through robot 1 (2 m ahead, robot 1 between them)
    sc["robots"][2]["follow"] = [{"robot": 0, "distance": 2.0, "angle": 180.0}]
    _, _, infos = _reference_run(sc, 1)
    assert infos[0].message_age[1] != infos[0].message_age[1]  # NaN: blocked
    assert infos[0].message_age[0] == 0
    sc["communication"]["occlusion"] = False
    _, _, infos = _reference_run(sc, 1)
    assert infos[0].message_age[1] == 0


def test_leader_outside_the_field_of_view_is_unseen():
    from tests.helpers import column

    sc = column(n=2, steps=1)
    sc["robots"][1]["pose"] = [-1.0, 0.5, 0.0]  # leader ahead, 26.6 degrees to the right
    for fov, seen in [(60.0, True), (53.0, False), (360.0, True)]:
        sc["sensing"]["robot"]["field_of_view"] = fov
        _, _, infos = _reference_run(sc, 1)
        assert infos[0].visible[0] is seen, fov
    sc["robots"][1]["pose"] = [1.0, 0.0, 0.0]  # leader straight behind
    sc["sensing"]["robot"]["field_of_view"] = 359.0
    _, _, infos = _reference_run(sc, 1)
    assert infos[0].visible[0] is False


def test_obstacle_outside_the_field_of_view_is_not_sensed():
    sc = {"schema_version": 1, "simulation": {"steps": 1},
          "sensing": {"obstacle": {"range": 2.0, "field_of_view": 90.0}},
          "robots": [{"id": 0, "pose": [0.0, 0.0, 0.0]},
                     {"id": 1, "pose": [1.0, 0.9, 0.0]},    # 42 degrees left: seen
                     {"id": 2, "pose": [-1.0, 0.0, 0.0]}]}  # behind: unseen
    _, _, infos = _reference_run(sc, 1)
    keys = sorted(rd.key for rd in infos[0].readings if rd.robot == 0)
    assert keys == [1]


# ------------------------------------------------------------------ engine = reference
def _everything_on(steps=120, fov=200.0):
    from tests.helpers import grid6

    sc = grid6(steps=steps, noise=0.001)
    sc["communication"] = {"enabled": True, "latency": 3, "fallback": "last", "range": 1.3,
                           "occlusion": True, "orientation_error": 0.05,
                           "loss": {"model": "burst", "p_good_to_bad": 0.1,
                                    "p_bad_to_good": 0.3, "loss_in_bad": 0.9}}
    sc["sensing"]["robot"]["field_of_view"] = fov
    sc["sensing"]["obstacle"] = {"field_of_view": 120.0, "distance_variance": 0.0001}
    sc["sensing"]["compass"] = {"variance": 0.0004}
    sc["world"] = {"obstacles": [{"ngon": {"center": [4.0, -0.6], "radius": 0.3,
                                           "sides": 6}}]}
    sc["events"] = [
        {"at": 3.0, "communication": {"loss": 0.4, "latency": 6, "fallback": "estimate"}},
        {"at": 6.0, "fail": {"robots": [1]}},
        {"at": 8.0, "communication": {"range": None, "occlusion": False}},
    ]
    return sc


def test_engine_is_the_reference_with_every_radio_and_view_option_on():
    import robosquad as rs
    from robosquad.reference import ReferenceSimulation

    sc = _everything_on()
    for seed in (3, 8):
        res = rs.simulate(sc, seed=seed)
        ref = ReferenceSimulation(sc, seed=seed).run()
        assert np.abs(res.trajectory - ref.pose).max() < 1e-9
    # the options did something: the run differs from the perfect radio's, all round
    perfect = {k: v for k, v in sc.items() if k not in ("communication", "events")}
    perfect["sensing"] = {**sc["sensing"], "robot": {**sc["sensing"]["robot"],
                                                     "field_of_view": 360.0}}
    assert np.abs(rs.simulate(perfect, seed=3).trajectory - res.trajectory).max() > 1e-3


def test_radio_batch_is_lone_and_threads_change_nothing():
    import robosquad as rs

    sc = _everything_on(steps=80)
    batch = rs.simulate_batch(sc, seeds=[3, 8, 11])
    for k, seed in enumerate((3, 8, 11)):
        lone = rs.simulate(sc, seed=seed)
        assert (batch[k].trajectory == lone.trajectory).all()
    two = rs.simulate(sc, seed=8, threads=2)
    assert (two.trajectory == batch[1].trajectory).all()


def test_perfect_radio_keeps_the_fused_tick():
    from robosquad.engine import compile_model
    from robosquad.scenario import load_scenario
    from tests.helpers import grid6

    assert compile_model(load_scenario(grid6())).fused
    sc = grid6()
    sc["communication"]["loss"] = 0.1
    assert not compile_model(load_scenario(sc)).fused


def test_a_radio_run_restores_from_a_checkpoint_bit_for_bit():
    import robosquad as rs

    sc = _everything_on(steps=60)
    sim = rs.Simulation(sc, seed=5)
    sim.step(25)
    cp = sim.checkpoint()
    sim.step(20)
    after = sim.pose
    sim.restore(cp)
    sim.step(20)
    assert (sim.pose == after).all()
    assert "@radio" in sim.state.memory
    # a perfect radio made lossy by a live event: its checkpoint carries the radio's
    # memory, and a fresh simulation of the scenario restores it
    from tests.helpers import column

    live = rs.Simulation(column(n=3, steps=50), seed=1)
    live.step(5)
    live.apply({"at": 0, "communication": {"loss": 0.5, "fallback": "last"}})
    live.step(5)
    cp = live.checkpoint()
    live.step(10)
    fresh = rs.Simulation(column(n=3, steps=50), seed=1)
    fresh.restore(cp)
    fresh.step(10)
    assert (fresh.pose == live.pose).all()


# ------------------------------------------------------------------ files, events, sweeps
@pytest.mark.parametrize(("edit", "expected"), [
    ({"communication": {"loss": 1.5}}, "communication.loss: expected a value less than or"),
    ({"communication": {"loss": True}}, "communication.loss: expected a number"),
    ({"communication": {"loss": {"model": "burst", "p_good_to_bad": 0.1}}},
     "communication.loss.p_bad_to_good: required field is missing"),
    ({"communication": {"loss": {"model": "burst", "p_good_to_bad": 0.1, "p_bad_to_good": 0}}},
     "communication.loss.p_bad_to_good: expected a value greater than 0"),
    ({"communication": {"latency": 2.5}}, "communication.latency"),
    ({"communication": {"fallback": "guess"}}, "communication.fallback"),
    ({"communication": {"range": 0}}, "communication.range: expected a value greater than 0"),
    ({"sensing": {"robot": {"field_of_view": 400}}},
     "sensing.robot.field_of_view: expected a value less than or equal to 360"),
    ({"sensing": {"obstacle": {"field_of_view": 0}}}, "sensing.obstacle.field_of_view"),
    ({"events": [{"at": 1, "communication": {"loss": 0.2, "robots": [1]}}]},
     "the radio settings apply to every robot"),
    ({"events": [{"at": 1, "communication": {}}]}, "expected 'on' or a radio setting"),
    ({"events": [{"at": 1, "communication": {"latency": None}}]}, "latency: expected a value"),
])
def test_bad_radio_fields_name_their_path(edit, expected):
    from robosquad.scenario import ScenarioError, load_scenario
    from tests.helpers import column

    sc = column(n=2, steps=5)
    for k, v in edit.items():
        sc[k] = {**sc.get(k, {}), **v} if isinstance(v, dict) else v
    with pytest.raises(ScenarioError) as err:
        load_scenario(sc)
    assert expected in str(err.value)


def test_radio_fields_are_dotted_paths_for_overrides_and_events():
    import robosquad as rs
    from robosquad.engine import Engine
    from robosquad.scenario import load_scenario
    from tests.helpers import column

    sc = rs.with_overrides(column(n=2, steps=5), {
        "communication.loss": {"model": "burst", "p_good_to_bad": 0.2, "p_bad_to_good": 0.5},
        "communication.latency": 4, "communication.range": 3.0,
        "communication.fallback": "last", "sensing.robot.field_of_view": 90.0})
    assert sc.communication.loss.p_bad_to_good == 0.5 and sc.communication.latency == 4
    sc = rs.with_overrides(sc, {"communication.loss.p_bad_to_good": 0.25})
    assert sc.communication.loss.p_bad_to_good == 0.25
    # a live event: a longer latency than the run's buffer is refused, the rest applied
    eng = Engine(load_scenario(column(n=2, steps=5)))
    with pytest.raises(ValueError, match="message buffer"):
        eng.apply({"at": 0, "communication": {"latency": 3}})
    eng.apply({"at": 0, "communication": {"loss": 1.0, "fallback": "last"}})
    assert not eng.model.fused and eng.model.team.channel == (1.0, 1.0, 1.0)
    eng.step()  # a run whose radio was perfect gets the radio's memory


def test_a_compare_spec_varies_the_radio():
    from robosquad.compare import parse_compare, plan_compare

    spec = parse_compare({
        "name": "radio", "controllers": {
            "perfect": {"law": "neighbor-following"},
            "lossy": {"law": "neighbor-following",
                      "overrides": {"communication.loss": 0.3, "communication.fallback": "last",
                                    "communication.latency": 5}}},
        "scenarios": {"thesis": {"groups": ["B"], "paths": ["8"]}},
        "replicates": 2, "steps": 20}, "spec")
    plan = plan_compare(spec, Path("."), "spec")
    assert plan.runs == 2 * 2


# ------------------------------------------------------------------ the study
def test_study_burst_channels_have_the_stated_rate_and_burst_length():
    from robosquad.experiments.radio import BURST_RATE, burst_loss

    for mean in (1.0, 2.0, 5.0, 20.0):
        ch = burst_loss(mean)
        g, b = ch["p_good_to_bad"], ch["p_bad_to_good"]
        assert g / (g + b) == pytest.approx(BURST_RATE) and 1 / b == pytest.approx(mean)
        lost = _run(2, 0, 300_000, ch)
        assert abs(lost.mean() - BURST_RATE) < 0.01


def test_study_cells_validate_and_the_findings_follow_the_numbers():
    from robosquad.experiments import radio as study
    from robosquad.scenario import load_scenario

    cells = study.plan(quick=True)
    for _, _, sc in cells:
        load_scenario(sc)
    axes = {what["axis"] for _, what, _ in cells}
    assert axes == {"estimation", "loss", "burst", "latency", "fov"}
    # a made-up study: the radio's E_ave rises with loss through 0.3 between 0.2 and 0.5
    assert study.overtake([(0.0, 0.1, 0), (0.2, 0.2, 0), (0.5, 0.5, 0)], 0.3) == \
        pytest.approx(0.3)
    assert study.overtake([(0.0, 0.1, 0), (0.9, 0.2, 0)], 0.3) is None
    assert study.overtake([(0.0, 0.4, 0), (0.9, 0.5, 0)], 0.3) == 0.0
    results = {}
    for key, what, _ in cells:
        level = what.get("level", 0.0)
        mean = {"estimation": 0.2 if what.get("window") == 1 else 0.1,
                "fov": {"single": 1.0, "two_leader": 0.75, "complete": 0.72}.get(
                    what.get("graph"), 0.0)}.get(what["axis"], 0.05 + 0.2 * level)
        results[key] = {**what, "mean": mean, "sem": 0.0}
    f = study.findings(results)
    assert f["grid6_8"]["loss/last"]["window5"] == pytest.approx(0.25)
    assert f["fov"]["120"]["two_leader_vs_single"] == pytest.approx(-0.25)
    text = study.report({"_meta": {"quick": True, "seeds": [1, 2], "noise": study.NOISE},
                         "findings": f})
    assert "window 5 at 0.25 loss" in text and "-25%" in text


def test_reproduce_radio_refuses_options_it_does_not_take(tmp_path, capsys):
    from robosquad.cli import main as cli_main

    assert cli_main(["reproduce", "radio", "--out", str(tmp_path), "--workers", "2"]) == 2
    assert "--workers: not for `reproduce radio`" in capsys.readouterr().err


def test_the_viewer_scene_carries_the_fields_of_view():
    from robosquad.scenario import load_scenario
    from robosquad.viewer.session import Session
    from tests.helpers import column

    sc = column(n=2, steps=5)
    sc["sensing"]["robot"]["field_of_view"] = 120.0
    scene = Session(load_scenario(sc), "cone").scene()
    assert scene["fovs"] == [120.0, 360.0]


@pytest.mark.parametrize("law", ["unit-center", "neighbor-referenced"])
def test_slot_laws_see_through_the_cone_and_hear_the_lossy_radio_as_the_reference(law):
    import robosquad as rs
    from robosquad.engine import Engine
    from robosquad.reference import ReferenceSimulation

    sc = rs.load_scenario("examples/fig18_row_right_turn_obstacles.yaml")
    sc = rs.with_overrides(sc, {
        "controller.law": law, "simulation.steps": 150, "sensing.robot.angle_variance": 0.001,
        "sensing.robot.field_of_view": 150.0, "sensing.obstacle.field_of_view": 200.0,
        "communication.loss": 0.4, "communication.latency": 2, "communication.fallback": "last"})
    eng = Engine(sc, seeds=[4])
    ref = ReferenceSimulation(sc, seed=4)
    for _ in range(150):
        eng.step()
        ref.step()
    np.testing.assert_allclose(eng.state.pose[0], ref.pose(), rtol=0, atol=1e-9)
