"""The single env's own path (ovruf.envs.single): one MjData, a running episode's step in two compiled
calls. Held to the bit against EnvCore's own step on the same MjData, against the vector env (the
Batch), and against `ovruf trials`; its observation kernel against the numpy Observer."""

import hashlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.envs import MethodPolicy, NavigateEnv, NavigateVectorEnv
from ovruf.envs import kernels as env_kernels
from ovruf.envs.observation import Observer
from ovruf.navigation import parse_method
from ovruf.scenes.model import OpponentPath, Scenario, Segment
from ovruf.trial.task import TrialState
from ovruf.util import jit

pytestmark = pytest.mark.skipif(not jit.ENABLED, reason="the compiled path is off (OVRUF_NUMBA=0)")


def _digest(a) -> str:
    a = np.ascontiguousarray(a)
    return hashlib.sha256(f"{a.dtype.str}{a.shape}".encode() + a.tobytes()).hexdigest()


def _state(rng, m, k):
    H = rng.uniform(-2.5, 2.5, (m, 2))
    O = H[:, None] + rng.normal(size=(m, k, 2)) * rng.choice([0.05, 1.0, 20.0], size=(m, 1, 1))
    Vo = rng.normal(size=(m, k, 2)) * rng.choice([0.3, 30.0], size=(m, 1, 1))
    theta = rng.uniform(-4.0, 4.0, m)
    if k > 1:
        O[::3, 1] = O[::3, 0]  # a tie for the nearest: the world's order stands
    if m > 2 and k:
        O[1, -1] = np.nan  # a diverged simulation's opponent
        Vo[2, 0, 0] = np.inf
        theta[2] = -0.0
    z = np.zeros(m)
    return TrialState(H, theta, rng.normal(size=m) * 50, rng.normal(size=m), rng.normal(size=(m, 2)),
                      rng.uniform(-2.5, 2.5, (m, 2)), O, Vo, np.zeros(m, dtype=np.int64), 0.01, 2000,
                      np.arange(m), slice(None), z > 0, z > 0, np.zeros((m, 7), dtype=np.int32))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 9), st.integers(0, 4), st.integers(0, 5))
def test_the_observation_kernel_gives_the_numpy_observers_bits(seed, m, k, observed):
    state = _state(np.random.default_rng(seed), m, k)
    observer = Observer(observed)
    ours = observer(state)
    theirs = observer.numpy(state)
    assert ours.dtype == theirs.dtype == np.float32 and ours.shape == theirs.shape
    assert ours.tobytes() == theirs.tobytes()


def _run(env, actions, seeds):
    """Step env through seeds' episodes with actions(k, obs); every return, and the logs of the ends."""
    out, k = [], 0
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        out.append((obs, info))
        while True:
            obs, reward, terminated, truncated, info = env.step(actions(k, obs))
            k += 1
            out.append((obs, reward, terminated, truncated, info))
            if terminated or truncated:
                log = env.unwrapped.core.ended[0].log
                out.append({name: _digest(a) for name, a in log.items() if name != "meta"})
                break
    return out


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        if isinstance(x, tuple):
            assert len(x) == len(y)
            for u, v in zip(x, y, strict=True):
                if isinstance(u, dict) and any(isinstance(w, np.ndarray) for w in u.values()):
                    assert u.keys() == v.keys() and all(np.array_equal(u[key], v[key]) for key in u)
                elif isinstance(u, np.ndarray):
                    assert u.dtype == v.dtype and u.tobytes() == v.tobytes()
                else:
                    assert u == v
        else:
            assert x == y


class _OneVector:
    """A NavigateVectorEnv of one sub-env (autoreset disabled) with a single env's signature."""

    def __init__(self, **kwargs):
        self.env = NavigateVectorEnv(1, autoreset_mode="disabled", **kwargs)
        self.unwrapped = self.env

    def reset(self, seed):
        obs, info = self.env.reset(seed=[seed])
        return self._one(obs), {key: info[key][0] for key in info if not key.startswith("_")}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(np.asarray(action)[None])
        info = {key: info[key][0] for key in info if not key.startswith("_") and info[f"_{key}"][0]}
        return self._one(obs), float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def _one(self, obs):
        return {key: v[0] for key, v in obs.items()} if isinstance(obs, dict) else obs[0]


@pytest.mark.parametrize("kwargs", [{}, {"action_type": "torque", "observation_type": "dict"}])
def test_the_lean_step_is_envcores_step_and_the_vector_envs_bit_for_bit(kwargs):
    rng = np.random.default_rng(7)
    lean = NavigateEnv(**kwargs)
    table = rng.uniform(lean.action_space.low, lean.action_space.high, (4000, 2)).astype(np.float32)

    def actions(k, _obs):
        return table[k % len(table)] * (0.2 if k % 300 < 150 else 1.0)  # drift, then jitter

    general = NavigateEnv(**kwargs)
    general.core._lean = False  # EnvCore's own step, on the same kind of MjData
    vector = _OneVector(**kwargs)
    ours = _run(lean, actions, [3, 5])
    assert lean.core._lean and isinstance(lean.core.batch, type(general.core.batch))
    _same(ours, _run(general, actions, [3, 5]))
    _same(ours, _run(vector, actions, [3, 5]))
    # the runs hold a contact's end (seed 3 meets an opponent) beside a timeout's
    ends = [x[-1]["outcome"] for x in ours if isinstance(x, tuple) and len(x) == 5 and (x[2] or x[3])]
    assert "collision" in ends and "timeout" in ends


