"""The ring methods' numba kernels (RUF, FRUF, OV-RUF and the speed law), beside their numpy twins.

ring_nearest repeats nearest.nearest_obstacle and terms.gamma_xy; ring_finish repeats ruf, fruf,
ov_ruf (through answer_nearest) and speed.speed_law, in the same floating-point operations and
order, so that they give the numpy functions' bits (tests/test_compiled.py). The constants and
tables are the numpy modules' own (EPS, TIE, DEGEN, OV-RUF's coefficients, FRUF's rules), imported.
numpy's arctan2 is not libm's on every machine (a SIMD implementation whose last bit differs now
and then), so gamma is computed with numpy between the two kernels (navigation.fast.RingKernel).
"""

from __future__ import annotations

import math

import numpy as np

from ovruf.navigation.fruf import _RULE_D, _RULE_G
from ovruf.navigation.ovruf import _SIGN_OV, _SIGN_RV
from ovruf.navigation.speed import MIN_FRACTION, SLOW_RADIUS
from ovruf.navigation.terms import DEGEN, EPS, TIE
from ovruf.util.jit import PI, jit, maximum, minimum, pairwise_sum, sign, warms

# method kinds of the navigation kernel
RUF, FRUF, OVRUF = 1, 2, 3
# a ring method's parameter row: r, R, gamma_threshold, w1, w2, w3, w4, interference_min_speed
N_RING_PARAMS = 8


@jit
def _toward(Hx, Hy, Tx, Ty):
    """The unit vector A from H to T and |HT| (terms.ring_geometry: the zero vector at |HT| <= EPS)."""
    HTx = Tx - Hx
    HTy = Ty - Hy
    HTn = math.hypot(HTx, HTy)
    if HTn > EPS:
        return HTx / HTn, HTy / HTn, HTn
    return 0.0, 0.0, HTn


@jit
def _unit_or(vx, vy, fx, fy):
    """(vx, vy) over its length, or (fx, fy) where that length is DEGEN or less (the ring fields'
    blend, as terms.finish_v gives it)."""
    n = math.hypot(vx, vy)
    if n > DEGEN:
        return vx / n, vy / n
    return fx, fy


@jit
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


# the (input term, angle term) pairs of _fuzzy_gain's rules, in its order: fruf's table, or the
# kernel no longer gives fruf's bits
_FOLD = ((0, 3), (0, 4), (1, 3), (0, 5), (1, 4), (2, 3), (1, 5), (2, 4), (2, 5))
if tuple(zip(_RULE_D.tolist(), _RULE_G.tolist(), strict=True)) != _FOLD:
    raise AssertionError("fruf's rule table changed: update ovruf.navigation.kernels._fuzzy_gain")


@jit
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
        mem = maximum(0.0, minimum(minimum(left, 1.0), right))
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
    # fruf's rule table (_RULE_D, _RULE_G) written out: high, mid, low, three rules each, folded with
    # max (scalars: indexing the table costs the kernel 4 %); _FOLD checks it against fruf's
    high = maximum(maximum(minimum(M0, M3), minimum(M0, M4)), minimum(M1, M3))
    mid = maximum(maximum(minimum(M0, M5), minimum(M1, M4)), minimum(M2, M3))
    low = maximum(maximum(minimum(M1, M5), minimum(M2, M4)), minimum(M2, M5))
    n = w_universe.shape[0]
    for j in range(n):
        a = maximum(minimum(low, low_t[j]), minimum(mid, mid_t[j]))
        a = maximum(a, minimum(high, high_t[j]))
        agg[j] = a
        wagg[j] = a * w_universe[j]
    den = pairwise_sum(agg, n)
    num = pairwise_sum(wagg, n)
    if den > 0.0:
        return num / den
    return 0.0


@jit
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
            fallback = -sign(tV) if abs(tV) > TIE else -1.0
        else:
            fallback = -1.0
        s = sign(tA) if abs(tA) > TIE else fallback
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
                mu = math.hypot(OTx, OTy) / maximum(HTn, EPS)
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
                    w = minimum(maximum((R - d) / (R - r), 0.0), 1.0)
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
        # the speed law (ovruf.navigation.speed.speed_law)
        th = theta[i]
        cos_e = Fx * math.cos(th) + Fy * math.sin(th)
        slow = minimum(maximum(HTn / SLOW_RADIUS, MIN_FRACTION), 1.0)
        v_des[i] = v_max * slow * maximum(cos_e, 0.0)
    return F, v_des, case, obstacle


@warms
def _warm_up():
    H = np.zeros((2, 2))
    T = np.ones((2, 2))
    O = np.full((2, 1, 2), 0.5)
    theta = np.zeros(2)
    index, gy, gx = ring_nearest(H, T, O)
    kinds = np.array([RUF, FRUF, OVRUF], dtype=np.int64)
    P = np.tile(np.array([0.25, 0.8, np.pi / 4, 3.0, 2.0, 3.0, 1.0, 0.05]), (3, 1))
    FZ = np.ones((3, 4, 6))
    ring_finish(np.array([1, 2]), kinds, P, FZ, np.ones((4, 101)), H, T, O, np.zeros((2, 1, 2)), theta, index,
                gy, 0.7)
