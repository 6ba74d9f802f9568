"""ovruf.envs.team_env: a team of robots as a PettingZoo ParallelEnv (docs/envs.md, "Teams").

The oracles: PettingZoo's own API test; the engine's records of the same team trials (run_trials
with team=3, written independently of the env's stepping); the protocol's rules by hand (the goal
tolerance, the 20 s time limit, the reward's formula); the symmetry of two teammates' views of each
other.
"""

import math
import subprocess
import sys
import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.envs import MethodPolicy, TeamVectorEnv, team_env
from ovruf.navigation import parse_method
from ovruf.protocol import GOAL_TOLERANCE
from ovruf.scenes.files import scene_from_json


def _run(env, policy, seed):
    obs, _ = env.reset(seed=seed)
    while env.agents:
        obs, *_ = env.step(policy(obs))
    return env.records


def _same_records(method: str, seeds, perception: str = "none"):
    env = team_env(team=3, perception=perception)
    policy = MethodPolicy(method, env)
    mine = [_run(env, policy, seed) for seed in seeds]
    specs = [TrialSpec(parse_method(method), seed, perception=perception, team=3) for seed in seeds]
    theirs = run_trials(specs, threads=1)
    assert len(theirs) == 3 * len(seeds)
    for i, seed in enumerate(seeds):
        for j in range(3):
            ref = theirs[3 * i + j]
            assert (ref["seed"], ref["robot_index"]) == (seed, j)
            got = mine[i][f"robot_{j}"]
            assert got.keys() == ref.keys() and got.get("perception", "none") == perception
            for key in ref:
                assert got[key] == ref[key], (seed, j, key)


def test_parallel_api_test_passes():
    env = team_env(team=3)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(env, num_cycles=300)
    assert [str(w.message) for w in caught] == []
    _, infos = env.reset(seed=0)
    assert not {"seen", "truth"} & set(infos["robot_0"])  # no perception: nothing of it


def test_parallel_api_test_passes_under_a_perception():
    env = team_env(team=2, perception="realistic")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(env, num_cycles=300)
    assert [str(w.message) for w in caught] == []
    _, infos = env.reset(seed=0)
    assert infos["robot_1"]["seen"]["opp_pos"].shape == infos["robot_1"]["truth"]["opp_pos"].shape == (3, 2)


def test_parallel_seed_test_passes():
    # PettingZoo's determinism check: two envs, one seed, the same observations, rewards and ends
    parallel_seed_test(lambda: team_env(team=3, opponent_behavior="pursue"), num_cycles=200)


def test_parallel_api_test_passes_with_dict_observations_and_orca_opponents():
    env = team_env(team=2, observation_type="dict", opponent_behavior="orca")
    parallel_api_test(env, num_cycles=100)
    obs, _ = env.reset(seed=1)
    assert set(obs) == {"robot_0", "robot_1"}
    # 3 opponents and the one teammate
    assert obs["robot_0"]["opponents"].shape == (4, 4)


@pytest.mark.parametrize("perception", ["none", "realistic"])
def test_method_policy_equals_ovruf_trials_team_3_on_two_seeds(perception):
    # under realistic: one camera per trial, its misses and lost commands (the last state's counted)
    _same_records("ovruf", [0, 1], perception)


def test_method_policy_with_orca_equals_trials_on_two_seeds():
    # ORCA keeps an agent per robot row and treats teammates as agents that share the avoidance
    _same_records("orca", [3, 4])


@pytest.mark.slow
@pytest.mark.parametrize("perception", ["none", "realistic"])
def test_method_policy_equals_ovruf_trials_team_3_on_ten_seeds(perception):
    _same_records("ovruf", list(range(10)), perception)


def test_an_agent_leaves_env_agents_when_its_robot_ends():
    env = team_env(team=3)
    policy = MethodPolicy("ovruf", env)
    obs, _ = env.reset(seed=1)
    assert env.agents == ["robot_0", "robot_1", "robot_2"]
    gone = set()
    while env.agents:
        before = list(env.agents)
        obs, rewards, terms, truncs, infos = env.step(policy(obs))
        assert set(obs) == set(rewards) == set(terms) == set(infos) == set(before)
        ended = {a for a in before if terms[a] or truncs[a]}
        assert set(env.agents) == set(before) - ended
        for agent in ended:
            assert "outcome" in infos[agent]
            if infos[agent]["outcome"] == "success":
                # the protocol's rule, by hand: the robot's centre within the goal tolerance of its target
                assert math.hypot(*obs[agent][:2]) <= GOAL_TOLERANCE + 1e-6
        if ended and env.agents:
            gone |= ended
            with pytest.raises(ValueError, match=r"^actions: 'robot_\d' is not an agent of the episode now"):
                env.step({**policy(obs), next(iter(ended)): np.zeros(2, np.float32)})
        gone |= ended
    assert gone == {"robot_0", "robot_1", "robot_2"}
    records = env.records
    assert {r["robot_index"] for r in records.values()} == {0, 1, 2}
    # team_success: every robot reached its target
    success = all(r["outcome"] == "success" for r in records.values())
    assert all(r["team_success"] == success for r in records.values())
    with pytest.raises(RuntimeError, match="call reset"):
        env.step({})


