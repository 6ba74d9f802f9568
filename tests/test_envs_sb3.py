"""ovruf.envs.sb3: the batched vector env as a Stable-Baselines3 VecEnv (docs/learning.md), against
SB3's own DummyVecEnv of single envs (the same steps, resets and infos, bit for bit), SB3's checks
and wrappers, and a short PPO run whose logged episode statistics are checked against the episodes'
own records. Needs the rl extra (pip install torch==2.13.0 && pip install -e ".[rl]"): skipped
without stable-baselines3; run with `pytest -m rl`."""

import csv
import importlib.util
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.logger import KVWriter, Logger  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.utils import check_for_correct_spaces  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan, VecEnv, VecMonitor  # noqa: E402

from ovruf.engine.batch import TrialSpec, run_trials  # noqa: E402
from ovruf.engine.rundir import read_records  # noqa: E402
from ovruf.envs import NavigateEnv, NavigateVectorEnv  # noqa: E402
from ovruf.envs.sb3 import ModelPolicy, NavigateVecEnv, make_vec_env  # noqa: E402
from ovruf.navigation import parse_method  # noqa: E402
from ovruf.scenes.draw import protocol_scenario  # noqa: E402
from ovruf.scenes.model import OpponentPath, Scenario, Segment  # noqa: E402

pytestmark = pytest.mark.rl
REPO = Path(__file__).resolve().parent.parent
EXAMPLE = REPO / "examples" / "train_ppo.py"

# a near target beside a standing opponent: episodes of a second or two (success or collision)
SHORT = Scenario((-2.0, 0.0), (-1.2, 0.3), (OpponentPath((-1.5, -0.4), (Segment(20.0, (0.0, 0.0)),)),),
                 "short")


def _actions(obs, rng):
    """Roughly at the target (normalised heading), a random speed: the same for both sides."""
    a = rng.uniform([-0.2, -1.0], [0.2, 1.0], (len(obs), 2)).astype(np.float32)
    a[:, 0] += np.arctan2(obs[:, 1], obs[:, 0]) / np.pi
    return a


def _without_log(record: dict) -> dict:
    return {k: v for k, v in record.items() if k != "log"}


def _without_wall_time(info: dict) -> dict:
    out = {k: v for k, v in info.items() if k != "terminal_observation"}
    if "episode" in out:
        out["episode"] = {k: v for k, v in out["episode"].items() if k != "t"}
    return out


def test_the_adapter_is_sb3s_dummy_vec_env_of_single_envs_bit_for_bit():
    kw = dict(scenario=SHORT, action_repeat=20, normalize_actions=True, episode_statistics=True)
    ours = make_vec_env(3, **kw)
    theirs = DummyVecEnv([lambda: NavigateEnv(**kw)] * 3)
    assert isinstance(ours, VecEnv) and ours.num_envs == 3
    check_for_correct_spaces(ours, theirs.observation_space, theirs.action_space)
    ours.seed(11)
    theirs.seed(11)
    obs, their_obs = ours.reset(), theirs.reset()
    assert np.array_equal(obs, their_obs) and ours.reset_infos == theirs.reset_infos
    assert [i["seed"] for i in ours.reset_infos] == [11, 12, 13]
    rng = np.random.default_rng(3)
    ends = 0
    for k in range(60):
        a = _actions(obs, rng)
        obs, rewards, dones, infos = ours.step(a)
        their_obs, their_rewards, their_dones, their_infos = theirs.step(a)
        assert np.array_equal(obs, their_obs), k
        assert np.array_equal(rewards, their_rewards) and rewards.dtype == their_rewards.dtype
        assert np.array_equal(dones, their_dones)
        assert [_without_wall_time(i) for i in infos] == [_without_wall_time(i) for i in their_infos], k
        for i in np.flatnonzero(dones):
            assert np.array_equal(infos[i]["terminal_observation"], their_infos[i]["terminal_observation"])
            assert infos[i]["record"]["outcome"] in ("success", "collision")
            assert infos[i]["episode"]["t"] > 0.0
            # the new episode: its first state returned, on the seed the sub-env's generator drew
            assert ours.reset_infos[i] == theirs.reset_infos[i] and ours.reset_infos[i]["t"] == 0.0
            assert ours.reset_infos[i]["seed"] != infos[i]["seed"]
            ends += 1
    assert ends >= 6


