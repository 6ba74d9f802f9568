"""NavigateEnv: ovruf/Navigate-v0, one robot crossing the field among opponents (docs/envs.md).

One episode is one trial of `ovruf trials`: the same world (MuJoCo at 2 ms, or --timestep's), scene,
opponents (any behaviour of ovruf.opponents.behaviors, as --opponent-behavior: scripted, pursue, orca or a
registered one), controller, outcome rules and record; one step is one control step (10 ms: 5 physics
steps at 2 ms).
"""

from __future__ import annotations

import copy
import math

import gymnasium as gym
import numpy as np

from ovruf.envs.actions import ActionMap, action_space
from ovruf.envs.config import EnvConfig, resolve_scenario
from ovruf.envs.core import EnvCore
from ovruf.envs.episodes import EpisodeStatistics
from ovruf.envs.observation import as_dict, space
from ovruf.envs.rendering import render_human, render_slots
from ovruf.envs.seen import pose_info
from ovruf.envs.single import SingleCore
from ovruf.errors import UserError, quote
from ovruf.protocol import CONTROL_PERIOD, TIME_LIMIT
from ovruf.video.render import parse_panel
from ovruf.viewer.window import display_problem

MAX_SEED = 2**63  # records keep a seed as a signed 64-bit integer, as ovruf trials does
OPTION_KEYS = ("scenario",)
# an episode's control steps at most, the registered spec's max_episode_steps: the protocol's 20 s at
# 100 Hz, 2000
CONTROL_STEPS = round(TIME_LIMIT / CONTROL_PERIOD)


def max_episode_steps(action_repeat: int = 1) -> int:
    """An episode's env steps at most: ceil(2000 / action_repeat). The trial times out on its control
    step 2000 (20 s), which env step ceil(2000 / k) holds when each holds k control steps."""
    return -(-CONTROL_STEPS // action_repeat)


ACTION_ELEMENTS = {"heading": ("heading", "speed"), "torque": ("left torque", "right torque")}


def check_finite(a: np.ndarray, where: str, core, rows=None) -> None:
    """A ValueError naming the first NaN or inf element of the actions (of `rows`, if given), its
    episode's seed and time: it would reach the wheels as a NaN torque and end the episode
    "diverged", blaming the physics. rows: (n,) bool, the rows whose actions are used."""
    bad = ~np.isfinite(a)
    if rows is not None:
        bad[~rows] = False
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        element = ACTION_ELEMENTS.get(core.config.action_type, ("", ""))[index[-1]]
        slot = index[0] if a.ndim == 2 else 0
        raise ValueError(f"{where}[{', '.join(map(str, index))}]: the {element} must be a finite number, "
                         f"got {a[index]} (seed {int(core.seed[slot])}, "
                         f"t = {int(core.ctx.step[slot]) * core.dt:.3f} s)")


def check_seed(seed, where: str = "seed") -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= seed < MAX_SEED:
        raise ValueError(f"{where}: expected an integer in [0, 2**63), got {quote(seed)}")
    return int(seed)


def check_seeds(seed, n: int) -> list:
    """A vector env's reset seeds: an int (sub-env i gets seed + i), a list of one seed or None per
    sub-env, or None (n Nones), each checked."""
    if seed is None:
        return [None] * n
    if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
        return [check_seed(int(seed) + i, f"seed + {i}") for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"seed: {len(seeds)} seeds for {n} sub-envs")
    return [None if s is None else check_seed(s, f"seed[{i}]") for i, s in enumerate(seeds)]


def check_render(render_mode, render_size, modes) -> tuple[int, int]:
    if render_mode not in (None, *modes):
        allowed = " or ".join(["None", *(repr(m) for m in modes)])
        raise ValueError(f"render_mode: expected {allowed}, got {quote(render_mode)}")
    if render_mode == "human":
        problem = display_problem()
        if problem is not None:
            raise ValueError(f"render_mode: 'human' shows the frames in a window, and that needs a display "
                             f"({problem}); render_mode='rgb_array' works anywhere: render() returns each "
                             "frame as an array, and `ovruf render` writes a video")
    try:
        return parse_panel(render_size)
    except UserError as exc:  # its message names the CLI's flag
        raise ValueError(f"render_size: {str(exc).partition(': ')[2]}") from None


def check_options(options) -> dict:
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"options: expected a dict, got {quote(options)}")
    unknown = sorted(set(options) - set(OPTION_KEYS))
    if unknown:
        raise ValueError(f"options: unknown key {quote(unknown[0])} (known: {', '.join(OPTION_KEYS)})")
    return options


