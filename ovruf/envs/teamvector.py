"""TeamVectorEnv: many team trials stepped together in one `mujoco.batch.Batch` (docs/team_envs.md).

    envs = ovruf.envs.TeamVectorEnv(num_envs=64, team=3)
    obs, infos = envs.reset(seed=0)                 # (64, 3, n): sub-env i, robot j
    obs, rewards, terminations, truncations, infos = envs.step(actions)   # actions (64, 3, 2)

Sub-env i is TeamEnv on its own slot of one TeamCore (ovruf.envs.teamcore): sub-env i reset with
seed s + i is the team trial of seed s + i of `ovruf trials --team N`. Every array has a row per
sub-env and a column per robot. A robot's end is reported once (terminations or truncations True
at [i, j]); from then on its actions are ignored and its reward is 0. Gymnasium's next-step autoreset:
the step after every robot of sub-env i has ended starts its next episode instead (its actions
ignored), on a scene seed drawn from that sub-env's generator.
"""

from __future__ import annotations

import copy

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space

from ovruf.envs.config import resolve_scenario
from ovruf.envs.navigate import MAX_SEED, action_space, check_options, check_seeds
from ovruf.envs.observation import as_dict, space
from ovruf.envs.teamcore import TeamCore, check_team, team_config
from ovruf.errors import quote


class TeamVectorEnv:
    """num_envs team trials of `team` robots in one Batch (the module's docstring).

    Args:
        num_envs: The number of sub-envs, each a team trial at a time.
        team: Robots of ours per sub-env, 2 to 6.
        threads: The Batch's threads (None: every CPU).
        **kwargs: TeamEnv's keyword arguments (EnvConfig's fields), for every sub-env.

    Raises:
        ValueError: A bad num_envs, team, threads or keyword argument; the message names it.
    """

    metadata = {"autoreset_mode": "next_step", "render_modes": []}

    def __init__(self, num_envs: int = 1, team: int = 3, threads: int | None = None, **kwargs):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs: expected an integer >= 1, got {quote(num_envs)}")
        if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
            raise ValueError(f"threads: expected an integer >= 1 or None, got {quote(threads)}")
        n = check_team(team)
        self.num_envs, self.team = int(num_envs), n
        self.config = config = team_config(n, kwargs)
        self.core = TeamCore(config, n, self.num_envs, threads)
        self.core.present = lambda offered: offered.reshape(self.num_envs, n, 2)
        self.single_action_space = action_space("heading")
        self.single_observation_space = space(config.observation_type, config.observed_opponents)
        self.action_space = batch_space(batch_space(self.single_action_space, n), self.num_envs)
        self.observation_space = batch_space(batch_space(self.single_observation_space, n), self.num_envs)
        self._rngs: list = [None] * self.num_envs
        self._restart = np.zeros(self.num_envs, dtype=bool)

    def _rng(self, i: int) -> np.random.Generator:
        if self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random()
        return self._rngs[i]

    def _obs(self):
        flat = self.core.obs.reshape(self.num_envs, self.team, -1)
        if self.config.observation_type == "dict":
            return as_dict(flat, self.config.observed_opponents)
        return flat.copy()

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        """Start an episode in every sub-env: seed an int (sub-env i gets seed + i), a list of one seed
        or None per sub-env, or None; options `{"scenario": ...}`, a fixed scene for these episodes."""
        n = self.num_envs
        seeds = check_seeds(seed, n)
        fixed = check_options(options).get("scenario", self.config.scenario)
        if fixed is not None:
            fixed = resolve_scenario(fixed, "options['scenario']")
        scene_seeds = []
        for i, s in enumerate(seeds):
            if s is not None:
                self._rngs[i], _ = seeding.np_random(s)
                scene_seeds.append(s)
            else:
                scene_seeds.append(int(self._rng(i).integers(MAX_SEED)))
        self.core.reset(scene_seeds, [self.core.scenario(s, fixed) for s in scene_seeds])
        self._restart[:] = False
        return self._obs(), self._infos(np.zeros((n, self.team), dtype=bool))

    def step(self, actions):
        """One 10 ms control step of every sub-env; actions (num_envs, team, 2), a (heading, speed)
        per robot (those of ended robots, and of sub-envs starting again, are ignored)."""
        core, n, m = self.core, self.num_envs, self.team
        if core.state is None:
            raise RuntimeError("step: call reset() first")
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (n, m, 2):
            raise ValueError(f"actions: expected shape ({n}, {m}, 2), got {a.shape}")
        given = ~core.reported.reshape(-1)
        bad = ~np.isfinite(a).all(axis=-1).reshape(-1) & given
        if bad.any():
            i, j = divmod(int(np.flatnonzero(bad)[0]), m)
            raise ValueError(f"actions[{i}, {j}]: the heading and speed must be finite numbers, "
                             f"got {a[i, j].tolist()}")
        restart = None
        if self._restart.any():
            slots = np.flatnonzero(self._restart)
            seeds = [int(self._rng(i).integers(MAX_SEED)) for i in slots.tolist()]
            restart = (slots, seeds, [core.scenario(s, self.config.scenario) for s in seeds])
        a = a.reshape(-1, 2)
        a[~given] = 0.0
        reward, ending = core.step(a, given, restart)
        timeout = np.zeros((n, m), dtype=bool)
        for i, j in np.argwhere(ending).tolist():
            timeout[i, j] = core.outcome_names[int(core.code[i, j]) - 1] == "timeout"
        # a sub-env whose every robot has ended starts again on the next step
        self._restart = ~core.running & core.reported.all(axis=1)
        if restart is not None:
            self._restart[restart[0]] = False
        return (self._obs(), reward.reshape(n, m), ending & ~timeout, ending & timeout,
                self._infos(ending))

    def _infos(self, ending: np.ndarray) -> dict:
        """Per sub-env: seed, scenario, t; per robot (num_envs, team) where "_key" is True: outcome on
        the step that reports a robot's end, record on the step its sub-env's episode ends."""
        core, n, m = self.core, self.num_envs, self.team
        names = np.empty(n, dtype=object)
        names[:] = core.scene_name
        every = np.ones(n, dtype=bool)
        infos = {"seed": core.seed.copy(), "_seed": every.copy(), "scenario": names,
                 "_scenario": every.copy(), "t": core.ctx.step * core.dt, "_t": every.copy()}
        if core.poses is not None:  # under a perception: what each robot was shown, and the truth
            for key, part in core.poses.items():
                infos[key] = {name: a.reshape(n, m, *a.shape[1:]).copy() for name, a in part.items()}
                infos[key].update({f"_{name}": every.copy() for name in part})
                infos[f"_{key}"] = every.copy()
        if ending.any():
            infos["outcome"] = np.full((n, m), None, dtype=object)
            infos["_outcome"] = ending.copy()
            for i, j in np.argwhere(ending).tolist():
                infos["outcome"][i, j] = core.outcome_names[int(core.code[i, j]) - 1]
            ended = np.array([bool(ending[i].any()) and not core.running[i] for i in range(n)])
            if ended.any():
                infos["record"] = np.full((n, m), None, dtype=object)
                infos["_record"] = np.repeat(ended[:, None], m, axis=1)
                for i in np.flatnonzero(ended).tolist():
                    for j, record in enumerate(core.records[i]):
                        infos["record"][i, j] = copy.deepcopy(record)
        return infos

    def close(self):
        pass
