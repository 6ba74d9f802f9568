"""The compiled hot path: numba kernels for the per-step math of navigation, control and the checks.

The numpy functions (ovruf.navigation, ovruf.sim.control, ovruf.trial.outcomes) stay the
reference; each kernel
here repeats their floating-point operations in the same order, so that it gives their bits
(tests/test_compiled.py holds it to them on random batches and on real trials, and the golden test
runs on it). Two of numpy's functions are not libm's on every machine: its arctan2 and exp are SIMD
implementations (AVX-512 here) whose last bit differs from libm's now and then. The kernels never
call atan2 or exp: the callers compute those with numpy between two kernels.

OVRUF_NUMBA=0 in the environment, or numba missing, turns the compiled path off (ENABLED False):
every caller then runs the numpy functions.

Compiled code is cached on disk (numba's cache=True). numba caches beside the source by default,
which a wheel's site-packages may not allow: NUMBA_CACHE_DIR is set to the user's cache
($XDG_CACHE_HOME/ovruf/numba, else ~/.cache/ovruf/numba) when it is unset, before numba loads.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np


def _cache_dir() -> str:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return str(Path(base) / "ovruf" / "numba")


# numba reads NUMBA_CACHE_DIR when it is first imported
os.environ.setdefault("NUMBA_CACHE_DIR", _cache_dir())

# OVRUF_NUMBA=0 does not even import numba (a tenth of a second of every command's start)
_OFF = os.environ.get("OVRUF_NUMBA", "1").strip().lower() in ("0", "false", "no", "off")
numba = None
if not _OFF:
    try:
        import numba
    except ImportError:  # the numpy path then serves every call
        numba = None

ENABLED = numba is not None


def _jit(fn):
    return numba.njit(cache=True, nogil=True)(fn) if numba is not None else fn


EPS = 1e-9  # ovruf.navigation.terms
TIE = 1e-9
DEGEN = 1e-6
TWO_PI = 2.0 * np.pi
PI = np.pi

# method kinds of the navigation kernel
RUF, FRUF, OVRUF = 1, 2, 3
# a ring method's parameter row: r, R, gamma_threshold, w1, w2, w3, w4, interference_min_speed
N_RING_PARAMS = 8

# OV-RUF's coefficient tables by case (ovruf.navigation.ovruf)
_SIGN_RV = np.array([0.0, 1.0, -1.0, 1.0, -1.0, 0.0])
_SIGN_OV = np.array([0.0, 1.0, -1.0, 0.0, 0.0, 0.0])


# numpy's elementwise semantics, NaN included: np.maximum / np.minimum propagate a NaN in either
# argument and, of two equal values (0.0 and -0.0), give the second; np.sign gives NaN for NaN

@_jit
def _max(a, b):
    if a > b or a != a:
        return a
    return b


@_jit
def _min(a, b):
    if a < b or a != a:
        return a
    return b


@_jit
def _sign(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    if x == 0.0:
        return 0.0
    return x


@_jit
def _wrap(a):
    """ovruf.util.angles.wrap: pi - mod(pi - a, 2 pi), with np.mod's float rule (npy_divmod)."""
    x = PI - a
    m = np.fmod(x, TWO_PI)
    if m != 0.0:  # a NaN too, which stays NaN
        if m < 0.0:
            m += TWO_PI
    else:
        m = 0.0
    return PI - m


