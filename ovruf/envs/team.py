"""TeamEnv: a team of N robots of ours as a PettingZoo ParallelEnv, one agent per robot (docs/team_envs.md).

    env = ovruf.envs.team_env(team=3)
    obs, infos = env.reset(seed=0)     # {"robot_0": ..., "robot_1": ..., "robot_2": ...}

One episode is one team trial of `ovruf trials --team N`, on one slot of TeamCore
(ovruf.envs.teamcore: the engine's TeamTask, its robots commanded by the agents' actions).
"""

from __future__ import annotations

import copy
import math

import numpy as np
from pettingzoo import ParallelEnv  # the marl extra

from ovruf.envs.config import resolve_scenario
from ovruf.envs.navigate import MAX_SEED, action_space, check_seed
from ovruf.envs.observation import as_dict, space
from ovruf.envs.teamcore import TeamCore, check_team, team_config
from ovruf.errors import quote


def agent_name(j: int) -> str:
    return f"robot_{j}"


class TeamEnv(ParallelEnv):
    """A team of N robots on ovruf's protocol as a PettingZoo ParallelEnv (docs/team_envs.md).

    Made by `ovruf.envs.team_env(team=N, **kwargs)`. Agents "robot_0" .. "robot_{N-1}"; robot 0 has
    the one-robot trial's start and target. `reset(seed=s)` is trial s of `ovruf trials --team N`.

    Args:
        team: Robots of ours, 2 to 6.
        threads: The Batch's threads (default 1: one team's step, about 0.6 ms, is no faster on 2).
        **kwargs: The fields of `EnvConfig`, as NavigateEnv takes them (observed_opponents defaults
            to every obstacle: the opponents and the N - 1 teammates); action_type "heading" only.

    Raises:
        ValueError: A bad keyword argument; the message names it.
    """

    metadata = {"name": "ovruf_team_v0", "render_modes": [], "render_fps": 100}

    def __init__(self, team: int = 3, threads: int | None = 1, **kwargs):
        n = check_team(team)
        if "render_mode" in kwargs and kwargs.pop("render_mode") is not None:
            raise ValueError("render_mode: the team env does not render; `ovruf render --team N` draws "
                             "a team's trials")
        self.config = config = team_config(n, kwargs)
        self.core = TeamCore(config, n, 1, threads)
        self.core.present = self._actions
        self.render_mode = None
        self.possible_agents = [agent_name(j) for j in range(n)]
        self.agents: list[str] = []
        self._index = {a: j for j, a in enumerate(self.possible_agents)}
        self._action_space = action_space("heading")
        self._observation_space = space(config.observation_type, config.observed_opponents)
        # the dicts some PettingZoo wrappers read, of the same objects
        self.observation_spaces = dict.fromkeys(self.possible_agents, self._observation_space)
        self.action_spaces = dict.fromkeys(self.possible_agents, self._action_space)
        self._rng = np.random.default_rng()

    def observation_space(self, agent):
        # one object for every agent and call (PettingZoo's test asks for the same object)
        return self._observation_space

    def action_space(self, agent):
        return self._action_space

    @property
    def records(self) -> dict[str, dict] | None:
        """The ended episode's records, {agent: record} (trials.jsonl's fields), or None."""
        recs = self.core.records.get(0)
        return None if recs is None else {agent_name(j): copy.deepcopy(r) for j, r in enumerate(recs)}

    def _actions(self, offered: np.ndarray) -> dict:
        """A MethodPolicy's actions: one per agent in env.agents."""
        return {agent: offered[self._index[agent]].copy() for agent in self.agents}

    def _obs(self, j: int):
        flat = self.core.obs[j]
        if self.config.observation_type == "dict":
            return as_dict(flat, self.config.observed_opponents)
        return flat.copy()

    def _info(self, j: int) -> dict:
        core = self.core
        info = {"seed": int(core.seed[0]), "scenario": core.scene_name[0],
                "t": float(core.ctx.step[0]) * core.dt, "robot_index": j}
        if core.poses is not None:  # under a perception: what the robot was shown, and the truth
            for key, part in core.poses.items():
                info[key] = {name: value[j].copy() for name, value in part.items()}
        code = int(core.code[0, j])
        if code:
            info["outcome"] = core.outcome_names[code - 1]
        records = core.records.get(0)
        if records is not None:
            info["record"] = copy.deepcopy(records[j])
            info["team_success"] = bool(records[j]["team_success"])
        return info

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode: the team trial of `seed` (None: one drawn from the env's generator).

        options: `{"scenario": ...}` a fixed scene for this episode; other keys are ignored (PettingZoo's
        API test passes one of its own)."""
        if seed is not None:
            seed = check_seed(seed)
            self._rng = np.random.default_rng(seed)
            scene_seed = seed
        else:
            scene_seed = int(self._rng.integers(MAX_SEED))
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options: expected a dict, got {quote(options)}")
        fixed = (options or {}).get("scenario", self.config.scenario)
        if fixed is not None:
            fixed = resolve_scenario(fixed, "options['scenario']")
        self.core.reset([scene_seed], [self.core.scenario(scene_seed, fixed)])
        self.agents = list(self.possible_agents)
        return ({a: self._obs(j) for j, a in enumerate(self.agents)},
                {a: self._info(j) for j, a in enumerate(self.agents)})

    def step(self, actions: dict):
        """One 10 ms control step of every robot; actions {agent: (heading, speed)} for every agent
        in `env.agents` (docs/team_envs.md). An agent ends, and leaves `env.agents`, on its
        robot's outcome: terminated on success, collision, collision_team, wall, diverged or a
        registered outcome; truncated on timeout."""
        core = self.core
        if not self.agents:
            raise RuntimeError("step: the episode has ended (or not begun); call reset()")
        if not isinstance(actions, dict):
            raise ValueError(f"actions: expected a dict {{agent: action}}, got {quote(actions)}")
        unknown = sorted(set(actions) - set(self.agents), key=str)
        if unknown:
            raise ValueError(f"actions: {quote(unknown[0])} is not an agent of the episode now "
                             f"({', '.join(self.agents) or 'none'})")
        a = np.zeros((core.n, 2))
        given = np.zeros(core.n, dtype=bool)
        for agent in self.agents:
            if agent not in actions:
                raise ValueError(f"actions: no action for {agent!r} (every agent in env.agents needs one)")
            j = self._index[agent]
            one = np.asarray(actions[agent], dtype=np.float64)
            if one.shape != (2,):
                raise ValueError(f"actions[{agent!r}]: expected shape (2,), got {one.shape}")
            if not (math.isfinite(one[0]) and math.isfinite(one[1])):
                raise ValueError(f"actions[{agent!r}]: the heading and speed must be finite numbers, "
                                 f"got {one.tolist()}")
            a[j], given[j] = one, True
        before = list(self.agents)
        reward, ending = core.step(a, given)
        ending = ending[0]
        obs, rewards, terminations, truncations, infos = {}, {}, {}, {}, {}
        for agent in before:
            j = self._index[agent]
            obs[agent] = self._obs(j)
            rewards[agent] = float(reward[j])
            timeout = bool(ending[j]) and core.outcome_names[int(core.code[0, j]) - 1] == "timeout"
            terminations[agent] = bool(ending[j]) and not timeout
            truncations[agent] = timeout
            infos[agent] = self._info(j)
        self.agents = [agent for agent in before if not ending[self._index[agent]]]
        return obs, rewards, terminations, truncations, infos

    def close(self):
        pass


def team_env(team: int = 3, **kwargs) -> TeamEnv:
    """The team env: a PettingZoo ParallelEnv of `team` robots (TeamEnv's arguments)."""
    return TeamEnv(team=team, **kwargs)