def test_dict_observations_come_as_sb3_takes_them():
    kw = dict(scenario=SHORT, observation_type="dict", action_type="torque", action_repeat=25)
    ours, theirs = make_vec_env(2, **kw), DummyVecEnv([lambda: NavigateEnv(**kw)] * 2)
    ours.seed(0)
    theirs.seed(0)
    obs, their_obs = ours.reset(), theirs.reset()
    done_once = False
    for _ in range(40):
        a = np.ones((2, 2), np.float32) * 0.8
        obs, _, dones, infos = ours.step(a)
        their_obs, _, _, their_infos = theirs.step(a)
        assert obs.keys() == their_obs.keys()
        assert all(np.array_equal(obs[key], their_obs[key]) for key in obs)
        for i in np.flatnonzero(dones):
            mine, other = infos[i]["terminal_observation"], their_infos[i]["terminal_observation"]
            assert all(np.array_equal(mine[key], other[key]) for key in mine)
            done_once = True
    assert done_once


def test_sb3s_checks_pass_and_its_monitors_agree_with_the_envs_statistics():
    env = NavigateEnv(normalize_actions=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, warn=True)  # SB3's own: spaces, returns, NaN; not even the radians warning
    assert [str(w.message) for w in caught] == []
    # VecCheckNan over the adapter: no NaN or inf in an observation, a reward or an action
    venv = VecCheckNan(make_vec_env(2, seed=0, action_repeat=50), raise_exception=True)
    venv.reset()
    for _ in range(45):  # past the 40 steps of a 20 s episode: through an auto-reset
        venv.step(np.stack([venv.action_space.sample() for _ in range(2)]))
    # SB3's Monitor over a single env, beside the env's own statistics: the same episode
    kw = dict(scenario=SHORT, action_repeat=5)
    monitored, ours = Monitor(NavigateEnv(**kw)), NavigateEnv(episode_statistics=True, **kw)
    obs, _ = monitored.reset(seed=0)
    ours.reset(seed=0)
    while True:
        a = np.array([math.atan2(obs[1], obs[0]), 1.0], np.float32)
        obs, _, term, trunc, theirs = monitored.step(a)
        *_, info = ours.step(a)
        if term or trunc:
            break
    assert theirs["episode"]["r"] == round(info["episode"]["r"], 6)  # Monitor rounds to 6 places
    assert theirs["episode"]["l"] == info["episode"]["l"] and info["outcome"] == "success"
    # VecMonitor over the adapter: no "already wrapped with a Monitor" warning, and the same lengths
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        vec = VecMonitor(make_vec_env(2, seed=0, scenario=SHORT, action_repeat=10))
    obs, seen = vec.reset(), 0
    for _ in range(40):
        a = np.stack([np.arctan2(obs[:, 1], obs[:, 0]), np.ones(2)], axis=1).astype(np.float32)
        obs, _, dones, infos = vec.step(a)
        for i in np.flatnonzero(dones):
            seen += 1
            assert infos[i]["episode"]["l"] == math.ceil((infos[i]["record"]["steps"] - 1) / 10)
    assert seen >= 2


