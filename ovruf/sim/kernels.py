"""numba kernels beside their numpy twins in ovruf.sim: the controller's law (control.Controller),
the yaw's atan2 arguments (world._quat_yaw) and the contact sensors' reductions
(world.WorldView.step_watching_contacts, a team's _team_touches), each giving the numpy code's
bits (tests/test_compiled.py).
The kernels never call atan2: numpy's is not libm's on every machine, so the callers compute it
with numpy around them.
"""

from __future__ import annotations

import numpy as np

from ovruf.util.jit import jit, maximum, minimum, sign, warms, wrap


@jit
def control_law(angle, theta, F, from_heading, v_des, omega, v, dt, integral, ids, gains):
    """ovruf.sim.control.Controller.torques (from_heading: angle = np.arctan2(F_y, F_x), the heading
    error wrap(angle - theta) computed here, a zero F holding the heading and stopping) or
    torques_from_error (angle is the error e; F and theta unused). integral (n,) is read and
    written at ids (m,), or at every row when ids is empty (an id out of range is an IndexError).
    gains: K_theta, K_omega, K_v, K_i, wheel_radius, track_width, wheel_damping, torque_limit,
    integral_limit. Returns (left, right) (m,)."""
    m = angle.shape[0]
    K_theta = gains[0]
    K_omega = gains[1]
    K_v = gains[2]
    K_i = gains[3]
    rho = gains[4]
    b = gains[5]
    c_w = gains[6]
    tau_max = gains[7]
    lim = gains[8]
    two_rho = 2.0 * rho
    left = np.empty(m)
    right = np.empty(m)
    n = integral.shape[0]
    all_rows = ids.shape[0] == 0
    for i in range(m):
        slot = i if all_rows else ids[i]
        if slot < 0:  # numpy's negative indices
            slot += n
        if slot < 0 or slot >= n:
            raise IndexError("ids: a trial index out of range")
        if from_heading:
            if F[i, 0] != 0.0 or F[i, 1] != 0.0:
                e = wrap(angle[i] - theta[i])
                vd = v_des[i]
            else:
                e = 0.0
                vd = 0.0
        else:
            e = angle[i]
            vd = v_des[i]
        w = omega[i]
        tau_d = K_theta * e - K_omega * w + c_w * w * b / two_rho
        tau_d = minimum(maximum(tau_d, -tau_max), tau_max)
        room = tau_max - abs(tau_d)
        integ = integral[slot]
        error = vd - v[i]
        proposed = minimum(maximum(integ + error * dt, -lim), lim)
        tau_s_raw = K_v * error + K_i * proposed + c_w * vd / rho
        tau_s = minimum(maximum(tau_s_raw, -room), room)
        winding = (tau_s_raw != tau_s) and (sign(error) == sign(tau_s_raw))
        integral[slot] = minimum(maximum(integ, -lim), lim) if winding else proposed
        left[i] = tau_s - tau_d
        right[i] = tau_s + tau_d
    return left, right


@jit
def quat_yaw_args(qpos, fq):
    """The atan2 arguments of world._quat_yaw for every slot: 2 (w z + x y), 1 - 2 (y^2 + z^2), from
    the free joint's quaternion qpos[:, fq[3:7]]."""
    n = qpos.shape[0]
    a = np.empty(n)
    b = np.empty(n)
    quat_yaw_args_into(qpos, fq, a, b)
    return a, b


@jit
def quat_yaw_args_into(qpos, fq, a, b):
    """quat_yaw_args into a and b (n,): for a caller that keeps them."""
    for s in range(qpos.shape[0]):
        w = qpos[s, fq[3]]
        x = qpos[s, fq[4]]
        y = qpos[s, fq[5]]
        z = qpos[s, fq[6]]
        a[s] = 2 * (w * z + x * y)
        b[s] = 1 - 2 * (y * y + z * z)


@jit
def touches(sd, opp_cols, wall_col, opponent, wall):
    """world.WorldView.step_watching_contacts' reduction of the rollout's sensordata (m, nstep, ns):
    opponent[i] whether any contact_opp column of any substep of row i is > 0, wall[i] the same for
    the walls' column (the numpy `(sd[...] > 0).any(...)`, NaN counting as no touch)."""
    m, nstep = sd.shape[0], sd.shape[1]
    for i in range(m):
        o = False
        w = False
        for t in range(nstep):
            for c in opp_cols:
                if sd[i, t, c] > 0:
                    o = True
            if sd[i, t, wall_col] > 0:
                w = True
        opponent[i] = o
        wall[i] = w


@jit
def team_touches(sd, opp_cols, wall_cols, pairs, opponent, wall, team):
    """world.WorldView._team_touches' reduction of the rollout's sensordata (m, nstep, ns) for a team:
    (m, N) each, robot j touched an opponent (a column of opp_cols[j]), a wall (wall_cols[j]), a
    teammate (a pair (j, l, column) of pairs, both robots touching) at any substep; NaN is no touch."""
    m, nstep = sd.shape[0], sd.shape[1]
    N, K = opp_cols.shape[0], opp_cols.shape[1]
    for i in range(m):
        for j in range(N):
            o = False
            w = False
            for t in range(nstep):
                for c in range(K):
                    if sd[i, t, opp_cols[j, c]] > 0:
                        o = True
                if sd[i, t, wall_cols[j]] > 0:
                    w = True
            opponent[i, j] = o
            wall[i, j] = w
            team[i, j] = False
        for p in range(pairs.shape[0]):
            hit = False
            for t in range(nstep):
                if sd[i, t, pairs[p, 2]] > 0:
                    hit = True
            if hit:
                team[i, pairs[p, 0]] = True
                team[i, pairs[p, 1]] = True


@warms
def _warm_up():
    theta = np.zeros(2)
    ids = np.zeros(0, dtype=np.int64)
    control_law(theta, theta, np.zeros((2, 2)), True, theta, theta, theta, 0.01, np.zeros(2), ids, np.ones(9))
    flags = np.zeros(2, dtype=np.bool_)
    touches(np.zeros((2, 1, 3)), np.array([0, 1], dtype=np.int64), 2, flags, flags.copy())
    pair = np.zeros((2, 2), dtype=np.bool_)
    team_touches(np.zeros((2, 1, 3)), np.array([[0], [1]], dtype=np.int64), np.array([2, 2], dtype=np.int64),
                 np.array([[0, 1, 2]], dtype=np.int64), pair, pair.copy(), pair.copy())
