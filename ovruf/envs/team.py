"""TeamEnv: a team of N robots of ours as a PettingZoo ParallelEnv, one agent per robot (docs/envs.md).

    env = ovruf.envs.team_env(team=3)
    obs, infos = env.reset(seed=0)     # {"robot_0": ..., "robot_1": ..., "robot_2": ...}

One episode is one team trial of `ovruf trials --team N`: the engine's own TeamTask (ovruf.trial.team)
on the engine's world of N robots, stepped in the engine's order, split where a step returns (as
EnvCore splits ProtocolTask's):

    reset:  initialize_episode, observe (read and log state 0), judge it
    step:   act (command from the actions and state k), physics, observe (state k + 1), judge it

Only where each robot's command comes from differs: the engine's navigation part is replaced by the
env's commands (ovruf.envs.task.CommandNavigation over the robots' rows), so the draw, what each robot
sees, the outcome rules, the held robots, the logs and the records are TeamTask's, written once.

The engine navigates a robot on the state it ends on and applies that command for one more control
step (its slot steps on for the teammates) before the robot holds its place. The env does the same:
on the step after an agent has left `env.agents`, its robot gets an attached MethodPolicy's command
of that state (as the engine's), or else brakes (its heading kept, speed 0); then TeamTask holds it.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
from pettingzoo import ParallelEnv  # the marl extra

from ovruf.engine.batch import TrialSpec
from ovruf.engine.slots import SlotRing
from ovruf.envs.config import EnvConfig, PolicyDriver, resolve_scenario
from ovruf.envs.navigate import MAX_SEED, action_space, check_seed
from ovruf.envs.observation import Observer, as_dict, space
from ovruf.envs.reward import Reward
from ovruf.envs.task import CommandNavigation, EpisodeScenes
from ovruf.errors import UserError, quote
from ovruf.navigation import parse_method
from ovruf.protocol import MAX_TEAM, V_MAX
from ovruf.scenes.draw import protocol_scenario
from ovruf.sim import mjlog
from ovruf.sim.world import build_world
from ovruf.trial.team import TeamTask
from ovruf.util.angles import wrap


def check_team(team) -> int:
    """team as an int 2..MAX_TEAM, or a one-line ValueError naming the argument."""
    if isinstance(team, bool) or not isinstance(team, int | np.integer):
        raise ValueError(f"team: expected a whole number of robots, 2 to {MAX_TEAM}, got {quote(team)}")
    if team == 1:
        raise ValueError("team: 1 robot is ovruf/Navigate-v0 (NavigateEnv); a team env has 2 to "
                         f"{MAX_TEAM} robots")
    if not 2 <= team <= MAX_TEAM:
        raise ValueError(f"team: must be 2 to {MAX_TEAM} robots, got {int(team)}")
    return int(team)


def agent_name(j: int) -> str:
    return f"robot_{j}"


class EnvTeamTask(TeamTask):
    """TeamTask over the env's slot, its robots commanded from outside (CommandNavigation over the
    slot N + robot rows), each episode's scene drawn for its own spec (EpisodeScenes)."""

    def __init__(self, world, view, nsim: int, placeholder, controller_params=None):
        # TeamTask builds its navigation from the specs' methods: a built-in one stands in for the
        # policy's driver, its part replaced at once (the episodes' specs come from EpisodeScenes)
        stand_in = dataclasses.replace(placeholder, method=parse_method("ovruf"))
        super().__init__(world, view, [stand_in] * nsim, nsim, controller_params=controller_params)
        self.navigation = CommandNavigation(nsim * self.n)
        self.scenes = EpisodeScenes(placeholder, nsim, self.k)

    def begin(self, slots: np.ndarray, specs) -> None:
        for s, spec in zip(slots.tolist(), specs, strict=True):
            self.scenes.begin(s, spec)
        self.initialize_episode(slots, slots)

    def abandon(self, slot: int) -> None:
        """The slot's episode stops unfinished (a reset): free what it held, keep no record."""
        self.end_episode(slot)
        self.trial_scene.pop(slot, None)
        self.trial_team.pop(slot, None)


