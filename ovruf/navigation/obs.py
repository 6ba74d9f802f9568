"""The one state type of a control step, and what a navigation method sees of it.

`State` holds the state of m lock-stepped trials at one control step; a trial's state
(ovruf.trial.task.TrialState) is a State with what the engine adds (forward speed, contacts,
warnings, the rows it came from). `Obs`, what a method's step is given, is a read-only view of a
State: the same arrays, not copies, that the method cannot write. `MethodStep` is the shape of a
method's per-trial object (what a registered factory returns).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


class State:
    """The state of m lock-stepped trials, as arrays with the trials along the first axis.

    H (m, 2) robot centre (m); theta (m,) yaw (rad); omega (m,) yaw rate (rad/s); Vr (m, 2) robot
    velocity (m/s); T (m, 2) target; O, Vo (m, K, 2) the opponents' centres and velocities; ids (m,)
    which trial each row is (stable for a trial's whole run; None: all, in order); dt the control
    period (s); k (m,) the control steps each trial has run, or None; t (m,) each trial's time (s, 0
    at its first step): given, or k dt computed on first use, or None where there is no clock.
    teammate (m, K) bool: which obstacles are the robot's teammates (a team's trial: the opponents
    first, then the other robots of its team), or None where every obstacle is an opponent.
    """

    __slots__ = ("H", "theta", "omega", "Vr", "T", "O", "Vo", "ids", "dt", "k", "_t", "teammate")

    # what Obs shows of a State: every field but the step count
    FIELDS = ("H", "theta", "omega", "Vr", "T", "O", "Vo", "ids", "dt", "t", "teammate")

    def __init__(self, H, theta, omega, Vr, T, O, Vo, ids, dt, k=None, t=None, teammate=None):
        self.H, self.theta, self.omega, self.Vr = H, theta, omega, Vr
        self.T, self.O, self.Vo = T, O, Vo
        self.ids, self.dt, self.k, self._t = ids, dt, k, t
        self.teammate = teammate

    @property
    def t(self) -> np.ndarray | None:
        if self._t is None and self.k is not None:
            self._t = self.k * self.dt
        return self._t


class Obs:
    """What a navigation method sees at one control step: a read-only view of a State (its FIELDS,
    the same arrays, none of them writable: they are the task's state, which the outcome rules and
    the opponents read after the method), and v_max the speed law's top speed (m/s).

    H, theta, omega, Vr, T, O, Vo, ids, dt, t, teammate as State's; m the rows; HT_norm (m,) |T - H|,
    computed on first use.
    """

    __slots__ = (*State.FIELDS, "v_max", "_HT_norm")

    def __init__(self, state: State, v_max: float):
        for name in State.FIELDS:
            setattr(self, name, _read_only(getattr(state, name)))
        self.v_max = v_max
        self._HT_norm = None

    @property
    def m(self) -> int:
        return len(self.H)

    @property
    def HT_norm(self) -> np.ndarray:
        if self._HT_norm is None:
            H, T = self.H, self.T
            self._HT_norm = _read_only(np.hypot(T[:, 0] - H[:, 0], T[:, 1] - H[:, 1]))
        return self._HT_norm

    def __repr__(self) -> str:
        return f"Obs(m={self.m}, K={self.O.shape[1]}, dt={self.dt})"


@runtime_checkable
class MethodStep(Protocol):
    """A method's per-trial object, as register_method's factory(params, n) returns it: step(obs)
    gives F (m, 2), or (F, v_des) or (F, v_des, case) or (F, v_des, case, obstacle) for the obs's m
    rows (v_des None: the speed law). reset(ids), if it has one, is called when trials ids start."""

    def step(self, obs: Obs): ...


def _read_only(a):
    if isinstance(a, np.ndarray):
        a = a.view()
        a.setflags(write=False)  # a third cheaper than a.flags.writeable = False
    return a
