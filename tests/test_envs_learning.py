"""ovruf.envs' options for learning (docs/learning.md): action_repeat, normalize_actions, the spec's
max_episode_steps and episode_statistics, each against an independent oracle: the same env at one
control step a step, the mapping worked by hand, the robot's own yaw, ovruf trials' records and
Gymnasium's own RecordEpisodeStatistics."""

import math
import time
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import RecordEpisodeStatistics
from gymnasium.wrappers.vector import RecordEpisodeStatistics as VectorRecordEpisodeStatistics

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.envs import ENV_ID, MethodPolicy, NavigateEnv, NavigateVectorEnv, max_episode_steps
from ovruf.navigation import parse_method
from ovruf.scenes.model import OpponentPath, Scenario, Segment

MAKE_ID = f"ovruf.envs:{ENV_ID}"


def _scene(start, target, *opponents, name="test"):
    paths = tuple(OpponentPath(p, (Segment(20.0, (0.0, 0.0)),)) for p in opponents)
    return Scenario(start, target, paths, name)


def _without_log(record: dict) -> dict:
    return {k: v for k, v in record.items() if k != "log"}


def _yaw(env) -> float:
    return float(env.unwrapped.core.state.theta[0])


# --- action_repeat ------------------------------------------------------------------------------


def test_a_held_torque_is_k_control_steps_of_that_torque_rewards_summed():
    rng = np.random.default_rng(1)
    k = 7
    held, plain = NavigateEnv(action_type="torque", action_repeat=k), NavigateEnv(action_type="torque")
    for seed in (2, 3):
        o_held, _ = held.reset(seed=seed)
        o_plain, _ = plain.reset(seed=seed)
        assert np.array_equal(o_held, o_plain)
        steps = 0
        while True:
            a = rng.uniform(-1.0, 1.0, 2).astype(np.float32)
            o_held, r_held, term, trunc, info = held.step(a)
            steps += 1
            total = None
            for _ in range(k):
                o_plain, r, p_term, p_trunc, p_info = plain.step(a)
                total = r if total is None else total + r
                if p_term or p_trunc:
                    break
            assert np.array_equal(o_held, o_plain) and r_held == total
            assert (term, trunc) == (p_term, p_trunc) and info["t"] == p_info["t"]
            if term or trunc:
                break
        assert info["record"] == p_info["record"]
        # the episode's env steps: its control steps (rows - 1) in periods of k, the last one short
        assert steps == math.ceil((info["record"]["steps"] - 1) / k)


def test_a_held_heading_keeps_its_direction_on_the_field_it_is_no_turn_rate():
    # one period of 1 s, turning on the spot toward 90 degrees to the left of the start heading
    env = NavigateEnv(scenario=_scene((-2.0, 0.0), (2.0, 0.0)), action_repeat=100)
    env.reset(seed=0)
    start = _yaw(env)
    _, _, terminated, truncated, info = env.step(np.array([math.pi / 2, 0.0], np.float32))
    assert not (terminated or truncated) and info["t"] == pytest.approx(1.0)
    # settled on the field direction chosen; the same relative heading held at each control step
    # would have kept turning it (the heading loop turns faster than 90 degrees a second)
    assert abs(math.remainder(_yaw(env) - (start + math.pi / 2), 2 * math.pi)) < 0.05
    spin = NavigateEnv(scenario=_scene((-2.0, 0.0), (2.0, 0.0)))
    spin.reset(seed=0)
    for _ in range(100):
        spin.step(np.array([math.pi / 2, 0.0], np.float32))
    assert abs(math.remainder(_yaw(spin) - (start + math.pi / 2), 2 * math.pi)) > 0.5


