"""numba kernels beside their numpy twins in ovruf.perception: the camera's control step
(camera.Camera.see: the frames taken, the frames arrived into the estimator, what the methods see),
with the Kalman filter's and the regression's frame (estimators.Kalman.frame, Regression.frame), each
giving the numpy code's bits (tests/test_perception_kernels.py).

One call serves the m rows of a control step; each row runs its frames in their order, as the numpy
code runs them frame by frame over the rows (the rows' slots are distinct, so the order across
rows changes nothing). The sums of the regression follow numpy's: the sums over a (m, window) array's
last axis are its pairwise sums (jit.pairwise_sum), those over the window of a (m, window, 2) array
are plain running sums (numpy's iterator puts the axis of the two coordinates inside). No atan2 nor
exp is needed: the angles are wrapped with fmod (jit.wrap, np.mod's rule).
"""

from __future__ import annotations

import functools

import numpy as np

from ovruf.navigation.obs import State
from ovruf.perception.estimators import Kalman, Regression
from ovruf.perception.stage import SceneState
from ovruf.util.jit import PI, TWO_PI, jit, maximum, minimum, pairwise_sum, warms
from ovruf.util.jit import wrap as jit_wrap

# the camera's kernels, by its estimator's class; a stage of another class runs the numpy code
KALMAN, REGRESSION = 1, 2
_KINDS = {Kalman: KALMAN, Regression: REGRESSION}


@jit
def wrap(a):
    """jit.wrap's bits (np.mod's rule), with fmod only where it must: for y <= |x| < 2 y, fmod(x, y)
    is x -+ y, which the subtraction gives exactly (Sterbenz), and x itself below y. libm's fmod is
    a slow loop, and the camera wraps twice an object and frame."""
    x = PI - a
    if -TWO_PI < x < TWO_PI:
        m = x
    elif TWO_PI <= x < 2.0 * TWO_PI:
        m = x - TWO_PI
    elif -2.0 * TWO_PI < x <= -TWO_PI:
        m = x + TWO_PI
    else:  # far out, inf or NaN: fmod
        return jit_wrap(a)
    if m < 0.0:  # np.mod's result takes the divisor's sign, a zero included
        m += TWO_PI
    elif m == 0.0:
        m = 0.0
    return PI - m


@jit
def _take(s, k, cur, prev_true, taken, noise, missed, meas, held, start_pose, rate, dt, R):
    """Camera._take for one row: slot s at step k, cur (n_obj, 3) its true state now."""
    n_obj = cur.shape[0]
    first = taken[k - 1] if k > 0 else 0
    for f in range(first, taken[k]):
        if k > 0:
            w = (f / rate - (k - 1) * dt) / dt
        else:
            w = 1.0
        w = minimum(maximum(w, 0.0), 1.0)  # np.clip's rule
        a = f % R
        b = (f - 1) % R
        for j in range(n_obj):
            lost = missed[s, f, j]
            for c in range(3):
                if c < 2:
                    x = (1.0 - w) * prev_true[s, j, c] + w * cur[j, c]
                else:
                    x = cur[j, 2] - (1.0 - w) * wrap(cur[j, 2] - prev_true[s, j, 2])
                x = x + noise[s, f, j, c]
                if c == 2:
                    x = wrap(x)
                meas[s, a, j, c] = x
                if not lost:
                    held[s, a, j, c] = x
                elif f > 0:
                    held[s, a, j, c] = held[s, b, j, c]
                else:
                    held[s, a, j, c] = start_pose[s, j, c]
    for j in range(n_obj):
        for c in range(3):
            prev_true[s, j, c] = cur[j, c]


@jit
def _kalman_frame(s, f, meas_f, seen_f, p, v, P00, P01, P11, h, q3, R):
    """Kalman.frame for slot s's frame f: meas_f (n_obj, 3) its measurements, seen_f (n_obj,) the
    detections; q3: Q00, Q01, Q11."""
    for j in range(meas_f.shape[0]):
        a00 = P00[s, j]
        a01 = P01[s, j]
        a11 = P11[s, j]
        if f > 0:
            for c in range(2):
                p[s, j, c] = p[s, j, c] + h * v[s, j, c]
            a00 = a00 + 2.0 * h * a01 + h * h * a11 + q3[0]
            a01 = a01 + h * a11 + q3[1]
            a11 = a11 + q3[2]
        S = a00 + R
        safe = S if S > 0 else 1.0
        gain = seen_f[j] and S > 0
        Kp = a00 / safe if gain else 0.0
        Kv = a01 / safe if gain else 0.0
        for c in range(2):
            y = meas_f[j, c] - p[s, j, c]
            p[s, j, c] = p[s, j, c] + Kp * y
            v[s, j, c] = v[s, j, c] + Kv * y
        P11[s, j] = a11 - Kv * a01
        P00[s, j] = (1.0 - Kp) * a00
        P01[s, j] = (1.0 - Kp) * a01