def test_a_lean_step_builds_no_trial_state_and_its_info_is_the_general_steps():
    # the lean path's point: its state is built only when asked for; a step's info asks for it only
    # under a perception (the seen pose beside the truth)
    lean, general = NavigateEnv(), NavigateEnv()
    general.core._lean = False
    lean.reset(seed=4), general.reset(seed=4)
    for k in range(40):
        action = np.array([0.3 * np.sin(k / 7), 0.5], dtype=np.float32)
        *_, info = lean.step(action)
        assert lean.core._fresh, f"step {k}: the TrialState was built"
        *_, expected = general.step(action)
        assert info == expected and "seen" not in info


def test_methodpolicy_through_the_lean_step_is_ovruf_trials_record():
    env = NavigateEnv()
    policy = MethodPolicy("ovruf", env)
    records = []
    for seed in (0, 2):
        env.reset(seed=seed)
        while True:
            _, _, terminated, truncated, info = env.step(policy(None))
            if terminated or truncated:
                records.append(info["record"])
                break
    theirs = run_trials([TrialSpec(parse_method("ovruf"), seed) for seed in (0, 2)])
    assert [{k: v for k, v in r.items() if k != "log"} for r in records] == [
        {k: v for k, v in r.items() if k != "log"} for r in theirs]


class _Exploding(Scenario):
    """The opponent's path turns NaN at 0.3 s: its servo's target is not finite (test_engine's)."""

    def opponent_states(self, t):
        pos, vel = super().opponent_states(t)
        return np.where((np.asarray(t) >= 0.3)[..., None, None], np.nan, pos), vel


def test_a_diverging_episode_ends_as_the_vector_envs_and_the_engines():
    mover = OpponentPath((0.0, 1.5), (Segment(20.0, (0.0, 0.0)),))
    scene = _Exploding((-2.0, 0.0), (2.0, 0.0), (mover,), "exploding")

    def actions(k, _obs):
        return np.array([0.1, 0.6], np.float32)

    # the warning rises within a control step: the step is taken again from its start, stopping at
    # that substep as Batch.rollout stops
    lean = _run(NavigateEnv(scenario=scene, n_opponents=1), actions, [0])
    _same(lean, _run(_OneVector(scenario=scene, n_opponents=1), actions, [0]))
    record = lean[-2][-1]["record"]
    assert record["outcome"] == "diverged" and "mjWARN" in record["warning"]
    assert record["sim_time"] <= 0.35  # noticed at the next control step
    # MethodPolicy's episode is the engine's trial, diverging as it does
    env = NavigateEnv(scenario=scene, n_opponents=1)
    policy = MethodPolicy("ovruf", env)
    env.reset(seed=0)
    while True:
        _, _, terminated, truncated, info = env.step(policy(None))
        if terminated or truncated:
            break
    (theirs,) = run_trials([TrialSpec(parse_method("ovruf"), 0, scene)])
    assert {k: v for k, v in info["record"].items() if k != "log"} == {
        k: v for k, v in theirs.items() if k != "log"}


def test_the_single_path_kernels_are_warmed_and_column_tables_are_flat():
    cols = env_kernels.act_columns([3, 4], [[5, 6]], [[7, 8]], [[9, 10]])
    assert cols.dtype == np.int64 and cols.tolist() == [3, 4, 5, 6, 7, 8, 9, 10]
    cols = env_kernels.observe_columns(np.arange(7), np.arange(6), np.zeros((0, 2)), np.zeros((0, 2)),
                                       [1, 2], np.array([0, 1, 2, 3, 4]))
    assert cols.tolist() == [*range(7), *range(6), 1, 2, 0, 1, 2, 3, 4]


@pytest.mark.parametrize("lean", [True, False])
def test_an_episode_a_policy_only_partly_drove_is_the_envs_record_without_cases(lean):
    # MethodPolicy's offers log OV-RUF's cases; an episode where some actions were not the offer is the
    # env's driver's record, and a driver has no cases (trial_metrics refused the mixture)
    env = NavigateEnv(label="mixed")
    env.core._lean = lean and env.core._lean
    policy = MethodPolicy("ovruf", env)
    obs, _ = env.reset(seed=4)
    for k in range(2000):
        action = policy(obs)
        if k % 5 == 0:
            action = np.array([0.2, 0.5], dtype=np.float32)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    record = info["record"]
    assert record["method"] == "mixed" and record["case_shares"] is None
    assert terminated or truncated
