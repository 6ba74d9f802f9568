"""ovruf's batched vector env as a Stable-Baselines3 `VecEnv` (docs/learning.md).

    from stable_baselines3 import PPO
    from ovruf.envs.sb3 import make_vec_env

    venv = make_vec_env(16, seed=0, action_repeat=10, normalize_actions=True)
    model = PPO("MlpPolicy", venv).learn(100_000)

SB3 takes a Gymnasium vector env for no env at all ("not a Gymnasium environment"); its own
make_vec_env builds one Python env per sub-env and steps them in a loop. NavigateVecEnv presents
NavigateVectorEnv, every sub-env a simulation of one `mujoco.batch.Batch` stepped in one call, through
SB3's VecEnv interface, with SB3's semantics:

- auto-reset in the step that ends an episode: the observation returned is the new episode's first,
  the last one is `infos[i]["terminal_observation"]`, the new episode's reset info `reset_infos[i]`;
  `infos[i]["TimeLimit.truncated"]` is a timeout (the protocol's 20 s);
- `seed(s)` gives sub-env i seed s + i at the next reset, as DummyVecEnv does; a sub-env reset by
  its episode's end draws its next scene seed from its own generator, as NavigateEnv.reset() does.
  So sub-env i is `DummyVecEnv([NavigateEnv, ...])`'s env i, bit for bit (tests/test_envs_sb3.py);
- infos are one dict per sub-env, NavigateEnv's keys (`record` at an episode's end), and with
  episode_statistics (make_vec_env's default) `infos[i]["episode"] = {"r", "l", "t"}`, which SB3's
  algorithms log as rollout/ep_rew_mean and ep_len_mean without a VecMonitor.

Needs the `rl` extra: pip install "ovruf[rl]" (stable-baselines3, with torch).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

try:
    from stable_baselines3.common.vec_env import VecEnv
except ImportError:  # pragma: no cover - the rl extra is installed where this module is tested
    raise ImportError('ovruf.envs.sb3 needs stable-baselines3: pip install "ovruf[rl]"') from None

from ovruf.envs.rendering import render_slots
from ovruf.envs.vector import NavigateVectorEnv
from ovruf.errors import quote


def _row(value, i: int):
    """Sub-env i's part of a batched info value: a dict's keys where their masks say so (a key
    without a mask is every sub-env's, as in RecordEpisodeStatistics' "episode"), a numpy scalar as
    a Python one, as NavigateEnv gives them."""
    if isinstance(value, dict):
        return {k: _row(v, i) for k, v in value.items()
                if not k.startswith("_") and (f"_{k}" not in value or value[f"_{k}"][i])}
    item = value[i]
    if isinstance(item, np.generic):
        return item.item()
    return item.copy() if isinstance(item, np.ndarray) else item


def unbatch_infos(infos: dict, n: int) -> list[dict]:
    """A Gymnasium vector env's info (arrays and their "_key" masks) as n dicts, one per sub-env."""
    return [_row(infos, i) for i in range(n)]


class SubEnv:
    """Sub-env i of the vector env, as get_attr, set_attr and env_method see it: its spaces (the
    vector env's single ones), its scene-seed generator and its frame; anything else is the vector
    env's own, shared by every sub-env."""

    def __init__(self, env: NavigateVectorEnv, index: int):
        self._env, self._index = env, index

    @property
    def observation_space(self) -> spaces.Space:
        return self._env.single_observation_space

    @property
    def action_space(self) -> spaces.Space:
        return self._env.single_action_space

    @property
    def np_random(self) -> np.random.Generator:
        return self._env._rng(self._index)

    def render(self):
        frames = render_slots(self._env, [self._index])
        return None if frames is None else frames[0]

    def __getattr__(self, name: str):
        return getattr(self._env, name)