def test_a_held_heading_is_the_field_direction_given_at_every_control_step():
    k = 10
    held, plain = NavigateEnv(action_repeat=k), NavigateEnv()
    rng = np.random.default_rng(4)
    held.reset(seed=5)
    plain.reset(seed=5)
    while True:
        a = np.array([rng.uniform(-math.pi, math.pi), rng.uniform(0.0, 1.0)], np.float32)
        direction = _yaw(plain) + float(a[0])
        _, r_held, term, trunc, info = held.step(a)
        total, first = 0.0, True
        for _ in range(k):
            e = a[0] if first else math.remainder(direction - _yaw(plain), 2 * math.pi)
            _, r, p_term, p_trunc, p_info = plain.step(np.array([e, a[1]]))
            total, first = (r if first else total + r), False
            if p_term or p_trunc:
                break
        assert r_held == pytest.approx(total, abs=1e-12)
        if term or trunc:
            break
    assert p_term or p_trunc
    mine, theirs = info["record"], p_info["record"]
    assert mine["outcome"] == theirs["outcome"] and mine["steps"] == theirs["steps"]
    assert mine["path_length"] == pytest.approx(theirs["path_length"], rel=1e-9)


def test_the_vector_env_with_a_period_is_n_single_envs_autoresets_included():
    # a near target beside an opponent, and headings roughly at it: short episodes (success or
    # collision), so that each sub-env ends several and autoresets
    scene = _scene((-2.0, 0.0), (-1.2, 0.3), (-1.5, -0.4))
    kw = dict(action_repeat=20, normalize_actions=True, scenario=scene)
    vec = gym.make_vec(MAKE_ID, num_envs=3, vectorization_mode="vector_entry_point", **kw)
    singles = [NavigateEnv(**kw) for _ in range(3)]
    vo, _ = vec.reset(seed=[7, 8, 9])
    for i, env in enumerate(singles):
        assert np.array_equal(env.reset(seed=7 + i)[0], vo[i])
    rng = np.random.default_rng(0)
    done, records = [False] * 3, [[] for _ in range(3)]
    for k in range(60):
        actions = rng.uniform([-0.2, -1.0], [0.2, 1.0], (3, 2)).astype(np.float32)
        actions[:, 0] += np.arctan2(vo[:, 1], vo[:, 0]) / np.pi
        vo, vr, vterm, vtrunc, vinfo = vec.step(actions)
        for i, env in enumerate(singles):
            if done[i]:  # the vector env's autoreset step: the new episode's first state, reward 0
                o, info = env.reset()
                r, term, trunc, done[i] = 0.0, False, False, False
                assert vinfo["seed"][i] == info["seed"] and vinfo["t"][i] == 0.0
            else:
                o, r, term, trunc, info = env.step(actions[i])
                done[i] = term or trunc
                if done[i]:
                    assert vinfo["_record"][i] and vinfo["record"][i] == info["record"]
                    records[i].append(info["record"])
            assert np.array_equal(o, vo[i]), (i, k)
            assert (r, term, trunc) == (vr[i], vterm[i], vtrunc[i]), (i, k)
            assert vinfo["t"][i] == info["t"]
    assert all(len(rs) >= 2 for rs in records), [len(rs) for rs in records]  # autoresets, every sub-env
    assert {r["outcome"] for rs in records for r in rs} - {"success", "collision"} == set()


def test_a_period_under_a_perception_holds_the_heading_the_camera_shows():
    # each control step of the period steers relative to the heading shown then, the camera's (60 Hz
    # frames, late and noisy: info["seen"]), in the vector env as in the single env
    kw = dict(perception="realistic")
    k = 7
    held, plain, vec = NavigateEnv(action_repeat=k, **kw), NavigateEnv(**kw), NavigateVectorEnv(
        2, action_repeat=k, **kw)
    vo, _ = vec.reset(seed=[4, 9])
    assert np.array_equal(held.reset(seed=4)[0], vo[0])
    _, shown = plain.reset(seed=4)
    rng = np.random.default_rng(6)
    for step in range(60):
        a = np.stack([rng.uniform([-math.pi, 0.0], [math.pi, 1.0]) for _ in range(2)]).astype(np.float32)
        vo, vr, vterm, vtrunc, vinfo = vec.step(a)
        o, r, term, trunc, info = held.step(a[0])
        assert np.array_equal(o, vo[0]) and (r, term, trunc) == (vr[0], vterm[0], vtrunc[0]), step
        direction = shown["seen"]["robot_pose"][2] + float(a[0, 0])
        for j in range(k):
            e = a[0, 0] if j == 0 else math.remainder(direction - shown["seen"]["robot_pose"][2], 2 * math.pi)
            p_obs, _, p_term, p_trunc, shown = plain.step(np.array([e, a[0, 1]]))
            if p_term or p_trunc:
                break
        assert np.abs(p_obs - o).max() < 1e-5 and (p_term, p_trunc) == (term, trunc), step
        if term or trunc:
            assert info["record"] == vinfo["record"][0]
            assert info["record"]["steps"] == shown["record"]["steps"]
            break


