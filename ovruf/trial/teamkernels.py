"""numba kernels beside their numpy twins in ovruf.trial.team: a team's observation (TeamTask._read:
every slot's log row and the active robots' rows, obstacles included; team._take, the running
robots' rows), its wheels' power row (TeamTask._log_power), the held robots' servo
(TeamTask._hold) and the outcome rules of a team
(the built-in ones and collision_team, with task._judge's choice), each giving the numpy code's
bits (tests/test_compiled.py).

The kernels never call atan2 (numpy's is not libm's on every machine): the caller computes the yaw
from team_yaw_args with numpy between two calls.
"""

from __future__ import annotations

import math

import numpy as np

from ovruf.util.jit import jit, maximum, minimum, pairwise_sum, warms


@jit
def team_yaw_args(qpos, tq):
    """world._quat_yaw's atan2 arguments, 2 (w z + x y) and 1 - 2 (y^2 + z^2), of every robot of every
    slot, (nsim, N) each, from the free joints' quaternions qpos[:, tq[j, 3:7]]."""
    n, N = qpos.shape[0], tq.shape[0]
    a = np.empty((n, N))
    b = np.empty((n, N))
    for s in range(n):
        for j in range(N):
            w = qpos[s, tq[j, 3]]
            x = qpos[s, tq[j, 4]]
            y = qpos[s, tq[j, 5]]
            z = qpos[s, tq[j, 6]]
            a[s, j] = 2 * (w * z + x * y)
            b[s, j] = 1 - 2 * (y * y + z * z)
    return a, b


@jit
def team_observe(qpos, qvel, tq, tv, oq, ov, theta_all, r, pose_log, opp_pos_log, opp_vel_log, omega_log,
                 active, all_rows, others, target, step, touched_opponent, touched_wall, touched_team,
                 warnings):
    """TeamTask._read after the yaw theta_all (nsim, N): every slot's row r of the logs (robot_pose,
    opp_pos, opp_vel, omega: the world's team getters, _rotated_z's operations), and the active slots'
    (every slot's when all_rows) arrays: H, theta, omega, v (world.forward_speed's operations), Vr, T,
    O, Vo, Ob and Vb (each robot's obstacles: the opponents, then the robots others[j]), k,
    touched_opponent, touched_wall, touched_team, warnings, with the robots along axis 1."""
    n, N, K = qpos.shape[0], tq.shape[0], oq.shape[0]
    M = others.shape[1]
    m = n if all_rows else active.shape[0]
    nw = warnings.shape[1]
    H = np.empty((m, N, 2))
    theta = np.empty((m, N))
    omega = np.empty((m, N))
    v = np.empty((m, N))
    Vr = np.empty((m, N, 2))
    T = np.empty((m, N, 2))
    O = np.empty((m, K, 2))
    Vo = np.empty((m, K, 2))
    Ob = np.empty((m, N, K + M, 2))
    Vb = np.empty((m, N, K + M, 2))
    k = np.empty((m, N), dtype=step.dtype)
    t_opp = np.empty((m, N), dtype=np.bool_)
    t_wall = np.empty((m, N), dtype=np.bool_)
    t_team = np.empty((m, N), dtype=np.bool_)
    warned = np.empty((m, N, nw), dtype=warnings.dtype)
    for s in range(n):
        for j in range(N):
            w = qpos[s, tq[j, 3]]
            ux = qpos[s, tq[j, 4]]
            uy = qpos[s, tq[j, 5]]
            uz = qpos[s, tq[j, 6]]
            vx = qvel[s, tv[j, 3]]
            vy = qvel[s, tv[j, 4]]
            vz = qvel[s, tv[j, 5]]
            tx = 2 * (uy * vz - uz * vy)
            ty = 2 * (uz * vx - ux * vz)
            tz = 2 * (ux * vy - uy * vx)
            omega_log[r, s, j] = vz + w * tz + (ux * ty - uy * tx)
            pose_log[r, s, j, 0] = qpos[s, tq[j, 0]]
            pose_log[r, s, j, 1] = qpos[s, tq[j, 1]]
            pose_log[r, s, j, 2] = theta_all[s, j]
        for i in range(K):
            opp_pos_log[r, s, i, 0] = qpos[s, oq[i, 0]]
            opp_pos_log[r, s, i, 1] = qpos[s, oq[i, 1]]
            opp_vel_log[r, s, i, 0] = qvel[s, ov[i, 0]]
            opp_vel_log[r, s, i, 1] = qvel[s, ov[i, 1]]
    for a in range(m):
        s = a if all_rows else active[a]
        for i in range(K):
            O[a, i, 0] = opp_pos_log[r, s, i, 0]
            O[a, i, 1] = opp_pos_log[r, s, i, 1]
            Vo[a, i, 0] = opp_vel_log[r, s, i, 0]
            Vo[a, i, 1] = opp_vel_log[r, s, i, 1]
        for j in range(N):
            H[a, j, 0] = pose_log[r, s, j, 0]
            H[a, j, 1] = pose_log[r, s, j, 1]
            th = theta_all[s, j]
            theta[a, j] = th
            omega[a, j] = omega_log[r, s, j]
            Vx = qvel[s, tv[j, 0]]
            Vy = qvel[s, tv[j, 1]]
            Vr[a, j, 0] = Vx
            Vr[a, j, 1] = Vy
            v[a, j] = Vx * math.cos(th) + Vy * math.sin(th)
            T[a, j, 0] = target[s, j, 0]
            T[a, j, 1] = target[s, j, 1]
            k[a, j] = step[s]
            t_opp[a, j] = touched_opponent[s, j]
            t_wall[a, j] = touched_wall[s, j]
            t_team[a, j] = touched_team[s, j]
            for c in range(nw):
                warned[a, j, c] = warnings[s, c]
        for j in range(N):
            for i in range(K):
                Ob[a, j, i, 0] = O[a, i, 0]
                Ob[a, j, i, 1] = O[a, i, 1]
                Vb[a, j, i, 0] = Vo[a, i, 0]
                Vb[a, j, i, 1] = Vo[a, i, 1]
            for c in range(M):
                o = others[j, c]
                Ob[a, j, K + c, 0] = H[a, o, 0]
                Ob[a, j, K + c, 1] = H[a, o, 1]
                Vb[a, j, K + c, 0] = Vr[a, o, 0]
                Vb[a, j, K + c, 1] = Vr[a, o, 1]
    return H, theta, omega, v, Vr, T, O, Vo, Ob, Vb, k, t_opp, t_wall, t_team, warned


