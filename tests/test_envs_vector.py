"""ovruf.envs on mujoco.batch: the vector env is N single envs bit for bit (autoresets included), and
MethodPolicy makes an episode the trial `ovruf trials` runs, bit for bit: the six built-in methods on
seeds 0-7, under the scripted and the reacting opponents (pursue, orca), and plugins, each against
run_trials' records and logs on the same machine."""

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import ovruf
from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.envs import ENV_ID, MethodPolicy, NavigateEnv, NavigateVectorEnv
from ovruf.navigation import parse_method, unregister_method
from ovruf.scenes.draw import protocol_scenario
from ovruf.util import plugins

HERE = Path(__file__).resolve().parent
BRAKE = HERE.parent / "examples" / "plugins" / "brake.py"
BUILT_IN = ("ruf", "fruf", "ovruf", "apf", "uvf", "orca")
MAKE_ID = f"ovruf.envs:{ENV_ID}"


def _line(x) -> str:
    return json.dumps(x, sort_keys=True, allow_nan=True)


def _digest(a: np.ndarray) -> str:  # tests/test_golden.py's
    a = np.ascontiguousarray(a)
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())
    return h.hexdigest()


def _without_log(record: dict) -> dict:
    return {k: v for k, v in record.items() if k != "log"}


def _make_vec(n, **kw):
    return gym.make_vec(MAKE_ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def _engine(methods, seeds, behavior, log_dir=None):
    """ovruf trials' records of these methods on these seeds under `behavior`: the engine's own."""
    specs = [TrialSpec(parse_method(m), s, None, behavior) for m, s in zip(methods, seeds, strict=True)]
    return run_trials(specs, log_dir=log_dir)


def _first_episodes(env, policy, n):
    """Step until each of n sub-envs (autoreset disabled) has ended: {sub-env: (record, log)}."""
    obs, ended = None, {}
    while len(ended) < n:
        obs, _, _, _, info = env.step(policy(obs))
        for i in np.flatnonzero(info.get("_record", [])):
            ended[int(i)] = (info["record"][i], env.unwrapped.core.ended[int(i)].log)
    return ended


def test_every_built_in_method_on_seeds_0_to_7_is_the_engines_trial_bit_for_bit(tmp_path):
    # against run_trials on this machine, not the golden file: the env and the engine must agree to
    # the bit wherever they run, while the golden trials carry over to another CPU only to a
    # tolerance (tests/test_golden.py holds the engine to them). Eight seeds hold collisions and
    # successes; each further sub-env costs every step of the run
    methods = [m for m in BUILT_IN for _ in range(8)]
    seeds = [s for _ in BUILT_IN for s in range(8)]
    env = _make_vec(len(methods), autoreset_mode="disabled")
    policy = MethodPolicy(methods, env)
    env.reset(seed=seeds)
    ended = _first_episodes(env, policy, len(methods))
    theirs = _engine(methods, seeds, "scripted", log_dir=tmp_path)
    outcomes = set()
    for i, record in enumerate(theirs):
        ours, log = ended[i]
        where = f"{methods[i]} seed {seeds[i]}"
        assert ours["method"] == methods[i] and ours["seed"] == seeds[i], where
        for key in ("outcome", "time_to_goal", "path_length"):
            assert _line(ours[key]) == _line(record[key]), f"{where}: {key}"
        assert _line(_without_log(ours)) == _line(_without_log(record)), where
        with np.load(record["log"]) as engine_log:  # every log array, byte for byte
            for key in engine_log.files:
                if key != "meta":
                    assert _digest(log[key]) == _digest(engine_log[key]), f"{where}: log {key}"
        outcomes.add(ours["outcome"])
    assert {"success", "collision"} <= outcomes


# orca's runs repeat pursue's check under another behaviour (13 s each): in the slow part
REACTING = ["pursue", pytest.param("orca", marks=pytest.mark.slow)]


@pytest.mark.parametrize("behavior", REACTING)
def test_every_built_in_method_under_reacting_opponents_is_the_engines_trial_bit_for_bit(behavior, tmp_path):
    # one vector env (autoreset disabled: sub-envs end at their own steps and stand still, the reacting
    # part then seeing only the running ones, as the engine's batch thins out) against run_trials
    seeds = [0, 1, 2, 3]
    methods = [m for m in BUILT_IN for _ in seeds]
    seeds = seeds * len(BUILT_IN)
    env = _make_vec(len(methods), autoreset_mode="disabled", opponent_behavior=behavior)
    policy = MethodPolicy(methods, env)
    env.reset(seed=seeds)
    ended = _first_episodes(env, policy, len(methods))
    theirs = _engine(methods, seeds, behavior, log_dir=tmp_path)
    outcomes = set()
    for i, record in enumerate(theirs):
        where = f"{methods[i]} seed {seeds[i]} under {behavior}"
        ours, log = ended[i]
        assert ours["opponent_behavior"] == behavior, where
        assert record["method"] == methods[i] and record["seed"] == seeds[i], where
        for key in ("outcome", "time_to_goal", "path_length"):
            assert _line(ours[key]) == _line(record[key]), f"{where}: {key}"
        assert _line(_without_log(ours)) == _line(_without_log(record)), where
        with np.load(record["log"]) as engine_log:  # every array: the opponents' paths too
            for key in engine_log.files:
                if key != "meta":
                    assert _digest(log[key]) == _digest(engine_log[key]), f"{where}: log {key}"
            assert json.loads(str(log["meta"])) == json.loads(str(engine_log["meta"])), where
        outcomes.add(record["outcome"])
    # pursuers catch some robots; ORCA's opponents, avoiding the robot, let nearly every one through
    assert {"success", "collision"} <= outcomes if behavior == "pursue" else "success" in outcomes, outcomes
    # the behaviour reacted: the opponents' paths are not the scripted ones of the same trials
    scripted = _engine(methods[:1], seeds[:1], "scripted", log_dir=tmp_path / "scripted")
    with np.load(scripted[0]["log"]) as a:
        n = min(len(a["opp_pos"]), len(ended[0][1]["opp_pos"]))
        assert not np.allclose(a["opp_pos"][:n], ended[0][1]["opp_pos"][:n], atol=0.05)


@dataclass(frozen=True)
class CountParams:
    share: float = 0.8


class Count:
    """A stateful user method: straight at the target, at `share` of the top speed for the first 50
    steps of each trial (a count per trial, cleared by reset)."""

    def __init__(self, params, n):
        self.params, self.count = params, np.full(n, -1)

    def reset(self, ids):
        self.count[ids] = 0

    def step(self, obs):
        assert np.all(self.count[obs.ids] >= 0)
        self.count[obs.ids] += 1
        A = obs.T - obs.H
        F = A / np.hypot(A[:, 0], A[:, 1])[:, None]
        return F, np.where(self.count[obs.ids] <= 50, self.params.share * obs.v_max, obs.v_max)


@pytest.fixture
def user_methods():
    plugin = plugins.load_plugin(str(BRAKE))
    ovruf.register_method("count", Count, params=CountParams, summary="straight, slowly at first")
    yield
    unregister_method("count")
    unregister_method("brake")
    plugins.unload(plugin)


def test_plugin_methods_drive_the_env_as_run_trials_runs_them(user_methods):
    methods = ["brake:factor=0.5", "brake:factor=0.5", "count:share=0.3", "count"]
    seeds = [0, 2, 1, 3]
    env = NavigateVectorEnv(len(methods), autoreset_mode="disabled")
    policy = MethodPolicy(methods, env)
    env.reset(seed=seeds)
    ended = _first_episodes(env, policy, len(methods))
    theirs = run_trials([TrialSpec(parse_method(m), s) for m, s in zip(methods, seeds, strict=True)])
    for i, record in enumerate(theirs):
        assert _without_log(ended[i][0]) == _without_log(record), methods[i]
    assert {r["name"] for r in theirs} == {"brake", "count"}


def _compare_with_single_envs(vec, singles, actions_of, steps):
    """Step the vector env and the single envs with the same actions (singles reset when they end, as
    the vector env autoresets); every return equal. The single envs' records, in order."""
    n = len(singles)
    done = [False] * n
    records = [[] for _ in range(n)]
    for k in range(steps):
        actions = actions_of(k)
        vo, vr, vterm, vtrunc, vinfo = vec.step(actions)
        for i, env in enumerate(singles):
            if done[i]:  # the vector env's autoreset step: a fresh episode, reward 0
                o, info = env.reset()
                r, term, trunc, done[i] = 0.0, False, False, False
                assert vinfo["seed"][i] == info["seed"] and vinfo["t"][i] == 0.0
            else:
                o, r, term, trunc, info = env.step(actions[i])
                done[i] = term or trunc
                if done[i]:
                    assert vinfo["_record"][i] and vinfo["record"][i] == info["record"]
                    assert vinfo["outcome"][i] == info["outcome"]
                    records[i].append(info["record"])
            if isinstance(o, dict):
                assert all(np.array_equal(o[key], vo[key][i]) for key in o), (i, k)
            else:
                assert np.array_equal(o, vo[i]), (i, k)
            assert (r, term, trunc) == (vr[i], vterm[i], vtrunc[i]), (i, k)
            assert vinfo["case"][i] == info["case"]
    return records


# 2003 steps of Python per env (12 s of CPU), in the slow part: the pursue run below checks the
# same against single envs across autoresets; a vector env's 20 s truncation is this test's alone
@pytest.mark.slow
def test_the_vector_env_is_n_single_envs_bit_for_bit_autoresets_included():
    seeds = [0, 1]
    vec = _make_vec(2)
    assert isinstance(vec.unwrapped, NavigateVectorEnv)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert vec.action_space.shape == (2, 2) and vec.single_observation_space.shape == (19,)
    singles = [NavigateEnv() for _ in seeds]
    # sub-env 0 follows ORCA (stateful: an agent per trial) from one episode to the next, 1 stands
    # still until its 20 s run out (seed 1: no opponent comes by)
    vec_policy, single_policy = MethodPolicy(["orca", None], vec), MethodPolicy("orca", singles[0])
    vo, vinfo = vec.reset(seed=seeds)
    for i, (env, seed) in enumerate(zip(singles, seeds, strict=True)):
        o, info = env.reset(seed=seed)
        assert np.array_equal(o, vo[i]) and vinfo["seed"][i] == info["seed"] == seed

    def actions_of(k):
        a = np.zeros((2, 2), np.float32)
        a[0] = vec_policy(None)[0]
        assert np.array_equal(a[0], single_policy(None))
        return a

    records = _compare_with_single_envs(vec, singles, actions_of, 2003)
    assert [r["outcome"] for r in records[1]] == ["timeout"]
    assert len(records[0]) >= 2  # autoresets, on new seeds
    assert len({r["seed"] for r in records[0]}) == len(records[0])
    # the reference's episodes, the first and those after autoresets, are ORCA's trials
    theirs = run_trials([TrialSpec(parse_method("orca"), r["seed"]) for r in records[0]])
    assert [_without_log(r) for r in records[0]] == [_without_log(r) for r in theirs]


@pytest.mark.parametrize("behavior", REACTING)
def test_the_vector_env_under_reacting_opponents_is_n_single_envs_autoresets_included(behavior):
    # sub-env 0 follows OV-RUF from one episode to the next, 1 stands still (pursuers run it down), 2
    # drives a seeded random policy: every episode under the behaviour, started on the seed the
    # sub-env's generator draws, as each single env's reset() draws it
    kw = dict(opponent_behavior=behavior)
    vec = _make_vec(3, **kw)
    singles = [NavigateEnv(**kw) for _ in range(3)]
    vec_policy, single_policy = MethodPolicy(["ovruf", None, None], vec), MethodPolicy("ovruf", singles[0])
    vo, _ = vec.reset(seed=[5, 6, 7])
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=5 + i)
        assert np.array_equal(o, vo[i])
    rng = np.random.default_rng(0)

    def actions_of(k):
        a = np.zeros((3, 2), np.float32)
        a[0] = vec_policy(None)[0]
        assert np.array_equal(a[0], single_policy(None))
        a[2] = rng.uniform([-np.pi, 0.0], [np.pi, 1.0])
        return a

    records = _compare_with_single_envs(vec, singles, actions_of, 1500)
    assert all(r["opponent_behavior"] == behavior for rs in records for r in rs)
    assert len(records[0]) >= 2  # autoresets, on new seeds
    if behavior == "pursue":
        assert len(records[1]) >= 2 and {r["outcome"] for r in records[1]} == {"collision"}
    # the reference's episodes, the first and those after autoresets, are OV-RUF's trials
    theirs = _engine(["ovruf"] * len(records[0]), [r["seed"] for r in records[0]], behavior)
    assert [_without_log(r) for r in records[0]] == [_without_log(r) for r in theirs]


