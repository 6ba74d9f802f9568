"""numba kernels beside their numpy twins in ovruf.trial: the task's observation
(task.ProtocolTask.observe, through the world's getters), the drive's power row
(drive.TorqueDrive.log_power), the built-in outcomes' rules with the task's choice (outcomes,
task._judge) and a trial's metrics' reductions (metrics.trial_metrics), each giving the numpy code's
bits (tests/test_compiled.py).
"""

from __future__ import annotations

import math

import numpy as np

from ovruf.util.jit import jit, pairwise_sum


@jit
def observe(qpos, qvel, fq, fv, oq, ov, theta_all, r, pose_log, opp_pos_log, opp_vel_log, omega_log, active,
            all_rows, target, step, touched_opponent, touched_wall):
    """ProtocolTask.observe after the yaw: every slot's row r of the logs (robot_pose, opp_pos, opp_vel,
    omega: world's getters, _rotated_z's operations), and the active rows' state (all slots when
    all_rows): H, theta, omega, v (world.forward_speed), Vr, T, O, Vo, k, touched_opponent,
    touched_wall."""
    n = qpos.shape[0]
    K = oq.shape[0]
    m = n if all_rows else active.shape[0]
    H = np.empty((m, 2))
    theta = np.empty(m)
    omega = np.empty(m)
    v = np.empty(m)
    Vr = np.empty((m, 2))
    T = np.empty((m, 2))
    O = np.empty((m, K, 2))
    Vo = np.empty((m, K, 2))
    k = np.empty(m, dtype=step.dtype)
    t_opp = np.empty(m, dtype=np.bool_)
    t_wall = np.empty(m, dtype=np.bool_)
    for s in range(n):
        w = qpos[s, fq[3]]
        ux = qpos[s, fq[4]]
        uy = qpos[s, fq[5]]
        uz = qpos[s, fq[6]]
        vx = qvel[s, fv[3]]
        vy = qvel[s, fv[4]]
        vz = qvel[s, fv[5]]
        tx = 2 * (uy * vz - uz * vy)
        ty = 2 * (uz * vx - ux * vz)
        tz = 2 * (ux * vy - uy * vx)
        omega_log[r, s] = vz + w * tz + (ux * ty - uy * tx)
        pose_log[r, s, 0] = qpos[s, fq[0]]
        pose_log[r, s, 1] = qpos[s, fq[1]]
        pose_log[r, s, 2] = theta_all[s]
        for j in range(K):
            opp_pos_log[r, s, j, 0] = qpos[s, oq[j, 0]]
            opp_pos_log[r, s, j, 1] = qpos[s, oq[j, 1]]
            opp_vel_log[r, s, j, 0] = qvel[s, ov[j, 0]]
            opp_vel_log[r, s, j, 1] = qvel[s, ov[j, 1]]
    for i in range(m):
        s = i if all_rows else active[i]
        H[i, 0] = pose_log[r, s, 0]
        H[i, 1] = pose_log[r, s, 1]
        th = theta_all[s]
        theta[i] = th
        omega[i] = omega_log[r, s]
        Vx = qvel[s, fv[0]]
        Vy = qvel[s, fv[1]]
        Vr[i, 0] = Vx
        Vr[i, 1] = Vy
        v[i] = Vx * math.cos(th) + Vy * math.sin(th)
        T[i, 0] = target[s, 0]
        T[i, 1] = target[s, 1]
        for j in range(K):
            O[i, j, 0] = opp_pos_log[r, s, j, 0]
            O[i, j, 1] = opp_pos_log[r, s, j, 1]
            Vo[i, j, 0] = opp_vel_log[r, s, j, 0]
            Vo[i, j, 1] = opp_vel_log[r, s, j, 1]
        k[i] = step[s]
        t_opp[i] = touched_opponent[s]
        t_wall[i] = touched_wall[s]
    return H, theta, omega, v, Vr, T, O, Vo, k, t_opp, t_wall


@jit
def wheel_power(angle, wheel_angle, tau_left, tau_right, dt, power_log, row):
    """TorqueDrive.log_power: the mean power of the hold that ended, into power_log[row]; the wheel
    angles kept for the next."""
    for s in range(angle.shape[0]):
        t0 = abs(angle[s, 0] - wheel_angle[s, 0])
        t1 = abs(angle[s, 1] - wheel_angle[s, 1])
        power_log[row, s] = (abs(tau_left[s]) * t0 + abs(tau_right[s]) * t1) / dt
        wheel_angle[s, 0] = angle[s, 0]
        wheel_angle[s, 1] = angle[s, 1]


@jit
def judge_builtin(H, T, theta, omega, v, O, Vo, k, max_steps, touched_opponent, touched_wall, warnings,
                  goal_tolerance, order):
    """The built-in outcomes' rules (ovruf.trial.outcomes: success, collision, wall, timeout, diverged, in
    that registration order) and task._judge's choice: codes (m,) (index + 1 of the highest
    priority rule that holds, 0 running) and whether any trial ends. order: the outcomes' indices by
    ascending priority (a stable sort), the later winning."""
    m = H.shape[0]
    K = O.shape[1]
    codes = np.zeros(m, dtype=np.int64)
    nw = warnings.shape[1]
    any_done = False
    holds = np.empty(5, dtype=np.bool_)
    for i in range(m):
        holds[0] = math.hypot(H[i, 0] - T[i, 0], H[i, 1] - T[i, 1]) <= goal_tolerance
        holds[1] = touched_opponent[i]
        holds[2] = touched_wall[i]
        holds[3] = k[i] >= max_steps
        so = 0.0
        sv = 0.0
        for j in range(K):
            so += O[i, j, 0]
            so += O[i, j, 1]
        for j in range(K):
            sv += Vo[i, j, 0]
            sv += Vo[i, j, 1]
        total = H[i, 0] + H[i, 1] + theta[i] + omega[i] + v[i] + so + sv
        warned = False
        for c in range(nw):
            if warnings[i, c] != 0:
                warned = True
        holds[4] = not math.isfinite(total) or warned
        code = 0
        for idx in order:
            if holds[idx]:
                code = idx + 1
        codes[i] = code
        if code:
            any_done = True
    return codes, any_done


@jit
def trial_sums(pose, opp, omega, power, r):
    """metrics.trial_metrics' reductions, numpy's to the bit: path_length (np.sum of the steps'
    norms), the smallest nearest-opponent distance (NaN propagated as np.min does), the steps within
    r of it, np.sum of |omega| and of power. pose (N, 3), opp (N, K, 2) with K >= 1."""
    n = pose.shape[0]
    steps = np.empty(max(n - 1, 0))
    for i in range(n - 1):
        dx = pose[i + 1, 0] - pose[i, 0]
        dy = pose[i + 1, 1] - pose[i, 1]
        steps[i] = math.sqrt(dx * dx + dy * dy)
    path_length = pairwise_sum(steps, n - 1)
    K = opp.shape[1]
    smallest = math.inf
    danger = 0
    for i in range(n):
        hx = pose[i, 0]
        hy = pose[i, 1]
        near = math.inf
        for j in range(K):
            dx = opp[i, j, 0] - hx
            dy = opp[i, j, 1] - hy
            d = math.sqrt(dx * dx + dy * dy)
            if d < near or d != d:
                near = d
            if near != near:
                break
        if near <= r:
            danger += 1
        if near < smallest or near != near:
            smallest = near
        if smallest != smallest:
            smallest = math.nan
    absw = np.empty(n)
    for i in range(n):
        absw[i] = abs(omega[i])
    return path_length, smallest, danger, pairwise_sum(absw, n), pairwise_sum(power, n)