class TeamCore:
    """One team trial at a time on one slot of the engine's slot ring; its robots are rows 0 .. N-1.

    Attributes that matter: state (the TeamState read last; its robots' rows in state.robots), obs
    (N, n) float32, code (N,) each robot's outcome code (TeamTask's, 0 running), reported (N,) bool:
    the robot's end has been returned by a step, records (the last ended episode's records, robot
    order, or None), policy / offered (an attached MethodPolicy and its actions of the current state).
    """

    single = False

    def __init__(self, config: EnvConfig, team: int, threads: int | None = 1):
        self.config, self.n = config, team
        self.world = world = build_world(config.robot, n_opponents=config.n_opponents,
                                         timestep=config.timestep, team=team)
        self.driver = PolicyDriver(config.label)
        self.placeholder = TrialSpec(self.driver, 0, None, config.opponent_behavior, config.perception, team)
        try:
            self.ring = ring = SlotRing(world, 1, threads, lambda view: EnvTeamTask(
                world, view, 1, self.placeholder, controller_params=config.controller))
        except UserError as exc:  # TeamTask's refusals name the CLI's flags
            raise ValueError(f"perception: {str(exc).partition(': ')[2]}") from None
        self.task, self.ctx, self.log = ring.task, ring.ctx, ring.log
        self.ctx.active = np.arange(1)
        self.ctx.sel = slice(None)
        self.navigation = self.task.navigation
        self.dt, self.max_steps = self.task.dt, self.task.max_steps
        self.outcome_names = [o.name for o in self.task.outcomes]
        self.observer = Observer(config.observed_opponents)
        self.reward = Reward(config.reward, team, self.dt)
        self.nsim = team  # the rows a MethodPolicy drives: one per robot
        self.state = None
        self.obs = np.zeros((team, self.observer.low.shape[0]), dtype=np.float32)
        self.running = False
        self.tick = 0
        self.seed = 0
        self.scene_name = ""
        self.code = np.zeros(team, dtype=np.int64)
        self.reported = np.ones(team, dtype=bool)
        self.records: list[dict] | None = None
        self.policy = None
        self.offered = np.zeros((team, 2), dtype=np.float32)
        self.ref_F = np.zeros((team, 2))
        self.ref_v = np.zeros(team)
        self.ref_case = np.zeros(team, dtype=np.int8)
        self.ref_obstacle = np.full(team, -1, dtype=np.int8)
        self.offer_tick = -1
        self.exact = np.zeros(team, dtype=bool)  # every command of the robot so far was the policy's

    # -- a reference method ----------------------------------------------------------------------

    def attach(self, policy) -> None:
        if len(policy.methods) != 1 or (policy.slot_method < 0).any():
            raise ValueError("name_or_method: a team env's robots run one method; give one method")
        self.policy = policy
        self.offer_tick = -1
        self.exact[:] = False  # an episode under way is not the method's
        if self.running:
            policy.initialize_episode(np.arange(self.n))
            self._offer()

    def as_actions(self, offered: np.ndarray) -> dict:
        """MethodPolicy's actions: one per agent still in the episode."""
        return {agent_name(j): offered[j].copy() for j in np.flatnonzero(~self.reported).tolist()}

    def _offer(self) -> None:
        """The policy navigates the running robots' rows of the state just read (as TeamTask's act
        navigates them), before they are judged."""
        sub = self.state.running
        if not len(sub.ids):
            return
        F, v_des, case, obstacle = self.policy.navigate(sub)
        rows = sub.ids  # slot 0: a row is the robot's index
        has = (F[:, 0] != 0.0) | (F[:, 1] != 0.0)
        e = np.where(has, wrap(np.arctan2(F[:, 1], F[:, 0]) - sub.theta), 0.0)
        speed = np.minimum(np.maximum(np.where(has, v_des, 0.0) / V_MAX, 0.0), 1.0)
        self.offered[rows] = np.stack([e, speed], axis=1)
        self.ref_F[rows], self.ref_v[rows] = F, v_des
        self.ref_case[rows], self.ref_obstacle[rows] = case, obstacle
        self.offer_tick = self.tick

    # -- episodes ----------------------------------------------------------------------------------

    def reset(self, seed: int, scenario) -> None:
        task = self.task
        if self.running:
            task.abandon(0)
        k = self.config.n_opponents
        if scenario is None:  # the protocol's scene of the seed, as EnvCore.scene draws it
            scenario = protocol_scenario(seed, k)
        elif scenario.n_opponents != k:
            raise ValueError(f"options['scenario']: {scenario.name!r} has {scenario.n_opponents} "
                             f"opponent(s), the env {k} (make it with n_opponents={scenario.n_opponents} "
                             "or scenario=...)")
        spec = TrialSpec(self.driver, seed, scenario, self.config.opponent_behavior, self.config.perception,
                         self.n)
        slots = np.arange(1)
        try:
            task.begin(slots, [spec])
        except UserError as exc:  # a scene without room for the team
            raise ValueError(f"team: {exc}") from None
        self.ring.started(slots)
        self.running = True
        self.seed, self.scene_name = seed, task.trial_scene[0].scenario.name
        self.code[:] = 0
        self.reported[:] = False
        self.records = None
        self.exact[:] = self.policy is not None
        if self.policy is not None:
            self.policy.initialize_episode(np.arange(self.n))
        self._observe()
        self.reward.start(np.arange(self.n), self.state.robots)

    def _observe(self) -> None:
        """Read and log the state, navigate it (an attached policy), judge it; end the trial if every
        robot has ended."""
        self.ring.begin_iteration()
        state = self.task.observe(self.ctx)
        self.state = state
        self.tick += 1
        if self.policy is not None:
            self._offer()
        codes = self.task.get_termination(state)
        self.code[:] = self.task.code[0]
        self.obs = self.observer(state.robots)
        if codes is not None and codes[0]:
            self._finish(self.outcome_names[int(codes[0]) - 1], None)

    def step(self, actions: np.ndarray, given: np.ndarray):
        """One control step from actions (N, 2) float64 (rows of `given` (N,) bool are the agents');
        (rewards (N,), the robots whose end this step reports (N,) bool)."""
        state = self.state
        nav = self.navigation
        go = state.go  # the rows TeamTask commands: those running when this state was read
        exact = np.zeros(self.n, dtype=bool)
        if self.policy is not None and self.offer_tick == self.tick:
            exact = (actions == self.offered).all(axis=1)
            exact |= ~given  # an ended robot's last command: the policy's, as the engine's
        self.exact[go] &= exact[go]
        theta = state.robots.theta
        heading = theta + wrap(actions[:, 0])
        nav.F[:, 0], nav.F[:, 1] = np.cos(heading), np.sin(heading)
        nav.v_des[:] = np.minimum(np.maximum(actions[:, 1], 0.0), 1.0) * V_MAX
        nav.v_des[~given] = 0.0  # no policy: an ended robot brakes along its heading
        nav.case[:] = 0
        nav.obstacle[:] = -1
        nav.F[exact], nav.v_des[exact] = self.ref_F[exact], self.ref_v[exact]
        nav.case[exact], nav.obstacle[exact] = self.ref_case[exact], self.ref_obstacle[exact]
        stepping = ~self.reported
        self.task.act(self.ctx, state)
        with mjlog.quiet():
            failed = self.ring.physics(None)
        if not failed:
            self.ctx.step[0] += 1
        self.ring.g += 1
        if failed:  # its last command was never applied: the robots still running end diverged
            self.code[self.code == 0] = self.outcome_names.index("diverged") + 1
            self._finish("diverged", f"SimulationError: {failed[0]}")
        else:
            self._observe()
        # a robot that ended as the episode began is reported by the first step
        ending = stepping & (self.code != 0)
        outcomes = {j: self.outcome_names[int(self.code[j]) - 1] for j in np.flatnonzero(ending).tolist()}
        reward = self.reward.step(self.state.robots, stepping, outcomes)
        self.reported |= ending
        return reward, ending

    def _finish(self, outcome: str, warning: str | None) -> None:
        """Every robot has ended: the trial's records (TeamTask.record), its slot freed."""
        task, ctx, r = self.task, self.ctx, self.ctx.row
        # the command on the state the last robots ended on, never applied (as Reference.last_command);
        # after a failed physics step the last row's command is the one act gave
        for j in ([] if warning is not None else self.state.go.tolist()):
            mine = self.policy is not None and self.exact[j]
            self.log["F"][r, 0, j] = self.ref_F[j] if mine else 0.0
            self.log["case"][r, 0, j] = self.ref_case[j] if mine else 0
            self.log["obstacle"][r, 0, j] = self.ref_obstacle[j] if mine else -1
        if self.policy is not None and self.exact.all():
            task.scenes.name_method(0, self.policy.method_of(0))
        n = int(ctx.step[0]) + 1
        log = task.trial_log(0, 0, self.ring.trial_rows(0), n)
        _, self.records = task.record(0, log, outcome, warning, n)
        task.end_episode(0)
        self.running = False