# --- normalize_actions --------------------------------------------------------------------------


@pytest.mark.parametrize(("normalized", "native"), [
    ((0.5, 0.0), (math.pi / 2, 0.5)),
    ((-1.0, 1.0), (-math.pi, 1.0)),
    ((-0.25, -0.5), (-math.pi / 4, 0.25)),
    ((2.0, -3.0), (math.pi, 0.0)),  # clipped into [-1, 1] first
])
def test_a_normalised_action_is_its_heading_and_speed_worked_by_hand(normalized, native):
    scene = _scene((-2.0, -1.0), (2.0, 1.0), (0.5, 1.5))
    unit, rad = NavigateEnv(scenario=scene, normalize_actions=True), NavigateEnv(scenario=scene)
    assert unit.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    unit.reset(seed=0)
    rad.reset(seed=0)
    for _ in range(150):
        o_unit, r_unit, *_ = unit.step(np.array(normalized))
        o_rad, r_rad, *_ = rad.step(np.array(native))
        assert np.array_equal(o_unit, o_rad) and r_unit == r_rad


def test_with_normalised_actions_checkers_find_nothing_and_torques_are_unchanged():
    for action_type in ("heading", "torque"):
        env = gym.make(MAKE_ID, action_type=action_type, normalize_actions=True)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped, skip_render_check=True)
        assert [str(w.message) for w in caught] == []  # not even the heading's radians
        assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    torque = NavigateEnv(action_type="torque", normalize_actions=True)
    plain = NavigateEnv(action_type="torque")
    torque.reset(seed=1)
    plain.reset(seed=1)
    for a in ([0.3, -0.7], [1.0, 1.0], [-2.0, 0.5]):
        assert np.array_equal(torque.step(np.array(a))[0], plain.step(np.array(a))[0])


def test_method_policy_under_normalised_actions_is_still_ovruf_trials_bit_for_bit():
    theirs = run_trials([TrialSpec(parse_method("ovruf"), s) for s in (0, 1)])
    env = NavigateEnv(normalize_actions=True)
    policy = MethodPolicy("ovruf", env)
    for seed, engine in zip((0, 1), theirs, strict=True):
        obs, _ = env.reset(seed=seed)
        while True:
            action = policy(obs)
            assert env.action_space.contains(action)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        assert _without_log(info["record"]) == _without_log(engine)
    vec = NavigateVectorEnv(2, autoreset_mode="disabled", normalize_actions=True)
    policy = MethodPolicy("ovruf", vec)
    vec.reset(seed=[0, 1])
    records = {}
    while len(records) < 2:
        *_, info = vec.step(policy(None))
        records.update({int(i): info["record"][i] for i in np.flatnonzero(info.get("_record", []))})
    assert [_without_log(records[i]) for i in (0, 1)] == [_without_log(r) for r in theirs]


# --- the spec's max_episode_steps ---------------------------------------------------------------


def test_the_spec_holds_the_protocols_2000_control_steps_and_a_period_divides_them():
    assert gym.spec(ENV_ID).max_episode_steps == 2000  # 20 s at 100 Hz
    assert [max_episode_steps(k) for k in (1, 2, 3, 7, 2000)] == [2000, 1000, 667, 286, 1]
    env = gym.make(MAKE_ID, scenario=_scene((-2.0, 0.0), (2.0, 0.0)), action_repeat=7)
    assert env.spec.max_episode_steps == 2000 and env.unwrapped.max_episode_steps == 286
    env.reset(seed=0)
    for k in range(1, 287):  # standing still: the env's own 20 s, before make's TimeLimit(2000)
        _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        assert not terminated and truncated == (k == 286), k
    assert info["outcome"] == "timeout" and info["t"] == 20.0 and info["record"]["steps"] == 2001
    # make_vec hands the spec's count to the vector env, which takes it and says its own
    vec = gym.make_vec(MAKE_ID, num_envs=2, vectorization_mode="vector_entry_point", action_repeat=4)
    assert vec.unwrapped.max_episode_steps == 500 and vec.spec.max_episode_steps == 2000
    with pytest.raises(ValueError, match=r"max_episode_steps: expected None or an integer >= 500"):
        gym.make_vec(MAKE_ID, num_envs=2, vectorization_mode="vector_entry_point", action_repeat=4,
                     max_episode_steps=100)