@jit
def _regression_frame(s, f, meas_f, seen_f, t, z, n, v, h, tt, dd):
    """Regression.frame for slot s's frame f (its detected objects); tt, dd (W,) scratch."""
    W = t.shape[2]
    for j in range(meas_f.shape[0]):
        if not seen_f[j]:
            continue
        at = n[s, j] % W
        t[s, j, at] = f * h
        z[s, j, at, 0] = meas_f[j, 0]
        z[s, j, at, 1] = meas_f[j, 1]
        n[s, j] += 1
        # Regression._slope: the buffer's first `count` places, the rest zeros
        count = min(n[s, j], W)
        c = max(count, 1)
        for i in range(W):
            tt[i] = t[s, j, i] if i < count else 0.0
        t_mean = (0.0 + pairwise_sum(tt, W)) / c
        for i in range(W):
            d = tt[i] - t_mean if i < count else 0.0
            dd[i] = d * d
        sxx = 0.0 + pairwise_sum(dd, W)
        ok = count >= 2 and sxx > 0
        for ax in range(2):
            zs = 0.0
            for i in range(W):
                zs += z[s, j, i, ax] if i < count else 0.0
            z_mean = zs / c
            sxz = 0.0
            for i in range(W):
                d = tt[i] - t_mean if i < count else 0.0
                zi = z[s, j, i, ax] if i < count else 0.0
                sxz += d * (zi - z_mean)
            v[s, j, ax] = sxz / sxx if ok else 0.0


@jit
def see(kind, slots, k, H, theta, O, OT, prev_true, taken, arrived, noise, missed, meas, held, start_pose,
        rate, dt, n_arrived, n_missed, v, h, p, P00, P01, P11, q3, t, z, n):
    """Camera.see's frames for the m rows (slots, k their steps, clipped to the time limit; H, theta, O
    their true state, OT (m, K) the obstacles' true headings, or (0, K) where they are not given): the
    frames taken since the last step (into meas and held), those arrived (into the estimator of `kind`,
    and the counts), and what the rows see: shown (m, n_obj, 3), the latest arrived frame's held poses
    (the start pose before any), and V (m, n_obj, 2) the estimator's velocities (v: its (nsim, n_obj, 2),
    h: its frame interval).

    KALMAN's arrays: p, P00, P01, P11 and q3 (Q00, Q01, Q11, R); REGRESSION's: t, z, n. The other
    estimator's are unused (any arrays of their dimensions)."""
    m = slots.shape[0]
    n_obj = prev_true.shape[1]
    K = n_obj - 1
    R = meas.shape[1]
    cur = np.empty((n_obj, 3))
    seen_f = np.empty(n_obj, dtype=np.bool_)
    shown = np.empty((m, n_obj, 3))
    V = np.empty((m, n_obj, 2))
    tt = np.empty(t.shape[2])
    dd = np.empty(t.shape[2])
    for i in range(m):
        s = slots[i]
        ki = k[i]
        cur[0, 0] = H[i, 0]
        cur[0, 1] = H[i, 1]
        cur[0, 2] = theta[i]
        for j in range(K):
            cur[1 + j, 0] = O[i, j, 0]
            cur[1 + j, 1] = O[i, j, 1]
            cur[1 + j, 2] = OT[i, j] if OT.shape[0] > 0 else 0.0  # an opponent's is not given
        _take(s, ki, cur, prev_true, taken, noise, missed, meas, held, start_pose, rate, dt, R)
        first = arrived[ki - 1] if ki > 0 else 0
        for f in range(first, arrived[ki]):
            lost = 0
            for j in range(n_obj):
                seen_f[j] = not missed[s, f, j]
                if not seen_f[j]:
                    lost += 1
            meas_f = meas[s, f % R]
            if kind == KALMAN:
                _kalman_frame(s, f, meas_f, seen_f, p, v, P00, P01, P11, h, q3, q3[3])
            else:
                _regression_frame(s, f, meas_f, seen_f, t, z, n, v, h, tt, dd)
            n_arrived[s] += 1
            n_missed[s] += lost
        last = arrived[ki]
        for j in range(n_obj):
            for c in range(3):
                shown[i, j, c] = held[s, (last - 1) % R, j, c] if last > 0 else start_pose[s, j, c]
            V[i, j, 0] = v[s, j, 0]
            V[i, j, 1] = v[s, j, 1]
    return shown, V


