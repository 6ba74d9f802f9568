"""ovruf.envs, one env: Gymnasium's checker, the registration, the observation, actions, reward,
episode ends, seeding, rendering, opponent behaviours (a user's) and the refusals (docs/envs.md).
The vector env and the reference methods are in test_envs_vector.py."""

import math
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ovruf
from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.envs import ENV_ID, MethodPolicy, NavigateEnv, RewardParams
from ovruf.errors import UserError
from ovruf.navigation import parse_method
from ovruf.scenes.draw import protocol_scenario
from ovruf.scenes.model import OpponentPath, Scenario, Segment
from ovruf.util import plugins
from ovruf.video.render import ComparisonRenderer, TrialLog

MAKE_ID = f"ovruf.envs:{ENV_ID}"
KEEPER = Path(__file__).resolve().parent.parent / "examples" / "plugins" / "keeper.py"
# the one warning check_env gives, by design: the heading action is in radians, not [-1, 1]
HEADING_WARNING = "we recommend using a symmetric and normalized space"


def _standing(*points):
    return tuple(OpponentPath(p, (Segment(20.0, (0.0, 0.0)),)) for p in points)


def _scene(start, target, *opponents, name="test"):
    return Scenario(start, target, _standing(*opponents), name)


@pytest.mark.parametrize("action_type", ["heading", "torque"])
@pytest.mark.parametrize("observation_type", ["box", "dict"])
def test_gymnasium_check_env_passes(action_type, observation_type):
    env = gym.make(MAKE_ID, action_type=action_type, observation_type=observation_type)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # rendering (half a second of EGL for a renderer) is checked below against ovruf render's own
        check_env(env.unwrapped, skip_render_check=True)
    messages = [str(w.message) for w in caught]
    expected = [HEADING_WARNING] if action_type == "heading" else []
    assert [m for m in messages if not any(e in m for e in expected)] == []
    assert env.observation_space == env.unwrapped.observation_space
    env.close()


def test_normalised_heading_actions_pass_check_env_without_a_warning():
    env = gym.make(MAKE_ID, normalize_actions=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    assert [str(w.message) for w in caught] == []
    env.close()


@pytest.mark.parametrize("behavior", ["pursue", "orca"])
def test_gymnasium_check_env_passes_with_reacting_opponents(behavior):
    env = NavigateEnv(opponent_behavior=behavior)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)  # its determinism checks: a seed gives one episode
    assert [str(w.message) for w in caught if HEADING_WARNING not in str(w.message)] == []
    assert env.config.opponent_behavior == behavior


def _episode(env, policy, seed):
    """The record and log of the policy's episode on seed."""
    obs, _ = env.reset(seed=seed)
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            return info["record"], env.unwrapped.core.ended[0].log


def _without_log(record: dict) -> dict:
    return {k: v for k, v in record.items() if k != "log"}


class Still:
    """A user's opponents: each stands at its scene's start, whatever its path says."""

    name = "still"

    def __init__(self, setup):
        self.start = np.zeros((setup.nsim, setup.k, 2))

    def initialize_episode(self, slots, scenes, seeds):
        self.start[slots] = [[p.start for p in sc.scenario.opponents] for sc in scenes]
        return self.start[slots]

    def command(self, state):
        pos = self.start[state.sel]
        return pos, np.zeros_like(pos)


