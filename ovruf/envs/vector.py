"""NavigateVectorEnv: N ovruf/Navigate-v0 sub-envs stepped together in one `mujoco.batch.Batch` call.

    envs = gymnasium.make_vec("ovruf.envs:ovruf/Navigate-v0", num_envs=256,
                              vectorization_mode="vector_entry_point")

Gymnasium's next-step autoreset (its default): the step after a sub-env's episode ends starts its next
episode instead (reward 0, not terminated, the action ignored), on a scene seed drawn from that
sub-env's generator, as NavigateEnv.reset() draws one. So sub-env i, reset with seed s + i and given
the same actions, is a NavigateEnv reset with seed s + i and reset() after each episode, bit for bit,
under any opponent behaviour (every sub-env runs the env's: its part told each episode's seed).
"""

from __future__ import annotations

import copy

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ovruf.envs.actions import ActionMap, action_space
from ovruf.envs.config import EnvConfig, resolve_scenario
from ovruf.envs.core import EnvCore
from ovruf.envs.episodes import EpisodeStatistics
from ovruf.envs.navigate import (
    MAX_SEED,
    check_finite,
    check_options,
    check_render,
    check_seed,
    check_seeds,
)
from ovruf.envs.navigate import max_episode_steps as episode_steps
from ovruf.envs.observation import as_dict, space
from ovruf.envs.rendering import render_slots
from ovruf.envs.seen import pose_info
from ovruf.errors import quote

AUTORESET_MODES = {"next_step": AutoresetMode.NEXT_STEP, "disabled": AutoresetMode.DISABLED}


def _autoreset_mode(value) -> AutoresetMode:
    if isinstance(value, AutoresetMode) and value in AUTORESET_MODES.values():
        return value
    if isinstance(value, str) and value in AUTORESET_MODES:
        return AUTORESET_MODES[value]
    raise ValueError(f"autoreset_mode: expected 'next_step' or 'disabled' (AutoresetMode.NEXT_STEP or "
                     f"DISABLED), got {quote(value)}")


