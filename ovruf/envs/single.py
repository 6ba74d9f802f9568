"""NavigateEnv's engine: one episode on one plain MjData, its control step in a few compiled calls.

EnvCore (ovruf.envs.core) steps N slots of a `mujoco.batch.Batch` with numpy over the slot axis. A
single env pays that machinery for one row: on a 2-core machine one step cost about 7 times the
bare physics of its simulation, in the Batch's call, the ring's bookkeeping and some fifty numpy
calls on 1-row arrays (docs/performance.md, "A single env"). SingleCore is EnvCore with one slot,
two differences:

- the simulation is one MjData stepped with `mujoco.mj_step` (SingleRing): the batch API's results
  are bit-identical to a loop over one MjData per simulation, and SingleRing repeats what
  `Batch.rollout` adds (the contact sensors seen at every substep, a simulation whose warning
  counters rise stopped at that substep, a MuJoCo error leaving the state as it was before the call);
- a running episode's step is `kernels.act_one`, the physics, numpy's arctan2 of the yaw, then
  `kernels.observe_one` (ovruf.envs.kernels), and the TrialState is built only when something asks
  for it (a MethodPolicy, a reacting opponent, an episode's end): the same numbers, without the
  per-step arrays.

Anything else (a reset, an episode that ended as it began, a failed physics step, an outcome rule
of a user's, OVRUF_NUMBA=0) takes EnvCore's own step, on the same MjData. tests/test_envs_single.py
holds the two paths, the vector env and `ovruf trials` to the same records and observations.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ovruf.engine.slots import SlotRing
from ovruf.envs import kernels
from ovruf.envs.config import EnvConfig
from ovruf.envs.core import EnvCore
from ovruf.opponents.scripted import ScriptedOpponents
from ovruf.protocol import GOAL_TOLERANCE
from ovruf.sim import mjlog
from ovruf.trial.task import TrialState
from ovruf.util import jit

INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION


class SingleRing(SlotRing):
    """The slot ring of one simulation: a plain MjData (`batch` is the MjData), stepped as the
    engine's Batch.rollout steps a slot."""

    @staticmethod
    def _simulations(model, nsim: int, threads):
        if nsim != 1:
            raise ValueError(f"nsim: a SingleRing holds one simulation, got {nsim}")
        data = mujoco.MjData(model)
        return data, data.warning.number[None]

    def __init__(self, world, nsim: int, threads, make_task):
        super().__init__(world, nsim, threads, make_task)
        model = world.model
        self.model, self.data = model, self.batch
        self.sensordata = self.data.sensordata  # live: mj_step writes it in place
        self.number, self.lastinfo = self.data.warning.number, self.data.warning.lastinfo
        self.record = np.empty((1, self.task.substeps, model.nsensordata))
        self.rows_of_record = list(self.record[0])
        self.saved = np.empty(mujoco.mj_stateSize(model, INTEGRATION))
        self.saved_warnings = np.zeros((2, len(self.number)), dtype=self.number.dtype)
        self.no_warnings = np.zeros_like(self.saved_warnings)
        self.before = self.saved_warnings  # the counters and last infos at the call's start
        self.contact_opp = world._names.contact_opp.astype(np.int64)
        self.contact_walls = int(world._names.contact_walls)
        self.qpos, self.free_qpos = self.view.state_columns()[0], self.view.state_columns()[2]
        self.yaw = np.zeros((3, 1))  # the yaw's atan2 arguments after the step, and (the caller's) yaw

    def step_watching_contacts(self, nstep: int, zero: bool = False) -> str | None:
        """WorldView.step_watching_contacts on the MjData: nstep substeps, the touches of any of them
        in ctx, the yaw's atan2 arguments in yaw[:2]; MuJoCo's message if it raised (the state is then
        as before the call), else None. zero: the warning counters are zero (a running episode of the
        built-in outcomes, which ends on any warning), so that they need no saving."""
        model, data, rows, sd = self.model, self.data, self.rows_of_record, self.sensordata
        mujoco.mj_getState(model, data, self.saved, INTEGRATION)
        self.before = self.no_warnings if zero else self.saved_warnings
        if not zero:
            np.copyto(self.saved_warnings[0], self.number)
            np.copyto(self.saved_warnings[1], self.lastinfo)
        try:
            for j in range(nstep):
                mujoco.mj_step(model, data)
                rows[j][...] = sd
            risen = self._seen(nstep)
        except mujoco.FatalError:
            risen = True
        if risen:  # rare: again from the call's start, stopping where a counter rises, as rollout does
            self._restore()
            try:
                self._watched(nstep)
            except mujoco.FatalError as exc:
                self._restore()
                return str(exc)
        return None

    def _seen(self, n: int) -> bool:
        """The touches of the n substeps recorded, the yaw's arguments; whether a counter rose."""
        ctx = self.ctx
        if jit.ENABLED:
            return kernels.substeps_seen(self.record, n, self.contact_opp, self.contact_walls, self.number,
                                         self.before[0], ctx.touched_opponent, ctx.touched_wall,
                                         self.qpos, self.free_qpos, self.yaw)
        record = self.record[:, :n]
        ctx.touched_opponent[0] = (record[:, :, self.contact_opp] > 0).any()
        ctx.touched_wall[0] = (record[:, :, self.contact_walls] > 0).any()
        return bool((self.number > self.before[0]).any())

    def _watched(self, nstep: int) -> None:
        """Substeps until a warning counter rises (that substep included, as rollout stops)."""
        for j in range(nstep):
            mujoco.mj_step(self.model, self.data)
            self.rows_of_record[j][...] = self.sensordata
            if self._seen(j + 1):
                return

    def _restore(self) -> None:
        mujoco.mj_setState(self.model, self.data, self.saved, INTEGRATION)
        self.number[:] = self.before[0]
        self.lastinfo[:] = self.before[1]

    def physics(self, ids) -> dict[int, str]:
        message = self.step_watching_contacts(self.task.substeps)
        return {} if message is None else {0: message}