def test_a_users_behaviour_registered_here_moves_the_envs_opponents_as_the_engines():
    ovruf.register_behavior("still", Still, summary="opponents that stand at their starts")
    env = NavigateEnv(opponent_behavior="still")
    policy = MethodPolicy("ruf", env)
    theirs = run_trials([TrialSpec(parse_method("ruf"), seed, None, "still") for seed in (0, 1)])
    for seed, engine in enumerate(theirs):
        record, log = _episode(env, policy, seed)
        assert record["opponent_behavior"] == "still" and _without_log(record) == _without_log(engine)
        # the opponents never left their starts, where the scene's paths would have moved them
        starts = np.array([p.start for p in protocol_scenario(seed).opponents])
        assert np.abs(log["opp_pos"] - starts).max() < 2e-3
    # and the plugin of examples/: its keepers slide along their own x, toward the robot's y
    plugin = plugins.load_plugin(str(KEEPER))
    try:
        env = NavigateEnv(opponent_behavior="keeper")
        record, log = _episode(env, MethodPolicy("ovruf", env), 3)
        engine = run_trials([TrialSpec(parse_method("ovruf"), 3, None, "keeper")])[0]
    finally:
        plugins.unload(plugin)
    assert _without_log(record) == _without_log(engine) and record["opponent_behavior"] == "keeper"
    travel = np.ptp(log["opp_pos"], axis=0)  # (K, 2): how far each opponent went along x and y
    assert travel[:, 0].max() < 2e-3 < travel[:, 1].min()


class Broken(Still):
    name = "broken"

    def command(self, state):
        raise KeyError("no such opponent")


def test_a_broken_users_behaviour_is_a_one_line_error_naming_it():
    ovruf.register_behavior("broken", Broken)
    env = NavigateEnv(opponent_behavior="broken")
    env.reset(seed=0)
    with pytest.raises(UserError, match="opponent behaviour broken: command: ") as caught:
        env.step(np.zeros(2, np.float32))
    assert "\n" not in str(caught.value) and "KeyError: 'no such opponent'" in str(caught.value)


def test_a_bad_behaviour_name_is_a_one_line_error_listing_the_known_ones():
    ovruf.register_behavior("still", Still)
    for bad, match in (("chase", "opponent_behavior: behavior: unknown opponent behavior 'chase'; "
                                 "known opponent behaviors: scripted, pursue, orca, still; a plugin may .*"),
                       (3, "opponent_behavior: expected an opponent behaviour's name \\(scripted, pursue, "
                           "orca, still\\), got 3")):
        with pytest.raises(ValueError, match=f"^{match}$") as caught:
            gym.make(MAKE_ID, opponent_behavior=bad)
        assert "\n" not in str(caught.value)


def test_a_fixed_scenes_own_behaviour_is_the_default_and_a_keyword_wins():
    # the opponent's path leads away from the robot, to the right; a pursuer turns back for it
    away = OpponentPath((0.0, 1.0), (Segment(3.0, (0.3, 0.0)), Segment(17.0, (0.0, 0.0))))
    scene = Scenario((-2.0, 0.0), (2.0, 0.0), (away,), "asks", opponent_behavior="pursue")
    gap = {}
    for kw in ({}, {"opponent_behavior": "scripted"}):
        env = NavigateEnv(scenario=scene, **kw)
        obs, _ = env.reset(seed=0)
        for _ in range(300):  # the robot stands still for 3 s
            obs, _, _, _, info = env.step(np.zeros(2, np.float32))
        gap[env.config.opponent_behavior] = math.hypot(obs[4], obs[5])
        # a frame of the running episode names reacting opponents on its clock line, as ovruf render's
        assert TrialLog.load(env.core.episode_log(0)).behavior == env.config.opponent_behavior
    start = math.dist((-2.0, 0.0), (0.0, 1.0))
    assert gap["pursue"] < start - 0.2 and gap["scripted"] > start + 0.2, gap
    with pytest.raises(ValueError, match="scenario 'odd': opponent_behavior: behavior: unknown opponent"):
        NavigateEnv(scenario=Scenario((-2.0, 0.0), (2.0, 0.0), name="odd", opponent_behavior="chase"))


