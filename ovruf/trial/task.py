"""The Task seam: what a trial means, batched over the engine's active slots.

The engine (ovruf.engine.batch) owns the simulation slots, the `mujoco.batch.Batch`, the log buffers and
the files; a Task owns the trials: how one starts, what the robot is told at each control step, how
it ends and what is recorded. Every hook works on all active slots at once (numpy over rows, no
loop over trials), in the spirit of dm_control's Task (initialize_episode, before_step,
get_termination):

    initialize_episode(slots, trials)     # set up the trials given these (sorted) slots
    before_step(ctx) -> state             # read the state, command every active slot, log its row
    get_termination(state) -> codes|None  # (m,) outcome codes, 0 still running; None: none ends
    end_episode(slot)                     # the slot's trial ended (free what it held)
    trial_log(trial, slot, rows, n)       # the trial's log arrays, from its rows of the buffers
    record(trial, log, outcome, warning, n) -> (log, record)   # the meta, and the record's fields

`ctx` is the engine's per-step view of the slots (SlotContext); `state` is the task's TrialState
over the active rows. Outcome codes index `outcomes` + 1, the task's snapshot of the ordered
outcome registry (ovruf.trial.outcomes).

ProtocolTask, the default, is the trial of docs/protocol.md built from three named parts: the
navigation (`MethodNavigation`: each trial's registered method), the opponents (the trials' opponent
behaviour from ovruf.opponents.behaviors: `ScriptedOpponents`, their pre-drawn paths, by default)
and the drive (`TorqueDrive`: the Controller's wheel torques), and a scene provider (where each
trial's spec and scene come from: ovruf.trial.provider). A task with other parts (another drive) is
the same class given other parts; their shapes are the Protocols of ovruf.trial.protocols.
"""

from __future__ import annotations

import abc
import json
import math

import numpy as np

from ovruf.errors import UserError
from ovruf.navigation.obs import State
from ovruf.opponents.behaviors import DEFAULT as DEFAULT_BEHAVIOR
from ovruf.opponents.behaviors import OpponentSetup, make_opponents
from ovruf.perception.record import perception_record
from ovruf.perception.registry import NONE, make_stage, parse_perception
from ovruf.perception.stage import PerceptionSetup
from ovruf.protocol import GOAL_TOLERANCE, TIME_LIMIT
from ovruf.sim import kernels as sim_kernels
from ovruf.sim.world import forward_speed
from ovruf.trial import kernels
from ovruf.trial import outcomes as outcome_registry
from ovruf.trial.drive import TorqueDrive
from ovruf.trial.navigation import MethodNavigation
from ovruf.trial.provider import Scene, SpecScenes
from ovruf.trial.records import meta_array, meta_radii, trial_meta, trial_record
from ovruf.util import jit
from ovruf.util.plugins import located


class SlotContext:
    """What the engine tells a task at each control step (attributes, updated in place).

    nsim: slots in the batch; active: the running slots, sorted (a new array whenever they change);
    sel: active, or slice(None) while every slot runs (no copies); step (nsim,): control steps each
    slot's trial has run; row / prev_row: the log buffers' rows of this step and the last;
    log: name -> buffer (rows, nsim, ...) of each of the task's log_channels; touched_opponent,
    touched_wall (nsim,): a contact at any physics step since the last control step; warnings
    (nsim, mjNWARNING): MuJoCo's warning counters, live. A team's (team N > 1): touched_opponent,
    touched_wall and touched_team (a teammate) are (nsim, N), per robot.
    """

    def __init__(self, nsim, log, warnings, team: int = 1):
        self.nsim = nsim
        self.active = np.zeros(0, dtype=np.int64)
        self.sel = self.active
        self.step = np.zeros(nsim, dtype=np.int64)
        self.row = 0
        self.prev_row = -1
        self.log = log
        shape = nsim if team == 1 else (nsim, team)
        self.touched_opponent = np.zeros(shape, dtype=bool)
        self.touched_wall = np.zeros(shape, dtype=bool)
        self.touched_team = None if team == 1 else np.zeros(shape, dtype=bool)
        self.warnings = warnings


