"""The team envs under a perception (docs/team_envs.md, "Perception"): each agent observes its robot's
row of the trial's one camera, the teammates among its obstacles as the camera shows them; reward and
ends are the truth's; a heading action is relative to the heading shown; a lost packet is the team's,
the last state's counted as ovruf trials counts it; the stage is asked once per state of a slot.

The oracles: the logged truth of the steps before (an exact camera, 50 ms late, shows the state of 5
control steps ago), the other agents' own infos, the protocol's draws of lost commands by hand, and
a second camera asked about each state once. Records equal to `ovruf trials --team N --perception P`
are tests/test_envs_team.py's.
"""

import math

import numpy as np
import pytest
from test_envs_perception import LATE, _lost_draws

from ovruf.envs import TeamVectorEnv, team_env
from ovruf.envs.seen import OncePerState
from ovruf.navigation.obs import State
from ovruf.perception.registry import make_stage, parse_perception, register_perception, unregister_perception
from ovruf.perception.stage import PerceptionSetup, SceneState

K = 3  # the protocol's opponents
AGENTS = ["robot_0", "robot_1", "robot_2"]


def _rotate(c, s, v):
    """v (..., 2) in the frame of a robot heading (c, s) = (cos, sin)."""
    return np.stack([c * v[..., 0] + s * v[..., 1], c * v[..., 1] - s * v[..., 0]], axis=-1)


def test_each_agent_observes_its_robots_row_of_the_camera_frame():
    env = team_env(team=3, perception=LATE)
    obs, infos = env.reset(seed=3)
    target = env.core.task.target[0].copy()  # each robot's, the team draw's
    truths, rewards = [infos], []
    actions = {a: np.array([0.1 * (j - 1), 0.8], np.float32) for j, a in enumerate(AGENTS)}
    lagged = 0.0
    for k in range(1, 60):
        obs, reward, terms, truncs, infos = env.step(actions)
        assert env.agents == AGENTS  # no robot ends in these 0.6 s
        truths.append(infos)
        rewards.append(reward)
        then = truths[max(k - 5, 0)]  # the latest frame that has arrived: 5 steps ago (the start before)
        for j, agent in enumerate(AGENTS):
            seen = infos[agent]["seen"]
            np.testing.assert_allclose(seen["robot_pose"], then[agent]["truth"]["robot_pose"], atol=1e-9)
            np.testing.assert_allclose(seen["opp_pos"], then[agent]["truth"]["opp_pos"], atol=1e-9)
            lagged = max(lagged, math.dist(seen["robot_pose"][:2], infos[agent]["truth"]["robot_pose"][:2]))
            # the observation by hand from what was seen: its own pose and velocity, then the opponents
            # and its teammates (their own seen poses and velocities), nearest first
            x, y, theta = seen["robot_pose"]
            c, s = math.cos(theta), math.sin(theta)
            o = obs[agent]
            np.testing.assert_allclose(o[:2], _rotate(c, s, target[j] - [x, y]), atol=1e-5)
            np.testing.assert_allclose(o[2], c * seen["robot_vel"][0] + s * seen["robot_vel"][1], atol=1e-5)
            mates = [m for m in AGENTS if m != agent]
            P = np.concatenate([seen["opp_pos"], [infos[m]["seen"]["robot_pose"][:2] for m in mates]])
            V = np.concatenate([seen["opp_vel"], [infos[m]["seen"]["robot_vel"] for m in mates]])
            order = np.argsort(np.hypot(*(P - [x, y]).T), kind="stable")
            rel = _rotate(c, s, (P - [x, y])[order])
            vel = _rotate(c, s, (V - seen["robot_vel"])[order])
            got = o[4:].reshape(K + 2, 5)
            np.testing.assert_allclose(got[:, :2], rel, atol=1e-5)
            np.testing.assert_allclose(got[:, 2:4], vel, atol=1e-5)
            assert (got[:, 4] == 1.0).all()
            # one camera: the opponents are seen alike by every robot
            assert np.array_equal(seen["opp_pos"], infos["robot_0"]["seen"]["opp_pos"])
    assert lagged > 0.01  # the robots have moved: the camera's view lags the truth
    # the reward is the truth's progress: each robot's true distance made good, less the time
    for agent, j in zip(AGENTS, range(3), strict=True):
        d = [math.dist(t[agent]["truth"]["robot_pose"][:2], target[j]) for t in truths]
        total = sum(r[agent] for r in rewards)
        assert total == pytest.approx(d[0] - d[-1] - 0.1 * 0.01 * len(rewards), abs=1e-9)