def test_standing_robots_are_truncated_together_at_the_time_limit():
    # no opponents and no motion: every robot times out at the protocol's 20 s, the 2000th step
    env = team_env(team=2, n_opponents=0)
    env.reset(seed=5)
    steps = 0
    while env.agents:
        _, _, terms, truncs, infos = env.step({a: np.array([0.0, 0.0], np.float32) for a in env.agents})
        steps += 1
    assert steps == 2000
    assert truncs == {"robot_0": True, "robot_1": True}
    assert terms == {"robot_0": False, "robot_1": False}
    assert {info["outcome"] for info in infos.values()} == {"timeout"}
    assert infos["robot_0"]["t"] == pytest.approx(20.0)


def test_rewards_follow_each_robots_progress():
    # RewardParams' defaults by hand: 1/m of progress toward the target, 0.1/s of time
    env = team_env(team=2, n_opponents=0)
    obs, _ = env.reset(seed=2)
    actions = {"robot_0": np.array([0.0, 1.0], np.float32), "robot_1": np.array([0.0, 0.0], np.float32)}
    for _ in range(30):
        d0 = {a: math.hypot(*obs[a][:2]) for a in obs}
        obs, rewards, *_ = env.step(actions)
        for a in obs:
            expected = (d0[a] - math.hypot(*obs[a][:2])) - 0.1 * 0.01
            assert rewards[a] == pytest.approx(expected, abs=1e-5)
    assert rewards["robot_1"] == pytest.approx(-0.001, abs=1e-5)  # standing: time only


def test_teammates_are_among_each_robots_obstacles():
    # no opponents: robot 0's one obstacle is robot 1 and robot 1's is robot 0, one distance apart
    env = team_env(team=2, n_opponents=0)
    obs, _ = env.reset(seed=7)
    assert env.observation_space("robot_0").shape == (4 + 5,)
    for _ in range(20):
        obs, *_ = env.step({a: np.array([0.3, 0.8], np.float32) for a in env.agents})
    a, b = obs["robot_0"][4:9], obs["robot_1"][4:9]
    assert a[4] == b[4] == 1.0
    assert math.hypot(a[0], a[1]) == pytest.approx(math.hypot(b[0], b[1]), abs=1e-5)
    assert math.hypot(a[2], a[3]) == pytest.approx(math.hypot(b[2], b[3]), abs=1e-5)


@pytest.mark.parametrize("team", [0, 1, 7, 2.5, True, "3", None])
def test_bad_team_values_are_one_line_value_errors(team):
    with pytest.raises(ValueError, match=r"^team: ") as info:
        team_env(team=team)
    assert "\n" not in str(info.value)


def test_bad_arguments_name_themselves():
    with pytest.raises(ValueError, match=r"^action_type: the team env takes 'heading'"):
        team_env(team=2, action_type="torque")
    with pytest.raises(ValueError, match=r"^colour: not a parameter of the team env"):
        team_env(team=2, colour=1)
    with pytest.raises(ValueError, match=r"^perception: unknown perception 'bogus'"):
        team_env(team=2, perception="bogus")
    with pytest.raises(ValueError, match=r"^perception: missing: a probability in \[0, 1\]"):
        TeamVectorEnv(num_envs=2, team=2, perception="realistic:missing=2")
    env = team_env(team=2)
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^actions: no action for 'robot_1'"):
        env.step({"robot_0": np.zeros(2, np.float32)})
    with pytest.raises(ValueError, match=r"^actions\['robot_0'\]: the heading and speed must be finite"):
        env.step({"robot_0": np.array([np.nan, 0.0]), "robot_1": np.zeros(2)})
    with pytest.raises(ValueError, match=r"^name_or_method: a team env's robots run one method"):
        MethodPolicy(["ovruf", "orca"], env)


def test_a_scene_that_lists_its_robots_runs_as_trials_run_it():
    head_on = scene_from_json({"name": "team_head_on", "robots": [
        {"start": [-1.9, 0.0], "target": [1.9, 0.0]},
        {"start": [1.9, 0.05], "target": [-1.9, 0.05]}]}, "head_on.json")
    env = team_env(team=2, scenario=head_on)
    policy = MethodPolicy("ovruf", env)
    obs, _ = env.reset(seed=0)
    # each robot's target 3.8 m straight ahead (the scene's starts face their targets)
    for agent in obs:
        assert obs[agent][0] == pytest.approx(3.8, abs=1e-5)
        assert obs[agent][1] == pytest.approx(0.0, abs=1e-5)
    while env.agents:
        obs, *_ = env.step(policy(obs))
    theirs = run_trials([TrialSpec(parse_method("ovruf"), 0, head_on, team=2)], threads=1)
    assert [env.records[f"robot_{j}"] for j in range(2)] == theirs