def test_attributes_methods_and_seeds_as_sb3_asks_for_them():
    venv = make_vec_env(3, action_repeat=10, render_mode="rgb_array", render_size=(160, 128))
    base = venv.base
    assert venv.get_attr("render_mode") == ["rgb_array"] * 3 and venv.render_mode == "rgb_array"
    assert venv.get_attr("action_space", [1]) == [base.single_action_space]
    assert venv.get_attr("max_episode_steps") == [200] * 3
    assert venv.env_is_wrapped(Monitor) == [False] * 3 and venv.has_attr("config")
    assert venv.seed(4) == [4, 5, 6]
    venv.reset()
    assert [i["seed"] for i in venv.reset_infos] == [4, 5, 6]
    frames = venv.env_method("render", indices=[2])
    assert len(frames) == 1 and frames[0].shape == (128, 160, 3)
    assert np.array_equal(venv.get_images()[2], frames[0])
    fixed = protocol_scenario(42)  # one fixed scene for every sub-env's next reset
    venv.set_options({"scenario": fixed})
    venv.reset()
    assert [i["scenario"] for i in venv.reset_infos] == ["protocol:42"] * 3
    venv.set_options([{"scenario": fixed}, {}, {}])
    with pytest.raises(ValueError, match="set_options: every sub-env of one batch takes the same options"):
        venv.reset()
    venv.set_attr("label", "mine")
    assert venv.get_attr("label") == ["mine"] * 3
    with pytest.raises(ValueError, match="set_attr: the sub-envs share the vector env's 'label'"):
        venv.set_attr("label", "x", indices=[0])
    with pytest.raises(ValueError, match="env_method: 'reset' is the vector env's"):
        venv.env_method("reset", indices=[1])
    with pytest.raises(ValueError, match="autoreset_mode='disabled'"):
        NavigateVecEnv(NavigateVectorEnv(2))
    with pytest.raises(ValueError, match="env: expected ovruf's NavigateVectorEnv"):
        NavigateVecEnv(NavigateEnv())
    venv.close()


def test_model_policy_drives_an_env_as_the_model_predicts_and_refuses_other_spaces():
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", make_vec_env(2, normalize_actions=True), n_steps=16, batch_size=32,
                device="cpu", seed=0)
    env = NavigateEnv(normalize_actions=True, action_repeat=10, label="ppo")
    policy = ModelPolicy(model, env)
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        action = policy(obs)
        assert np.array_equal(action, model.predict(obs, deterministic=True)[0])
        obs, *_ = env.step(action)
    with pytest.raises(ValueError, match="env: its action space Box"):
        ModelPolicy(model, NavigateEnv())  # radians, not [-1, 1]
    with pytest.raises(ValueError, match="env: its observation space"):
        ModelPolicy(model, NavigateVectorEnv(2, normalize_actions=True, n_opponents=2))


class _Capture(KVWriter):
    """The logger's dumps, kept."""

    def __init__(self):
        self.rows = []

    def write(self, key_values, key_excluded, step=0):
        self.rows.append(dict(key_values))

    def close(self):
        pass


# a PPO run of 2048 steps: 10-20 s on 2 cores (torch's import and 10 s of physics), in the slow part
@pytest.mark.slow
def test_ppo_runs_2000_steps_on_the_adapter_and_logs_the_envs_own_episodes():
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    ended = []

    class Episodes(BaseCallback):
        def _on_step(self):
            for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
                if done:
                    ended.append(info)
            return True

    k = 10
    torch.set_num_threads(1)  # a small MLP: the cores are the physics's (4 times faster on 2 busy cores)
    venv = make_vec_env(4, seed=0, action_repeat=k, normalize_actions=True)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=2, seed=0, device="cpu")
    capture = _Capture()
    model.set_logger(Logger(None, [capture]))
    model.learn(total_timesteps=2000, callback=Episodes())
    # two rollouts of 4 x 256 steps: PPO stops at the first multiple of 1024 past 2000
    assert model.num_timesteps == 2048
    last = capture.rows[-1]
    assert last["time/total_timesteps"] == 2048
    losses = {key: value for row in capture.rows for key, value in row.items() if key.startswith("train/")}
    expected = {"train/loss", "train/value_loss", "train/policy_gradient_loss", "train/entropy_loss"}
    assert expected <= set(losses)
    assert all(math.isfinite(v) for v in losses.values()), losses
    assert losses["train/value_loss"] >= 0.0 and 0.0 <= losses["train/clip_fraction"] <= 1.0
    # the logged episodes are the env's: each one's return and length from its own record and scene
    assert 8 <= len(ended) <= 100
    bonus = {"success": 10.0, "collision": -10.0, "wall": -10.0}
    for info in ended:
        record, terminal = info["record"], info["terminal_observation"]
        scene = protocol_scenario(record["seed"])
        progress = math.dist(scene.start, scene.target) - math.hypot(terminal[0], terminal[1])
        expected = progress - 0.1 * record["sim_time"] + bonus.get(record["outcome"], 0.0)
        assert info["episode"]["r"] == pytest.approx(expected, abs=1e-5)
        assert info["episode"]["l"] == math.ceil((record["steps"] - 1) / k) <= 200
    assert last["rollout/ep_len_mean"] == pytest.approx(np.mean([i["episode"]["l"] for i in ended]))
    assert last["rollout/ep_rew_mean"] == pytest.approx(np.mean([i["episode"]["r"] for i in ended]))


