"""A team's trial (docs/protocol.md, "Teams"): N robots of ours in one slot, batched as rows.

`TeamTask` is the Task (ovruf.trial.task) the engine runs for TrialSpecs with team N > 1. A slot
holds one trial with N robots; robot j of slot s is row s N + j of the navigation, the controller
and the outcome rules, so that one method call per control step serves every robot of every trial
(the same Navigator and RingKernel as one robot's: a row is a row).

What a robot sees: the opponents, then its N - 1 teammates (robot order, itself left out), as
obstacles with their velocities; `State.teammate` (m, K + N - 1) marks the teammates' columns.
Through a perception stage, one camera serves the whole team: the stage sees each slot as a
SceneState whose robot is robot 0 and whose obstacles are the opponents, then robots 1 .. N-1 (with
their headings), and every robot's row is cut from what it shows: the robot's own pose and velocity
as the camera has it (its yaw rate from its own gyro), the others' likewise. A lost command is the
slot's (one radio packet carries the team's commands): every robot of it keeps its last torques.

How a robot ends: the outcome registry's rules over its row (its own contacts, its target, the
trial's clock and warnings), and `collision_team`, a contact with a teammate (both robots touch, so
both end). Its record is made from its rows up to that step. A robot that has ended, whatever its
outcome, holds its place for the rest of the trial: the controller keeps the heading it ended with
and servos its position along that heading (HOLD_GAIN, HOLD_SPEED), so that it stays an obstacle
where it stopped; the opponents and teammates still meet it. A trial ends when every robot has; a
simulation error ends the robots still running as diverged.

Records: one per robot, the protocol's fields plus `robot_index` (0 .. N-1; `robot` is the robot file's
path, as in every record), `team` (N), `team_success`
(every robot of the trial succeeded) and `team_crossings` (pairs of the trial's robots whose straight
start-to-target paths cross).
"""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np

from ovruf.errors import UserError
from ovruf.navigation.obs import State
from ovruf.opponents.behaviors import DEFAULT as DEFAULT_BEHAVIOR
from ovruf.opponents.behaviors import OpponentSetup, make_opponents
from ovruf.perception.record import perception_record
from ovruf.perception.registry import NONE, make_stage, parse_perception
from ovruf.perception.stage import PerceptionSetup, SceneState
from ovruf.protocol import GOAL_TOLERANCE
from ovruf.scenes.team import crossings, team_of
from ovruf.sim.control import Controller
from ovruf.trial import outcomes as outcome_registry
from ovruf.trial import teamkernels
from ovruf.trial.navigation import MethodNavigation
from ovruf.trial.provider import SpecScenes
from ovruf.trial.records import meta_array, meta_radii, trial_meta, trial_record
from ovruf.trial.task import Task, TrialState, _judge, protocol_clock
from ovruf.util import jit

# A held robot's position servo: v_des = HOLD_GAIN x (its along-heading offset from where it ended),
# clipped to HOLD_SPEED. 5 /s stops a robot that ends at the speed law's 0.21 m/s near its target within
# about 2 cm and brings it back.
HOLD_GAIN = 5.0  # 1/s
HOLD_SPEED = 0.2  # m/s


class TeamState(TrialState):
    """The slot-level state of a team's control step (what the opponents part reads): a TrialState
    whose H, theta, ... are robot 0's, with team_H (m, N, 2) and team_V (m, N, 2), every robot's
    position and velocity, so that a reacting opponent can pick among them."""

    __slots__ = ("team_H", "team_V", "touched_team", "robots", "go", "held", "running", "seen_running",
                 "seen_theta", "seen_scene", "seen_robots")


class RobotRows(TrialState):
    """Every robot's row of a team's control step (ids: slot N + robot), what the navigation and the
    outcome rules read; touched_team (m,) bool: a contact with a teammate since the last step."""

    __slots__ = ("touched_team",)


