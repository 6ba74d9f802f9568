"""numba kernels beside their numpy twins in ovruf.envs: the observation (observation.Observer), and
the two halves of a single env's control step around its physics (single.SingleCore), each giving
the numpy code's bits (tests/test_envs_single.py).

A single env's step is one episode's handful of numbers: dozens of numpy calls on 1-row arrays cost
it several times its physics. `act_one` is everything before the physics (core.EnvCore._commands and
the task's act: the command, the controller, the log's command row, the scripted opponents'
setpoints, the simulation's controls), `observe_one` everything after it (the task's observe and
power row, the outcome rules, the observation, the reward). Both call the kernels of the layers
below (the controller's law, the scripted setpoints, the task's observe, the outcome rules), so
that no formula is written twice. Like those, they never call atan2: the callers compute it with
numpy around them. numba keys each cached kernel on its own file (ovruf.util.jit): after a change to
a kernel these call, clear the cache (or touch this file) so that they are compiled again.
"""

from __future__ import annotations

import math

import numpy as np

from ovruf.opponents import kernels as opponent_kernels
from ovruf.protocol import V_MAX
from ovruf.sim import kernels as sim_kernels
from ovruf.trial import kernels as trial_kernels
from ovruf.util.jit import jit, maximum, minimum, warms, wrap

PER_OPPONENT = 5  # observation.PER_OPPONENT


@jit
def _nearest_first(dist, order):
    """order: the indices of dist, sorted as np.argsort(kind="stable") sorts (NaN last)."""
    n = dist.shape[0]
    for i in range(n):
        order[i] = i
    for i in range(1, n):
        j = order[i]
        d = dist[j]
        p = i
        while p > 0:
            e = dist[order[p - 1]]
            if d < e or (e != e and d == d):
                order[p] = order[p - 1]
                p -= 1
            else:
                break
        order[p] = j


@jit
def observation(H, theta, omega, v, Vr, T, O, Vo, low, high, out):
    """observation.Observer: the (m, n) float32 observations of m rows into out (n = 4 + 5 K)."""
    m = H.shape[0]
    n = out.shape[1]
    k = (n - 4) // PER_OPPONENT
    seen = min(k, O.shape[1])
    row = np.empty(n)
    dist = np.empty(O.shape[1])
    order = np.empty(O.shape[1], dtype=np.int64)
    for i in range(m):
        c = math.cos(theta[i])
        s = math.sin(theta[i])
        row[:] = 0.0
        dx = T[i, 0] - H[i, 0]
        dy = T[i, 1] - H[i, 1]
        row[0] = c * dx + s * dy
        row[1] = c * dy - s * dx
        row[2] = v[i]
        row[3] = omega[i]
        if seen:
            for j in range(O.shape[1]):
                dist[j] = math.hypot(O[i, j, 0] - H[i, 0], O[i, j, 1] - H[i, 1])
            _nearest_first(dist, order)
            for j in range(seen):
                o = order[j]
                rx = O[i, o, 0] - H[i, 0]
                ry = O[i, o, 1] - H[i, 1]
                wx = Vo[i, o, 0] - Vr[i, 0]
                wy = Vo[i, o, 1] - Vr[i, 1]
                b = 4 + PER_OPPONENT * j
                row[b] = c * rx + s * ry
                row[b + 1] = c * ry - s * rx
                row[b + 2] = c * wx + s * wy
                row[b + 3] = c * wy - s * wx
                row[b + 4] = 1.0
        for e in range(n):
            x = row[e]
            if not math.isfinite(x):  # a diverged simulation's NaN must not leave the space
                x = 0.0
            out[i, e] = np.float32(minimum(maximum(x, np.float64(low[e])), np.float64(high[e])))


