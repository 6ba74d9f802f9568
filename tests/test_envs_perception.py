"""ovruf.envs under a perception (docs/envs.md, "Perception"): the observation is what the methods see,
reward and outcomes the truth's; a lost command keeps the wheels' last torques; MethodPolicy gives
`ovruf trials --perception`'s record and log bit for bit, in the single and the vector env; `none`
changes nothing."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.envs import ENV_ID, MethodPolicy, NavigateEnv, NavigateVectorEnv
from ovruf.navigation import parse_method
from ovruf.navigation.obs import State
from ovruf.perception.registry import parse_perception, register_perception, unregister_perception
from ovruf.scenes.draw import protocol_scenario
from ovruf.scenes.model import OpponentPath, Scenario, Segment

MAKE_ID = f"ovruf.envs:{ENV_ID}"
K = 3  # the protocol's opponents
# a camera at the control rate, 50 ms late, exact and complete: the methods see the state of 5 steps ago
LATE = "realistic:rate=100,delay=0.05,position_noise=0,heading_noise=0,missing=0,command_loss=0"


def _lost_draws(seed: int, command_loss: float, k: int, rate: float = 60.0) -> np.ndarray:
    """The protocol's draws of lost commands, by hand (docs/protocol.md, "Perception"): after the
    frames' normals (frames, 1 + k, 3) and misses (frames, 1 + k), k opponents, one uniform per
    control step."""
    frames = math.floor(20.0 * rate + 1e-9) + 1  # a frame at k / rate, the first at t = 0, to 20 s
    rng = np.random.Generator(np.random.PCG64([seed, 2]))
    rng.standard_normal((frames, 1 + k, 3))
    rng.random((frames, 1 + k))
    return rng.random(2001) < command_loss


def _same_trials(ours: dict, theirs: dict, log: dict, where: str) -> None:
    """The env's record and log are the engine's, to the bit (every log array byte for byte)."""
    fields = {k: v for k, v in ours.items() if k != "log"}
    assert json.dumps(fields, sort_keys=True) == json.dumps({k: theirs[k] for k in fields}, sort_keys=True)
    assert set(theirs) - set(fields) == {"log"}, where
    with np.load(theirs["log"]) as engine_log:  # what was seen included
        assert {"seen_robot_pose", "seen_opp_pos", "seen_opp_vel"} <= set(engine_log.files)
        for key in engine_log.files:
            if key != "meta":
                a, b = np.asarray(log[key]), engine_log[key]
                same = (a.dtype, a.shape) == (b.dtype, b.shape) and a.tobytes() == b.tobytes()
                assert same, f"{where}: log {key}"


def test_method_policy_under_a_perception_is_ovruf_trials_perception_bit_for_bit(tmp_path):
    env = gym.make(MAKE_ID, perception="realistic")
    policy = MethodPolicy("ovruf", env)
    obs, info = env.reset(seed=0)
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            break
    ours, log = info["record"], env.unwrapped.core.ended[0].log
    theirs = run_trials([TrialSpec(parse_method("ovruf"), 0, perception="realistic")], log_dir=tmp_path)[0]
    assert ours["method"] == "ovruf" and ours["perception"] == "realistic"
    assert ours["lost_commands"] > 0 and ours["missed_detections"] > 0  # the losses happened
    _same_trials(ours, theirs, log, "seed 0")


def test_the_vector_env_under_a_perception_is_ovruf_trials_too_as_episodes_end_apart(tmp_path):
    # autoreset disabled: the first sub-env to end stands still while the other runs on (the env
    # still reads it, the engine's batch has thinned out); both records are the engine's
    env = gym.make_vec(MAKE_ID, num_envs=2, vectorization_mode="vector_entry_point",
                       autoreset_mode="disabled", perception="friendly:command_loss=0.1")
    policy = MethodPolicy(["ovruf", "ruf"], env)
    obs, _ = env.reset(seed=[1, 2])
    ended = {}
    while len(ended) < 2:
        obs, _, _, _, info = env.step(policy(obs))
        assert info["_seen"].all() and info["seen"]["opp_pos"].shape == (2, K, 2)
        assert info["truth"]["robot_pose"].shape == (2, 3)
        for i in np.flatnonzero(info.get("_record", [])):
            ended[int(i)] = (info["record"][i], env.unwrapped.core.ended[int(i)].log)
    assert ended[0][0]["steps"] != ended[1][0]["steps"]
    theirs = run_trials([TrialSpec(parse_method(m), s, perception="friendly:command_loss=0.1")
                         for m, s in (("ovruf", 1), ("ruf", 2))], log_dir=tmp_path)
    for i, record in enumerate(theirs):
        assert ended[i][0]["perception"] == "friendly:command_loss=0.1"
        _same_trials(ended[i][0], record, ended[i][1], f"sub-env {i}")


def test_the_observation_and_info_are_what_the_camera_gave_reward_and_end_the_truths():
    env = NavigateEnv(perception=LATE)
    obs, info = env.reset(seed=3)
    sc = protocol_scenario(3)
    truths, rewards = [info["truth"]], []
    for k in range(1, 60):
        obs, reward, terminated, truncated, info = env.step(np.array([0.3, 1.0], np.float32))
        assert not (terminated or truncated)
        truths.append(info["truth"])
        rewards.append(reward)
        seen = info["seen"]
        # the latest frame that has arrived is the state of 5 steps ago (the start's before)
        then = truths[max(k - 5, 0)]
        np.testing.assert_allclose(seen["robot_pose"], then["robot_pose"], atol=1e-9)
        np.testing.assert_allclose(seen["opp_pos"], then["opp_pos"], atol=1e-9)
        # the observation, by hand, from what was seen: the target and opponents in the seen frame
        x, y, theta = seen["robot_pose"]
        c, s = math.cos(theta), math.sin(theta)
        dx, dy = sc.target[0] - x, sc.target[1] - y
        speed = c * seen["robot_vel"][0] + s * seen["robot_vel"][1]
        np.testing.assert_allclose(obs[[0, 1, 2]], [c * dx + s * dy, c * dy - s * dx, speed], atol=1e-5)
        rel = seen["opp_pos"] - [x, y]
        ox, oy = rel[np.argmin(np.hypot(rel[:, 0], rel[:, 1]))]
        np.testing.assert_allclose(obs[4:6], [c * ox + s * oy, c * oy - s * ox], atol=1e-5)
    # the robot has moved: the camera's view lags the truth
    assert math.dist(truths[-1]["robot_pose"][:2], info["seen"]["robot_pose"][:2]) > 0.01
    # the reward is the truth's progress: over the steps, the true distance made good, less the time
    d = [math.dist(t["robot_pose"][:2], sc.target) for t in truths]
    assert sum(rewards) == pytest.approx(d[0] - d[-1] - 0.1 * 0.01 * len(rewards), abs=1e-9)


def test_a_lost_command_keeps_the_last_torques_whatever_the_action():
    # backwards into the wall behind under torque actions, half of the commands lost: on a lost step
    # the wheels keep the last torques, on the others they take the action's; the record counts the
    # losses of every state read, the last one's included, as ovruf trials counts them
    env = NavigateEnv(perception="friendly:command_loss=0.5", action_type="torque",
                      scenario=Scenario((-2.0, 0.0), (2.0, 0.0), (), "backwards"))
    lost = _lost_draws(5, 0.5, 0)
    env.reset(seed=5)
    drive = env.unwrapped.core.drive
    limit = drive.torque_limit
    rng = np.random.default_rng(0)
    applied, k = np.zeros(2), 0
    while True:
        u = rng.uniform(-0.9, 0.3)  # both inside the limits: no clipping
        action = np.array([u, u + rng.uniform(-0.1, 0.1)], np.float32)
        _, _, terminated, truncated, info = env.step(action)
        if not lost[k]:
            applied = action.astype(np.float64) * limit
        np.testing.assert_array_equal([drive.tau_left[0], drive.tau_right[0]], applied, err_msg=f"step {k}")
        k += 1
        if terminated or truncated:
            break
    assert info["outcome"] == "wall" and lost[:k].any() and (~lost[:k]).any()
    assert info["record"]["lost_commands"] == int(lost[:k + 1].sum())


def test_every_command_lost_leaves_the_robot_at_rest():
    env = NavigateEnv(perception="friendly:command_loss=1")
    _, info = env.reset(seed=0)
    start = info["truth"]["robot_pose"]
    for _ in range(30):
        _, _, _, _, info = env.step(np.array([0.0, 1.0], np.float32))
    np.testing.assert_allclose(info["truth"]["robot_pose"], start, atol=1e-6)


def test_torque_actions_offered_under_a_perception_are_the_torques_the_drive_applies():
    # the offer is the controller's torques from the camera's heading, as the drive computes them
    env = NavigateEnv(perception="realistic:command_loss=0", action_type="torque")
    policy = MethodPolicy("ovruf", env)
    obs, _ = env.reset(seed=2)
    drive = env.unwrapped.core.drive
    for _ in range(40):
        action = policy(obs)
        obs, *_ = env.step(action)
        applied = np.array([drive.tau_left[0], drive.tau_right[0]]) / drive.torque_limit
        np.testing.assert_allclose(action, applied, rtol=1e-6, atol=1e-7)


def test_a_masked_reset_under_a_perception_leaves_the_other_sub_env_bit_for_bit():
    vec = NavigateVectorEnv(2, perception="realistic")
    single = NavigateEnv(perception="realistic")
    vec.reset(seed=[0, 3])
    single.reset(seed=3)
    ahead = np.array([[0.2, 1.0], [0.1, 1.0]], np.float32)
    for _ in range(30):
        vec.step(ahead)
        single.step(ahead[1])
    _, info = vec.reset(seed=[9, None], options={"reset_mask": np.array([True, False])})
    assert info["_seen"].tolist() == info["seen"]["_opp_pos"].tolist() == [True, False]
    while True:
        obs, _, term, trunc, vinfo = vec.step(ahead)
        o, _, sterm, strunc, sinfo = single.step(ahead[1])
        assert np.array_equal(obs[1], o) and (term[1], trunc[1]) == (sterm, strunc)
        if sterm or strunc:
            break
    assert vinfo["record"][1] == sinfo["record"] and sinfo["record"]["frames"] > 0


@pytest.mark.slow  # 16 s: its twins, every test of test_envs*.py under none, run in the default set
def test_none_is_the_default_to_the_bit_and_its_info_has_no_seen():
    plain, none = NavigateEnv(), NavigateEnv(perception="none")
    assert none.config.perception == parse_perception("none") == plain.config.perception
    a, info = plain.reset(seed=1)
    b, other = none.reset(seed=1)
    assert "seen" not in info and info == other
    for _ in range(50):
        assert np.array_equal(a, b)
        a, *_ = plain.step(np.array([0.2, 0.7], np.float32))
        b, *_ = none.step(np.array([0.2, 0.7], np.float32))


@pytest.mark.parametrize(("value", "match"), [
    ("bogus", "^perception: unknown perception 'bogus'"),
    (3, "^perception: expected a perception such as 'realistic'"),
    ("realistic:delay=x", "^perception: delay: expected a number"),
    ("realistic:missing=2", r"^perception: missing: a probability in \[0, 1\]"),
    ("realistic:speed=1", "^perception: speed: not a parameter of realistic"),
])
def test_a_bad_perception_is_a_one_line_error_naming_it(value, match):
    with pytest.raises(ValueError, match=match) as caught:
        NavigateEnv(perception=value)
    assert "\n" not in str(caught.value)


class Offset:
    """A user's perception: the exact state, but every opponent seen 0.2 m to its left (+y) and at
    rest; it counts the rows it is asked about, per slot."""

    def __init__(self, params, setup):
        self.seen = np.zeros(setup.nsim, dtype=np.int64)

    def initialize_episode(self, slots, start, seeds):
        self.seen[slots] = 0

    def see(self, state):
        np.add.at(self.seen, state.ids, 1)
        return State(state.H, state.theta, state.omega, state.Vr, state.T, state.O + [0.0, 0.2],
                     np.zeros_like(state.Vo), state.ids, state.dt, state.k)


@pytest.fixture
def offset():
    register_perception("offset", Offset, summary="opponents seen 0.2 m to their left")
    try:
        yield
    finally:
        unregister_perception("offset")


def test_a_users_perception_is_asked_once_per_state_and_runs_as_in_ovruf_trials(offset, tmp_path):
    # sub-env 0: OV-RUF past a standing opponent; sub-env 1 turns about into the wall behind and ends
    # first, then stands still while the env goes on reading it: its stage is not asked again
    scene = Scenario((-2.0, 0.0), (-0.8, 0.4), (OpponentPath((-1.4, 0.5), (Segment(20.0, (0.0, 0.0)),)),),
                     "short")
    env = NavigateVectorEnv(2, autoreset_mode="disabled", perception="offset", scenario=scene)
    policy = MethodPolicy(["ovruf", None], env)
    obs, info = env.reset(seed=[0, 1])
    stage = env.core.task.stage.stage.stage  # OncePerState, then the user's check, then the user's
    ended = {}
    while len(ended) < 2:
        np.testing.assert_allclose(info["seen"]["opp_pos"], info["truth"]["opp_pos"] + [0.0, 0.2])
        action = policy(obs)
        theta = info["seen"]["robot_pose"][1, 2]
        action[1] = [math.remainder(math.pi - theta, 2 * math.pi), 1.0]  # the field's -x
        obs, _, _, _, info = env.step(action)
        for i in np.flatnonzero(info.get("_record", [])):
            ended[int(i)] = (info["record"][i], env.core.ended[int(i)].log)
    assert ended[1][0]["outcome"] == "wall" and ended[0][0]["outcome"] == "success"
    assert ended[1][0]["steps"] < ended[0][0]["steps"]
    # once per state read: a record's steps are its log's rows, the final state included
    assert stage.seen.tolist() == [ended[0][0]["steps"], ended[1][0]["steps"]]
    theirs = run_trials([TrialSpec(parse_method("ovruf"), 0, scene, perception="offset")], log_dir=tmp_path)
    assert ended[0][0]["perception"] == "offset"
    _same_trials(ended[0][0], theirs[0], ended[0][1], "ovruf under offset")


def test_the_vector_env_under_a_perception_is_n_single_envs_autoresets_included():
    perception = "friendly:command_loss=0.2"
    vec = NavigateVectorEnv(2, perception=perception)
    singles = [NavigateEnv(perception=perception) for _ in range(2)]
    vec.reset(seed=10)
    for i, env in enumerate(singles):
        env.reset(seed=10 + i)
    ahead = np.array([[0.05, 1.0], [-0.05, 1.0]], np.float32)
    after, again = [None, None], [False, False]
    while min(a if a is not None else 0 for a in after) < 20:
        vobs, vreward, vterm, vtrunc, vinfo = vec.step(ahead)
        for i, env in enumerate(singles):
            if again[i]:  # the vector env's next-step autoreset: the single env's reset()
                (obs, info), reward, term, trunc, again[i] = env.reset(), 0.0, False, False, False
                after[i] = 0
            else:
                obs, reward, term, trunc, info = env.step(ahead[i])
                after[i] = None if after[i] is None else after[i] + 1
            assert np.array_equal(obs, vobs[i]) and reward == vreward[i]
            assert (term, trunc) == (vterm[i], vtrunc[i])
            assert np.array_equal(info["seen"]["opp_vel"], vinfo["seen"]["opp_vel"][i])
            if term or trunc:
                assert info["record"] == vinfo["record"][i] and info["record"]["lost_commands"] > 0
                again[i] = True