def test_a_timestep_of_its_own_gives_ovruf_runs_trials_at_that_step():
    env = NavigateEnv(timestep=0.001, opponent_behavior="pursue")
    assert env.core.substeps == 10 and env.core.dt == 0.01  # a step is still one 10 ms control step
    policy = MethodPolicy("ovruf", env)
    ours = [_episode(env, policy, seed)[0] for seed in (0, 1)]
    theirs = ovruf.run(["ovruf"], seeds=[0, 1], timestep=0.001, opponent_behavior="pursue").records
    assert [r["timestep"] for r in ours] == [0.001, 0.001]
    for mine, run in zip(ours, theirs, strict=True):  # ovruf.run's also carry the run's identity
        assert {k: run[k] for k in mine if k != "log"} == _without_log(mine)
    # and the physics did change: the same trial at 2 ms drives another path
    two_ms = NavigateEnv(opponent_behavior="pursue")
    record = _episode(two_ms, MethodPolicy("ovruf", two_ms), 0)[0]
    assert record["timestep"] == 0.002 and record["path_length"] != ours[0]["path_length"]


def test_import_ovruf_alone_does_not_import_gymnasium_and_make_needs_no_import_of_ours():
    code = ("import sys, ovruf, ovruf.engine.batch, ovruf.navigation, ovruf.cli\n"
            "assert 'gymnasium' not in sys.modules and 'ovruf.envs' not in sys.modules\n"
            "import gymnasium\n"
            f"env = gymnasium.make({MAKE_ID!r})\n"
            "obs, info = env.reset(seed=0)\n"
            "assert info['scenario'] == 'protocol:0' and obs.shape == (19,), (info, obs.shape)\n"
            "assert gymnasium.spec('ovruf/Navigate-v0').vector_entry_point == "
            "'ovruf.envs.vector:NavigateVectorEnv'\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr


def test_the_observation_element_by_element_in_the_robot_frame():
    # facing +y (start to target straight up): the world's +x is the robot's right, -y its back
    scene = _scene((0.0, -1.5), (0.0, 1.5), (1.0, -1.5), (-0.5, 0.0), (0.0, -0.9), name="up")
    env = NavigateEnv(scenario=scene, observed_opponents=4)
    obs, info = env.reset(seed=0)
    assert info == {"seed": 0, "scenario": "up", "t": 0.0, "case": 0}
    assert obs.dtype == np.float32 and obs.shape == (4 + 5 * 4,)
    expected = [3.0, 0.0, 0.0, 0.0,  # target 3 m ahead; at rest
                0.6, 0.0, 0.0, 0.0, 1.0,  # (0, -0.9): 0.6 m ahead
                0.0, -1.0, 0.0, 0.0, 1.0,  # (1, -1.5): 1 m to the right
                1.5, 0.5, 0.0, 0.0, 1.0,  # (-0.5, 0): 1.58 m, ahead and to the left
                0.0, 0.0, 0.0, 0.0, 0.0]  # padding
    np.testing.assert_allclose(obs, expected, atol=1e-6)
    # driving straight ahead past standing opponents: their velocity relative to the robot is minus
    # the robot's, and the target comes nearer by the distance driven
    for _ in range(40):
        obs, *_ = env.step(np.array([0.0, 1.0], np.float32))
    v = obs[2]
    assert v > 0.3
    np.testing.assert_allclose(obs[4 + 2], -v, atol=1e-5)
    np.testing.assert_allclose(obs[4 + 5 + 2], -v, atol=1e-5)
    assert obs[0] < 3.0 - 0.1 and abs(obs[1]) < 1e-3


def test_the_dict_observation_holds_the_box_values():
    box, dct = NavigateEnv(observed_opponents=2), NavigateEnv(observed_opponents=2, observation_type="dict")
    a, _ = box.reset(seed=4)
    b, _ = dct.reset(seed=4)
    for _ in range(30):
        flat = np.concatenate([b["target"], b["robot"],
                               np.column_stack([b["opponents"], b["opponent_mask"]]).ravel()])
        assert np.array_equal(a, flat)
        action = np.array([0.4, 0.8], np.float32)
        a, *_ = box.step(action)
        b, *_ = dct.step(action)
    assert set(b) == {"target", "robot", "opponents", "opponent_mask"}
    assert dct.observation_space.contains(b)


def test_the_nearest_opponents_come_first():
    scene = _scene((-2.0, 0.0), (2.0, 0.0), (1.5, 0.0), (-1.0, 0.0), (0.0, 0.0))
    obs, _ = NavigateEnv(scenario=scene, observed_opponents=2).reset(seed=0)
    assert obs.shape == (14,)
    np.testing.assert_allclose(obs[[4, 9]], [1.0, 2.0], atol=1e-6)  # the third, 3.5 m off, is left out


def test_a_seed_is_its_protocol_scene_and_an_option_a_fixed_one():
    env = NavigateEnv()
    obs, info = env.reset(seed=5)
    sc = protocol_scenario(5)
    assert info["scenario"] == "protocol:5" and info["seed"] == 5
    np.testing.assert_allclose(obs[0], math.dist(sc.start, sc.target), rtol=1e-6)
    first = obs.copy()
    _, drawn = env.reset()
    assert drawn["scenario"] == f"protocol:{drawn['seed']}"
    again, _ = env.reset(seed=5)
    assert np.array_equal(again, first)
    assert env.reset()[1]["seed"] == drawn["seed"]  # the unseeded reset after seed 5, again
    one = NavigateEnv(scenario="crossing")
    assert one.config.n_opponents == 1 and one.observation_space.shape == (9,)
    _, info = one.reset(seed=3)
    assert info["scenario"] == "crossing" and info["seed"] == 3
    _, info = one.reset(options={"scenario": "head_on"})
    assert info["scenario"] == "head_on"
    with pytest.raises(ValueError, match=r"options\['scenario'\].*1 opponent"):
        env.reset(options={"scenario": "crossing"})


def test_actions_turn_and_drive_the_robot_the_way_they_say():
    scene = _scene((-2.0, 0.0), (2.0, 0.0))
    heading = NavigateEnv(scenario=scene)
    obs, _ = heading.reset(seed=0)
    obs, *_ = heading.step(np.array([math.pi / 2, 0.0], np.float32))
    assert obs[3] > 0  # a heading to the left turns the robot counter-clockwise
    for _ in range(100):  # face the field's +y on the spot: the heading is relative to the robot's
        bearing = math.atan2(obs[1], obs[0])  # of the target, straight along +x: minus the yaw
        obs, *_ = heading.step(np.array([math.pi / 2 + bearing, 0.0], np.float32))
    # the target, ahead at the start, is now on the right
    np.testing.assert_allclose(obs[:2], [0.0, -4.0], atol=0.02)
    assert abs(obs[2]) < 0.01 and abs(obs[3]) < 0.05  # speed 0: it turned without driving
    torque = NavigateEnv(scenario=scene, action_type="torque")
    torque.reset(seed=0)
    for _ in range(20):
        obs, *_ = torque.step(np.array([1.0, 1.0], np.float32))
    assert obs[2] > 0.2 and abs(obs[3]) < 0.05  # both wheels forward: straight ahead
    for _ in range(20):
        obs, *_ = torque.step(np.array([-1.0, 1.0], np.float32))
    assert obs[3] > 1.0  # right wheel forward, left back: counter-clockwise


def test_reward_sums_to_its_parts_and_episodes_end_as_the_protocol_says():
    reward = RewardParams(progress=2.0, success=5.0, collision=3.0, wall=4.0, time=0.5)
    # straight at a standing opponent: a collision; straight at a near target: a success
    for scene, outcome, bonus in (
            (_scene((-2.0, 0.0), (2.0, 0.0), (-1.0, 0.0)), "collision", -3.0),
            (_scene((-2.0, 0.0), (-1.0, 0.3)), "success", 5.0)):
        env = NavigateEnv(scenario=scene, reward=reward)
        obs, _ = env.reset(seed=0)
        d0, total, steps = math.dist(scene.start, scene.target), 0.0, 0
        while True:
            obs, r, terminated, truncated, info = env.step(np.array([math.atan2(obs[1], obs[0]), 1.0]))
            total, steps = total + r, steps + 1
            if terminated or truncated:
                break
        assert terminated and not truncated and info["outcome"] == outcome
        expected = 2.0 * (d0 - math.hypot(obs[0], obs[1])) - 0.5 * 0.01 * steps + bonus
        assert total == pytest.approx(expected, abs=1e-5)
        record = info["record"]
        assert record["outcome"] == outcome and record["steps"] == steps + 1
        assert record["method"] == "policy" and record["case_shares"] is None
        assert info["time_to_goal"] == (pytest.approx(steps * 0.01) if outcome == "success" else None)
        with pytest.raises(RuntimeError, match="reset"):
            env.step(np.zeros(2))


def test_the_time_limit_truncates_at_20_s():
    env = NavigateEnv(scenario=_scene((-2.0, 0.0), (2.0, 0.0)))
    env.reset(seed=0)
    for k in range(1, 2001):
        _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))  # standing still
        assert not terminated and truncated == (k == 2000)
    assert info["outcome"] == "timeout" and info["t"] == 20.0 and info["time_to_goal"] is None
    assert info["record"]["steps"] == 2001 and info["record"]["sim_time"] == 20.0


