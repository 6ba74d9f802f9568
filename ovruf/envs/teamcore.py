"""The team envs' engine: team trials on the slots of one `mujoco.batch.Batch`, as Gymnasium steps them.

A slot runs one team trial of `ovruf trials --team N` at a time: the engine's own TeamTask
(ovruf.trial.team) on the engine's world of N robots, robot j of slot s being row s N + j. Both team
envs run on it: TeamEnv (the PettingZoo ParallelEnv, one slot) and TeamVectorEnv (one slot per
sub-env). The engine's order is kept, split where a step returns (as EnvCore splits ProtocolTask's):

    reset:  initialize_episode, observe (read and log state 0), judge it
    step:   act (commands from the actions and state k), physics, observe (state k + 1), judge it

and, as in the engine, only the slots whose trial runs are read, commanded and stepped (ctx.active).
Only where each robot's command comes from differs: the navigation part is the env's commands
(ovruf.envs.task.CommandNavigation over the robots' rows), so the draw, what each robot sees, the
outcome rules, the held robots, the logs and the records are TeamTask's, written once.

The engine navigates a robot on the state it ends on and applies that command for one more control
step (its slot steps on for the teammates) before the robot holds its place. The envs do the same: on
the step after a robot has ended, it gets an attached MethodPolicy's command of that state (as the
engine's), or else brakes (its heading kept, speed 0); then TeamTask holds it.

Under a perception, TeamTask's one camera per slot shows every robot (ovruf.trial.team): each
agent observes its robot's row of the frame (its own pose and velocity, the opponents and its
teammates as shown), its heading action is relative to the heading it was shown, an attached
MethodPolicy navigates what the engine's method would; the reward and the ends are the truth's.
The stage is asked once per state of a slot (ovruf.envs.seen.OncePerState), and about the state a
trial ends on before its record is made, whose command the engine gives and whose loss it counts.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ovruf.engine.batch import TrialSpec
from ovruf.engine.slots import SlotRing
from ovruf.envs.config import EnvConfig, PolicyDriver
from ovruf.envs.observation import Observer
from ovruf.envs.seen import OncePerState, Seen, pose_info, state_rows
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


def team_config(team: int, kwargs: dict) -> EnvConfig:
    """A team env's EnvConfig from its keyword arguments: observed_opponents defaults to every obstacle
    (the opponents and the N - 1 teammates); heading actions only."""
    try:
        config = EnvConfig.from_kwargs(kwargs)
    except ValueError as exc:
        raise ValueError(str(exc).replace("ovruf/Navigate-v0", "the team env").replace(
            "render_mode, render_size", "team, threads")) from None
    if config.action_type != "heading":
        raise ValueError(f"action_type: the team env takes 'heading' actions, got "
                         f"{quote(config.action_type)}")
    if "observed_opponents" not in kwargs:
        config = dataclasses.replace(config, observed_opponents=config.n_opponents + team - 1)
    return config


class EnvTeamTask(TeamTask):
    """TeamTask over the env's slots, its robots commanded from outside (CommandNavigation over the
    slot N + robot rows), each episode's scene drawn for its own spec (EpisodeScenes), its perception
    stage asked once per state of a slot (OncePerState)."""

    def __init__(self, world, view, nsim: int, placeholder, controller_params=None):
        # TeamTask builds its navigation from the specs' methods: a built-in one stands in for the
        # policy's driver, its part replaced at once (the episodes' specs come from EpisodeScenes)
        stand_in = dataclasses.replace(placeholder, method=parse_method("ovruf"))
        super().__init__(world, view, [stand_in] * nsim, nsim, controller_params=controller_params)
        self.navigation = CommandNavigation(nsim * self.n)
        self.scenes = EpisodeScenes(placeholder, nsim, self.k)
        if self.stage is not None:
            has_loss = self._command_lost is not None
            self.stage = OncePerState(self.stage, nsim)
            self._command_lost = self.stage.command_lost if has_loss else None

    def last_command(self, state, slot: int) -> None:
        """The engine commands the state a trial ends on too (never applied): whether that command is
        lost counts in the record, as in ovruf trials' (EnvTask.last_command, for a team's slot)."""
        if self._command_lost is not None:
            scene = state.seen_scene
            self._command_lost(state_rows(scene, np.flatnonzero(scene.ids == slot)))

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
    """nsim team trials on one slot ring; slot s's robot j is row s N + j of every (nsim N, ...) array.

    Attributes that matter: state (the TeamState read last, of the running slots; their robots' rows
    in state.robots), obs (nsim N, n) float32, code (nsim, N) each robot's outcome code (0 running),
    reported (nsim, N) bool: the robot's end has been returned by a step, running (nsim,) bool,
    records {slot: [record of each robot]} of each slot's last ended episode, policy / offered (an
    attached MethodPolicy and its actions (nsim N, 2) of the current state).
    """

    single = False

    def __init__(self, config: EnvConfig, team: int, slots: int = 1, threads: int | None = 1):
        self.config, self.n, self.slots = config, team, slots
        self.world = world = build_world(config.robot, n_opponents=config.n_opponents,
                                         timestep=config.timestep, team=team)
        self.driver = PolicyDriver(config.label)
        placeholder = TrialSpec(self.driver, 0, None, config.opponent_behavior, config.perception, team)
        self.ring = ring = SlotRing(world, slots, threads, lambda view: EnvTeamTask(
            world, view, slots, placeholder, controller_params=config.controller))
        self.task, self.ctx, self.log = ring.task, ring.ctx, ring.log
        self.navigation = self.task.navigation
        self.dt, self.max_steps = self.task.dt, self.task.max_steps
        self.outcome_names = [o.name for o in self.task.outcomes]
        self.observer = Observer(config.observed_opponents)
        self.reward_params = config.reward
        self.terminal = config.reward.terminal()
        rows = slots * team
        self.nsim = rows  # the rows a MethodPolicy drives: one per robot
        self.state = None
        self.obs = np.zeros((rows, self.observer.low.shape[0]), dtype=np.float32)
        self.distance = np.zeros(rows)  # each robot's centre to its target at the state read last
        self.theta = np.zeros(rows)  # its heading there, as it was shown (a heading action's reference)
        # under a perception, each robot's info "seen" and "truth" (pose_info's fields) at that state
        self.poses = None if self.task.stage is None else {
            key: {"robot_pose": np.zeros((rows, 3)), "robot_vel": np.zeros((rows, 2)),
                  "opp_pos": np.zeros((rows, config.n_opponents, 2)),
                  "opp_vel": np.zeros((rows, config.n_opponents, 2))} for key in ("seen", "truth")}
        self.running = np.zeros(slots, dtype=bool)
        # recorded, its slot still active for one act (the engine commands a trial's last state too)
        self.closing = np.zeros(slots, dtype=bool)
        self.tick = 0
        self.seed = np.zeros(slots, dtype=np.int64)
        self.scene_name = [""] * slots
        self.code = np.zeros((slots, team), dtype=np.int64)
        self.reported = np.ones((slots, team), dtype=bool)
        self.records: dict[int, list[dict]] = {}
        self.policy = None
        self.offered = np.zeros((rows, 2), dtype=np.float32)
        self.ref_F = np.zeros((rows, 2))
        self.ref_v = np.zeros(rows)
        self.ref_case = np.zeros(rows, dtype=np.int8)
        self.ref_obstacle = np.full(rows, -1, dtype=np.int8)
        self.offer_tick = -1
        self.exact = np.zeros(rows, dtype=bool)  # every command of the robot so far was the policy's
        self._set_active()

    def _set_active(self) -> None:
        active = np.flatnonzero(self.running | self.closing)
        self.ctx.active = active
        self.ctx.sel = slice(None) if len(active) == self.slots else active

    def rows_of(self, slots: np.ndarray) -> np.ndarray:
        return (np.asarray(slots)[:, None] * self.n + np.arange(self.n)).reshape(-1)

    # -- a reference method ----------------------------------------------------------------------

    def attach(self, policy) -> None:
        if len(policy.methods) != 1 or (policy.slot_method < 0).any():
            raise ValueError("name_or_method: a team env's robots run one method; give one method")
        self.policy = policy
        self.offer_tick = -1
        self.exact[:] = False  # an episode under way is not the method's
        if self.running.any():
            policy.initialize_episode(self.rows_of(np.flatnonzero(self.running)))
            self._offer()

    def as_actions(self, offered: np.ndarray):
        """MethodPolicy's actions (the env's own form, set by the env that owns this core)."""
        return self.present(offered)

    def present(self, offered: np.ndarray):
        return offered

    def _offer(self) -> None:
        """The policy navigates the running robots' rows of the state just read (as TeamTask's act
        navigates them: as the camera shows them, under a perception), before they are judged."""
        sub = self.state.running if self.state.seen_running is None else self.state.seen_running
        if not len(sub.ids):
            return
        F, v_des, case, obstacle = self.policy.navigate(sub)
        rows = sub.ids
        has = (F[:, 0] != 0.0) | (F[:, 1] != 0.0)
        e = np.where(has, wrap(np.arctan2(F[:, 1], F[:, 0]) - sub.theta), 0.0)
        speed = np.minimum(np.maximum(np.where(has, v_des, 0.0) / V_MAX, 0.0), 1.0)
        self.offered[rows] = np.stack([e, speed], axis=1)
        self.ref_F[rows], self.ref_v[rows] = F, v_des
        self.ref_case[rows], self.ref_obstacle[rows] = case, obstacle
        self.offer_tick = self.tick

    # -- episodes ----------------------------------------------------------------------------------

    def scenario(self, seed: int, scenario):
        """The episode's Scenario: the fixed one (checked) or the protocol scene of the seed, as
        EnvCore.scene draws it."""
        k = self.config.n_opponents
        if scenario is None:
            return protocol_scenario(seed, k)
        if scenario.n_opponents != k:
            raise ValueError(f"options['scenario']: {scenario.name!r} has {scenario.n_opponents} "
                             f"opponent(s), the env {k} (make it with n_opponents={scenario.n_opponents} "
                             "or scenario=...)")
        return scenario

    def begin(self, slots: np.ndarray, seeds, scenarios) -> None:
        """New episodes in slots (sorted) on these seeds and Scenarios; running ones stop unrecorded."""
        task = self.task
        for s in slots[self.running[slots]].tolist():
            task.abandon(s)
        for s in slots[self.closing[slots]].tolist():
            task.end_episode(s)
        self.closing[slots] = False
        specs = [TrialSpec(self.driver, int(seed), sc, self.config.opponent_behavior, self.config.perception,
                           self.n) for seed, sc in zip(seeds, scenarios, strict=True)]
        try:
            task.begin(slots, specs)
        except UserError as exc:  # a scene without room for the team
            raise ValueError(f"team: {exc}") from None
        self.ring.started(slots)
        self.running[slots] = True
        for s, seed in zip(slots.tolist(), seeds, strict=True):
            self.seed[s] = int(seed)
            self.scene_name[s] = task.trial_scene[s].scenario.name
            self.records.pop(s, None)
        self.code[slots] = 0
        self.reported[slots] = False
        rows = self.rows_of(slots)
        self.exact[rows] = self.policy is not None
        if self.policy is not None:
            self.policy.initialize_episode(rows)

    def reset(self, seeds, scenarios) -> None:
        """Every slot starts an episode (slot s on seeds[s] and scenarios[s]), observed."""
        slots = np.arange(self.slots)
        self.begin(slots, seeds, scenarios)
        self._set_active()
        self._observe()

    def _observe(self) -> None:
        """Read and log the running slots' state, navigate it (an attached policy), judge it; end the
        trials whose every robot has ended."""
        if not self.running.any():
            return
        self.ring.begin_iteration()
        state = self.task.observe(self.ctx)
        self.state = state
        self.tick += 1
        if self.policy is not None:
            self._offer()
        codes = self.task.get_termination(state)
        active = self.ctx.active
        self.code[active] = self.task.code[active]
        robots = state.robots
        # the reward's distance is the truth's; the observation and the heading what each robot is shown
        shown = robots if self.task.stage is None else state.seen_robots
        self.obs[robots.ids] = self.observer(robots if shown is robots else Seen(shown, len(robots.ids)))
        self.distance[robots.ids] = np.hypot(robots.T[:, 0] - robots.H[:, 0], robots.T[:, 1] - robots.H[:, 1])
        self.theta[robots.ids] = shown.theta
        if self.poses is not None:
            k = self.config.n_opponents
            for key, of in (("seen", shown), ("truth", robots)):
                part = pose_info(of, slice(None))
                part["opp_pos"], part["opp_vel"] = part["opp_pos"][:, :k], part["opp_vel"][:, :k]
                for name, value in part.items():
                    self.poses[key][name][robots.ids] = value
        if codes is not None:
            for row in np.flatnonzero(codes).tolist():
                self._finish(int(active[row]), self.outcome_names[int(codes[row]) - 1], None)

    def step(self, actions: np.ndarray, given: np.ndarray, restart=None) -> tuple[np.ndarray, np.ndarray]:
        """One control step of the running slots from actions (nsim N, 2) float64; given (nsim N,) bool:
        the rows whose robot has not ended (an agent's). restart (slots, seeds, scenarios): slots,
        not running, that start again after the physics (the vector env's autoreset). Returns the
        rewards (nsim N,) and ending (nsim, N) bool: the robots whose end this step reports."""
        state = self.state
        nav = self.navigation
        before = self.distance.copy()
        # the robots whose episode steps (a slot that ended as it began reports its robots, unstepped)
        stepping = ~self.reported.reshape(-1) & np.repeat(self.running, self.n)
        active = self.ctx.active
        if len(active):
            go = state.robots.ids[state.go]  # the rows TeamTask commands: running when the state was read
            exact = np.zeros(len(actions), dtype=bool)
            if self.policy is not None and self.offer_tick == self.tick:
                exact = (actions == self.offered).all(axis=1)
                # an ended robot's last command: the policy's, as the engine's, if it drove the robot
                exact |= ~given & self.exact
            self.exact[go] &= exact[go]
            heading = self.theta + wrap(actions[:, 0])
            nav.F[:, 0], nav.F[:, 1] = np.cos(heading), np.sin(heading)
            nav.v_des[:] = np.minimum(np.maximum(actions[:, 1], 0.0), 1.0) * V_MAX
            nav.v_des[~given] = 0.0  # no policy: an ended robot brakes along its heading
            nav.case[:] = 0
            nav.obstacle[:] = -1
            nav.F[exact], nav.v_des[exact] = self.ref_F[exact], self.ref_v[exact]
            nav.case[exact], nav.obstacle[exact] = self.ref_case[exact], self.ref_obstacle[exact]
            self.task.act(self.ctx, state)
            live = np.flatnonzero(self.running)  # the slots whose trial goes on
            failed = {}
            if len(live):
                with mjlog.quiet():
                    failed = self.ring.physics(None if len(live) == self.slots else live)
            self.ctx.step[live] += 1
            for s, message in failed.items():
                self.ctx.step[s] -= 1  # its last command was never applied
                # the robots still running end diverged (TeamTask.record gives them the slot's outcome)
                self.code[s][self.code[s] == 0] = self.outcome_names.index("diverged") + 1
                self._finish(s, "diverged", f"SimulationError: {message}")
        for s in np.flatnonzero(self.closing).tolist():  # as the engine frees a slot after its step
            self.task.end_episode(s)
        self.closing[:] = False
        self.ring.g += 1
        if restart is not None and len(restart[0]):
            self.begin(*restart)
        self._set_active()
        self._observe()
        ending = ~self.reported & (self.code != 0)
        p = self.reward_params
        reward = np.where(stepping, p.progress * (before - self.distance) - p.time * self.dt, 0.0)
        for row in np.flatnonzero(ending.reshape(-1)).tolist():
            reward[row] += self.terminal.get(self.outcome_names[int(self.code.reshape(-1)[row]) - 1], 0.0)
        self.reported |= ending
        return reward, ending

    def _finish(self, s: int, outcome: str, warning: str | None) -> None:
        """Every robot of slot s has ended: the trial's records (TeamTask.record), its slot freed."""
        task, r = self.task, self.ctx.row
        rows = self.rows_of(np.array([s]))
        if warning is None:
            task.last_command(self.state, s)
            # the command on the state the last robots ended on, never applied (as
            # Reference.last_command); after a failed physics step the last row's is the one act gave
            go = self.state.robots.ids[self.state.go]
            for row in go[(go >= rows[0]) & (go <= rows[-1])].tolist():
                j = row - rows[0]
                mine = self.policy is not None and self.exact[row]
                self.log["F"][r, s, j] = self.ref_F[row] if mine else 0.0
                self.log["case"][r, s, j] = self.ref_case[row] if mine else 0
                self.log["obstacle"][r, s, j] = self.ref_obstacle[row] if mine else -1
        trial_rows = self.ring.trial_rows(s)
        if self.policy is not None and self.exact[rows].all():
            task.scenes.name_method(s, self.policy.method_of(int(rows[0])))
        else:  # the policy's record, of a driver without cases: the steps a method's offer drove log none
            trial_rows["case"][:] = 0
            trial_rows["obstacle"][:] = -1
        n = int(self.ctx.step[s]) + 1
        log = task.trial_log(s, s, trial_rows, n)
        _, self.records[s] = task.record(s, log, outcome, warning, n)
        self.running[s] = False
        if warning is None:
            self.closing[s] = True  # the next step's act commands its last state, as the engine's
        else:
            task.end_episode(s)