class TrialState(State):
    """The state a task read at one control step, over its m active slots (rows): a State
    (ovruf.navigation.obs: H, theta, omega, Vr, T, O, Vo, ids, dt, k, t) with what the engine adds.

    v (m,) forward speed (m/s); max_steps the steps of the time limit; ids (m,) the slots (stable
    over a trial's run); touched_opponent, touched_wall (m,) bool: a contact since the last control
    step; warnings (m, mjNWARNING) MuJoCo's warning counters. sel: the rows in the engine's slot
    arrays (ids, or slice(None) while every slot runs); m: the number of rows. seen: the State the
    methods see of it (ovruf.perception), or None where they see this one, the exact state.
    """

    __slots__ = ("v", "max_steps", "sel", "m", "touched_opponent", "touched_wall", "warnings", "seen")

    def __init__(self, H, theta, omega, v, Vr, T, O, Vo, k, dt, max_steps, ids, sel, touched_opponent,
                 touched_wall, warnings):
        State.__init__(self, H, theta, omega, Vr, T, O, Vo, ids, dt, k)
        self.v, self.max_steps, self.sel, self.m = v, max_steps, sel, len(ids)
        self.touched_opponent, self.touched_wall, self.warnings = touched_opponent, touched_wall, warnings
        self.seen = None

    def take(self, rows: np.ndarray) -> TrialState:
        """The state of some of its rows (slot ids, sorted), as the engine hands a part the active
        slots once some have ended: ids and sel both these rows."""
        state = TrialState(self.H[rows], self.theta[rows], self.omega[rows], self.v[rows], self.Vr[rows],
                           self.T[rows], self.O[rows], self.Vo[rows], self.k[rows], self.dt, self.max_steps,
                           rows, rows, self.touched_opponent[rows], self.touched_wall[rows],
                           self.warnings[rows])
        if self.seen is not None:
            seen = self.seen
            state.seen = State(seen.H[rows], seen.theta[rows], seen.omega[rows], seen.Vr[rows], seen.T[rows],
                               seen.O[rows], seen.Vo[rows], rows, seen.dt, seen.k[rows])
        return state

    def driven(self) -> TrialState:
        """The state the drive reads: the robot's heading as the methods see it (the camera's), its
        yaw rate and forward speed as its own sensors do (the true ones)."""
        if self.seen is None:
            return self
        return TrialState(self.H, self.seen.theta, self.omega, self.v, self.Vr, self.T, self.O, self.Vo,
                          self.k, self.dt, self.max_steps, self.ids, self.sel, self.touched_opponent,
                          self.touched_wall, self.warnings)


class Task(abc.ABC):
    """The hooks the engine calls; see the module's docstring. Subclass it and pass its factory to
    run_trials(task=...); end_episode is optional, the other hooks are abstract."""

    dt: float  # the control period (s)
    substeps: int  # physics steps per control step
    max_steps: int  # control steps of the longest trial (the log buffers hold max_steps + 1 rows)
    log_channels: dict  # name -> (shape of one row, dtype): the engine's log buffers
    outcomes: tuple  # the Outcomes its codes index (code = index + 1)

    @abc.abstractmethod
    def initialize_episode(self, slots: np.ndarray, trials: np.ndarray) -> None:
        """Set up trials in these (sorted) slots: reset their simulations, start their parts."""

    @abc.abstractmethod
    def before_step(self, ctx: SlotContext) -> TrialState:
        """Read the state, command every active slot, log its row; the state read."""

    @abc.abstractmethod
    def get_termination(self, state) -> np.ndarray | None:
        """(m,) outcome codes of the state's rows, 0 still running; None: none ends."""

    def end_episode(self, slot: int) -> None:  # noqa: B027 - optional, nothing to free by default
        """The slot's trial ended: free what it held."""

    @abc.abstractmethod
    def trial_log(self, trial: int, slot: int, rows: dict, n: int) -> dict:
        """The trial's log arrays, from its n rows of the buffers."""

    @abc.abstractmethod
    def record(self, trial: int, log: dict, outcome: str, warning: str | None, n: int) -> tuple[dict, dict]:
        """(log with its meta, the record's fields) of the trial that ended."""


def _judge(outcomes, state) -> np.ndarray | None:
    """Outcome codes (index + 1) of the state's rows, 0 for those still running; None if none ends.

    Most steps end no trial: the codes are only sorted out when one does, the highest priority
    winning (ties to the later registered)."""
    masks = [o.rule(state) if o.rule in outcome_registry.BUILT_IN_RULES else _user_mask(o, state)
             for o in outcomes]
    done = masks[0]
    for mask in masks[1:]:
        done = done | mask
    if not done.any():
        return None
    codes = np.zeros(state.m, dtype=np.int64)
    for i in sorted(range(len(outcomes)), key=lambda i: outcomes[i].priority):
        codes = np.where(masks[i], i + 1, codes)
    return codes