class TeamEnv(ParallelEnv):
    """A team of N robots on ovruf's protocol as a PettingZoo ParallelEnv (docs/envs.md, "Teams").

    Made by `ovruf.envs.team_env(team=N, **kwargs)`. Agents "robot_0" .. "robot_{N-1}"; robot 0 has
    the one-robot trial's start and target. `reset(seed=s)` is trial s of `ovruf trials --team N`.

    Args:
        team: Robots of ours, 2 to 6.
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
        try:
            config = EnvConfig.from_kwargs(kwargs)
        except ValueError as exc:
            raise ValueError(str(exc).replace("ovruf/Navigate-v0", "the team env").replace(
                "render_mode, render_size", "team, threads")) from None
        if config.action_type != "heading":
            raise ValueError(f"action_type: the team env takes 'heading' actions, got "
                             f"{quote(config.action_type)}")
        if "observed_opponents" not in kwargs:
            config = dataclasses.replace(config, observed_opponents=config.n_opponents + n - 1)
        self.config = config
        self.core = TeamCore(config, n, threads)
        self.render_mode = None
        self.possible_agents = [agent_name(j) for j in range(n)]
        self.agents: list[str] = []
        self._index = {a: j for j, a in enumerate(self.possible_agents)}
        self._action_space = action_space("heading")
        self._observation_space = space(config.observation_type, config.observed_opponents)
        self._rng = np.random.default_rng()

    def observation_space(self, agent):
        # one object for every agent and call (PettingZoo's test asks for the same object)
        return self._observation_space

    def action_space(self, agent):
        return self._action_space

    @property
    def records(self) -> dict[str, dict] | None:
        """The last ended episode's records, {agent: record} (trials.jsonl's fields), or None."""
        recs = self.core.records
        return None if recs is None else {agent_name(j): copy.deepcopy(r) for j, r in enumerate(recs)}

    def _obs(self, j: int):
        flat = self.core.obs[j]
        if self.config.observation_type == "dict":
            return as_dict(flat, self.config.observed_opponents)
        return flat.copy()

    def _info(self, j: int) -> dict:
        core = self.core
        info = {"seed": int(core.seed), "scenario": core.scene_name, "t": float(core.ctx.step[0]) * core.dt,
                "robot_index": j}
        code = int(core.code[j])
        if code:
            info["outcome"] = core.outcome_names[code - 1]
        if core.records is not None:
            info["record"] = copy.deepcopy(core.records[j])
            info["team_success"] = bool(core.records[j]["team_success"])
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
        self.core.reset(scene_seed, fixed)
        self.agents = list(self.possible_agents)
        return ({a: self._obs(j) for j, a in enumerate(self.agents)},
                {a: self._info(j) for j, a in enumerate(self.agents)})

    def step(self, actions: dict):
        """One 10 ms control step of every robot; actions {agent: (heading, speed)} for every agent
        in `env.agents` (docs/envs.md, "Actions"). An agent ends, and leaves `env.agents`, on its
        robot's outcome: terminated on success, collision, collision_team, wall, diverged or a
        registered outcome; truncated on timeout."""
        core = self.core
        if not core.running and not self.agents:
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
        if core.running:
            reward, ending = core.step(a, given)
        else:  # robots that ended as the episode began: this step reports them
            reward, ending = np.zeros(core.n), given.copy()
            core.reported |= ending
        obs, rewards, terminations, truncations, infos = {}, {}, {}, {}, {}
        for agent in before:
            j = self._index[agent]
            obs[agent] = self._obs(j)
            rewards[agent] = float(reward[j])
            timeout = bool(ending[j]) and core.outcome_names[int(core.code[j]) - 1] == "timeout"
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