def step_info(core: EnvCore, s: int) -> dict:
    """A step's info for slot s: the scene, the time, the reference's case; at the end, the outcome,
    the time to goal and the record (the fields of a trials.jsonl line)."""
    info = {"seed": int(core.seed[s]), "scenario": core.scene_name[s],
            "t": float(core.ctx.step[s]) * core.dt, "case": int(core.navigation.case[s])}
    # only a perception's stage sets the state's `seen`: without one the state is not asked for, as a
    # single env builds it only on demand (ovruf.envs.single)
    state = core.state if core.task.stage is not None else None
    if state is not None and state.seen is not None:  # under a perception: what was seen, and the truth
        info["seen"], info["truth"] = pose_info(state.seen, s), pose_info(state, s)
    ended = core.ended.get(s)
    if ended is not None:
        info["outcome"] = ended.outcome
        info["time_to_goal"] = ended.record["time_to_goal"]
        info["record"] = copy.deepcopy(ended.record)
    return info


class NavigateEnv(gym.Env):
    """ovruf/Navigate-v0: one episode is one trial of `ovruf trials`, one step a 10 ms control step.

    Made by `gymnasium.make("ovruf.envs:ovruf/Navigate-v0", **kwargs)`; docs/envs.md gives the
    observation, the actions and the reward element by element. `reset(seed=s)` is trial s of
    `ovruf trials --opponent-behavior NAME`.

    Args:
        render_mode: "rgb_array" (frames from `render()`, drawn offscreen), "human" (MuJoCo's viewer
            follows the episode at the wall clock's pace, from reset() and every step()) or None.
        render_size: (width, height) of a frame in pixels, multiples of 16.
        **kwargs: The fields of `EnvConfig`: robot, n_opponents, opponent_behavior ("scripted",
            "pursue", "orca" or any registered behaviour; None: a fixed scenario's own, else
            "scripted"), scenario, action_type, observation_type, observed_opponents, reward,
            controller, label, timestep, perception ("none", "friendly", "realistic", ...),
            action_repeat (control steps an action is held, default 1), normalize_actions (heading
            actions in [-1, 1]), episode_statistics (info["episode"] at an episode's end).

    One step is `action_repeat` control steps of 10 ms, so an episode has at most
    `max_episode_steps(action_repeat)` = ceil(2000 / action_repeat) steps, its 20 s. The registered
    spec's max_episode_steps is 2000, the count at action_repeat=1: gymnasium.make's TimeLimit(2000)
    then never ends an episode before the env does; `gym.make(..., action_repeat=k,
    max_episode_steps=ceil(2000 / k))` makes the spec say the count at k.

    Raises:
        ValueError: A bad keyword argument; the message names it.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 100}

    def __init__(self, render_mode: str | None = None, render_size=(480, 384), **kwargs):
        self.render_size = check_render(render_mode, render_size, self.metadata["render_modes"])
        self.config = EnvConfig.from_kwargs(kwargs)
        self.core = SingleCore(self.config)  # one MjData, its steps compiled
        self.action_space = action_space(self.config.action_type, self.config.normalize_actions)
        self.observation_space = space(self.config.observation_type, self.config.observed_opponents)
        self.render_mode = render_mode
        self._renderer = None
        self._slot = np.zeros(1, dtype=np.int64)
        self.actions = self.core.actions = ActionMap(self.config.action_type, self.config.normalize_actions)
        self._stats = EpisodeStatistics(1) if self.config.episode_statistics else None
        self.max_episode_steps = max_episode_steps(self.config.action_repeat)

    def _obs(self, flat: np.ndarray):
        if self.config.observation_type == "dict":
            return as_dict(flat[0], self.config.observed_opponents)
        return flat[0].copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: the protocol scene of `seed`, or a fixed scene.

        Args:
            seed: The scene seed (the protocol seed of `ovruf trials`); None: one drawn from the
                env's generator.
            options: `{"scenario": ...}`, a fixed scene for this episode (a Scenario, a named scene or
                a scene file), or None.

        Returns:
            The first observation and the info dict (docs/envs.md, "Episode end and info").

        Raises:
            ValueError: A bad seed or option.
        """
        if seed is not None:
            seed = check_seed(seed)  # a numpy integer too: Gymnasium's seeding takes an int
        super().reset(seed=seed)
        options = check_options(options)
        scene_seed = int(seed) if seed is not None else int(self.np_random.integers(MAX_SEED))
        fixed = options.get("scenario")
        if fixed is not None:
            fixed = resolve_scenario(fixed, "options['scenario']")
        obs, _ = self.core.reset(self._slot, [scene_seed], [self.core.scene(scene_seed, fixed)])
        if self._stats is not None:
            self._stats.start(self._slot)
        if self.render_mode == "human":
            render_human(self)
        return self._obs(obs), step_info(self.core, 0)

    def step(self, action):
        """One control period: `action_repeat` 10 ms control steps (one by default), fewer if the
        episode ends within it.

        Args:
            action: Shape (2,): a heading relative to the robot's and a speed, or, with
                action_type="torque", the two wheel torques as shares of the torque limit
                (docs/envs.md, "Actions"); with normalize_actions both heading elements in [-1, 1].

        Returns:
            (observation, reward, terminated, truncated, info): terminated on success, collision,
            wall, diverged or a registered outcome; truncated on timeout, at 20 s. The reward is the
            sum of the control steps' rewards.

        Raises:
            RuntimeError: Before `reset`, or after the episode has ended.
            ValueError: An action of another shape, or not finite.
        """
        core = self.core
        if core.tick == 0:  # no state read yet
            raise RuntimeError("step: call reset() first")
        if not (core.running[0] or core.pending[0]):
            raise RuntimeError("step: the episode has ended (terminated or truncated); call reset()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,):
            raise ValueError(f"action: expected shape (2,), got {a.shape}")
        if not (math.isfinite(a[0]) and math.isfinite(a[1])):
            check_finite(a, "action", core)
        a = self.actions.native(a, core)
        repeat = self.config.action_repeat
        if repeat > 1:
            self.actions.hold(a, core)  # the heading shown as the period starts
        obs, reward, ended = core.step_one(a)
        for _ in range(repeat - 1):
            if ended:
                break
            obs, more, ended = core.step_one(self.actions.held(a, core))
            reward += more
        terminated = truncated = False
        if ended:
            truncated = core.ended[0].outcome == "timeout"
            terminated = not truncated
        info = step_info(core, 0)
        if self._stats is not None:
            self._stats.add(reward)
            if ended:
                info["episode"] = self._stats.episode(0)
        if self.render_mode == "human":
            render_human(self)
        return self._obs(obs), reward, terminated, truncated, info

    def render(self):
        if self.render_mode == "human":  # reset() and step() have shown it already, as Gymnasium's envs do
            return render_human(self)
        frames = render_slots(self, [0])
        return None if frames is None else frames[0]

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def make_env(render_mode: str | None = None, **kwargs) -> gym.Env:
    """ovruf/Navigate-v0's entry point: a NavigateEnv (render_mode "human" opens MuJoCo's viewer on
    its episodes, ovruf.viewer.window; refused here, at make time, where no window can open)."""
    return NavigateEnv(render_mode=render_mode, **kwargs)


# gymnasium.make reads the entry point's render modes: "human" and "rgb_array" come here, and
# "rgb_array_list" still gets Gymnasium's RenderCollection over "rgb_array"
make_env.metadata = NavigateEnv.metadata