@_jit
def _pairwise_block(a, lo, n):
    """numpy's pairwise sum of a[lo:lo + n] for n <= 128 (its block: 8 accumulators)."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0 = a[lo]
    r1 = a[lo + 1]
    r2 = a[lo + 2]
    r3 = a[lo + 3]
    r4 = a[lo + 4]
    r5 = a[lo + 5]
    r6 = a[lo + 6]
    r7 = a[lo + 7]
    i = 8
    end = n - (n % 8)
    while i < end:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@_jit
def _pairwise_sum(a, n):
    """np.sum of a contiguous a[:n]: numpy's pairwise sum, its halving (to a multiple of 8) above
    128 values done with an explicit stack, not by recursion (numba's cache loads recursive
    functions badly)."""
    if n <= 128:
        return _pairwise_block(a, 0, n)
    tasks = np.empty((3 * 64, 3), dtype=np.int64)  # (combine?, lo, n); depth <= log2(n / 128) + 1
    vals = np.empty(64)
    t = 1
    v = 0
    tasks[0, 0] = 0
    tasks[0, 1] = 0
    tasks[0, 2] = n
    while t > 0:
        t -= 1
        kind = tasks[t, 0]
        lo = tasks[t, 1]
        m = tasks[t, 2]
        if kind == 1:
            vals[v - 2] = vals[v - 2] + vals[v - 1]
            v -= 1
        elif m <= 128:
            vals[v] = _pairwise_block(a, lo, m)
            v += 1
        else:
            m2 = m // 2
            m2 -= m2 % 8
            tasks[t, 0] = 1  # the sum of the two halves, after both
            tasks[t + 1, 0] = 0  # the second half, evaluated after the first
            tasks[t + 1, 1] = lo + m2
            tasks[t + 1, 2] = m - m2
            tasks[t + 2, 0] = 0
            tasks[t + 2, 1] = lo
            tasks[t + 2, 2] = m2
            t += 3
    return 0.0 + vals[0]


# -- navigation ------------------------------------------------------------------------------------

@_jit
def _toward(Hx, Hy, Tx, Ty):
    """The unit vector A from H to T and |HT| (terms.ring_geometry: the zero vector at |HT| <= EPS)."""
    HTx = Tx - Hx
    HTy = Ty - Hy
    HTn = math.hypot(HTx, HTy)
    if HTn > EPS:
        return HTx / HTn, HTy / HTn, HTn
    return 0.0, 0.0, HTn


@_jit
def _unit_or(vx, vy, fx, fy):
    """(vx, vy) over its length, or (fx, fy) where that length is DEGEN or less (the ring fields'
    blend, as terms.finish_v gives it)."""
    n = math.hypot(vx, vy)
    if n > DEGEN:
        return vx / n, vy / n
    return fx, fy


@_jit
def ring_nearest(H, T, O):
    """The nearest obstacle of every row (ovruf.navigation.nearest: hypot distances, the first
    minimum, a NaN winning as np.argmin has it) and gamma's atan2 arguments (terms.gamma_xy):
    index (m,), gy, gx (m,). O has K >= 1 obstacles."""
    m = H.shape[0]
    K = O.shape[1]
    index = np.empty(m, dtype=np.int64)
    gy = np.empty(m)
    gx = np.empty(m)
    for i in range(m):
        Hx = H[i, 0]
        Hy = H[i, 1]
        best = 0
        bd = math.hypot(O[i, 0, 0] - Hx, O[i, 0, 1] - Hy)
        if bd == bd:
            for k in range(1, K):
                dk = math.hypot(O[i, k, 0] - Hx, O[i, k, 1] - Hy)
                if dk != dk:
                    best = k
                    break
                if dk < bd:
                    best = k
                    bd = dk
        index[i] = best
        Ax, Ay, HTn = _toward(Hx, Hy, T[i, 0], T[i, 1])
        HOx = O[i, best, 0] - Hx
        HOy = O[i, best, 1] - Hy
        gy[i] = Ax * HOy - Ay * HOx
        gx[i] = Ax * HOx + Ay * HOy
    return index, gy, gx


@_jit
def _fuzzy_gain(d, g, fa, fba, fdd, fdc, low_t, mid_t, high_t, w_universe, agg, wagg):
    """ovruf.navigation.fruf.fuzzy_gain for one (d, |gamma|): the six memberships, the nine rules,
    the aggregate over the discrete universe and its centroid with numpy's pairwise sums. Rows 0
    and 3 of the term table are left shoulders (edge 0), rows 2 and 5 right shoulders (edges inf,
    pi)."""
    M0 = 0.0
    M1 = 0.0
    M2 = 0.0
    M3 = 0.0
    M4 = 0.0
    M5 = 0.0
    for row in range(6):
        X = d if row < 3 else g
        if row == 0 or row == 3:
            left = 1.0 if X >= fa[row] else 0.0
        else:
            left = (X - fa[row]) / fba[row]
        if row == 2:
            right = 1.0 if X <= math.inf else 0.0
        elif row == 5:
            right = 1.0 if X <= PI else 0.0
        else:
            right = (fdd[row] - X) / fdc[row]
        mem = _max(0.0, _min(_min(left, 1.0), right))
        if row == 0:
            M0 = mem
        elif row == 1:
            M1 = mem
        elif row == 2:
            M2 = mem
        elif row == 3:
            M3 = mem
        elif row == 4:
            M4 = mem
        else:
            M5 = mem
    # the rule table of fruf (_RULE_D, _RULE_G): high, mid, low, three rules each, folded with max
    high = _max(_max(_min(M0, M3), _min(M0, M4)), _min(M1, M3))
    mid = _max(_max(_min(M0, M5), _min(M1, M4)), _min(M2, M3))
    low = _max(_max(_min(M1, M5), _min(M2, M4)), _min(M2, M5))
    n = w_universe.shape[0]
    for j in range(n):
        a = _max(_min(low, low_t[j]), _min(mid, mid_t[j]))
        a = _max(a, _min(high, high_t[j]))
        agg[j] = a
        wagg[j] = a * w_universe[j]
    den = _pairwise_sum(agg, n)
    num = _pairwise_sum(wagg, n)
    if den > 0.0:
        return num / den
    return 0.0


@_jit
def ring_finish(method, kinds, P, FZ, fuzzy_tables, H, T, O, Vo, theta, index, gamma, v_max):
    """RUF, FRUF and OV-RUF on each row's nearest obstacle (index, from ring_nearest; gamma =
    np.arctan2(gy, gx)), and the speed law: F (m, 2), v_des (m,), case (m,) int8, obstacle (m,)
    int64 (-1 where the case is 5), as answer_nearest and Navigator.step give them.

    method (m,): each row's method index into kinds (J,) (RUF, FRUF, OVRUF), P (J, 8) the ring
    parameters and FZ (J, 4, 6) FRUF's term table (a, b - a, d, d - c of fruf._term_table);
    fuzzy_tables (4, 101): the output terms low, mid, high and the universe."""
    m = H.shape[0]
    F = np.empty((m, 2))
    v_des = np.empty(m)
    case = np.empty(m, dtype=np.int8)
    obstacle = np.empty(m, dtype=np.int64)
    nw = fuzzy_tables.shape[1]
    agg = np.empty(nw)
    wagg = np.empty(nw)
    for i in range(m):
        j = method[i]
        kind = kinds[j]
        r = P[j, 0]
        R = P[j, 1]
        Hx = H[i, 0]
        Hy = H[i, 1]
        k = index[i]
        Ox = O[i, k, 0]
        Oy = O[i, k, 1]
        Vox = Vo[i, k, 0]
        Voy = Vo[i, k, 1]
        Ax, Ay, HTn = _toward(Hx, Hy, T[i, 0], T[i, 1])
        at_target = HTn <= EPS
        HOx = Ox - Hx
        HOy = Oy - Hy
        d = math.hypot(HOx, HOy)
        if d > EPS:
            nx = -HOx / d
            ny = -HOy / d
        else:
            nx = -Ax
            ny = -Ay
        tA = nx * Ay - ny * Ax
        if kind == OVRUF:
            tV = nx * Voy - ny * Vox
            fallback = -_sign(tV) if abs(tV) > TIE else -1.0
        else:
            fallback = -1.0
        s = _sign(tA) if abs(tA) > TIE else fallback
        RVx = -s * ny
        RVy = s * nx
        if kind == OVRUF:
            interfering = (RVx * Vox + RVy * Voy >= 0.0) and (math.hypot(Vox, Voy) >= P[j, 7])
            on_path = abs(gamma[i]) < P[j, 2]
            if d <= r:
                c = 4 if interfering else 3
            elif d <= R:
                c = 2 if (on_path and interfering) else 1
            else:
                c = 5
            if at_target:
                c = 5
            if c == 5:
                Fx = Ax
                Fy = Ay
            else:
                OTx = T[i, 0] - Ox
                OTy = T[i, 1] - Oy
                Vx = OTx - HOx
                Vy = OTy - HOy
                Vn = math.hypot(Vx, Vy)
                if Vn > EPS:
                    OVx = Vx / Vn
                    OVy = Vy / Vn
                else:
                    OVx = 0.0
                    OVy = 0.0
                mu = math.hypot(OTx, OTy) / _max(HTn, EPS)
                wA = P[j, 2 + c]
                sRV = _SIGN_RV[c]
                sOV = _SIGN_OV[c] * mu
                vx = wA * Ax + sRV * RVx + sOV * OVx
                vy = wA * Ay + sRV * RVy + sOV * OVy
                Fx, Fy = _unit_or(vx, vy, nx, ny)
        else:
            inside = d <= R and not at_target
            c = 1 if inside else 5
            if inside:
                if kind == RUF:
                    w = _min(_max((R - d) / (R - r), 0.0), 1.0)
                else:
                    w = _fuzzy_gain(d, abs(gamma[i]), FZ[j, 0], FZ[j, 1], FZ[j, 2], FZ[j, 3], fuzzy_tables[0],
                                    fuzzy_tables[1], fuzzy_tables[2], fuzzy_tables[3], agg, wagg)
                vx = (1.0 - w) * Ax + w * RVx
                vy = (1.0 - w) * Ay + w * RVy
                Fx, Fy = _unit_or(vx, vy, nx, ny)
            else:
                Fx = Ax
                Fy = Ay
        F[i, 0] = Fx
        F[i, 1] = Fy
        case[i] = c
        obstacle[i] = -1 if c == 5 else k
        # the speed law (ovruf.navigation.speed)
        th = theta[i]
        cos_e = Fx * math.cos(th) + Fy * math.sin(th)
        slow = _min(_max(HTn / 0.5, 0.3), 1.0)
        v_des[i] = v_max * slow * _max(cos_e, 0.0)
    return F, v_des, case, obstacle


# -- control ---------------------------------------------------------------------------------------

@_jit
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
                e = _wrap(angle[i] - theta[i])
                vd = v_des[i]
            else:
                e = 0.0
                vd = 0.0
        else:
            e = angle[i]
            vd = v_des[i]
        w = omega[i]
        tau_d = K_theta * e - K_omega * w + c_w * w * b / two_rho
        tau_d = _min(_max(tau_d, -tau_max), tau_max)
        room = tau_max - abs(tau_d)
        integ = integral[slot]
        error = vd - v[i]
        proposed = _min(_max(integ + error * dt, -lim), lim)
        tau_s_raw = K_v * error + K_i * proposed + c_w * vd / rho
        tau_s = _min(_max(tau_s_raw, -room), room)
        winding = (tau_s_raw != tau_s) and (_sign(error) == _sign(tau_s_raw))
        integral[slot] = _min(_max(integ, -lim), lim) if winding else proposed
        left[i] = tau_s - tau_d
        right[i] = tau_s + tau_d
    return left, right


# -- the task's observation and checks --------------------------------------------------------------

@_jit
def quat_yaw_args(qpos, fq):
    """The atan2 arguments of world._quat_yaw for every slot: 2 (w z + x y), 1 - 2 (y^2 + z^2), from
    the free joint's quaternion qpos[:, fq[3:7]]."""
    n = qpos.shape[0]
    a = np.empty(n)
    b = np.empty(n)
    for s in range(n):
        w = qpos[s, fq[3]]
        x = qpos[s, fq[4]]
        y = qpos[s, fq[5]]
        z = qpos[s, fq[6]]
        a[s] = 2 * (w * z + x * y)
        b[s] = 1 - 2 * (y * y + z * z)
    return a, b