def test_a_heading_action_is_relative_to_the_heading_the_robot_was_shown():
    env = team_env(team=2, n_opponents=0, perception=LATE)
    _, infos = env.reset(seed=1)
    nav = env.core.navigation
    apart = 0.0
    for k in range(40):
        e = [0.5, -0.4]  # both turning: the shown heading lags the true one
        shown = [infos[a]["seen"]["robot_pose"][2] for a in AGENTS[:2]]
        true = [infos[a]["truth"]["robot_pose"][2] for a in AGENTS[:2]]
        _, _, _, _, infos = env.step({a: np.array([e[j], 0.5]) for j, a in enumerate(AGENTS[:2])})
        for j in range(2):
            np.testing.assert_allclose(nav.F[j], [math.cos(shown[j] + e[j]), math.sin(shown[j] + e[j])],
                                       atol=1e-12, err_msg=f"step {k}, robot {j}")
            apart = max(apart, abs(math.remainder(shown[j] - true[j], 2 * math.pi)))
    assert apart > 0.05  # the shown heading was not the truth's: the test tells the two apart


def test_every_command_lost_leaves_every_robot_at_rest():
    env = team_env(team=3, perception="friendly:command_loss=1")
    _, infos = env.reset(seed=0)
    start = {a: infos[a]["truth"]["robot_pose"] for a in AGENTS}
    for _ in range(30):
        _, _, _, _, infos = env.step({a: np.array([0.3, 1.0]) for a in env.agents})
    for a in AGENTS:
        np.testing.assert_allclose(infos[a]["truth"]["robot_pose"], start[a], atol=1e-6)


def test_lost_commands_count_every_state_read_the_last_one_included():
    # two robots turn about into the wall behind them, half of the commands lost: the record counts
    # the losses of every state the trial read, the one it ends on too, as ovruf trials counts them
    env = team_env(team=2, n_opponents=0, perception="friendly:command_loss=0.5")
    _, infos = env.reset(seed=5)
    lost = _lost_draws(5, 0.5, 0 + 2 - 1)  # the camera's one obstacle: robot 1
    behind = {a: infos[a]["truth"]["robot_pose"][2] + math.pi for a in env.agents}
    steps = 0
    while env.agents:
        actions = {}
        for a in env.agents:
            e = math.remainder(behind[a] - infos[a]["seen"]["robot_pose"][2], 2 * math.pi)
            actions[a] = np.array([e, 1.0])
        _, _, _, _, infos = env.step(actions)
        steps += 1
    records = env.records
    assert {r["outcome"] for r in records.values()} <= {"wall", "collision_team"}
    rows = max(r["steps"] for r in records.values())  # the trial's rows: its last robot's
    assert rows == steps + 1 and lost[:rows - 1].any() and (~lost[:rows - 1]).any()
    for r in records.values():
        assert r["lost_commands"] == int(lost[:rows].sum())


class Lifted:
    """A user's perception: the exact state, every obstacle (the opponents, then robots 1 .. N-1) seen
    0.2 m to its left (+y), a plain State (the teammates' headings left true). It notes every state it
    is asked about and every command's, as (slot, the slot's episode, step)."""

    def __init__(self, params, setup):
        self.episode = np.zeros(setup.nsim, dtype=np.int64)
        self.asked: list = []
        self.commanded: list = []

    def initialize_episode(self, slots, start, seeds):
        self.episode[slots] += 1

    def _note(self, notes: list, state) -> None:
        steps = np.asarray(state.k).tolist()
        notes += [(s, int(self.episode[s]), k) for s, k in zip(state.ids.tolist(), steps, strict=True)]

    def see(self, state):
        self._note(self.asked, state)
        return State(state.H, state.theta, state.omega, state.Vr, state.T, state.O + [0.0, 0.2], state.Vo,
                     state.ids, state.dt, state.k)

    def command_lost(self, state):
        self._note(self.commanded, state)
        return np.zeros(len(state.ids), dtype=bool)


@pytest.fixture
def lifted():
    register_perception("lifted", Lifted, summary="obstacles seen 0.2 m to their left")
    try:
        yield
    finally:
        unregister_perception("lifted")