class NavigateVectorEnv(VectorEnv):
    """ovruf/Navigate-v0 vectorised: every sub-env in one `mujoco.batch.Batch`.

    Made by `gymnasium.make_vec("ovruf.envs:ovruf/Navigate-v0", num_envs=n,
    vectorization_mode="vector_entry_point", ...)`.

    Args:
        num_envs: The number of sub-envs.
        threads: The Batch's threads (None: every CPU).
        autoreset_mode: "next_step" (Gymnasium's default), or "disabled": a sub-env whose episode
            has ended stands still (no physics, reward 0, not terminated or truncated again, its
            last observation) until `reset(options={"reset_mask": mask})` starts it again, which is
            how an evaluation runs each seed once.
        render_mode: "rgb_array" renders a tuple of one frame per sub-env; or None.
        render_size: (width, height) of a frame in pixels, multiples of 16.
        max_episode_steps: What `gymnasium.make_vec` passes on from the registered spec (2000) or
            from its own keyword: None, or at least the env's own count ceil(2000 / action_repeat),
            at which every episode has ended (its 20 s); a smaller one is refused, since cutting an
            episode short would end its trial without an outcome (the single env's TimeLimit does
            that).
        **kwargs: `NavigateEnv`'s keyword arguments, for every sub-env (action_repeat,
            normalize_actions and episode_statistics among them).

    Raises:
        ValueError: A bad num_envs, threads or keyword argument; the message names it.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(self, num_envs: int = 1, threads: int | None = None, autoreset_mode="next_step",
                 render_mode: str | None = None, render_size=(480, 384), max_episode_steps=None, **kwargs):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs: expected an integer >= 1, got {quote(num_envs)}")
        if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
            raise ValueError(f"threads: expected an integer >= 1 or None, got {quote(threads)}")
        self.render_size = check_render(render_mode, render_size, self.metadata["render_modes"])
        self.metadata = {**self.metadata, "autoreset_mode": _autoreset_mode(autoreset_mode)}
        self.config = EnvConfig.from_kwargs(kwargs)
        self.num_envs = int(num_envs)
        limit = episode_steps(self.config.action_repeat)
        if max_episode_steps is not None and (isinstance(max_episode_steps, bool) or not isinstance(
                max_episode_steps, int | np.integer) or max_episode_steps < limit):
            raise ValueError(f"max_episode_steps: expected None or an integer >= {limit} (every episode "
                             f"ends by its 20 s, step {limit} at action_repeat="
                             f"{self.config.action_repeat}), got {quote(max_episode_steps)}")
        self.max_episode_steps = limit
        self.core = EnvCore(self.config, self.num_envs, threads=threads)
        self.actions = self.core.actions = ActionMap(self.config.action_type, self.config.normalize_actions)
        self._stats = EpisodeStatistics(self.num_envs) if self.config.episode_statistics else None
        self.single_action_space = action_space(self.config.action_type, self.config.normalize_actions)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.single_observation_space = space(self.config.observation_type, self.config.observed_opponents)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = render_mode
        self._renderer = None
        self._rngs: list = [None] * self.num_envs  # each sub-env's generator of scene seeds
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._next_step = self.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP

    def _rng(self, i: int) -> np.random.Generator:
        if self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random()
        return self._rngs[i]

    def _obs(self, flat: np.ndarray):
        if self.config.observation_type == "dict":
            return as_dict(flat, self.config.observed_opponents)
        return flat.copy()

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        """Start new episodes: in every sub-env, or in those of a mask, the others going on.

        Args:
            seed: An int (sub-env i gets seed + i), a list of one seed or None per sub-env, or None
                (each draws its scene seed from its generator).
            options: `{"reset_mask": mask}` (a numpy bool array (num_envs,)): only those sub-envs;
                `{"scenario": ...}`: a fixed scene for these episodes.

        Returns:
            The observations (num_envs, ...) and the info dict.

        Raises:
            ValueError: A bad seed, mask or option.
        """
        n = self.num_envs
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(n, dtype=bool)
        elif not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (n,)
                  and mask.any()):
            raise ValueError(f"options['reset_mask']: expected a numpy bool array of shape ({n},) with a "
                             f"True, got {quote(mask)}")
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            super().reset(seed=check_seed(seed))
        seeds = check_seeds(seed, n)
        options = check_options(options)
        fixed = options.get("scenario")
        if fixed is not None:
            fixed = resolve_scenario(fixed, "options['scenario']")
        slots = np.flatnonzero(mask)
        scene_seeds = []
        for i in slots.tolist():
            if seeds[i] is not None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
                scene_seeds.append(seeds[i])
            else:
                scene_seeds.append(int(self._rng(i).integers(MAX_SEED)))
        scenes = [self.core.scene(s, fixed) for s in scene_seeds]
        obs, _ = self.core.reset(slots, scene_seeds, scenes)
        self._autoreset[slots] = False
        if self._stats is not None:
            self._stats.start(slots)
        infos = self._infos(np.zeros(n, dtype=bool))
        for key in [k for k in infos if k.startswith("_")]:
            infos[key] &= mask
            if isinstance(infos[key[1:]], dict):  # "seen", "truth": their own masks too
                for name in [k for k in infos[key[1:]] if k.startswith("_")]:
                    infos[key[1:]][name] &= mask
        return self._obs(obs), infos

    def step(self, actions):
        """One control period of every running sub-env: `action_repeat` 10 ms control steps (one
        by default); a sub-env whose episode ends within it stands still for the rest.

        Args:
            actions: Shape (num_envs, 2), one action per sub-env (docs/envs.md, "Actions").

        Returns:
            (observations, rewards, terminations, truncations, infos), each with num_envs rows; the
            record of a sub-env whose episode ended is `infos["record"][i]`, where
            `infos["_record"][i]` is True. A reward is the sum of the period's control steps'.

        Raises:
            RuntimeError: Before `reset`.
            ValueError: Actions of another shape, or not finite.
        """
        core = self.core
        if core.state is None:
            raise RuntimeError("step: call reset() first")
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 2):
            raise ValueError(f"actions: expected shape ({self.num_envs}, 2), got {a.shape}")
        # a sub-env that resets on this step ignores its action, as Gymnasium's next-step autoreset does
        check_finite(a, "actions", core, ~self._autoreset if self._next_step else None)
        restart = None
        if self._next_step and self._autoreset.any():
            slots = np.flatnonzero(self._autoreset)
            seeds = [int(self._rng(i).integers(MAX_SEED)) for i in slots.tolist()]
            restart = (slots, seeds, [core.scene(s) for s in seeds])
        a = self.actions.native(a, core)
        repeat = self.config.action_repeat
        if repeat == 1:
            obs, reward, ended = core.step(a, restart)
        else:
            obs, reward, ended = self._period(a, restart, repeat)
        timeout = np.zeros(self.num_envs, dtype=bool)
        for s in np.flatnonzero(ended).tolist():
            timeout[s] = core.ended[s].outcome == "timeout"
        self._autoreset = ended
        infos = self._infos(ended)
        if self._stats is not None:
            # a restarted sub-env's step is no step of its new episode (RecordEpisodeStatistics' rule)
            counted = np.ones(self.num_envs, dtype=bool)
            if restart is not None:
                counted[restart[0]] = False
                self._stats.start(restart[0])
            self._stats.add(reward, counted)
            if ended.any():
                infos["episode"], infos["_episode"] = self._stats.episodes(ended), ended.copy()
        return self._obs(obs), reward, ended & ~timeout, ended & timeout, infos

    def _period(self, a: np.ndarray, restart, repeat: int):
        """`repeat` control steps holding the actions a (native): the rewards summed, the episodes that
        ended in any of them. Those that restart do so on the last, so that they stand still until
        their new episode's first state, which the step returns, as with one control step."""
        core = self.core
        self.actions.hold(a, core)
        total = np.zeros(self.num_envs)
        ended = np.zeros(self.num_envs, dtype=bool)
        now = a
        for j in range(repeat):
            last = j == repeat - 1
            obs, reward, done = core.step(now, restart if last else None)
            total += reward
            ended |= done
            if not last:
                if not (core.running | core.pending).any() and restart is None:
                    break  # every sub-env has ended: the rest of the period would move nothing
                now = self.actions.held(a, core)
        return obs, total, ended

    def _infos(self, ended: np.ndarray) -> dict:
        """NavigateEnv's info keys, batched as Gymnasium's vector envs batch them (an array per key and
        a mask "_key" of the sub-envs that have it)."""
        core, n = self.core, self.num_envs
        every = np.ones(n, dtype=bool)
        names = np.empty(n, dtype=object)
        names[:] = core.scene_name
        infos = {"seed": core.seed.copy(), "scenario": names, "t": core.ctx.step * core.dt,
                 "case": core.navigation.case.astype(np.int64)}
        for key in list(infos):
            infos[f"_{key}"] = every.copy()
        state = core.state
        if state is not None and state.seen is not None:  # under a perception: what was seen, and the truth
            for key, of in (("seen", state.seen), ("truth", state)):
                part = pose_info(of, slice(None))
                infos[key] = {**part, **{f"_{name}": every.copy() for name in part}}
                infos[f"_{key}"] = every.copy()
        if ended.any():
            # object arrays: a time to goal is a number or None, a record a dict (trials.jsonl's fields)
            for key in ("outcome", "time_to_goal", "record"):
                infos[key] = np.full(n, None, dtype=object)
                infos[f"_{key}"] = ended.copy()
            for s in np.flatnonzero(ended).tolist():
                e = core.ended[s]
                infos["outcome"][s] = e.outcome
                infos["time_to_goal"][s] = e.record["time_to_goal"]
                infos["record"][s] = copy.deepcopy(e.record)
        return infos

    def render(self):
        frames = render_slots(self, range(self.num_envs))
        return None if frames is None else tuple(frames)

    def close_extras(self, **kwargs):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