class NavigateVecEnv(VecEnv):
    """A NavigateVectorEnv (ovruf/Navigate-v0 vectorised, one mujoco.batch.Batch) as an SB3 VecEnv.

    Args:
        env: A NavigateVectorEnv made with autoreset_mode="disabled" (this adapter resets each
            sub-env in the step that ends its episode, as SB3 expects), or a Gymnasium vector
            wrapper of one.

    Raises:
        ValueError: Another env, or one that resets itself.
    """

    def __init__(self, env):
        base = getattr(env, "unwrapped", env)
        if not isinstance(base, NavigateVectorEnv):
            raise ValueError(f"env: expected ovruf's NavigateVectorEnv (gymnasium.make_vec(..., "
                             f"vectorization_mode='vector_entry_point')), got {quote(env)}")
        if base.metadata["autoreset_mode"] != AutoresetMode.DISABLED:
            raise ValueError("env: make it with autoreset_mode='disabled': the adapter resets a sub-env "
                             "in the step that ends its episode, as SB3 expects (or use make_vec_env)")
        self.env, self.base = env, base
        self.sub_envs = [SubEnv(base, i) for i in range(base.num_envs)]
        self._actions = None
        super().__init__(base.num_envs, base.single_observation_space, base.single_action_space)

    # -- SB3's VecEnv ------------------------------------------------------------------------------

    def reset(self):
        seeds = self._seeds
        seed = None if all(s is None for s in seeds) else list(seeds)
        options = self._options
        if any(options) and any(o != options[0] for o in options):
            raise ValueError("set_options: every sub-env of one batch takes the same options (a "
                             "scenario); give one dict")
        obs, infos = self.env.reset(seed=seed, options=dict(options[0]) or None)
        self.reset_infos = unbatch_infos(infos, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait: call step_async(actions) first")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, infos = self.env.step(actions)
        dones = terminated | truncated
        out = unbatch_infos(infos, self.num_envs)
        for i, info in enumerate(out):
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        if dones.any():
            for i in np.flatnonzero(dones).tolist():
                out[i]["terminal_observation"] = _obs_row(obs, i)
            fresh, reset = self.env.reset(options={"reset_mask": dones})
            reset = unbatch_infos(reset, self.num_envs)
            for i in np.flatnonzero(dones).tolist():
                self.reset_infos[i] = reset[i]
            obs = _merge(obs, fresh, dones)
        # float32, as DummyVecEnv's buffer keeps them
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices=None) -> list:
        return [getattr(self.sub_envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        # the sub-envs share the vector env's attributes: one value for all, or none
        if sorted(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError(f"set_attr: the sub-envs share the vector env's {attr_name!r}; set it for "
                             "all of them (indices=None)")
        setattr(self.base, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        chosen = list(self._get_indices(indices))
        if method_name in vars(SubEnv):  # a sub-env's own: its frame
            return [getattr(self.sub_envs[i], method_name)(*method_args, **method_kwargs) for i in chosen]
        if sorted(chosen) != list(range(self.num_envs)):
            raise ValueError(f"env_method: {method_name!r} is the vector env's, shared by every sub-env; "
                             "call it for all of them (indices=None)")
        result = getattr(self.base, method_name)(*method_args, **method_kwargs)
        return [result] * len(chosen)

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        # the sub-envs are simulations of one Batch, never gymnasium.Wrapper-wrapped envs
        return [False] * len(list(self._get_indices(indices)))

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            warnings.warn(f"The render mode is {self.render_mode}, but this method assumes it is "
                          "`rgb_array` to obtain images.", stacklevel=2)
            return [None] * self.num_envs
        return list(render_slots(self.base, range(self.num_envs)))


def _obs_row(obs, i: int):
    if isinstance(obs, dict):
        return {k: v[i].copy() for k, v in obs.items()}
    return obs[i].copy()


def _merge(obs, fresh, rows: np.ndarray):
    """The step's observations with the rows of the sub-envs just reset from `fresh`."""
    if isinstance(obs, dict):
        return {k: np.where(rows.reshape(-1, *[1] * (v.ndim - 1)), fresh[k], v) for k, v in obs.items()}
    out = obs.copy()
    out[rows] = fresh[rows]
    return out


def make_vec_env(num_envs: int = 8, seed: int | None = None, threads: int | None = None,
                 **kwargs) -> NavigateVecEnv:
    """An SB3 VecEnv of num_envs ovruf/Navigate-v0 sub-envs in one mujoco.batch.Batch.

    Args:
        num_envs: The sub-envs.
        seed: Sub-env i's first scene is protocol seed `seed + i` (None: drawn).
        threads: The Batch's threads (None: every CPU).
        **kwargs: NavigateEnv's keyword arguments (docs/envs.md), action_repeat and
            normalize_actions among them; episode_statistics defaults to True here.

    Returns:
        The NavigateVecEnv.

    Raises:
        ValueError: A bad argument; the message names it.
    """
    kwargs.setdefault("episode_statistics", True)
    if "autoreset_mode" in kwargs:
        raise ValueError("autoreset_mode: the adapter resets each sub-env itself, as SB3 expects; "
                         "leave it out")
    venv = NavigateVecEnv(NavigateVectorEnv(num_envs, threads=threads, autoreset_mode="disabled", **kwargs))
    if seed is not None:
        venv.seed(seed)
    return venv


class ModelPolicy:
    """A trained SB3 model as the policy of an ovruf env, as MethodPolicy is a method's: `policy(obs)`
    is the model's action for the observations (`model.predict`, deterministic by default), for a
    single env or a vector env alike. Its episodes' records carry the env's `label`.

    Evaluate it in an env made as the one it learned in (the same action_repeat, normalize_actions,
    observation and action type): the spaces are checked, the control period cannot be.

    Args:
        model: A Stable-Baselines3 model (PPO, SAC, ..., or anything with `predict` and the two spaces).
        env: The ovruf env (NavigateEnv or NavigateVectorEnv, wrapped or not) it will drive.
        deterministic: The model's most likely action (True), or one sampled.

    Raises:
        ValueError: The env's observation or action space is not the model's.
    """

    def __init__(self, model, env, deterministic: bool = True):
        base = getattr(env, "unwrapped", env)
        vector = isinstance(base, NavigateVectorEnv)
        obs_space = base.single_observation_space if vector else base.observation_space
        act_space = base.single_action_space if vector else base.action_space
        for name, ours, theirs in (("observation", obs_space, model.observation_space),
                                   ("action", act_space, model.action_space)):
            if ours != theirs:
                raise ValueError(f"env: its {name} space {ours} is not the model's {theirs} (make the env "
                                 "as the one the model learned in: action_type, normalize_actions, "
                                 "observation_type, observed_opponents)")
        self.model, self.env, self.deterministic = model, env, deterministic

    def __call__(self, obs) -> np.ndarray:
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        return action