def test_a_users_stage_is_asked_once_per_state_as_episodes_end_and_start_again(lifted):
    envs = TeamVectorEnv(num_envs=2, team=2, threads=1, perception="lifted")
    stage = envs.core.task.stage.stage.stage  # OncePerState, then the user's check, then the user's
    _, infos = envs.reset(seed=[1, 2])
    ended: list = []  # (sub-env, its episode, its rows) of each ended episode
    ahead = np.tile([0.0, 1.0], (2, 2, 1))
    while len(ended) < 3:
        # robot 0 is the camera's robot, seen as it is; robot 1 an obstacle, lifted, its heading true
        seen, truth = infos["seen"]["robot_pose"], infos["truth"]["robot_pose"]
        np.testing.assert_array_equal(seen[:, 0], truth[:, 0])
        np.testing.assert_allclose(seen[:, 1], truth[:, 1] + [0.0, 0.2, 0.0], atol=1e-12)
        np.testing.assert_allclose(infos["seen"]["opp_pos"], infos["truth"]["opp_pos"] + [0.0, 0.2])
        _, _, _, _, infos = envs.step(ahead)
        for i in np.flatnonzero(infos.get("_record", np.zeros((2, 2), bool))[:, 0]).tolist():
            ended.append((i, int(stage.episode[i]), max(r["steps"] for r in infos["record"][i])))
    # every state an episode read asked about once, and its command once, the last state's too: an
    # ended episode's slot is commanded on the step after (the engine's last command), not asked again
    assert len(set(stage.asked)) == len(stage.asked)
    assert len(set(stage.commanded)) == len(stage.commanded)
    assert {e for i, e, _ in ended} >= {1} and len({i for i, _, _ in ended}) == 2
    for i, episode, rows in ended:
        for notes in (stage.asked, stage.commanded):
            assert sorted(k for s, e, k in notes if (s, e) == (i, episode)) == list(range(rows)), (i, episode)


def _scene(ids, k, t):
    """A SceneState of slots ids at steps k: two robots and two opponents moving, time t (m,)."""
    t = np.asarray(t, dtype=np.float64)[:, None]
    ids = np.asarray(ids)
    base = ids[:, None].astype(np.float64)
    H = np.concatenate([0.3 * t - 1.0 + base, 0.1 * t], axis=1)
    theta = (0.4 * t + base)[:, 0]
    O = np.stack([np.concatenate([0.2 * t + j, -0.1 * t - base], axis=1) for j in range(3)], axis=1)
    Vo = np.broadcast_to([[0.2, -0.1]], (len(ids), 3, 2)).copy()
    O_theta = np.stack([np.zeros(len(ids)), np.zeros(len(ids)), (0.3 * t - base)[:, 0]], axis=1)
    return SceneState(H, theta, np.full(len(ids), 0.4), np.broadcast_to([[0.3, 0.1]], (len(ids), 2)).copy(),
                      np.zeros((len(ids), 2)), O, Vo, ids, 0.01, np.asarray(k), O_theta=O_theta)


def test_once_per_state_holds_a_scene_and_its_headings_and_cuts_it_by_position():
    # slots 1 and 2 of 3 run (slot 0 idle): the rows' positions are not their ids. Slot 2 is seen
    # first alone, then with slot 1 at the same step: the camera takes slot 2's frames once, and
    # what both see is what a camera asked once per state shows, the teammate's heading included
    perception = parse_perception("realistic:missing=0.3")
    setup = PerceptionSetup(3, 3, 0.01, np.arange(2001) * 0.01)
    once, plain = OncePerState(make_stage(perception, setup), 3), make_stage(perception, setup)
    start = np.zeros((2, 4, 3))
    for stage in (once, plain):
        stage.initialize_episode(np.array([1, 2]), start, np.array([7, 8]))
    for k in range(60):
        both = _scene([1, 2], [k, k], [k * 0.01] * 2)
        if k % 3 == 0:
            alone = once.see(_scene([2], [k], [k * 0.01]))
        got, want = once.see(both), plain.see(both)
        if k % 3 == 0:
            assert np.array_equal(alone.H, want.H[1:]) and np.array_equal(alone.O_theta, want.O_theta[1:])
        again = once.see(both)  # the same state again: held, not seen twice
        for seen in (got, again):
            assert isinstance(seen, SceneState)
            for name in ("H", "theta", "Vr", "O", "Vo", "O_theta"):
                assert np.array_equal(getattr(seen, name), getattr(want, name)), (k, name)
        lost = once.command_lost(both), once.command_lost(both)
        assert np.array_equal(lost[0], plain.command_lost(both)) and not lost[1].any()
    assert once.record_fields(2) == plain.record_fields(2) and once.record_fields(2)["frames"] > 0