@jit
def team_power(qpos, wq, sign, wheel_angle, tau, dt, power_log, row):
    """TeamTask._log_power: every robot's mean wheel power over the hold that ended, into
    power_log[row] (nsim, N); the wheel angles (qpos[:, wq] * sign) kept in wheel_angle for the next."""
    n, N = qpos.shape[0], wq.shape[0]
    for s in range(n):
        for j in range(N):
            a0 = qpos[s, wq[j, 0]] * sign[0]
            a1 = qpos[s, wq[j, 1]] * sign[1]
            # two products >= 0 (or NaN): numpy's sum over the pair is their plain sum
            power_log[row, s, j] = (abs(tau[s, j, 0]) * abs(a0 - wheel_angle[s, j, 0])
                                    + abs(tau[s, j, 1]) * abs(a1 - wheel_angle[s, j, 1])) / dt
            wheel_angle[s, j, 0] = a0
            wheel_angle[s, j, 1] = a1


@jit
def hold_command(hold, active, all_rows, N, held, H, gain, top, F, v_des):
    """TeamTask._hold into F and v_des at the rows held (positions into the robots' rows, robot j of
    active slot a at a N + j): the heading the robot ended with as F, and v_des its along-heading
    offset from where it ended (hold (nsim, N, 3): x, y, heading) times gain, clipped to +-top."""
    for p in held:
        a = p // N
        s = a if all_rows else active[a]
        j = p - a * N
        ux = math.cos(hold[s, j, 2])
        uy = math.sin(hold[s, j, 2])
        # numpy's sum over the pair: 0.0 + the first + the second (+0.0 for two zeros of any sign)
        along = 0.0 + (hold[s, j, 0] - H[p, 0]) * ux
        along = along + (hold[s, j, 1] - H[p, 1]) * uy
        F[p, 0] = ux
        F[p, 1] = uy
        v_des[p] = minimum(maximum(gain * along, -top), top)


@jit
def take_rows(go, H, theta, omega, v, Vr, T, O, Vo, k, ids, touched_opponent, touched_wall, touched_team,
              warnings):
    """team._take's gather: rows go (positions) of each of a robots' rows arrays, in that order."""
    m, K, nw = go.shape[0], O.shape[1], warnings.shape[1]
    H2 = np.empty((m, 2))
    theta2 = np.empty(m)
    omega2 = np.empty(m)
    v2 = np.empty(m)
    Vr2 = np.empty((m, 2))
    T2 = np.empty((m, 2))
    O2 = np.empty((m, K, 2))
    Vo2 = np.empty((m, K, 2))
    k2 = np.empty(m, dtype=k.dtype)
    ids2 = np.empty(m, dtype=ids.dtype)
    t_opp = np.empty(m, dtype=np.bool_)
    t_wall = np.empty(m, dtype=np.bool_)
    t_team = np.empty(m, dtype=np.bool_)
    warned = np.empty((m, nw), dtype=warnings.dtype)
    for a in range(m):
        p = go[a]
        for c in range(2):
            H2[a, c] = H[p, c]
            Vr2[a, c] = Vr[p, c]
            T2[a, c] = T[p, c]
        theta2[a] = theta[p]
        omega2[a] = omega[p]
        v2[a] = v[p]
        for i in range(K):
            O2[a, i, 0] = O[p, i, 0]
            O2[a, i, 1] = O[p, i, 1]
            Vo2[a, i, 0] = Vo[p, i, 0]
            Vo2[a, i, 1] = Vo[p, i, 1]
        k2[a] = k[p]
        ids2[a] = ids[p]
        t_opp[a] = touched_opponent[p]
        t_wall[a] = touched_wall[p]
        t_team[a] = touched_team[p]
        for c in range(nw):
            warned[a, c] = warnings[p, c]
    return H2, theta2, omega2, v2, Vr2, T2, O2, Vo2, k2, ids2, t_opp, t_wall, t_team, warned