def _example():
    spec = importlib.util.spec_from_file_location("train_ppo", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# 1,024 training steps, then 3 held-out seeds for each of three policies: 20-40 s on 2 cores
@pytest.mark.slow
def test_the_ppo_example_trains_and_is_judged_beside_the_built_ins_on_held_out_seeds(tmp_path, monkeypatch):
    from figcheck import catch_saves

    saved = catch_saves(monkeypatch)
    out = tmp_path / "ppo"
    argv = ["--timesteps", "1024", "--envs", "4", "--eval-seeds", "3", "--out", str(out)]
    assert _example().main(argv) == 0
    records = read_records(out / "trials.jsonl", repair=False)  # checked field by field
    by = {(r["method"], r["seed"]): r for r in records}
    assert sorted(by) == sorted((m, s) for m in ("ppo", "ovruf", "ruf") for s in range(3))
    # the built-ins through the env are ovruf trials' own trials
    theirs = run_trials([TrialSpec(parse_method(m), s) for m in ("ovruf", "ruf") for s in range(3)])
    assert [_without_log(by[(r["method"], r["seed"])]) for r in theirs] == [_without_log(r) for r in theirs]
    assert {by[("ppo", s)]["name"] for s in range(3)} == {"policy"}
    # the learning curve: every training episode, none on a held-out seed, each within its 20 s
    with open(out / "learning_curve.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) >= 4  # 256 steps a sub-env, an episode at most 200
    steps = [int(r["timesteps"]) for r in rows]
    assert steps == sorted(steps) and steps[-1] <= 1024
    assert all(1 <= int(r["length"]) <= 200 and int(r["seed"]) >= 3 for r in rows)
    png = [s for s in saved if s["path"].endswith("learning_curve.png")]
    assert len(png) == 1 and png[0]["cut"] == []
    assert (out / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "summary.md").read_text()
    assert "| ppo |" in md and "| ovruf |" in md and (out / "ppo_model.zip").stat().st_size > 0


# one PPO rollout of 2,048 steps and five held-out episodes: 15-30 s on 2 cores
@pytest.mark.slow
def test_the_pages_sb3_example_runs(capsys):
    # docs/learning.md's Stable-Baselines3 example, in a plain fence (the docs' own test runs the
    # python ones where SB3 may be absent): here, where it is installed
    text = (REPO / "docs" / "learning.md").read_text(encoding="utf-8")
    blocks = [code for lang, code in re.findall(r"^```(\w*)\n(.*?)^```", text, re.S | re.M)
              if lang == "" and "stable_baselines3" in code]
    assert len(blocks) == 1
    code = blocks[0].replace("total_timesteps=100_000", "total_timesteps=256")
    assert code != blocks[0]  # the page's count, cut for the test
    scope: dict = {"__name__": "__docs__"}
    exec(compile(code, "learning.md", "exec"), scope)
    assert scope["model"].num_timesteps == 2048  # one rollout: 16 sub-envs x n_steps 128
    records = scope["records"]
    assert sorted(records) == [0, 1, 2, 3, 4] and {r["method"] for r in records.values()} == {"ppo"}
    wins = sum(r["outcome"] == "success" for r in records.values())
    assert capsys.readouterr().out.strip() == f"{wins} of 5"