def _user_mask(outcome, state) -> np.ndarray:
    """A registered rule's answer as an (m,) bool array; anything else is a UserError naming the
    outcome, its file and line (as a method's mistakes are)."""
    try:
        mask = np.asarray(outcome.rule(state))
    except UserError:
        raise
    except Exception as exc:
        raise UserError(f"outcome {outcome.name}: rule: {located(exc)}") from exc
    if mask.shape == (state.m,) and mask.dtype == np.bool_:
        return mask
    code = getattr(outcome.rule, "__code__", None)
    where = f"{code.co_filename}: line {code.co_firstlineno}: " if code is not None else ""
    if mask.shape != (state.m,) or mask.dtype.kind not in "biuf":
        raise UserError(f"outcome {outcome.name}: {where}rule returned {mask.dtype} of shape {mask.shape} "
                        f"for {state.m} trials; expected ({state.m},) bool")
    if mask.dtype.kind == "f" and np.isnan(mask).any():
        raise UserError(f"outcome {outcome.name}: {where}rule returned NaN; expected ({state.m},) bool")
    return mask.astype(bool)


def protocol_clock(world) -> tuple[int, float, int, np.ndarray]:
    """The protocol's control clock in world: physics steps per control step, the control period dt
    (10 ms at any physics step), the control steps of the time limit, and the times of its rows."""
    substeps = world.substeps
    dt = substeps * world.timestep
    max_steps = int(round(TIME_LIMIT / dt))
    return substeps, dt, max_steps, np.arange(max_steps + 1) * dt  # state at t = 0, dt, ..., TIME_LIMIT


def _batch_columns(view):
    """What the compiled observe reads, where the view is a Batch's: its live qpos and qvel and the
    world's columns of the robot's free joint and the opponents' slides; None otherwise."""
    if not getattr(view, "batched", False):
        return None
    columns = view.state_columns()
    if columns[0].dtype != np.float64 or columns[1].dtype != np.float64:
        return None
    return columns


