"""Velocity estimators over a camera's frames, batched over slots and objects (numpy, both axes at once).

Each keeps per slot and object what it needs, takes one frame at a time (`frame`), and gives the
velocity at the latest frame (`velocity`). Rows are slot ids; z (n, O, 2) the frame's positions;
seen (n, O) bool the detections (a missed one carries no position).

- Kalman: per object and axis, constant velocity, white-acceleration process noise of spectral
  density q, measurement noise R; started at the known start state at rest (variance 0); a missed
  detection is a predict step alone; frame 0 (t = 0) has no predict.
- Regression: the least-squares slope over the last `window` detections per axis (0 before two).
  `difference` is the regression over two: the last two detections' difference quotient.
"""

from __future__ import annotations

import numpy as np


class Kalman:
    """Constant-velocity Kalman filters, one per slot, object and axis (the covariance is the same
    for both axes: the same model, the same detections)."""

    def __init__(self, nsim: int, n_obj: int, h: float, q: float, R: float):
        self.h, self.q, self.R = h, q, R
        self.p = np.zeros((nsim, n_obj, 2))
        self.v = np.zeros((nsim, n_obj, 2))
        self.P00 = np.zeros((nsim, n_obj))
        self.P01 = np.zeros((nsim, n_obj))
        self.P11 = np.zeros((nsim, n_obj))
        # the discrete white-acceleration noise of one frame interval
        self.Q00, self.Q01, self.Q11 = q * h**3 / 3.0, q * h**2 / 2.0, q * h

    def start(self, slots, p0) -> None:
        self.p[slots] = p0
        self.v[slots] = 0.0
        self.P00[slots] = 0.0
        self.P01[slots] = 0.0
        self.P11[slots] = 0.0

    def frame(self, rows, index: np.ndarray, z, seen) -> None:
        p, v = self.p[rows], self.v[rows]
        P00, P01, P11 = self.P00[rows], self.P01[rows], self.P11[rows]
        h = self.h
        pr = np.asarray(index) > 0  # no predict at frame 0, the start state's time
        p = np.where(pr[:, None, None], p + h * v, p)
        P00, P01, P11 = (np.where(pr[:, None], P00 + 2.0 * h * P01 + h * h * P11 + self.Q00, P00),
                         np.where(pr[:, None], P01 + h * P11 + self.Q01, P01),
                         np.where(pr[:, None], P11 + self.Q11, P11))
        # update where detected; S = 0 (a known state, no noise) gains nothing
        S = P00 + self.R
        safe = np.where(S > 0, S, 1.0)
        Kp = np.where(seen & (S > 0), P00 / safe, 0.0)
        Kv = np.where(seen & (S > 0), P01 / safe, 0.0)
        y = z - p
        p = p + Kp[..., None] * y
        v = v + Kv[..., None] * y
        P11 = P11 - Kv * P01
        P00, P01 = (1.0 - Kp) * P00, (1.0 - Kp) * P01
        self.p[rows], self.v[rows] = p, v
        self.P00[rows], self.P01[rows], self.P11[rows] = P00, P01, P11

    def velocity(self, rows) -> np.ndarray:
        return self.v[rows]


class Regression:
    """The least-squares slope over the last `window` detections of each slot, object and axis."""

    def __init__(self, nsim: int, n_obj: int, h: float, window: int):
        self.h, self.W = h, window
        self.t = np.zeros((nsim, n_obj, window))
        self.z = np.zeros((nsim, n_obj, window, 2))
        self.n = np.zeros((nsim, n_obj), dtype=np.int64)
        self.v = np.zeros((nsim, n_obj, 2))

    def start(self, slots, p0) -> None:
        self.n[slots] = 0
        self.v[slots] = 0.0

    def frame(self, rows, index, z, seen) -> None:
        rows = np.asarray(rows)
        r, o = np.nonzero(seen)
        if not len(r):
            return
        slots = rows[r]
        at = self.n[slots, o] % self.W
        self.t[slots, o, at] = np.asarray(index, dtype=np.float64)[r] * self.h
        self.z[slots, o, at] = z[r, o]
        self.n[slots, o] += 1
        self.v[slots, o] = self._slope(slots, o)

    def _slope(self, slots, o) -> np.ndarray:
        count = np.minimum(self.n[slots, o], self.W)
        valid = np.arange(self.W)[None, :] < count[:, None]  # a buffer fills from its first place
        t = np.where(valid, self.t[slots, o], 0.0)
        z = np.where(valid[..., None], self.z[slots, o], 0.0)
        c = np.maximum(count, 1)[:, None]
        t_mean = t.sum(axis=1, keepdims=True) / c
        z_mean = z.sum(axis=1, keepdims=True) / c[..., None]
        dt = np.where(valid, t - t_mean, 0.0)
        sxx = (dt * dt).sum(axis=1)
        sxz = (dt[..., None] * (z - z_mean)).sum(axis=1)
        ok = (count >= 2) & (sxx > 0)
        return np.where(ok[:, None], sxz / np.where(ok, sxx, 1.0)[:, None], 0.0)

    def velocity(self, rows) -> np.ndarray:
        return self.v[rows]


def make_estimator(params, nsim: int, n_obj: int):
    h = 1.0 / params.rate
    if params.estimator == "kalman":
        return Kalman(nsim, n_obj, h, params.accel_noise, params.position_noise**2)
    return Regression(nsim, n_obj, h, 2 if params.estimator == "difference" else params.window)