# the unused estimator's arrays
_NO_KALMAN = (np.zeros((1, 1, 2)), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros(4))
_NO_REGRESSION = (np.zeros((1, 1, 2)), np.zeros((1, 1, 2, 2)), np.zeros((1, 1), dtype=np.int64))


def serves(camera, base) -> bool:
    """Whether the kernel serves this camera: its estimator one of the built-in classes, and its
    steps those of `base`, the built-in Camera (a subclass that changes one runs the numpy code)."""
    return type(camera.estimator) in _KINDS and _plain_steps(type(camera), base)


@functools.cache
def _plain_steps(cls, base) -> bool:
    return all(getattr(cls, name) is getattr(base, name) for name in ("see", "_take", "_arrive", "_seen"))


def camera_see(camera, s) -> State:
    """Camera.see on the compiled path: the same arrays written, the same State."""
    c, est = camera, camera.estimator
    slots = np.asarray(s.ids, dtype=np.int64)
    k = np.minimum(np.asarray(s.k), c.max_steps).astype(np.int64, copy=False)
    kind = _KINDS[type(est)]
    if kind == KALMAN:
        kalman = (est.p, est.P00, est.P01, est.P11, np.array([est.Q00, est.Q01, est.Q11, est.R]))
        regression = _NO_REGRESSION
    else:
        kalman, regression = _NO_KALMAN, (est.t, est.z, est.n)
    heads = getattr(s, "O_theta", None)
    OT = np.zeros((0, c.n_obj - 1)) if heads is None else np.asarray(heads, dtype=np.float64)
    shown, V = see(kind, slots, k, np.asarray(s.H, dtype=np.float64), np.asarray(s.theta, dtype=np.float64),
                   np.asarray(s.O, dtype=np.float64), OT, c.prev_true, c.taken, c.arrived, c.noise, c.missed,
                   c.meas, c.held, c.start_pose, float(c.params.rate), float(c.dt), c.n_arrived,
                   c.n_missed, est.v, float(est.h), *kalman, *regression)
    if heads is not None:
        return SceneState(shown[:, 0, :2], shown[:, 0, 2], s.omega, V[:, 0], s.T, shown[:, 1:, :2],
                          V[:, 1:], s.ids, s.dt, s.k, O_theta=shown[:, 1:, 2])
    return State(shown[:, 0, :2], shown[:, 0, 2], s.omega, V[:, 0], s.T, shown[:, 1:, :2], V[:, 1:],
                 s.ids, s.dt, s.k)


@warms
def _warm_up():
    nsim, n_obj, frames, R, W = 2, 2, 3, 3, 4
    z = np.zeros
    ints = np.zeros(nsim, dtype=np.int64)
    grid = np.array([1, 2, 2], dtype=np.int64)
    true = (z((nsim, 2)), z(nsim), z((nsim, n_obj - 1, 2)), z((0, n_obj - 1)))
    camera = (z((nsim, n_obj, 3)), grid, grid - 1, z((nsim, frames, n_obj, 3)),
              z((nsim, frames, n_obj), dtype=np.bool_), z((nsim, R, n_obj, 3)), z((nsim, R, n_obj, 3)),
              z((nsim, n_obj, 3)), 60.0, 0.01, ints.copy(), ints.copy(), z((nsim, n_obj, 2)), 1 / 60)
    kalman = (z((nsim, n_obj, 2)), z((nsim, n_obj)), z((nsim, n_obj)), z((nsim, n_obj)), np.ones(4))
    regression = (z((nsim, n_obj, W)), z((nsim, n_obj, W, 2)), z((nsim, n_obj), dtype=np.int64))
    for kind in (KALMAN, REGRESSION):
        see(kind, np.arange(nsim), np.array([0, 1]), *true, *camera, *kalman, *regression)