class ProtocolTask(Task):
    """The protocol's trial (docs/protocol.md), built from a navigation, an opponents and a drive part.

    specs: the TrialSpecs the batch runs (their method and scene, and one opponent behaviour for all
    of them: the engine gives each behaviour its own Batch); nsim: its slots. The injection points:
    navigation, opponents, drive: parts to use instead of the specs' methods (MethodNavigation), the
    specs' behaviour (ovruf.opponents.behaviors) and the Controller (TorqueDrive); scenes: the scene
    provider (ovruf.trial.provider; None: SpecScenes over specs); behavior: the opponents' name in the
    records (None: the specs' behaviour, or the given part's `name`); perception: what the methods see
    (ovruf.perception; None: the specs', one for all of them, as the behaviour).
    """

    log_channels: dict

    def __init__(self, world, view, specs, nsim: int, controller_params=None, navigation=None,
                 opponents=None, drive=None, scenes=None, behavior: str | None = None, perception=None):
        self.world, self.view, self.nsim = world, view, nsim
        self.k = int(world.n_opponents)
        self.substeps, self.dt, self.max_steps, self.t_grid = protocol_clock(world)
        self.outcomes = outcome_registry.registered()
        self.log_channels = {
            "robot_pose": ((3,), np.float64),
            "opp_pos": ((self.k, 2), np.float64),
            "opp_vel": ((self.k, 2), np.float64),
            "case": ((), np.int8),
            "F": ((2,), np.float64),
            "obstacle": ((), np.int8),
            "omega": ((), np.float64),
            "power": ((), np.float64),
        }

        # the methods of the batch, each once; a trial's index into them
        methods: list = []
        self.spec_method = np.empty(len(specs), dtype=np.int64)
        for i, spec in enumerate(specs):
            for j, m in enumerate(methods):
                if m == spec.method:
                    self.spec_method[i] = j
                    break
            else:
                methods.append(spec.method)
                self.spec_method[i] = len(methods) - 1
        self.navigation = navigation or MethodNavigation(methods, nsim)
        behaviors = {getattr(sp, "opponent_behavior", DEFAULT_BEHAVIOR) for sp in specs}
        behaviors = behaviors or {DEFAULT_BEHAVIOR}
        if len(behaviors) > 1:
            raise ValueError(f"specs: one opponent behaviour per task, got {sorted(behaviors)}")
        if opponents is None:
            behavior = behaviors.pop()
            opponents = make_opponents(behavior, OpponentSetup(nsim, self.k, self.dt, self.t_grid))
        self.behavior = str(getattr(opponents, "name", "custom")) if behavior is None else behavior
        self.opponents = opponents
        self.drive = drive or TorqueDrive(world, view, nsim, self.dt, controller_params)
        self.parts = {"navigation": self.navigation, "opponents": self.opponents, "drive": self.drive}
        if perception is None:
            seen_by = {getattr(sp, "perception", NONE) for sp in specs} or {NONE}
            if len(seen_by) > 1:
                raise ValueError(f"specs: one perception per task, got {sorted(map(str, seen_by))}")
            perception = seen_by.pop()
        self.perception = parse_perception(perception)
        self.stage = make_stage(self.perception, PerceptionSetup(nsim, self.k, self.dt, self.t_grid))
        self._command_lost = getattr(self.stage, "command_lost", None)  # optional in a user's stage
        if self.stage is not None:
            self.parts["perception"] = self.stage
            self.log_channels.update({"seen_robot_pose": ((3,), np.float64),
                                      "seen_opp_pos": ((self.k, 2), np.float64),
                                      "seen_opp_vel": ((self.k, 2), np.float64)})

        self.target = np.zeros((nsim, 2))
        self.cmd_pos = np.zeros((nsim, self.k, 2))
        self.cmd_vel = np.zeros((nsim, self.k, 2))
        self.trial_scene: dict[int, Scene] = {}  # running trials' scenes, until their record
        self.slot_trial = np.full(nsim, -1, dtype=np.int64)  # to name a trial's seed in an error
        # the registered methods' outputs are user code (or fed by a user's parameters): checked each
        # step; a part of another kind (the Gymnasium env's actions) checks its own input
        self._check_output = isinstance(self.navigation, MethodNavigation)
        self.scenes = SpecScenes(specs, self.k) if scenes is None else scenes
        self._stage_fields: dict[int, dict] = {}  # a trial's stage figures, from its log to its record

        # the compiled path (ovruf.trial.kernels) of observe and of the built-in outcomes' checks: the
        # same bits, in a few calls instead of dozens of numpy ones
        self._columns = _batch_columns(view) if jit.ENABLED else None
        rules = tuple(o.rule for o in self.outcomes)
        self._judge_order = None
        if jit.ENABLED and rules == outcome_registry.BUILT_IN_RULES:
            self._judge_order = np.array(sorted(range(len(rules)), key=lambda i: self.outcomes[i].priority),
                                         dtype=np.int64)

    # -- the start of a trial ------------------------------------------------------------------

    def initialize_episode(self, slots: np.ndarray, trials: np.ndarray) -> None:
        scenes = [self.scenes.scene(int(i)) for i in trials]
        for i, scene in zip(trials.tolist(), scenes, strict=True):
            self.trial_scene[i] = scene
        self.slot_trial[slots] = trials
        start = np.array([sc.S for sc in scenes]).reshape(len(slots), 2)
        yaw = np.array([sc.yaw for sc in scenes])
        self.target[slots] = np.array([sc.T for sc in scenes]).reshape(len(slots), 2)
        # the seeds as the provider holds them now (the Gymnasium env's: a new spec each episode)
        seeds = np.array([int(self.scenes.spec(i).seed) for i in trials.tolist()], dtype=np.int64)
        opp0 = self.opponents.initialize_episode(slots, scenes, seeds)
        # a reused slot must not remember anything of its last trial: set_initial_state resets the
        # simulation (state, warnings, warm-start), writes the start and runs the forward dynamics
        self.view.set_initial_state(slots, start, yaw, opp0)
        self.drive.initialize_episode(slots)
        self.navigation.initialize_episode(slots, self.spec_method[trials])
        if self.stage is not None:
            pose = np.zeros((len(slots), self.k + 1, 3))
            pose[:, 0, :2], pose[:, 0, 2], pose[:, 1:, :2] = start, yaw, opp0
            self.stage.initialize_episode(slots, pose, seeds)

    # -- a control step ------------------------------------------------------------------------

    def before_step(self, ctx: SlotContext) -> TrialState:
        """Read every slot, log the state row; navigate, control and command the active slots."""
        state = self.observe(ctx)
        self.act(ctx, state)
        return state

    # observe and act are before_step's two halves, for a caller that returns the state before it
    # is told the command (ovruf.envs: a Gymnasium step ends on an observation). Call observe once
    # per control step: it also closes the last hold's power row.

    def observe(self, ctx: SlotContext) -> TrialState:
        """Read every slot and log its state row; the active slots' TrialState, with what the methods
        see of it (its `seen`, logged too) where a perception stage stands between them."""
        state = self._observe(ctx)
        if self.stage is not None:
            seen = state.seen = self.stage.see(state)
            log, r, sel = ctx.log, ctx.row, ctx.sel
            log["seen_robot_pose"][r, sel, :2] = seen.H
            log["seen_robot_pose"][r, sel, 2] = seen.theta
            log["seen_opp_pos"][r, sel] = seen.O
            log["seen_opp_vel"][r, sel] = seen.Vo
        return state

    def _observe(self, ctx: SlotContext) -> TrialState:
        view, log, r = self.view, ctx.log, ctx.row
        active, sel = ctx.active, ctx.sel
        if self._columns is not None and (isinstance(sel, np.ndarray) or sel == slice(None)):
            return self._observe_compiled(ctx)
        # state of every slot, through the world's named bindings; logged as read
        H_all = view.robot_position()
        theta_all, omega_all = view.robot_yaw_and_rate()
        Vr_all = view.robot_velocity()
        O_all = view.opponent_positions()
        Vo_all = view.opponent_velocities()
        pose = log["robot_pose"]
        pose[r, :, :2] = H_all
        pose[r, :, 2] = theta_all
        log["opp_pos"][r] = O_all
        log["opp_vel"][r] = Vo_all
        log["omega"][r] = omega_all
        self.drive.log_power(ctx)
        theta, Vr = theta_all[sel], Vr_all[sel]
        # v: WorldView.robot_forward_speed, without reading the yaw again
        return TrialState(H_all[sel], theta, omega_all[sel], forward_speed(Vr, theta), Vr, self.target[sel],
                          O_all[sel], Vo_all[sel], ctx.step[sel], self.dt, self.max_steps, active, sel,
                          ctx.touched_opponent[sel], ctx.touched_wall[sel], ctx.warnings[sel])

    def _observe_compiled(self, ctx: SlotContext) -> TrialState:
        """observe() on the compiled path: the same logs and state."""
        qpos, qvel, fq, fv, oq, ov = self._columns
        log, sel = ctx.log, ctx.sel
        # numpy's arctan2 between two kernels: the kernels cannot give its bits
        theta_all = np.arctan2(*sim_kernels.quat_yaw_args(qpos, fq))
        all_rows = not isinstance(sel, np.ndarray)
        H, theta, omega, v, Vr, T, O, Vo, k, t_opp, t_wall = kernels.observe(
            qpos, qvel, fq, fv, oq, ov, theta_all, ctx.row % len(log["omega"]), log["robot_pose"],
            log["opp_pos"], log["opp_vel"], log["omega"], self._no_rows if all_rows else sel, all_rows,
            self.target, ctx.step, ctx.touched_opponent, ctx.touched_wall)
        self.drive.log_power(ctx)
        return TrialState(H, theta, omega, v, Vr, T, O, Vo, k, self.dt, self.max_steps, ctx.active, sel,
                          t_opp, t_wall, ctx.warnings[sel])

    _no_rows = np.zeros(0, dtype=np.int64)

    def act(self, ctx: SlotContext, s: TrialState) -> None:
        """Navigate, control and command the active slots from the state observe read; log the command."""
        view, log, r, sel = self.view, ctx.log, ctx.row, ctx.sel
        F, v_des, case, obstacle = self.navigation.command(s if s.seen is None else s.seen)
        # one sum over the batch: finite unless some value is NaN or inf (or the sum overflows,
        # which _non_finite sorts out)
        if self._check_output and not math.isfinite(F.sum() + v_des.sum()):
            self._non_finite(s, F, v_des)
        if self.stage is None:
            self.drive.command(s, F, v_des)
        else:
            lost = None if self._command_lost is None else self._command_lost(s)
            if lost is not None and lost.any():
                self.drive.command(s.driven(), F, v_des, keep=lost)
            else:
                self.drive.command(s.driven(), F, v_des)
        log["F"][r, sel] = F
        log["case"][r, sel] = case
        log["obstacle"][r, sel] = obstacle
        # every active slot's targets: one that ends now never steps with them (see TorqueDrive). A
        # part may write them in place (ScriptedOpponents.command_into, compiled)
        into = getattr(self.opponents, "command_into", None)
        if into is None or not (isinstance(sel, np.ndarray) or sel == slice(None)) \
                or not into(s, self.cmd_pos, self.cmd_vel):
            self.cmd_pos[sel], self.cmd_vel[sel] = self.opponents.command(s)
        view.set_opponent_targets(self.cmd_pos, self.cmd_vel)

    def _non_finite(self, s: TrialState, F, v_des) -> None:
        """A UserError naming the method, seed and time of the first row whose F or v_des is not
        finite although the state it was given is (a diverged simulation's NaN state is the diverged
        outcome's, judged next)."""
        bad_F = ~np.isfinite(F).all(axis=1)
        bad = bad_F | ~np.isfinite(v_des)
        m = s.m
        state = (s.H.sum(axis=1) + s.theta + s.omega + s.Vr.sum(axis=1) + s.T.sum(axis=1)
                 + s.O.reshape(m, -1).sum(axis=1) + s.Vo.reshape(m, -1).sum(axis=1))
        rows = np.flatnonzero(bad & np.isfinite(state))
        if not len(rows):
            return
        row = int(rows[0])
        slot = int(s.ids[row])
        spec = self.scenes.spec(int(self.slot_trial[slot]))
        method = self.navigation.methods[int(self.navigation.slot_method[slot])]
        what = "F" if bad_F[row] else "v_des"
        raise UserError(f"method {method.label}: returned a non-finite {what} at seed {spec.seed}, "
                        f"t = {float(s.k[row]) * self.dt:.3f} s")

    def get_termination(self, state: TrialState) -> np.ndarray | None:
        if self._judge_order is not None:
            codes, done = kernels.judge_builtin(
                state.H, state.T, state.theta, state.omega, state.v, state.O, state.Vo, state.k,
                state.max_steps, state.touched_opponent, state.touched_wall, state.warnings, GOAL_TOLERANCE,
                self._judge_order)
            return codes if done else None
        return _judge(self.outcomes, state)

    def end_episode(self, slot: int) -> None:
        if self.stage is not None and hasattr(self.stage, "end_episode"):
            self.stage.end_episode(slot)
        self.opponents.end_episode(slot)
        self.navigation.end_episode(slot)
        self.drive.end_episode(slot)

    # -- the end of a trial --------------------------------------------------------------------

    def trial_log(self, trial: int, slot: int, rows: dict, n: int) -> dict:
        """The log of docs/internals.md ("Trial log") from the trial's rows of the buffers."""
        scene = self.trial_scene[trial]
        log = {
            "t": self.t_grid[:n].copy(),
            "robot_pose": rows["robot_pose"],
            "opp_pos": rows["opp_pos"],
            "opp_vel": rows["opp_vel"],
            "case": rows["case"],
            "F": rows["F"],
            "obstacle": rows["obstacle"],
            "target": self.target[slot].copy(),
            "start": np.asarray(scene.scenario.start, dtype=float),
            "omega": rows["omega"],
            "power": rows["power"],
        }
        if self.stage is not None:
            for name in ("seen_robot_pose", "seen_opp_pos", "seen_opp_vel"):
                log[name] = rows[name]
            fields = getattr(self.stage, "record_fields", None)
            self._stage_fields[trial] = fields(slot) if fields is not None else {}
        self.drive.finish_log(log)
        return log

    def record(self, trial: int, log: dict, outcome: str, warning: str | None, n: int) -> tuple[dict, dict]:
        spec = self.scenes.spec(trial)
        scene = self.trial_scene.pop(trial)  # done with it
        scenario = scene.scenario
        time_to_goal = (n - 1) * self.dt if outcome == "success" else None
        meta = trial_meta(spec, scenario, outcome, warning, time_to_goal, self.world.robot, self.dt,
                          self.behavior)
        # the scene's JSON once for the trials that share it (the methods compared on a seed)
        text = scene.parts.get("meta_json")
        if text is None:
            text = scene.parts["meta_json"] = json.dumps(meta["scenario"])
        log = {**log, "meta": meta_array(meta, text)}
        record = trial_record(spec, scenario, log, outcome, warning, time_to_goal, self.world.robot,
                              self.dt, n, self.behavior, radii=meta_radii(meta))
        record["timestep"] = self.world.timestep  # the physics' (s); control is 100 Hz at any
        if self.stage is not None:
            record.update(perception_record(self.perception, log, self._stage_fields.pop(trial, {})))
        return log, record