@_jit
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


@_jit
def wheel_power(angle, wheel_angle, tau_left, tau_right, dt, power_log, row):
    """TorqueDrive.log_power: the mean power of the hold that ended, into power_log[row]; the wheel
    angles kept for the next."""
    for s in range(angle.shape[0]):
        t0 = abs(angle[s, 0] - wheel_angle[s, 0])
        t1 = abs(angle[s, 1] - wheel_angle[s, 1])
        power_log[row, s] = (abs(tau_left[s]) * t0 + abs(tau_right[s]) * t1) / dt
        wheel_angle[s, 0] = angle[s, 0]
        wheel_angle[s, 1] = angle[s, 1]


@_jit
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


@_jit
def scripted_command(table_pos, table_vel, slot_table, active, all_rows, k, pos, vel):
    """ScriptedOpponents.command into the task's (nsim, K, 2) setpoints: each active slot's table row
    at its step k (the active rows' steps, in the order of active)."""
    m = pos.shape[0] if all_rows else active.shape[0]
    K = pos.shape[1]
    for i in range(m):
        s = i if all_rows else active[i]
        t = slot_table[s]
        step = k[i]
        for j in range(K):
            pos[s, j, 0] = table_pos[t, step, j, 0]
            pos[s, j, 1] = table_pos[t, step, j, 1]
            vel[s, j, 0] = table_vel[t, step, j, 0]
            vel[s, j, 1] = table_vel[t, step, j, 1]


