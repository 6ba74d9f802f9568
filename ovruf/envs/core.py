"""The env's engine: N episodes lock-stepped on one `mujoco.batch.Batch`, one per slot.

Both envs run on it: NavigateEnv with one slot, NavigateVectorEnv with one per sub-env. It keeps
what ovruf.engine.batch keeps (the Batch, the log ring, the slots' steps) and steps ovruf's own task
(EnvTask, a ProtocolTask) in the engine's order, split where a Gymnasium step returns:

    reset:  initialize_episode, observe (read and log state 0), judge it
    step:   act (command from the action and state k), physics, observe (state k + 1), judge it

so that an episode is a trial of `ovruf trials`: the same rows, log, outcome and record (a trial
is judged on the state it read before its command is applied; here, on the state a step returns).
"""

from __future__ import annotations

import dataclasses

import mujoco
import mujoco.batch
import numpy as np

from ovruf.engine.batch import TrialSpec
from ovruf.envs.config import EnvConfig, PolicyDriver
from ovruf.envs.observation import Observer
from ovruf.envs.task import EnvTask, rows_of
from ovruf.protocol import V_MAX
from ovruf.scenes.draw import protocol_scenario
from ovruf.sim import mjlog
from ovruf.sim.world import build_world
from ovruf.trial.records import case_meta
from ovruf.trial.task import SlotContext
from ovruf.util.angles import wrap


@dataclasses.dataclass
class Ended:
    """A slot's episode as it ended: its outcome, the record (trials.jsonl's fields) and its log."""

    outcome: str
    record: dict
    log: dict