@jit
def act_one(a0, a1, exact, angle, r, step, now, heading, ref_F, ref_v_des, ref_case,
            ref_obstacle, dt, integral, gains, drive_error, drive_torque, tau_left, tau_right, drive_exact,
            nav_F, nav_v_des, nav_case, nav_obstacle, log_F, log_case, log_obstacle, scripted, table_pos,
            table_vel, slot_table, cmd_pos, cmd_vel, ctrl, act, columns):
    """A single env's command from its action (a0, a1) (or, exact, the reference's offer) applied to
    slot 0: core.EnvCore._commands, then task.ProtocolTask.act with the env's parts (CommandNavigation,
    CommandDrive through the controller's law, the scripted setpoints unless the caller wrote
    cmd_pos and cmd_vel already), into the simulation's ctrl and act (WorldView's setters).
    angle (1,): np.arctan2 of ref_F, for an exact step; r: the log's row; step: the episode's control
    steps so far; now: the state's theta, omega, v, ... (observe_one's `now`); columns: act_columns'.
    The rest stays the same objects for an env's life (fewer arrays: each costs the call to unbox)."""
    theta = now[0]
    if heading:
        e = wrap(a0)
        drive_error[0] = e
        nav_v_des[0] = minimum(maximum(a1, 0.0), 1.0) * V_MAX
        nav_F[0, 0] = math.cos(theta + e)
        nav_F[0, 1] = math.sin(theta + e)
    else:
        limit = gains[7]
        drive_torque[0, 0] = minimum(maximum(a0, -1.0), 1.0) * limit
        drive_torque[0, 1] = minimum(maximum(a1, -1.0), 1.0) * limit
        nav_F[0, 0] = 0.0
        nav_F[0, 1] = 0.0
        nav_v_des[0] = 0.0
    nav_case[0] = 0
    nav_obstacle[0] = -1
    if exact:
        nav_F[0, 0] = ref_F[0, 0]
        nav_F[0, 1] = ref_F[0, 1]
        nav_v_des[0] = ref_v_des[0]
        nav_case[0] = ref_case[0]
        nav_obstacle[0] = ref_obstacle[0]
    drive_exact[0] = exact
    # CommandDrive.command: the reference's heading through the controller, the action's error, or
    # its torques
    th = now[0:1]
    w = now[1:2]
    sp = now[2:3]
    ids = np.zeros(1, dtype=np.int64)
    if exact:
        left, right = sim_kernels.control_law(angle, th, nav_F, True, nav_v_des, w, sp, dt, integral, ids,
                                              gains)
        tau_left[0] = left[0]
        tau_right[0] = right[0]
    elif heading:
        left, right = sim_kernels.control_law(drive_error, drive_error, nav_F[:0], False, nav_v_des, w, sp,
                                              dt, integral, ids, gains)
        tau_left[0] = left[0]
        tau_right[0] = right[0]
    else:
        tau_left[0] = drive_torque[0, 0]
        tau_right[0] = drive_torque[0, 1]
    K = cmd_pos.shape[1]
    ctrl[columns[0]] = tau_left[0]
    ctrl[columns[1]] = tau_right[0]
    log_F[r, 0, 0] = nav_F[0, 0]
    log_F[r, 0, 1] = nav_F[0, 1]
    log_case[r, 0] = nav_case[0]
    log_obstacle[r, 0] = nav_obstacle[0]
    if scripted:
        k = np.empty(1, dtype=np.int64)
        k[0] = step
        opponent_kernels.scripted_command(table_pos, table_vel, slot_table, ids[:0], True, k, cmd_pos,
                                          cmd_vel)
    # WorldView.set_opponent_targets: the setpoints (act), then both servos' velocity (ctrl)
    for i in range(2 * K):
        act[columns[2 + i]] = cmd_pos[0, i // 2, i % 2]
    for i in range(2 * K):
        ctrl[columns[2 + 2 * K + i]] = cmd_vel[0, i // 2, i % 2]
    for i in range(2 * K):
        ctrl[columns[2 + 4 * K + i]] = cmd_vel[0, i // 2, i % 2]


def act_columns(wheel_ctrl, opp_setpoint, opp_pos_ctrl, opp_vel_ctrl) -> np.ndarray:
    """act_one's columns, one int64 array: the wheels' ctrl (2), then the opponents' setpoints in act,
    their position servos' and their velocity servos' ctrl, (K, 2) each, flat."""
    return np.concatenate([np.ravel(a) for a in (wheel_ctrl, opp_setpoint, opp_pos_ctrl, opp_vel_ctrl)]
                          ).astype(np.int64)


def observe_columns(fq, fv, oq, ov, wheel_qpos, order) -> np.ndarray:
    """observe_one's columns, one int64 array: the free joint's 7 qpos and 6 qvel, the opponents'
    (K, 2) qpos and qvel, the wheels' 2 qpos, the outcomes' order (as trial.kernels.judge_builtin
    takes it)."""
    return np.concatenate([np.ravel(a) for a in (fq, fv, oq, ov, wheel_qpos, order)]).astype(np.int64)


@jit
def observe_one(theta_all, r, prev_row, distance, qpos, qvel, columns, pose_log, opp_pos_log, opp_vel_log,
                omega_log, wheel_sign, wheel_angle, tau_left, tau_right, dt, power_log, target, step,
                touched_opponent, touched_wall, warnings, max_steps, goal_tolerance, bounds, obs, progress,
                time_cost, now):
    """A single env's observation of slot 0 after its physics: task.ProtocolTask.observe's log rows
    and state (trial.kernels.observe), TorqueDrive.log_power's row, the outcome code
    (trial.kernels.judge_builtin: 0 running), the observation into obs (1, n) and the reward before
    any terminal bonus (reward.Reward.step), the distance kept for the next, and the episode's step
    count (ctx.step) advanced by the step taken. theta_all (1,): np.arctan2
    of sim.kernels.quat_yaw_args; r, prev_row: the log's rows of this step and the last; columns:
    observe_columns'; bounds (2, n): the observation's low and high. now (6,): the state's theta,
    omega, forward speed v and velocity Vr, and the reward. Returns the outcome code."""
    step[0] += 1  # the control step just taken
    K = opp_pos_log.shape[2]
    fq = columns[0:7]
    fv = columns[7:13]
    oq = columns[13:13 + 2 * K].reshape(K, 2)
    ov = columns[13 + 2 * K:13 + 4 * K].reshape(K, 2)
    wheels = columns[13 + 4 * K:15 + 4 * K]
    order = columns[15 + 4 * K:]
    no_rows = np.zeros(0, dtype=np.int64)
    H, theta, omega, v, Vr, T, O, Vo, k, t_opp, t_wall = trial_kernels.observe(
        qpos, qvel, fq, fv, oq, ov, theta_all, r, pose_log, opp_pos_log, opp_vel_log, omega_log, no_rows,
        True, target, step, touched_opponent, touched_wall)
    angle = np.empty((1, 2))
    angle[0, 0] = qpos[0, wheels[0]] * wheel_sign[0]
    angle[0, 1] = qpos[0, wheels[1]] * wheel_sign[1]
    trial_kernels.wheel_power(angle, wheel_angle, tau_left, tau_right, dt, power_log, prev_row)
    codes, _ = trial_kernels.judge_builtin(H, T, theta, omega, v, O, Vo, k, max_steps, t_opp, t_wall,
                                           warnings, goal_tolerance, order)
    observation(H, theta, omega, v, Vr, T, O, Vo, bounds[0], bounds[1], obs)
    now[0] = theta[0]
    now[1] = omega[0]
    now[2] = v[0]
    now[3] = Vr[0, 0]
    now[4] = Vr[0, 1]
    d = math.hypot(T[0, 0] - H[0, 0], T[0, 1] - H[0, 1])
    now[5] = progress * (distance[0] - d) - time_cost
    distance[0] = d
    return codes[0]


@jit
def substeps_seen(record, n, opp_cols, wall_col, number, before, touched_opponent, touched_wall, qpos, fq,
                  yaw):
    """After a single env's substeps: whether a warning counter rose above `before` (the call's
    start), the contacts of the n substeps recorded (sim.kernels.touches, into the touched flags), and
    the yaw's atan2 arguments of the state now into yaw[0], yaw[1] (sim.kernels.quat_yaw_args)."""
    risen = False
    for c in range(number.shape[0]):
        if number[c] > before[c]:
            risen = True
    sim_kernels.touches(record[:, :n], opp_cols, wall_col, touched_opponent, touched_wall)
    sim_kernels.quat_yaw_args_into(qpos, fq, yaw[0], yaw[1])
    return risen


@warms
def _warm_up():
    m, k = 2, 3
    H = np.zeros((m, 2))
    O = np.ones((m, k, 2))
    low, high = -np.ones(4 + PER_OPPONENT * k, np.float32), np.ones(4 + PER_OPPONENT * k, np.float32)
    observation(H, H[:, 0], H[:, 0], H[:, 0], H, H, O, O, low, high, np.zeros((m, low.size), np.float32))