@_jit
def opponent_table(times, pos, vel, t_grid, dt):
    """Scenario.opponent_states(t_grid) and ScriptedOpponents' setpoint velocities, numpy's bits:
    times (K, M) each opponent's breakpoints (sorted, +inf past its last), pos, vel (K, M, 2) at
    them; t_grid (N,) increasing from 0. Returns the positions (N, K, 2) (the breakpoint in force:
    the last at or before t, as searchsorted(side="right") - 1 finds it; then pos + vel max(t - time,
    0)) and the commanded velocities (N, K, 2): (p(t_k+1) - p(t_k)) / dt, the last row the path's."""
    K = times.shape[0]
    M = times.shape[1]
    N = t_grid.shape[0]
    P = np.empty((N, K, 2))
    V = np.empty((N, K, 2))
    last = np.empty((K, 2))
    for j in range(K):
        idx = 0
        for r in range(N):
            t = t_grid[r]
            while idx + 1 < M and times[j, idx + 1] <= t:
                idx += 1
            e = _max(t - times[j, idx], 0.0)
            P[r, j, 0] = pos[j, idx, 0] + vel[j, idx, 0] * e
            P[r, j, 1] = pos[j, idx, 1] + vel[j, idx, 1] * e
        last[j, 0] = vel[j, idx, 0]
        last[j, 1] = vel[j, idx, 1]
    for r in range(N - 1):
        for j in range(K):
            V[r, j, 0] = (P[r + 1, j, 0] - P[r, j, 0]) / dt
            V[r, j, 1] = (P[r + 1, j, 1] - P[r, j, 1]) / dt
    if N:
        for j in range(K):
            V[N - 1, j, 0] = last[j, 0]
            V[N - 1, j, 1] = last[j, 1]
    return P, V


