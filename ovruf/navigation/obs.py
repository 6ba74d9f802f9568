"""Obs: what a navigation method sees at one control step, over the m trials being stepped."""

from __future__ import annotations

import numpy as np


class Obs:
    """The state of m lock-stepped trials, as arrays with the trials along the first axis.

    H (m, 2) robot centre (m); theta (m,) yaw (rad); Vr (m, 2) robot velocity (m/s); omega (m,) yaw
    rate (rad/s); T (m, 2) target; O, Vo (m, K, 2) the opponents' centres and velocities; ids (m,)
    which of the method's n trials each row is (stable for a trial's whole run; None: all n, in
    order); dt the control period (s); t (m,) each trial's time (s, 0 at its first step), or None
    where the caller has no clock (a field plot); v_max the speed law's top speed (m/s).
    HT_norm (m,) |T - H|, computed on first use.
    """

    __slots__ = ("H", "theta", "Vr", "omega", "T", "O", "Vo", "ids", "dt", "t", "v_max", "_HT_norm")

    def __init__(self, H, theta, Vr, omega, T, O, Vo, ids, dt, t, v_max):
        self.H, self.theta, self.Vr, self.omega, self.T = H, theta, Vr, omega, T
        self.O, self.Vo, self.ids, self.dt, self.t, self.v_max = O, Vo, ids, dt, t, v_max
        self._HT_norm = None

    @property
    def m(self) -> int:
        return len(self.H)

    @property
    def HT_norm(self) -> np.ndarray:
        if self._HT_norm is None:
            H, T = self.H, self.T
            self._HT_norm = np.hypot(T[:, 0] - H[:, 0], T[:, 1] - H[:, 1])
        return self._HT_norm

    def __repr__(self) -> str:
        return f"Obs(m={self.m}, K={self.O.shape[1]}, dt={self.dt})"