class EnvCore:
    def __init__(self, config: EnvConfig, nsim: int, threads: int | None = None, single: bool = False):
        self.config = config
        self.nsim = nsim
        self.single = single  # a NavigateEnv's: actions and observations without the slot axis
        self.world = build_world(config.robot, n_opponents=config.n_opponents, timestep=config.timestep)
        self.batch = mujoco.batch.Batch(self.world.model, nsim,
                                        nthread=0 if threads is None else int(threads))
        self.view = self.world.view(self.batch)
        self.driver = PolicyDriver(config.label)
        self.behavior = config.opponent_behavior
        self.task = EnvTask(self.world, self.view, nsim, TrialSpec(self.driver, 0, None, self.behavior),
                            controller_params=config.controller, action_type=config.action_type)
        self.navigation, self.drive = self.task.navigation, self.task.drive
        self.dt, self.substeps, self.max_steps = self.task.dt, self.task.substeps, self.task.max_steps
        self.terminal_reward = config.reward.terminal()
        self.outcome_names = [o.name for o in self.task.outcomes]
        self.observer = Observer(config.observed_opponents)
        # the log ring, as the engine's: observation g writes row g % rows of every slot
        self.rows = rows = self.max_steps + 1
        self.log = {name: np.zeros((rows, nsim, *shape), dtype=dtype)
                    for name, (shape, dtype) in self.task.log_channels.items()}
        self.ctx = SlotContext(nsim, self.log, self.batch.warning[..., 1])
        self.ctx.active = np.arange(nsim)  # every slot always holds an episode (running or just ended)
        self.ctx.sel = slice(None)
        self.g = 0
        self.tick = 0  # observations so far: a policy's action is for the state of one tick
        self.slot_g0 = np.zeros(nsim, dtype=np.int64)
        self.running = np.zeros(nsim, dtype=bool)  # an episode that has not ended
        self.started = np.zeros(nsim, dtype=bool)  # the slot has had an episode
        self.seed = np.zeros(nsim, dtype=np.int64)
        self.scene_name: list[str] = [""] * nsim
        self.exact = np.zeros(nsim, dtype=bool)  # so far, every step of the episode was the reference's
        self.distance = np.zeros(nsim)
        self.state = None
        self.obs = np.zeros((nsim, self.observer.low.shape[0]), dtype=np.float32)
        self.policy = None  # the MethodPolicy attached, if any
        self.driven = np.zeros(nsim, dtype=bool)  # the slots it drives
        # its offer for each slot's current state: the action that stands for the method's command
        # (float32, as the policy returns it), and the command (F, v_des, case, obstacle)
        self.offer_tick = -1
        self.offered = np.zeros((nsim, 2), dtype=np.float32)
        self.offer_F = np.zeros((nsim, 2))
        self.offer_v = np.zeros(nsim)
        self.offer_case = np.zeros(nsim, dtype=np.int8)
        self.offer_obstacle = np.full(nsim, -1, dtype=np.int8)
        self.ended: dict[int, Ended] = {}  # each slot's last ended episode
        self.pending = np.zeros(nsim, dtype=bool)  # ended at its start, not reported yet

    # -- episodes ----------------------------------------------------------------------------------

    def scene(self, seed: int, scenario=None):
        """The TrialSpec scene of an episode: the fixed scene (given, or the env's) or the seed's."""
        scenario = scenario if scenario is not None else self.config.scenario
        if scenario is None:
            return protocol_scenario(seed, self.config.n_opponents)
        if scenario.n_opponents != self.config.n_opponents:
            raise ValueError(f"options['scenario']: {scenario.name!r} has {scenario.n_opponents} "
                             f"opponent(s), the env {self.config.n_opponents} (make it with n_opponents="
                             f"{scenario.n_opponents} or scenario=...)")
        return scenario

    def start(self, slots: np.ndarray, seeds, scenes) -> None:
        """Begin new episodes in slots (sorted) on these seeds and scenes; running ones stop unrecorded."""
        for s in slots[self.running[slots]].tolist():
            self.task.abandon(s)
        specs = [TrialSpec(self.driver, int(seed), scene, self.behavior)
                 for seed, scene in zip(seeds, scenes, strict=True)]
        self.task.start(slots, specs)
        ctx = self.ctx
        ctx.step[slots] = 0
        self.slot_g0[slots] = self.g
        ctx.touched_opponent[slots] = self.view.robot_opponent_contact()[slots]
        ctx.touched_wall[slots] = self.view.robot_wall_contact()[slots]
        self.running[slots] = True
        self.started[slots] = True
        self.pending[slots] = False
        self.navigation.case[slots] = 0  # an info's case is the last command's: none yet
        self.seed[slots] = np.asarray(seeds, dtype=np.int64)
        for s, scene in zip(slots.tolist(), scenes, strict=True):
            self.scene_name[s] = scene.name
            self.ended.pop(s, None)
        self.exact[slots] = self.driven[slots]
        if self.policy is not None:
            self.policy.initialize_episode(slots[self.driven[slots]])

    def reset(self, slots: np.ndarray, seeds, scenes) -> tuple[np.ndarray, np.ndarray]:
        """Start slots' episodes and observe them: (observations of every slot, ended mask).

        No physics runs, so the ring's row stays: the slots started write their row 0 over their last
        state (its episode is recorded or abandoned), the others the state they have there already.
        Their power row, which observing again would zero, is kept, and their offer stands."""
        others = np.ones(self.nsim, dtype=bool)
        others[slots] = False
        power = self.log["power"][(self.g - 1) % self.rows]
        kept = power[others]
        self.start(slots, seeds, scenes)
        ended = self._observe({}, fresh=None if not others.any() else slots)
        power[others] = kept
        self.distance[slots] = self._distance()[slots]
        return self.obs, ended

    # -- a step ------------------------------------------------------------------------------------

    def step(self, actions: np.ndarray, restart=None):
        """One control step of every running slot from `actions` (nsim, 2); `restart` (slots, seeds,
        scenes): slots that start again instead (the vector env's autoreset). Returns observations,
        rewards, ended (nsim,) bool: the episodes that ended on this step."""
        state = self.state
        stepping = self.running.copy()
        pending = self.pending.copy()  # ended as they began: this step reports it, unstepped
        if restart is not None:
            stepping[restart[0]] = False
            pending[restart[0]] = False
        self.pending[:] = False
        self._commands(actions, state, stepping)
        self.task.act(self.ctx, state)
        live = np.flatnonzero(stepping)
        failed = self._physics(None if len(live) == self.nsim else live) if len(live) else {}
        self.ctx.step[live] += 1
        for s in failed:
            self.ctx.step[s] -= 1  # its last command was never applied
        self.g += 1
        if restart is not None:
            self.start(*restart)
        before = self.distance
        ended = self._observe({s: f"SimulationError: {message}" for s, message in failed.items()})
        ended |= pending
        now = self._distance()
        reward = self.config.reward.progress * (before - now) - self.config.reward.time * self.dt
        reward[~stepping] = 0.0
        for s in np.flatnonzero(ended).tolist():
            reward[s] += self.terminal_reward.get(self.ended[s].outcome, 0.0)
        self.distance = now
        return self.obs, reward, ended

    def _physics(self, ids):
        # MuJoCo's console and file log off while stepping, as in run_trials (ovruf.sim.mjlog): the
        # episode's record names every warning
        with mjlog.quiet():
            opponent, wall, failed = self.view.step_watching_contacts(self.substeps, ids)
        rows = slice(None) if ids is None else ids
        self.ctx.touched_opponent[rows] = opponent
        self.ctx.touched_wall[rows] = wall
        return failed

    def _commands(self, actions: np.ndarray, state, stepping: np.ndarray) -> None:
        """The task's command of every slot: the reference's where the action is its offer, else the
        action's."""
        nav, drive = self.navigation, self.drive
        actions = np.asarray(actions, dtype=np.float64).reshape(self.nsim, 2)
        exact = np.zeros(self.nsim, dtype=bool)
        if self.policy is not None and self.offer_tick == self.tick:
            exact = (actions == self.offered).all(axis=1) & self.driven
        self.exact &= exact | ~stepping
        if self.config.action_type == "heading":
            e = wrap(actions[:, 0])
            drive.error[:] = e
            nav.v_des[:] = np.minimum(np.maximum(actions[:, 1], 0.0), 1.0) * V_MAX
            heading = state.theta + e
            nav.F[:, 0], nav.F[:, 1] = np.cos(heading), np.sin(heading)
        else:
            drive.torque[:] = np.minimum(np.maximum(actions, -1.0), 1.0) * drive.torque_limit
            nav.F[:] = 0.0  # no heading to draw
            nav.v_des[:] = 0.0
        nav.case[:] = 0
        nav.obstacle[:] = -1
        if exact.any():
            nav.F[exact], nav.v_des[exact] = self.offer_F[exact], self.offer_v[exact]
            nav.case[exact], nav.obstacle[exact] = self.offer_case[exact], self.offer_obstacle[exact]
        drive.exact[:] = exact

    # -- observing and ending ----------------------------------------------------------------------

    def _observe(self, failed: dict, fresh=None) -> np.ndarray:
        """Read and log every slot's state, judge it, end the episodes that end; the ended mask.

        failed: {slot: warning} of the simulations whose physics step failed: they end diverged.
        fresh: the only slots whose state is new (a reset of some; None: all)."""
        ctx = self.ctx
        ctx.row = self.g % self.rows
        ctx.prev_row = (self.g - 1) % self.rows
        mask = np.zeros(self.nsim, dtype=bool)
        for s, warning in failed.items():
            self._end(s, "diverged", warning)
            mask[s] = True
        state = self.task.observe(ctx)
        self.state = state
        self.tick += 1
        if self.policy is not None:
            # the running episodes' states (an ended one's actions are not used), before they are
            # judged: the engine navigates the state a trial ends on too
            rows = self.running & self.driven
            if fresh is not None:
                rows &= np.isin(np.arange(self.nsim), fresh)
            if rows.any():
                self._offer(None if rows.all() else np.flatnonzero(rows))
        codes = self.task.get_termination(state)
        if codes is not None:
            for s in np.flatnonzero((codes != 0) & self.running).tolist():
                self._last_command(s)
                name = self.outcome_names[int(codes[s]) - 1]
                warning = None
                if name == "diverged":
                    counts = ctx.warnings[s]
                    warning = ", ".join(mujoco.mjtWarning(i).name for i in np.flatnonzero(counts)) or \
                        "non-finite state"
                self._end(s, name, warning)
                if ctx.step[s] > 0:
                    mask[s] = True
                else:  # ended as it began (a robot touching as it is placed): the next step says so
                    self.pending[s] = True
        self.obs = self.observer(state)
        return mask

    def _end(self, s: int, outcome: str, warning: str | None) -> None:
        n = int(self.ctx.step[s]) + 1
        g0 = int(self.slot_g0[s]) % self.rows
        wrap_rows = g0 + n - self.rows

        def rows(a: np.ndarray) -> np.ndarray:
            if wrap_rows <= 0:
                return a[g0:g0 + n, s].copy()
            return np.concatenate((a[g0:, s], a[:wrap_rows, s]))

        task = self.task
        if self.exact[s] and self.policy is not None:
            task.specs[s] = dataclasses.replace(task.specs[s], method=self.policy.method_of(s))
        log = task.trial_log(s, s, {name: rows(a) for name, a in self.log.items()}, n)
        log, record = task.record(s, log, outcome, warning, n)
        task.end_episode(s)
        self.running[s] = False
        self.ended[s] = Ended(outcome, record, log)

    def _distance(self) -> np.ndarray:
        s = self.state
        return np.hypot(s.T[:, 0] - s.H[:, 0], s.T[:, 1] - s.H[:, 1])

    # -- the episode so far ------------------------------------------------------------------------

    def episode_log(self, s: int) -> dict:
        """Slot s's log so far (its rows up to the state just read), or the ended episode's."""
        if s in self.ended:
            return self.ended[s].log
        n = int(self.ctx.step[s]) + 1
        g0 = int(self.slot_g0[s]) % self.rows
        idx = (g0 + np.arange(n)) % self.rows
        rows = {name: a[idx, s] for name, a in self.log.items()}
        # the last row's command is not given yet: it shows the one being followed
        for name in ("F", "case", "obstacle"):
            rows[name][-1] = rows[name][-2] if n > 1 else (-1 if name == "obstacle" else 0)
        log = self.task.trial_log(s, s, rows, n)
        method = self.policy.method_of(s) if self.exact[s] and self.policy is not None else self.driver
        log["meta"] = {"label": method.label, **case_meta(method.info),
                       "opponent_behavior": self.behavior,  # a frame names reacting opponents, as a video
                       # and its scene and seed, as a video's panel does from the trial's meta
                       "scenario": {"name": self.scene_name[s]}, "seed": int(self.task.specs[s].seed)}
        return log

    # -- a reference method --------------------------------------------------------------------------

    def attach(self, policy) -> None:
        """policy (a MethodPolicy) drives from now on: episodes that began before it are not its."""
        self.policy = policy
        self.driven = policy.slot_method >= 0
        self.offer_tick = -1
        self.offered[:] = 0.0
        self.exact[:] = self.running & (self.ctx.step == 0) & self.driven
        rows = self.started & self.driven
        if rows.any():
            policy.initialize_episode(np.flatnonzero(rows))
            rows &= self.running
            if rows.any():
                self._offer(None if rows.all() else np.flatnonzero(rows))

    def _last_command(self, s: int) -> None:
        """The command on slot s's last row, never applied: the reference's, navigated from the state
        the episode ended on as ovruf trials navigates it, or none."""
        r = self.ctx.row
        log = self.log
        if self.exact[s] and self.policy is not None:
            log["F"][r, s], log["case"][r, s] = self.offer_F[s], self.offer_case[s]
            log["obstacle"][r, s] = self.offer_obstacle[s]
        else:
            log["F"][r, s], log["case"][r, s], log["obstacle"][r, s] = 0.0, 0, -1

    def _offer(self, rows=None) -> None:
        """The attached policy navigates the state just read (of every slot, or of rows), as the
        engine navigates every state it reads; its offer is the action that stands for that command:
        given back to step() unchanged, it applies the command itself, unrounded."""
        state = self.state
        sel = slice(None)
        if rows is not None:
            sel = rows
            state = rows_of(state, rows)
        F, v_des, case, obstacle = self.policy.navigate(state)
        if self.config.action_type == "heading":
            has = (F[:, 0] != 0.0) | (F[:, 1] != 0.0)
            e = np.where(has, wrap(np.arctan2(F[:, 1], F[:, 0]) - state.theta), 0.0)
            speed = np.where(has, v_des, 0.0) / V_MAX
            action = np.stack([e, np.minimum(np.maximum(speed, 0.0), 1.0)], axis=1)
        else:
            left, right = self.drive.preview(state, F, v_des, rows)
            share = np.stack([left, right], axis=1) / self.drive.torque_limit
            action = np.minimum(np.maximum(share, -1.0), 1.0)
        self.offered[sel] = action
        self.offer_F[sel], self.offer_v[sel] = F, v_des
        self.offer_case[sel], self.offer_obstacle[sel] = case, obstacle
        self.offer_tick = self.tick