def test_torque_actions_and_dict_observations_likewise():
    kw = dict(action_type="torque", observation_type="dict", n_opponents=2)
    vec = NavigateVectorEnv(2, **kw)
    singles = [NavigateEnv(**kw) for _ in range(2)]
    # sub-env 1's full torque is the reference's action too as OV-RUF speeds up: it drives sub-env 0 only
    vec_policy, single_policy = MethodPolicy(["ovruf", None], vec), MethodPolicy("ovruf", singles[0])
    vec.reset(seed=[4, 5])
    for env, seed in zip(singles, (4, 5), strict=True):
        env.reset(seed=seed)

    def actions_of(k):
        a = np.ones((2, 2), np.float32)  # sub-env 1: full torque ahead, into whatever is there
        a[0] = vec_policy(None)[0]
        assert np.array_equal(a[0], single_policy(None))
        return a

    records = _compare_with_single_envs(vec, singles, actions_of, 700)
    assert records[0] and records[1]
    # the reference through its torques is OV-RUF's trial too (ovruf trials --opponents 2)
    theirs = run_trials([TrialSpec(parse_method("ovruf"), r["seed"], protocol_scenario(r["seed"], 2))
                         for r in records[0]])
    assert [_without_log(r) for r in records[0]] == [_without_log(r) for r in theirs]