class SingleCore(EnvCore):
    """EnvCore of one slot on one MjData, whose running episode steps on the compiled path (the
    module's docstring). `step_one(action)` is the single env's step."""

    ring_type = SingleRing

    def __init__(self, config: EnvConfig):
        self._state = None
        self._fresh = False  # the state just read is in the log's row and `now`, not built yet
        self.now = np.zeros(6)  # the state's theta, omega, v, Vr; the last step's reward before its bonus
        super().__init__(config, 1, threads=1, single=True)
        # a perception's stage runs in EnvCore's step (the compiled one reads the exact state)
        self._lean = jit.ENABLED and self.task._judge_order is not None and self.task.stage is None
        self._obs = np.zeros_like(self.obs)
        self._no_angle = np.zeros(1)
        self._scripted = type(self.task.opponents.part) is ScriptedOpponents  # its setpoints in act_one
        # only the lean path's kernels take them (without numba, or with a plugin's outcome, there is
        # no compiled judge whose order they would hold)
        self._act_args, self._observe_args = self._kernel_args() if self._lean else ((), ())

    def _kernel_args(self) -> tuple[tuple, tuple]:
        """act_one's and observe_one's arguments after the first few: the arrays they read and write,
        the same objects for the env's life (every part writes its arrays in place)."""
        task, data, log, ctx = self.task, self.batch, self.log, self.ctx
        nav, drive, ref = self.navigation, self.drive, self.reference
        names = self.world._names

        part = task.opponents.part
        k = task.k
        tables = ((part.table_pos, part.table_vel, part.slot_table) if self._scripted else
                  (np.zeros((1, 1, k, 2)), np.zeros((1, 1, k, 2)), np.zeros(1, dtype=np.int64)))
        act = (self.now, self.config.action_type == "heading", ref.F, ref.v_des, ref.case, ref.obstacle,
               self.dt, drive.controller.integral, drive.controller._gains, drive.error, drive.torque,
               drive.tau_left, drive.tau_right, drive.exact, nav.F, nav.v_des, nav.case, nav.obstacle,
               log["F"], log["case"], log["obstacle"], self._scripted, *tables, task.cmd_pos, task.cmd_vel,
               data.ctrl, data.act, kernels.act_columns(names.wheel_ctrl, names.opp_setpoint,
                                                        names.opp_pos_ctrl, names.opp_vel_ctrl))
        qpos, qvel, fq, fv, oq, ov = self.view.state_columns()
        order = task._judge_order
        observe = (qpos, qvel, kernels.observe_columns(fq, fv, oq, ov, names.wheel_qpos, order),
                   log["robot_pose"], log["opp_pos"], log["opp_vel"], log["omega"],
                   np.asarray(names.wheel_sign, dtype=np.float64), drive.wheel_angle, drive.tau_left,
                   drive.tau_right, self.dt, log["power"], task.target, ctx.step, ctx.touched_opponent,
                   ctx.touched_wall, ctx.warnings, self.max_steps, GOAL_TOLERANCE,
                   np.stack([self.observer.low, self.observer.high]), self._obs, self.reward.params.progress,
                   self.reward.params.time * self.dt, self.now)
        return act, observe

    # -- the state, built when asked for -----------------------------------------------------------

    @property
    def state(self):
        """The TrialState read last (EnvCore.state), built from the log's row on first access."""
        if self._fresh:
            self._state = self._built()
            self._fresh = False
        return self._state

    @state.setter
    def state(self, value) -> None:
        self._state = value
        self._fresh = False
        if value is not None:  # EnvCore's own observe: act_one reads the state from `now`
            self.now[:5] = value.theta[0], value.omega[0], value.v[0], value.Vr[0, 0], value.Vr[0, 1]

    def _built(self) -> TrialState:
        """The state observe_one read, as ProtocolTask.observe returns it."""
        ctx, log, r, now = self.ctx, self.log, self.ctx.row, self.now
        pose = log["robot_pose"][r]
        return TrialState(pose[:, :2].copy(), now[0:1].copy(), now[1:2].copy(), now[2:3].copy(),
                          now[3:5].reshape(1, 2).copy(), self.task.target.copy(), log["opp_pos"][r].copy(),
                          log["opp_vel"][r].copy(), ctx.step.copy(), self.dt, self.max_steps, ctx.active,
                          ctx.sel, ctx.touched_opponent.copy(), ctx.touched_wall.copy(),
                          ctx.warnings[ctx.sel])

    # -- a step ------------------------------------------------------------------------------------

    def step_one(self, action: np.ndarray) -> tuple[np.ndarray, float, bool]:
        """One control step from action (2,) float64, finite: (observations (1, n), reward, ended)."""
        if not (self._lean and self.running[0] and not self.pending[0]):
            obs, reward, ended = self.step(action[None])
            return obs, float(reward[0]), bool(ended[0])
        ctx, ref, ring = self.ctx, self.reference, self.ring
        a0, a1 = float(action[0]), float(action[1])
        angle = self._no_angle
        exact = False
        if ref.policy is not None:
            # Reference.matches: the action is the offer for this state; the controller's heading of
            # the offer's F is numpy's arctan2, between the kernels
            exact = (ref.tick == self.tick and bool(ref.driven[0]) and a0 == ref.offered[0, 0]
                     and a1 == ref.offered[0, 1])
            if exact:
                angle = np.arctan2(ref.F[:, 1], ref.F[:, 0])
        if not exact and ref.exact[0]:  # Reference.exact: every step so far applied the offer
            ref.exact[0] = False
        if not self._scripted:
            task = self.task
            task.cmd_pos[:], task.cmd_vel[:] = task.opponents.command(self.state)
        kernels.act_one(a0, a1, exact, angle, ctx.row, int(ctx.step[0]), *self._act_args)
        with mjlog.quiet():
            message = ring.step_watching_contacts(self.substeps, zero=True)
        ring.g += 1
        if message is not None:  # its last command was never applied: EnvCore's ending
            ended = self._observe({0: f"SimulationError: {message}"})
            reward = self.reward.step(self.state, np.ones(1, dtype=bool), {0: self.ended[0].outcome})
            return self.obs, float(reward[0]), bool(ended[0])
        g = ring.g
        ctx.row, ctx.prev_row = g % self.rows, (g - 1) % self.rows  # ring.begin_iteration()
        yaw = ring.yaw
        np.arctan2(yaw[0], yaw[1], out=yaw[2])  # numpy's, between the kernels
        code = kernels.observe_one(yaw[2], ctx.row, ctx.prev_row, self.reward.distance, *self._observe_args)
        self._fresh = True
        self.tick += 1
        self.obs = self._obs
        if ref.policy is not None and ref.driven[0]:
            # navigated before it is judged, as EnvCore._observe does
            ref.offer(self.state, self.tick, None)
        reward = float(self.now[5])
        ended = False
        if code:
            ended = self._judged(0, int(code))
            reward += self.reward.terminal.get(self.ended[0].outcome, 0.0)
        return self.obs, reward, ended