def test_ovruf_envs_works_without_pettingzoo_and_says_what_team_env_needs():
    code = ("import sys; sys.modules['pettingzoo'] = None\n"
            "import ovruf.envs as E\n"
            "E.NavigateEnv()\n"
            "try:\n"
            "    E.team_env(team=2)\n"
            "except ImportError as exc:\n"
            "    print(exc)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == 'ovruf.envs.team_env needs pettingzoo: pip install "ovruf[marl]"'


# -- the batched form ------------------------------------------------------------------------------

@pytest.mark.parametrize("perception", ["none", "friendly:command_loss=0.1"])
def test_vector_env_sub_envs_equal_trials_and_reset_on_the_next_step(perception):
    # records as run_trials' on one thread
    envs = TeamVectorEnv(num_envs=3, team=3, threads=2, perception=perception)
    assert envs.observation_space.shape == (3, 3, 4 + 5 * 5)
    assert envs.action_space.shape == (3, 3, 2)
    policy = MethodPolicy("ovruf", envs)
    obs, infos = envs.reset(seed=0)
    assert obs.shape == (3, 3, 29) and list(infos["seed"]) == [0, 1, 2]
    first: dict = {}
    reported = np.zeros((3, 3), dtype=int)
    restarted = None  # (sub-env, its seed, its observation) at the first autoreset
    while len(first) < 3:
        obs, rewards, terms, truncs, infos = envs.step(policy(obs))
        assert rewards.shape == terms.shape == truncs.shape == (3, 3)
        # what each robot was shown, and the truth, under a perception only
        assert ("seen" in infos) == (perception != "none")
        if "seen" in infos:
            assert infos["_seen"].all() and infos["seen"]["robot_pose"].shape == (3, 3, 3)
            assert infos["truth"]["opp_vel"].shape == (3, 3, 3, 2) and infos["truth"]["_opp_vel"].all()
        for i in range(3):
            if i not in first:
                reported[i] += terms[i] | truncs[i]
        for i in np.flatnonzero(infos.get("_record", np.zeros((3, 3), bool))[:, 0]).tolist():
            first.setdefault(i, list(infos["record"][i]))
        new = [i for i, seed in enumerate(infos["seed"].tolist()) if seed not in (0, 1, 2)]
        if new and restarted is None:
            restarted = (new[0], int(infos["seed"][new[0]]), obs[new[0]].copy())
            assert infos["t"][new[0]] == 0.0
    # every robot's end reported exactly once in its first episode
    assert all((reported[i] == 1).all() for i in first)
    theirs = run_trials([TrialSpec(parse_method("ovruf"), seed, perception=perception, team=3)
                         for seed in range(3)], threads=1)
    for i, records in first.items():
        assert records == theirs[3 * i:3 * i + 3]
    if perception != "none":
        assert sum(r["lost_commands"] for r in theirs) > 0
    # a restarted sub-env's episode is the team env's of the seed it drew, state for state
    assert restarted is not None
    i, seed, seen = restarted
    single, _ = team_env(team=3, perception=perception).reset(seed=seed)
    assert np.array_equal(np.stack([single[f"robot_{j}"] for j in range(3)]), seen)


def test_vector_env_refuses_bad_input():
    with pytest.raises(ValueError, match=r"^num_envs: expected an integer >= 1"):
        TeamVectorEnv(num_envs=0, team=2)
    with pytest.raises(ValueError, match=r"^team: must be 2 to 6 robots, got 9"):
        TeamVectorEnv(num_envs=2, team=9)
    envs = TeamVectorEnv(num_envs=2, team=2, threads=1)
    with pytest.raises(RuntimeError, match="call reset"):
        envs.step(np.zeros((2, 2, 2)))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"^actions: expected shape \(2, 2, 2\), got \(2, 2\)"):
        envs.step(np.zeros((2, 2)))
    bad = np.zeros((2, 2, 2))
    bad[1, 0, 1] = np.inf
    with pytest.raises(ValueError, match=r"^actions\[1, 0\]: the heading and speed must be finite"):
        envs.step(bad)
    with pytest.raises(ValueError, match=r"^options: unknown key 'x'"):
        envs.reset(options={"x": 1})


def test_an_episode_a_policy_only_partly_drove_is_the_policys_record():
    env = team_env(team=2, label="mixed")
    policy = MethodPolicy("ovruf", env)
    obs, _ = env.reset(seed=4)
    k = 0
    while env.agents:
        actions = policy(obs)
        if k % 5 == 0 and "robot_1" in actions:  # robot 1 now and then not the method's
            actions["robot_1"] = np.array([0.2, 0.5], np.float32)
        obs, *_ = env.step(actions)
        k += 1
    for record in env.records.values():
        # the env's label, and no case shares: a policy has no cases, whatever steps OV-RUF's offer drove
        assert record["method"] == "mixed"
        assert record["case_shares"] is None