def test_a_masked_reset_restarts_those_sub_envs_and_leaves_the_others_bit_for_bit():
    vec = NavigateVectorEnv(2)
    singles = [NavigateEnv(), NavigateEnv()]
    vec.reset(seed=[0, 3])
    singles[0].reset(seed=0)
    singles[1].reset(seed=3)
    ahead = np.array([[0.2, 1.0], [0.0, 1.0]], np.float32)
    for _ in range(40):
        vec.step(ahead)
        for env, a in zip(singles, ahead, strict=True):
            env.step(a)
    obs, info = vec.reset(seed=[9, None], options={"reset_mask": np.array([True, False])})
    o, _ = singles[0].reset(seed=9)
    assert np.array_equal(obs[0], o) and info["_seed"].tolist() == [True, False] and info["seed"][0] == 9
    # sub-env 1 went on: its record, energy included, is the single env's that was never reset
    while True:
        _, _, term, trunc, vinfo = vec.step(ahead)
        _, _, sterm, strunc, sinfo = singles[1].step(ahead[1])
        assert (term[1], trunc[1]) == (sterm, strunc)
        if sterm or strunc:
            break
    assert vinfo["record"][1] == sinfo["record"] and sinfo["record"]["energy"] > 0


def test_disabled_autoreset_holds_an_ended_sub_env_still():
    vec = NavigateVectorEnv(2, autoreset_mode="disabled")
    assert vec.metadata["autoreset_mode"] == AutoresetMode.DISABLED
    obs, _ = vec.reset(seed=[0, 1])
    into_wall = np.array([[0.0, 1.0], [0.0, 0.0]], np.float32)
    while True:
        obs, reward, term, trunc, info = vec.step(into_wall)
        if term[0] or trunc[0]:
            break
    last = obs[0].copy()
    for _ in range(3):
        obs, reward, term, trunc, info = vec.step(into_wall)
        assert np.array_equal(obs[0], last) and reward[0] == 0.0 and not (term[0] or trunc[0])
        assert "_record" not in info
    assert not vec.unwrapped.core.running[0] and vec.unwrapped.core.running[1]


def test_bad_vector_calls_are_refused():
    with pytest.raises(ValueError, match="num_envs"):
        NavigateVectorEnv(0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        NavigateVectorEnv(2, autoreset_mode="same_step")
    vec = NavigateVectorEnv(2)
    with pytest.raises(ValueError, match="name_or_method: 1 methods for 2 sub-env"):
        MethodPolicy(["ruf"], vec)
    with pytest.raises(ValueError, match="seed: 3 seeds for 2"):
        vec.reset(seed=[1, 2, 3])
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions: expected shape \(2, 2\)"):
        vec.step(np.zeros(2))
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.array([False, False])})