# --- episode_statistics -------------------------------------------------------------------------


def test_the_single_envs_episode_statistics_are_record_episode_statistics_own():
    scene = _scene((-2.0, 0.0), (2.0, 0.0), (0.0, 0.1))
    ours = gym.make(MAKE_ID, scenario=scene, episode_statistics=True, action_repeat=3)
    theirs = RecordEpisodeStatistics(gym.make(MAKE_ID, scenario=scene, action_repeat=3))
    for seed in (0, 1):
        began = time.perf_counter()
        obs, info = ours.reset(seed=seed)
        theirs.reset(seed=seed)
        assert "episode" not in info
        steps = 0
        while True:
            a = np.array([math.atan2(obs[1], obs[0]), 0.8], np.float32)  # at the target, and the opponent
            obs, _, term, trunc, info = ours.step(a)
            *_, their_info = theirs.step(a)
            steps += 1
            if term or trunc:
                break
            assert "episode" not in info
        wall = time.perf_counter() - began
        mine, stats = info["episode"], their_info["episode"]
        assert mine["r"] == stats["r"] and mine["l"] == stats["l"] == steps
        assert isinstance(mine["r"], float) and isinstance(mine["l"], int) and isinstance(mine["t"], float)
        assert 0.0 < mine["t"] <= wall + 1e-6
    assert info["outcome"] == "collision"


@pytest.mark.parametrize("autoreset_mode", ["next_step", "disabled"])
def test_the_vector_envs_episode_statistics_are_the_vector_wrappers_own(autoreset_mode):
    # driving forward past a standing opponent, into it or a wall: episodes of a second or two
    kw = dict(num_envs=3, autoreset_mode=autoreset_mode, action_repeat=10, action_type="torque",
              scenario=_scene((-2.0, 0.0), (2.0, 0.0), (-1.5, 0.1)))
    ours = NavigateVectorEnv(episode_statistics=True, **kw)
    theirs = VectorRecordEpisodeStatistics(NavigateVectorEnv(**kw))
    ours.reset(seed=3)
    theirs.reset(seed=3)
    rng = np.random.default_rng(2)
    ended = 0
    for _ in range(60):
        a = rng.uniform(0.0, 1.0, (3, 2)).astype(np.float32)
        _, _, term, trunc, info = ours.step(a)
        *_, their_info = theirs.step(a)
        assert ("episode" in info) == ("episode" in their_info) == bool((term | trunc).any())
        if "episode" in info:
            assert np.array_equal(info["_episode"], their_info["_episode"])
            for key in ("r", "l"):
                assert np.array_equal(info["episode"][key], their_info["episode"][key]), key
            assert info["episode"]["l"].dtype.kind == "i" and (info["episode"]["t"] >= 0).all()
            assert (info["episode"]["l"][info["_episode"]] <= 200).all()  # 20 s in periods of 0.1 s
            ended += int(info["_episode"].sum())
            if autoreset_mode == "disabled":
                mask = info["_episode"]
                ours.reset(options={"reset_mask": mask})
                theirs.reset(options={"reset_mask": mask})
    assert ended >= 6


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"action_repeat": 0}, "action_repeat: must be 1..2000"),
    ({"action_repeat": 2.5}, "action_repeat: expected an integer"),
    ({"action_repeat": True}, "action_repeat: expected an integer"),
    ({"normalize_actions": "yes"}, "normalize_actions: expected True or False"),
    ({"episode_statistics": 1}, "episode_statistics: expected True or False"),
])
def test_bad_learning_options_are_refused_naming_them(kwargs, match):
    with pytest.raises(ValueError, match=match):
        NavigateEnv(**kwargs)
    with pytest.raises(ValueError, match=match):
        NavigateVectorEnv(2, **kwargs)