# -- contacts ------------------------------------------------------------------------------------

@_jit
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


# -- a trial's metrics ----------------------------------------------------------------------------

@_jit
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
    path_length = _pairwise_sum(steps, n - 1)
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
    return path_length, smallest, danger, _pairwise_sum(absw, n), _pairwise_sum(power, n)


# -- the compile cost ------------------------------------------------------------------------------

def warm_up() -> float:
    """Call every kernel once on a tiny batch (compiling it, or loading it from the cache); the
    seconds it took. 0 when the compiled path is off."""
    if not ENABLED:
        return 0.0
    t0 = time.perf_counter()
    H = np.zeros((2, 2))
    T = np.ones((2, 2))
    O = np.full((2, 1, 2), 0.5)
    Vo = np.zeros((2, 1, 2))
    theta = np.zeros(2)
    index, gy, gx = ring_nearest(H, T, O)
    kinds = np.array([RUF, FRUF, OVRUF], dtype=np.int64)
    P = np.tile(np.array([0.25, 0.8, np.pi / 4, 3.0, 2.0, 3.0, 1.0, 0.05]), (3, 1))
    FZ = np.ones((3, 4, 6))
    ring_finish(np.array([1, 2]), kinds, P, FZ, np.ones((4, 101)), H, T, O, Vo, theta, index, gy, 0.7)
    ids = np.zeros(0, dtype=np.int64)
    control_law(theta, theta, H, True, theta, theta, theta, 0.01, np.zeros(2), ids, np.ones(9))
    flags = np.zeros(2, dtype=np.bool_)
    touches(np.zeros((2, 1, 3)), np.array([0, 1], dtype=np.int64), 2, flags, flags.copy())
    return time.perf_counter() - t0