class TeamTask(Task):
    """The protocol's trial for a team of world.team robots per slot (see the module's docstring)."""

    def __init__(self, world, view, specs, nsim: int, controller_params=None):
        self.world, self.view, self.nsim = world, view, nsim
        self.n = n = int(world.team)
        self.k = k = int(world.n_opponents)
        self.substeps, self.dt, self.max_steps, self.t_grid = protocol_clock(world)
        self.outcomes = (*outcome_registry.registered(), outcome_registry.COLLISION_TEAM)
        self._team_code = len(self.outcomes)  # collision_team's code
        self.log_channels = {
            "robot_pose": ((n, 3), np.float64),
            "opp_pos": ((k, 2), np.float64),
            "opp_vel": ((k, 2), np.float64),
            "case": ((n,), np.int8),
            "F": ((n, 2), np.float64),
            "obstacle": ((n,), np.int8),
            "omega": ((n,), np.float64),
            "power": ((n,), np.float64),
        }
        methods: list = []
        self.spec_method = np.empty(len(specs), dtype=np.int64)
        for i, spec in enumerate(specs):
            if spec.method not in methods:
                methods.append(spec.method)
            self.spec_method[i] = methods.index(spec.method)
        self.navigation = MethodNavigation(methods, nsim * n)  # a row per robot
        behaviors = {getattr(sp, "opponent_behavior", DEFAULT_BEHAVIOR) for sp in specs} or {DEFAULT_BEHAVIOR}
        if len(behaviors) > 1:
            raise ValueError(f"specs: one opponent behaviour per task, got {sorted(behaviors)}")
        self.behavior = behaviors.pop()
        self.opponents = make_opponents(self.behavior, OpponentSetup(nsim, k, self.dt, self.t_grid))
        seen_by = {getattr(sp, "perception", NONE) for sp in specs} or {NONE}
        if len(seen_by) > 1:
            raise ValueError(f"specs: one perception per task, got {sorted(map(str, seen_by))}")
        self.perception = parse_perception(seen_by.pop())
        # one camera per slot: robot 0, then the opponents and robots 1 .. N-1 as its obstacles
        self.stage = make_stage(self.perception, PerceptionSetup(nsim, k + n - 1, self.dt, self.t_grid))
        self._command_lost = getattr(self.stage, "command_lost", None)  # optional in a user's stage
        self._stage_fields: dict = {}
        if self.stage is not None:
            self.log_channels.update({"seen_robot_pose": ((n, 3), np.float64),
                                      "seen_opp_pos": ((k, 2), np.float64),
                                      "seen_opp_vel": ((k, 2), np.float64)})
        self.controller = Controller(world.robot, controller_params, nsim * n)
        self.scenes = SpecScenes(specs, k)

        self.target = np.zeros((nsim, n, 2))
        self.start = np.zeros((nsim, n, 2))
        self.cmd_pos = np.zeros((nsim, k, 2))
        self.cmd_vel = np.zeros((nsim, k, 2))
        self.tau = np.zeros((nsim, n, 2))  # [left, right] wheel torques held over the control step
        self.wheel_angle = np.zeros((nsim, n, 2))
        self.code = np.zeros((nsim, n), dtype=np.int64)  # each robot's outcome code, 0 running
        self.end_step = np.zeros((nsim, n), dtype=np.int64)
        self.hold = np.zeros((nsim, n, 3))  # where an ended robot holds: x, y, heading
        self.warning: dict[tuple[int, int], str | None] = {}
        self.trial_scene: dict = {}
        self.trial_team: dict = {}  # trial -> (starts, targets, crossings)
        self.slot_trial = np.full(nsim, -1, dtype=np.int64)
        # obstacle columns of robot j: the opponents, then the other robots in order
        self._others = np.array([[m for m in range(n) if m != j] for j in range(n)], dtype=np.int64)
        self._teammate = np.concatenate([np.zeros(k, dtype=bool), np.ones(n - 1, dtype=bool)])
        self._robots = np.arange(n)
        self._rows_key, self._rows = None, None  # the active slots' robot rows, and their teammate flags
        # the compiled path (ovruf.trial.teamkernels) of observe, the held robots' servo and the
        # outcome rules: the same bits, in a few calls instead of dozens of numpy ones
        self._columns = view.team_state_columns() if jit.ENABLED and getattr(view, "batched", False) else None
        if self._columns is not None and (self._columns[0].dtype != np.float64
                                          or self._columns[1].dtype != np.float64):
            self._columns = None
        rules = tuple(o.rule for o in self.outcomes)
        self._judge_order = None
        if jit.ENABLED and rules == (*outcome_registry.BUILT_IN_RULES, outcome_registry.COLLISION_TEAM.rule):
            order = sorted(range(len(self.outcomes)), key=lambda i: self.outcomes[i].priority)
            self._judge_order = np.array(order, dtype=np.int64)

    # -- the start of a trial ------------------------------------------------------------------

    def initialize_episode(self, slots: np.ndarray, trials: np.ndarray) -> None:
        scenes = [self.scenes.scene(int(i)) for i in trials]
        starts, targets = [], []
        for i, scene in zip(trials.tolist(), scenes, strict=True):
            self.trial_scene[i] = scene
            team = scene.parts.get("team")
            if team is None:
                try:
                    S, T = team_of(int(self.scenes.spec(i).seed), self.n, scene.scenario)
                except ValueError as exc:
                    raise UserError(f"scene {scene.scenario.name}: {exc}") from None
                team = scene.parts["team"] = (S, T, crossings(S, T))
            self.trial_team[i] = team
            starts.append(team[0])
            targets.append(team[1])
        S, T = np.array(starts), np.array(targets)
        yaw = np.arctan2(T[..., 1] - S[..., 1], T[..., 0] - S[..., 0])
        self.slot_trial[slots] = trials
        self.start[slots], self.target[slots] = S, T
        seeds = np.array([int(self.scenes.spec(i).seed) for i in trials.tolist()], dtype=np.int64)
        opp0 = self.opponents.initialize_episode(slots, scenes, seeds)
        # robot 0's yaw as a one-robot trial takes it (the scene's math.atan2), the teammates' likewise
        yaw[:, 0] = [sc.yaw for sc in scenes]
        self.view.set_initial_state(slots, S[:, 0], yaw[:, 0], opp0, mates=(S[:, 1:], yaw[:, 1:]))
        self.tau[slots] = 0.0
        self.wheel_angle[slots] = self.view.team_wheel_angles()[slots]
        self.code[slots] = 0
        self.end_step[slots] = 0
        rows = (slots[:, None] * self.n + self._robots).reshape(-1)
        self.controller.reset(rows)
        self.navigation.initialize_episode(rows, np.repeat(self.spec_method[trials], self.n))
        if self.stage is not None:
            k = self.k
            pose = np.zeros((len(slots), k + self.n, 3))  # robot 0, the opponents, robots 1 .. N-1
            pose[:, 0, :2], pose[:, 0, 2], pose[:, 1:k + 1, :2] = S[:, 0], yaw[:, 0], opp0
            pose[:, k + 1:, :2], pose[:, k + 1:, 2] = S[:, 1:], yaw[:, 1:]
            self.stage.initialize_episode(slots, pose, seeds)

    # -- a control step ------------------------------------------------------------------------

    def before_step(self, ctx) -> TeamState:
        state = self.observe(ctx)
        self.act(ctx, state)
        return state

    def observe(self, ctx) -> TeamState:
        """Read every slot, log its row; the active slots' TeamState, its robots' rows in `robots`."""
        sel, active = ctx.sel, ctx.active
        compiled = self._columns is not None and (isinstance(sel, np.ndarray) or sel == slice(None))
        # the active slots' arrays, the robots along axis 1: H, theta, ... as the world's getters give
        # them, each robot's obstacles Ob, Vb, and its row of the slot's clock, contacts and warnings
        H, theta, omega, v, Vr, T, O, Vo, Ob, Vb, k, t_opp, t_wall, t_team, warnings = (
            self._read_compiled(ctx) if compiled else self._read(ctx))
        m, n = len(active), self.n
        state = TeamState(H[:, 0], theta[:, 0], omega[:, 0], v[:, 0], Vr[:, 0], T[:, 0], O, Vo, k[:, 0],
                          self.dt, self.max_steps, active, sel, t_opp[:, 0], t_wall[:, 0], warnings[:, 0])
        state.team_H, state.team_V, state.touched_team = H, Vr, t_team
        # every robot's row: the opponents, then its teammates, as obstacles
        kk = self.k + n - 1
        rows, teammate = self._robot_rows(active)
        robots = RobotRows(H.reshape(-1, 2), theta.reshape(-1), omega.reshape(-1), v.reshape(-1),
                            Vr.reshape(-1, 2), T.reshape(-1, 2), Ob.reshape(-1, kk, 2), Vb.reshape(-1, kk, 2),
                            k.reshape(-1), self.dt, self.max_steps, rows, rows, t_opp.reshape(-1),
                            t_wall.reshape(-1), warnings.reshape(m * n, -1))
        robots.touched_team = t_team.reshape(-1)
        robots.teammate = teammate
        state.robots = robots
        # the robots still running (positions into robots' rows) and their rows, taken once for the
        # navigation and the outcome rules
        live = (self.code[sel] == 0).reshape(-1)
        go = np.flatnonzero(live)
        state.go = go
        state.held = go[:0] if len(go) == m * n else np.flatnonzero(~live)
        state.running = robots if len(go) == m * n else _take(robots, go)
        state.seen_running = None
        if self.stage is not None:
            self._see(ctx, state, H, theta, omega, Vr, O, Vo)
        return state

    def _read(self, ctx) -> tuple:
        """observe's arrays (see there) through the world's getters, every slot's row logged."""
        view, log, r, sel = self.view, ctx.log, ctx.row, ctx.sel
        H = view.team_positions()
        theta, omega = view.team_yaw_and_rate()
        Vr = view.team_velocities()
        O, Vo = view.opponent_positions(), view.opponent_velocities()
        log["robot_pose"][r, :, :, :2] = H
        log["robot_pose"][r, :, :, 2] = theta
        log["opp_pos"][r], log["opp_vel"][r] = O, Vo
        log["omega"][r] = omega
        self._log_power(ctx)
        H, theta, omega, Vr, O, Vo = H[sel], theta[sel], omega[sel], Vr[sel], O[sel], Vo[sel]
        v = Vr[..., 0] * np.cos(theta) + Vr[..., 1] * np.sin(theta)  # world.forward_speed, per robot
        n = self.n
        Ob, Vb = self._obstacles(O, Vo, H, Vr)
        k = np.repeat(ctx.step[sel][:, None], n, axis=1)
        warnings = np.repeat(ctx.warnings[sel][:, None], n, axis=1)
        return (H, theta, omega, v, Vr, self.target[sel], O, Vo, Ob, Vb, k, ctx.touched_opponent[sel],
                ctx.touched_wall[sel], ctx.touched_team[sel], warnings)

    def _read_compiled(self, ctx) -> tuple:
        """_read on the compiled path (ovruf.trial.teamkernels): the same logs and arrays."""
        qpos, qvel, tq, tv, oq, ov, wq, sign = self._columns
        log, sel = ctx.log, ctx.sel
        # numpy's arctan2 between two kernels: the kernels cannot give its bits
        theta_all = np.arctan2(*teamkernels.team_yaw_args(qpos, tq))
        all_rows = not isinstance(sel, np.ndarray)
        out = teamkernels.team_observe(
            qpos, qvel, tq, tv, oq, ov, theta_all, ctx.row % len(log["omega"]), log["robot_pose"],
            log["opp_pos"], log["opp_vel"], log["omega"], _NO_ROWS if all_rows else sel, all_rows,
            self._others, self.target, ctx.step, ctx.touched_opponent, ctx.touched_wall, ctx.touched_team,
            ctx.warnings)
        power = log["power"]
        teamkernels.team_power(qpos, wq, sign, self.wheel_angle, self.tau, self.dt, power,
                               ctx.prev_row % len(power))
        return out

    def _robot_rows(self, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The robots' rows of the active slots (slot N + robot) and their teammate flags (m N, K + N - 1);
        the engine hands a new active array whenever the running slots change, so its identity keys
        the cache."""
        if active is not self._rows_key:
            rows = (active[:, None] * self.n + self._robots).reshape(-1)
            self._rows = rows, np.broadcast_to(self._teammate, (len(rows), len(self._teammate)))
            self._rows_key = active
        return self._rows

    def _obstacles(self, O, Vo, H, Vr) -> tuple[np.ndarray, np.ndarray]:
        """Every robot's obstacles (m, N, K + N - 1, 2), positions and velocities: the opponents O, Vo
        (m, K, 2), then the other robots of H, Vr (m, N, 2) in robot order."""
        m, n, k = len(H), self.n, O.shape[1]
        Ob = np.empty((m, n, k + n - 1, 2))
        Vb = np.empty((m, n, k + n - 1, 2))
        Ob[:, :, :k] = O[:, None]
        Vb[:, :, :k] = Vo[:, None]
        Ob[:, :, k:] = H[:, self._others]
        Vb[:, :, k:] = Vr[:, self._others]
        return Ob, Vb

    def _see(self, ctx, state: TeamState, H, theta, omega, Vr, O, Vo) -> None:
        """What the camera shows of the active slots, logged, and every robot's row of it
        (state.seen_robots, as state.robots' rows; state.seen_running, as state.running's);
        state.seen_theta (m N,) every robot's heading as shown, for its controller."""
        k, n = self.k, self.n
        m = len(ctx.active)
        scene = SceneState(H[:, 0], theta[:, 0], omega[:, 0], Vr[:, 0], self.target[ctx.sel][:, 0],
                           np.concatenate((O, H[:, 1:]), axis=1), np.concatenate((Vo, Vr[:, 1:]), axis=1),
                           ctx.active, self.dt, ctx.step[ctx.sel],
                           O_theta=np.concatenate((np.zeros((m, k)), theta[:, 1:]), axis=1))
        scene.teammate = np.broadcast_to(self._teammate, (m, k + n - 1))
        seen = self.stage.see(scene)
        state.seen, state.seen_scene = seen, scene
        # every robot as the camera shows it, robot order
        P = np.concatenate((seen.H[:, None], seen.O[:, k:]), axis=1)
        V = np.concatenate((seen.Vr[:, None], seen.Vo[:, k:]), axis=1)
        heads = getattr(seen, "O_theta", None)
        th = np.concatenate((seen.theta[:, None], theta[:, 1:] if heads is None else heads[:, k:]), axis=1)
        log, r, sel = ctx.log, ctx.row, ctx.sel
        log["seen_robot_pose"][r, sel, :, :2] = P
        log["seen_robot_pose"][r, sel, :, 2] = th
        log["seen_opp_pos"][r, sel] = seen.O[:, :k]
        log["seen_opp_vel"][r, sel] = seen.Vo[:, :k]
        kk = k + n - 1
        Ob, Vb = self._obstacles(seen.O[:, :k], seen.Vo[:, :k], P, V)
        rs, go = state.robots, state.go
        state.seen_theta = th.reshape(-1)
        # every robot's row as shown, held ones too (a team env observes them), as state.robots' rows
        shown = state.seen_robots = State(P.reshape(-1, 2), state.seen_theta, rs.omega, V.reshape(-1, 2),
                                          rs.T, Ob.reshape(-1, kk, 2), Vb.reshape(-1, kk, 2), rs.ids, self.dt,
                                          rs.k, teammate=rs.teammate)
        state.seen_running = State(shown.H[go], shown.theta[go], rs.omega[go], shown.Vr[go], rs.T[go],
                                   shown.O[go], shown.Vo[go], rs.ids[go], self.dt, rs.k[go],
                                   teammate=rs.teammate[go])

    def _log_power(self, ctx) -> None:
        # as TorqueDrive.log_power: every slot's row of the hold that has just ended
        angle = self.view.team_wheel_angles()
        turned = np.abs(angle - self.wheel_angle)
        ctx.log["power"][ctx.prev_row] = (np.abs(self.tau) * turned).sum(axis=-1) / self.dt
        self.wheel_angle = angle

    def act(self, ctx, state: TeamState) -> None:
        log, r, sel = ctx.log, ctx.row, ctx.sel
        rs = state.robots
        m = len(rs.ids)
        F = np.empty((m, 2))
        v_des = np.empty(m)
        case = np.zeros(m, dtype=np.int8)
        obstacle = np.full(m, -1, dtype=np.int8)
        go = state.go
        if len(go):
            sub = state.running if state.seen_running is None else state.seen_running
            F[go], v_des[go], case[go], obstacle[go] = self.navigation.command(sub)
            if not math.isfinite(F[go].sum() + v_des[go].sum()):
                self._non_finite(state.running, F[go], v_des[go])
        held = state.held
        if len(held):
            self._hold(sel, rs, held, F, v_des)
        full = m == self.nsim * self.n
        theta = rs.theta
        if state.seen_running is not None:  # a running robot steers by the heading the camera shows
            theta = theta.copy()
            theta[go] = state.seen_theta[go]
        tl, tr = self.controller.torques(F, v_des, theta, rs.omega, rs.v, self.dt,
                                         ids=None if full else rs.ids)
        lost = None if self._command_lost is None else self._command_lost(state.seen_scene)
        tau = self.tau.reshape(-1, 2)
        if lost is not None and lost.any():  # the slot's packet is lost: its robots keep their torques
            keep = np.repeat(lost, self.n)
            tl = np.where(keep, tau[rs.ids, 0], tl)
            tr = np.where(keep, tau[rs.ids, 1], tr)
        tau[rs.ids, 0], tau[rs.ids, 1] = tl, tr
        self.view.set_team_wheel_torques(self.tau[..., 0], self.tau[..., 1])
        n = self.n
        log["F"][r, sel] = F.reshape(-1, n, 2)
        log["case"][r, sel] = case.reshape(-1, n)
        log["obstacle"][r, sel] = obstacle.reshape(-1, n)
        # as ProtocolTask.act: a part may write the targets in place (ScriptedOpponents.command_into)
        into = getattr(self.opponents, "command_into", None)
        if into is None or not (isinstance(sel, np.ndarray) or sel == slice(None)) \
                or not into(state, self.cmd_pos, self.cmd_vel):
            self.cmd_pos[sel], self.cmd_vel[sel] = self.opponents.command(state)
        self.view.set_opponent_targets(self.cmd_pos, self.cmd_vel)

    def _hold(self, sel, rs: RobotRows, held: np.ndarray, F: np.ndarray, v_des: np.ndarray) -> None:
        """The held robots' command into F and v_des at their rows (positions into rs): the heading
        each ended with, and a speed servoing it back along that heading to where it ended."""
        if jit.ENABLED:
            all_rows = not isinstance(sel, np.ndarray)
            teamkernels.hold_command(self.hold, _NO_ROWS if all_rows else sel, all_rows, self.n, held, rs.H,
                                     HOLD_GAIN, HOLD_SPEED, F, v_des)
            return
        hold = self.hold[sel].reshape(-1, 3)[held]
        u = np.stack((np.cos(hold[:, 2]), np.sin(hold[:, 2])), axis=-1)
        along = ((hold[:, :2] - rs.H[held]) * u).sum(axis=1)
        F[held] = u
        v_des[held] = np.clip(HOLD_GAIN * along, -HOLD_SPEED, HOLD_SPEED)

    def _non_finite(self, s, F, v_des) -> None:
        bad = ~np.isfinite(F).all(axis=1) | ~np.isfinite(v_des)
        finite = np.isfinite(s.H.sum(axis=1) + s.O.reshape(len(s.ids), -1).sum(axis=1))
        rows = np.flatnonzero(bad & finite)
        if not len(rows):
            return
        row = int(rows[0])
        slot, j = divmod(int(s.ids[row]), self.n)
        spec = self.scenes.spec(int(self.slot_trial[slot]))
        raise UserError(f"method {spec.method.label}: returned a non-finite F or v_des at seed {spec.seed}, "
                        f"robot {j}, t = {float(s.k[row]) * self.dt:.3f} s")

    def get_termination(self, state: TeamState) -> np.ndarray | None:
        """Each running robot's outcome; a slot's code (its robot 0's outcome) once all have ended."""
        sel = state.sel
        if len(state.go) == 0:
            return None  # nothing runs: the engine ended these slots already
        sub = state.running
        if self._judge_order is not None:
            m = len(sub.ids)
            codes, done = teamkernels.judge_team(
                sub.H, sub.T, sub.theta, sub.omega, sub.v, sub.O.reshape(m, -1), sub.Vo.reshape(m, -1), sub.k,
                sub.max_steps, sub.touched_opponent, sub.touched_wall, sub.warnings, sub.touched_team,
                GOAL_TOLERANCE, self._judge_order)
            if not done:
                return None
        else:
            codes = _judge(self.outcomes, sub)
            if codes is None:
                return None
        ended = np.flatnonzero(codes)
        rows = sub.ids[ended]
        slots, robots = np.divmod(rows, self.n)
        self.code[slots, robots] = codes[ended]
        self.end_step[slots, robots] = sub.k[ended]
        self.hold[slots, robots, :2] = sub.H[ended]
        self.hold[slots, robots, 2] = sub.theta[ended]
        for row, s, j, c in zip(ended.tolist(), slots.tolist(), robots.tolist(), codes[ended].tolist(),
                                strict=True):
            if self.outcomes[c - 1].name == "diverged":  # the engine's warning text, per robot
                names = [mujoco.mjtWarning(i).name for i in np.flatnonzero(sub.warnings[row])]
                self.warning[(s, j)] = ", ".join(names) if names else "non-finite state"
        done = (self.code[sel] != 0).all(axis=1)
        if not done.any():
            return None
        return np.where(done, self.code[sel][:, 0], 0)

    def end_episode(self, slot: int) -> None:
        if self.stage is not None and hasattr(self.stage, "end_episode"):
            self.stage.end_episode(slot)
        self.opponents.end_episode(slot)
        for j in range(self.n):
            self.navigation.end_episode(slot * self.n + j)

    # -- the end of a trial --------------------------------------------------------------------

    def trial_log(self, trial: int, slot: int, rows: dict, n: int) -> dict:
        """The trial's rows and each robot's ending, for record() to cut into the robots' logs."""
        if self.stage is not None:
            fields = getattr(self.stage, "record_fields", None)
            self._stage_fields[trial] = fields(slot) if fields is not None else {}
        return {"rows": rows, "n": n, "code": self.code[slot].copy(), "end_step": self.end_step[slot].copy(),
                "target": self.target[slot].copy(), "start": self.start[slot].copy(),
                "warning": [self.warning.pop((slot, j), None) for j in range(self.n)]}

    def record(self, trial: int, log: dict, outcome: str, warning: str | None, n: int):
        """([log of each robot], [record of each robot]): robot j's rows up to the step it ended."""
        spec = self.scenes.spec(trial)
        scene = self.trial_scene.pop(trial)
        _, _, crossed = self.trial_team.pop(trial)
        rows = log["rows"]
        names, steps, warnings = [], [], []
        for j in range(self.n):
            code = int(log["code"][j])
            if code == 0:  # still running when its slot ended (a simulation error): the slot's outcome
                names.append(outcome)
                steps.append(n)
                warnings.append(warning)
            else:
                names.append(self.outcomes[code - 1].name)
                steps.append(int(log["end_step"][j]) + 1)
                warnings.append(log["warning"][j])
        team_success = all(name == "success" for name in names)
        logs, records = [], []
        fields = self._stage_fields.pop(trial, {})
        text = scene.parts.get("meta_json")
        for j in range(self.n):
            nj = steps[j]
            robot_log = {
                "t": self.t_grid[:nj].copy(),
                "robot_pose": rows["robot_pose"][:nj, j].copy(),
                "opp_pos": rows["opp_pos"][:nj],
                "opp_vel": rows["opp_vel"][:nj],
                "case": rows["case"][:nj, j].copy(),
                "F": rows["F"][:nj, j].copy(),
                "obstacle": rows["obstacle"][:nj, j].copy(),
                "target": log["target"][j],
                "start": log["start"][j],
                "omega": rows["omega"][:nj, j].copy(),
                "power": rows["power"][:nj, j].copy(),
                "team_pose": rows["robot_pose"][:nj],  # every robot, for videos
            }
            robot_log["power"][-1] = 0.0  # the last row's command is never applied (TorqueDrive.finish_log)
            if self.stage is not None:  # what the camera showed: this robot's pose, the opponents
                robot_log["seen_robot_pose"] = rows["seen_robot_pose"][:nj, j].copy()
                robot_log["seen_opp_pos"] = rows["seen_opp_pos"][:nj]
                robot_log["seen_opp_vel"] = rows["seen_opp_vel"][:nj]
            name = names[j]
            time_to_goal = (nj - 1) * self.dt if name == "success" else None
            meta = trial_meta(spec, scene.scenario, name, warnings[j], time_to_goal, self.world.robot,
                              self.dt, self.behavior)
            meta.update(robot_index=j, team=self.n, team_success=team_success)
            if text is None:
                text = scene.parts["meta_json"] = json.dumps(meta["scenario"])
            robot_log["meta"] = meta_array(meta, text)
            record = trial_record(spec, scene.scenario, robot_log, name, warnings[j], time_to_goal,
                                  self.world.robot, self.dt, nj, self.behavior, radii=meta_radii(meta))
            record["timestep"] = self.world.timestep
            record.update(robot_index=j, team=self.n, team_success=team_success, team_crossings=int(crossed))
            if self.stage is not None:
                record.update(perception_record(self.perception, robot_log, fields))
            logs.append(robot_log)
            records.append(record)
        return logs, records


_NO_ROWS = np.zeros(0, dtype=np.int64)


def _take(s: RobotRows, rows: np.ndarray) -> RobotRows:
    """Some rows of a robots' TrialState (positions into its arrays), ids those rows' own."""
    if jit.ENABLED:
        H, theta, omega, v, Vr, T, O, Vo, k, ids, t_opp, t_wall, t_team, warnings = teamkernels.take_rows(
            rows, s.H, s.theta, s.omega, s.v, s.Vr, s.T, s.O, s.Vo, s.k, s.ids, s.touched_opponent,
            s.touched_wall, s.touched_team, s.warnings)
        out = RobotRows(H, theta, omega, v, Vr, T, O, Vo, k, s.dt, s.max_steps, ids, ids, t_opp, t_wall,
                        warnings)
        out.touched_team = t_team
        out.teammate = s.teammate[rows]
        return out
    out = RobotRows(s.H[rows], s.theta[rows], s.omega[rows], s.v[rows], s.Vr[rows], s.T[rows], s.O[rows],
                     s.Vo[rows], s.k[rows], s.dt, s.max_steps, s.ids[rows], s.ids[rows],
                     s.touched_opponent[rows], s.touched_wall[rows], s.warnings[rows])
    out.touched_team = s.touched_team[rows]
    out.teammate = s.teammate[rows]
    return out