@jit
def judge_team(H, T, theta, omega, v, O, Vo, k, max_steps, touched_opponent, touched_wall, warnings,
               touched_team, goal_tolerance, order):
    """The built-in outcomes' rules (ovruf.trial.outcomes, in their registration order) and then
    collision_team's, with task._judge's choice: codes (m,) (index + 1 of the highest priority rule
    that holds, 0 running) and whether any robot ends. O, Vo (m, 2 K') flattened per row, summed as
    numpy sums a row (its pairwise sum: the same overflow to inf). order: the outcomes' indices by
    ascending priority (a stable sort), the later winning."""
    m = H.shape[0]
    n2 = O.shape[1]
    nw = warnings.shape[1]
    codes = np.zeros(m, dtype=np.int64)
    any_done = False
    holds = np.empty(6, dtype=np.bool_)
    for i in range(m):
        holds[0] = math.hypot(H[i, 0] - T[i, 0], H[i, 1] - T[i, 1]) <= goal_tolerance
        holds[1] = touched_opponent[i]
        holds[2] = touched_wall[i]
        holds[3] = k[i] >= max_steps
        total = (H[i, 0] + H[i, 1] + theta[i] + omega[i] + v[i] + pairwise_sum(O[i], n2)
                 + pairwise_sum(Vo[i], n2))
        warned = False
        for c in range(nw):
            if warnings[i, c] != 0:
                warned = True
        holds[4] = not math.isfinite(total) or warned
        holds[5] = touched_team[i]
        code = 0
        for idx in order:
            if holds[idx]:
                code = idx + 1
        codes[i] = code
        if code:
            any_done = True
    return codes, any_done


@warms
def _warm_up():
    n, N, K = 2, 2, 1
    qpos = np.zeros((n, 32))[:, :16]  # the batch's bound arrays and warnings are strided views
    tq = np.arange(14, dtype=np.int64).reshape(N, 7)
    tv = np.arange(12, dtype=np.int64).reshape(N, 6)
    oq = np.array([[14, 15]], dtype=np.int64)
    theta = np.zeros((n, N))
    team_yaw_args(qpos, tq)
    flags = np.zeros((n, N), dtype=np.bool_)
    warnings = np.zeros((n, 8, 2), dtype=np.int32)[..., 1]
    rows = np.zeros(0, dtype=np.int64)
    others = np.array([[1], [0]], dtype=np.int64)
    team_observe(qpos, qpos, tq, tv, oq, oq, theta, 0, np.zeros((1, n, N, 3)), np.zeros((1, n, K, 2)),
                 np.zeros((1, n, K, 2)), np.zeros((1, n, N)), rows, True, others, np.zeros((n, N, 2)),
                 np.zeros(n, dtype=np.int64), flags, flags, flags, warnings)
    pair = np.zeros((n, N, 2))
    team_power(qpos, tq[:, :2], np.ones(2), pair, pair.copy(), 0.01, np.zeros((1, n, N)), 0)
    H = np.zeros((n * N, 2))
    hold_command(np.zeros((n, N, 3)), rows, True, N, np.array([1], dtype=np.int64), H, 5.0, 0.2, H.copy(),
                 np.zeros(n * N))
    m = n * N
    row = flags.reshape(-1)
    O = np.zeros((m, 2))
    go = np.array([1], dtype=np.int64)
    w = np.zeros((m, 8), dtype=np.int32)
    take_rows(go, H, H[:, 0], H[:, 0], H[:, 0], H, H, np.zeros((m, 1, 2)), np.zeros((m, 1, 2)),
              np.zeros(m, dtype=np.int64), np.zeros(m, dtype=np.int64), row, row, row, w)
    judge_team(H, H, H[:, 0], H[:, 0], H[:, 0], O, O, np.zeros(m, dtype=np.int64), 10, row, row,
               np.zeros((m, 8), dtype=np.int32), row, 0.1, np.arange(6, dtype=np.int64))
