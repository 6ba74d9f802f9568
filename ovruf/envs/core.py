"""The env's engine: N episodes lock-stepped on one `mujoco.batch.Batch`, one per slot.

Both envs run on it: NavigateVectorEnv with one slot per sub-env, NavigateEnv with one (through
ovruf.envs.single.SingleCore: one MjData for the Batch, its running steps compiled). It keeps
what ovruf.engine.batch keeps (the Batch, the log ring, the slots' steps) and steps ovruf's own task
(EnvTask, a ProtocolTask) in the engine's order, split where a Gymnasium step returns:

    reset:  initialize_episode, observe (read and log state 0), judge it
    step:   act (command from the action and state k), physics, observe (state k + 1), judge it

so that an episode is a trial of `ovruf trials`: the same rows, log, outcome and record (a trial
is judged on the state it read before its command is applied; here, on the state a step returns).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ovruf.engine.batch import TrialSpec
from ovruf.engine.slots import SlotRing
from ovruf.envs.config import EnvConfig, PolicyDriver
from ovruf.envs.observation import Observer
from ovruf.envs.reference import Reference
from ovruf.envs.reward import Reward
from ovruf.envs.seen import observed
from ovruf.envs.task import EnvTask
from ovruf.protocol import V_MAX
from ovruf.scenes.draw import protocol_scenario
from ovruf.sim import mjlog
from ovruf.sim.world import build_world
from ovruf.trial.records import case_meta
from ovruf.util.angles import wrap


@dataclasses.dataclass
class Ended:
    """A slot's episode as it ended: its outcome, the record (trials.jsonl's fields) and its log."""

    outcome: str
    record: dict
    log: dict


class EnvCore:
    """N episodes on one slot ring (ovruf.engine.slots), stepped as Gymnasium steps them.

    A slot is one simulation of the Batch, running one episode at a time, a trial of `ovruf trials`
    (trial index = slot; its rows of the log ring, its record when it ends). NavigateEnv has one,
    NavigateVectorEnv one per sub-env; single: a NavigateEnv's (actions and observations without the
    slot axis). Every slot always holds an episode, running or ended, so the task sees every slot
    at every step (ctx.sel is slice(None)).

    Three parts, each with its own job: the slots (`ring`, `task`: an EnvTask, the protocol's task
    with the env's commands), the reference policy (`reference`: an attached MethodPolicy's offer of
    each state) and the reward (`reward`, RewardParams over every slot).

    Attributes that matter (each (nsim,) unless said):

    ==============  ================================================================================
    state           the TrialState read last (None before the first reset)
    obs             (nsim, n) float32: its observation (ovruf.envs.observation)
    running         bool: the slot's episode has not ended
    pending         bool: it ended as it began (placed touching): the next step reports it
    ended           {slot: Ended}: each slot's last ended episode (outcome, record, log)
    seed            int64: the episode's scene seed; scene_name: list of its scene's names
    ctx             the ring's SlotContext: ctx.step, the control steps each episode has run
    dt, substeps    the control period (s) and physics steps per control step
    ==============  ================================================================================
    """

    ring_type = SlotRing  # the slots' simulations: one Batch

    def __init__(self, config: EnvConfig, nsim: int, threads: int | None = None, single: bool = False):
        self.config = config
        self.nsim = nsim
        self.single = single  # a NavigateEnv's: actions and observations without the slot axis
        self.world = world = build_world(config.robot, n_opponents=config.n_opponents,
                                         timestep=config.timestep)
        self.driver = PolicyDriver(config.label)
        self.behavior = config.opponent_behavior
        # the engine's slot ring: observation g writes row g % rows of every slot
        self.ring = ring = self.ring_type(world, nsim, threads, lambda view: EnvTask(
            world, view, nsim, TrialSpec(self.driver, 0, None, self.behavior, config.perception),
            controller_params=config.controller, action_type=config.action_type))
        self.batch, self.view, self.task = ring.batch, ring.view, ring.task
        self.navigation, self.drive = self.task.navigation, self.task.drive
        self.dt, self.substeps, self.max_steps = self.task.dt, self.task.substeps, self.task.max_steps
        self.outcome_names = [o.name for o in self.task.outcomes]
        self.observer = Observer(config.observed_opponents)
        self.rows, self.log, self.ctx = ring.rows, ring.log, ring.ctx
        self.ctx.active = np.arange(nsim)  # every slot always holds an episode (running or just ended)
        self.ctx.sel = slice(None)
        self.tick = 0  # observations so far: a policy's action is for the state of one tick
        self.running = np.zeros(nsim, dtype=bool)  # an episode that has not ended
        self.started = np.zeros(nsim, dtype=bool)  # the slot has had an episode
        self.seed = np.zeros(nsim, dtype=np.int64)
        self.scene_name: list[str] = [""] * nsim
        self.state = None
        self.obs = np.zeros((nsim, self.observer.low.shape[0]), dtype=np.float32)
        self.reference = Reference(nsim, config.action_type, self.drive)
        self.reward = Reward(config.reward, nsim, self.dt)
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
        specs = [TrialSpec(self.driver, int(seed), scene, self.behavior, self.config.perception)
                 for seed, scene in zip(seeds, scenes, strict=True)]
        self.task.start(slots, specs)
        self.ring.started(slots)
        self.running[slots] = True
        self.started[slots] = True
        self.pending[slots] = False
        self.navigation.case[slots] = 0  # an info's case is the last command's: none yet
        self.seed[slots] = np.asarray(seeds, dtype=np.int64)
        for s, scene in zip(slots.tolist(), scenes, strict=True):
            self.scene_name[s] = scene.name
            self.ended.pop(s, None)
        self.reference.start(slots)

    def reset(self, slots: np.ndarray, seeds, scenes) -> tuple[np.ndarray, np.ndarray]:
        """Start slots' episodes and observe them: (observations of every slot, ended mask).

        No physics runs, so the ring's row stays: the slots started write their row 0 over their last
        state (its episode is recorded or abandoned), the others the state they have there already.
        Their power row, which observing again would zero, is kept, and their offer stands."""
        others = np.ones(self.nsim, dtype=bool)
        others[slots] = False
        power = self.log["power"][(self.ring.g - 1) % self.rows]
        kept = power[others]
        self.start(slots, seeds, scenes)
        ended = self._observe({}, fresh=None if not others.any() else slots)
        power[others] = kept
        self.reward.start(slots, self.state)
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
        self.ring.g += 1
        if restart is not None:
            self.start(*restart)
        ended = self._observe({s: f"SimulationError: {message}" for s, message in failed.items()})
        ended |= pending
        outcomes = {s: self.ended[s].outcome for s in np.flatnonzero(ended).tolist()}
        return self.obs, self.reward.step(self.state, stepping, outcomes), ended

    def _physics(self, ids):
        # MuJoCo's console and file log off while stepping, as in run_trials (ovruf.sim.mjlog): the
        # episode's record names every warning
        with mjlog.quiet():
            return self.ring.physics(ids)

    def _commands(self, actions: np.ndarray, state, stepping: np.ndarray) -> None:
        """The task's command of every slot: the reference's where the action is its offer, else the
        action's."""
        nav, drive = self.navigation, self.drive
        actions = np.asarray(actions, dtype=np.float64).reshape(self.nsim, 2)
        ref = self.reference
        exact = ref.matches(actions, self.tick)
        ref.exact &= exact | ~stepping
        if self.config.action_type == "heading":
            e = wrap(actions[:, 0])
            drive.error[:] = e
            nav.v_des[:] = np.minimum(np.maximum(actions[:, 1], 0.0), 1.0) * V_MAX
            # relative to the heading the policy was shown (the camera's, under a perception)
            heading = (state.theta if state.seen is None else state.seen.theta) + e
            nav.F[:, 0], nav.F[:, 1] = np.cos(heading), np.sin(heading)
        else:
            drive.torque[:] = np.minimum(np.maximum(actions, -1.0), 1.0) * drive.torque_limit
            nav.F[:] = 0.0  # no heading to draw
            nav.v_des[:] = 0.0
        nav.case[:] = 0
        nav.obstacle[:] = -1
        if exact.any():
            nav.F[exact], nav.v_des[exact] = ref.F[exact], ref.v_des[exact]
            nav.case[exact], nav.obstacle[exact] = ref.case[exact], ref.obstacle[exact]
        drive.exact[:] = exact

    # -- observing and ending ----------------------------------------------------------------------

    def _observe(self, failed: dict, fresh=None) -> np.ndarray:
        """Read and log every slot's state, judge it, end the episodes that end; the ended mask.

        failed: {slot: warning} of the simulations whose physics step failed: they end diverged.
        fresh: the only slots whose state is new (a reset of some; None: all)."""
        ctx = self.ctx
        self.ring.begin_iteration()
        mask = np.zeros(self.nsim, dtype=bool)
        for s, warning in failed.items():
            self._end(s, "diverged", warning)
            mask[s] = True
        state = self.task.observe(ctx)
        self.state = state
        self.tick += 1
        if self.reference.policy is not None:
            # the running episodes' states (an ended one's actions are not used), before they are
            # judged: the engine navigates the state a trial ends on too
            rows = self.running & self.reference.driven
            if fresh is not None:
                rows &= np.isin(np.arange(self.nsim), fresh)
            if rows.any():
                self.reference.offer(state, self.tick, None if rows.all() else np.flatnonzero(rows))
        codes = self.task.get_termination(state)
        if codes is not None:
            for s in np.flatnonzero((codes != 0) & self.running).tolist():
                mask[s] = self._judged(s, int(codes[s]))
        self.obs = self.observer(observed(state))
        return mask

    def _judged(self, s: int, code: int) -> bool:
        """Slot s's running episode ends on its state just read, with outcome code (index + 1);
        whether this step reports it (False: it ended as it began, and the next step says so)."""
        self.reference.last_command(self.log, self.ctx.row, s)
        if self.task.stage is not None:  # (a single env builds its state only when asked)
            self.task.last_command(self.state, s)
        name = self.outcome_names[code - 1]
        warning = None
        if name == "diverged":
            warning = self.ring.warning_text(s) or "non-finite state"
        self._end(s, name, warning)
        if self.ctx.step[s] > 0:
            return True
        self.pending[s] = True  # a robot touching as it is placed
        return False

    def _end(self, s: int, outcome: str, warning: str | None) -> None:
        n = int(self.ctx.step[s]) + 1
        task = self.task
        method = self.reference.method_of(s)
        rows = self.ring.trial_rows(s)
        if method is not None:
            task.scenes.name_method(s, method)
        else:  # the env driver's record, which has no cases: steps a policy's offer drove logged its method's
            rows["case"][:] = 0
            rows["obstacle"][:] = -1
        log = task.trial_log(s, s, rows, n)
        log, record = task.record(s, log, outcome, warning, n)
        task.end_episode(s)
        self.running[s] = False
        self.ended[s] = Ended(outcome, record, log)

    # -- the episode so far ------------------------------------------------------------------------

    def episode_log(self, s: int) -> dict:
        """Slot s's log so far (its rows up to the state just read), or the ended episode's."""
        if s in self.ended:
            return self.ended[s].log
        n = int(self.ctx.step[s]) + 1
        rows = self.ring.trial_rows(s)
        # the last row's command is not given yet: it shows the one being followed
        for name in ("F", "case", "obstacle"):
            rows[name][-1] = rows[name][-2] if n > 1 else (-1 if name == "obstacle" else 0)
        log = self.task.trial_log(s, s, rows, n)
        method = self.reference.method_of(s)
        method = self.driver if method is None else method
        log["meta"] = {"label": method.label, **case_meta(method.info),
                       "opponent_behavior": self.behavior,  # a frame names reacting opponents, as a video
                       # and its scene and seed, as a video's panel does from the trial's meta
                       "scenario": {"name": self.scene_name[s]}, "seed": int(self.seed[s])}
        return log

    # -- a reference method --------------------------------------------------------------------------

    @property
    def policy(self):
        """The MethodPolicy attached, if any."""
        return self.reference.policy

    @property
    def offered(self) -> np.ndarray:
        """(nsim, 2) float32: the attached policy's action for each slot's current state."""
        return self.reference.offered

    def as_actions(self, offered: np.ndarray):
        """A MethodPolicy's return for the offer (nsim, 2), in the env's own units (normalize_actions:
        [-1, 1], which step() maps back onto the offer): a single env's one row, else every row."""
        actions = getattr(self, "actions", None)  # the env that owns the core sets its ActionMap
        if actions is not None:
            offered = actions.offered(offered)
        return offered[0] if self.single else offered

    def attach(self, policy) -> None:
        """policy (a MethodPolicy) drives from now on: episodes that began before it are not its."""
        ref = self.reference
        ref.attach(policy)
        ref.exact[:] = self.running & (self.ctx.step == 0) & ref.driven
        rows = self.started & ref.driven
        if rows.any():
            policy.initialize_episode(np.flatnonzero(rows))
            rows &= self.running
            if rows.any():
                ref.offer(self.state, self.tick, None if rows.all() else np.flatnonzero(rows))