def test_rgb_array_draws_the_panel_ovruf_render_draws(tmp_path):
    scene = _scene((-2.0, 0.0), (-1.0, 0.3), (0.0, 1.0))
    env = gym.make(MAKE_ID, scenario=scene, render_mode="rgb_array", render_size=(160, 128))
    obs, _ = env.reset(seed=0)
    policy = MethodPolicy("ovruf", env)
    start = env.render()
    assert start.shape == (128, 160, 3) and start.dtype == np.uint8
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            break
    end = env.render()
    assert info["outcome"] == "success" and not np.array_equal(start, end)
    log = env.unwrapped.core.ended[0].log
    with ComparisonRenderer(env.unwrapped.core.world, [log], panel=(160, 128)) as cr:
        theirs = cr.render_frame(cr.first_frame_at(cr.t_end))
    assert np.array_equal(end, theirs)
    env.close()


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"opponent_behavior": "chase"}, "opponent_behavior: behavior: unknown opponent behavior 'chase'"),
    ({"action_type": "velocity"}, "action_type"),
    ({"observation_type": "image"}, "observation_type"),
    ({"label": "ovruf"}, "label: 'ovruf' names the registered method"),
    ({"n_opponents": 2, "scenario": "crossing"}, "n_opponents: 2, but the scenario 'crossing' has 1"),
    ({"n_opponents": 40}, "n_opponents: at most 28"),
    ({"scenario": "nowhere"}, "scenario: unknown scenario 'nowhere'"),
    ({"reward": {"progres": 1.0}}, "reward: unknown key 'progres'"),
    ({"reward": {"time": math.inf}}, "reward: time: must be finite"),
    ({"observed_opponents": -1}, "observed_opponents"),
    ({"frame_skip": 5}, "frame_skip: not a parameter of ovruf/Navigate-v0"),
    ({"timestep": 0.003}, "timestep: must divide the 10 ms control period"),
    ({"timestep": "2 ms"}, "timestep: expected a number"),
    ({"render_mode": "ansi"}, "render_mode"),
    ({"render_mode": "rgb_array", "render_size": (100, 64)}, "render_size: width 100 must be a multiple"),
])
def test_bad_parameters_are_refused_naming_them(kwargs, match):
    with pytest.raises(ValueError, match=match):
        NavigateEnv(**kwargs)


def test_bad_calls_are_refused_naming_what_is_wrong():
    env = NavigateEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    with pytest.raises(ValueError, match="options: unknown key 'speed'"):
        env.reset(options={"speed": 1})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action: expected shape \(2,\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="name_or_method: method: unknown method 'nope'"):
        MethodPolicy("nope", env)
    with pytest.raises(UserError, match="robot"):
        NavigateEnv(robot="no_such_robot")
