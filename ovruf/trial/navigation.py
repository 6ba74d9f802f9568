"""The navigation part of a task: each trial's method, stepped once per method over its active slots.

A slot belongs to one method at a time and steps with that method's Navigator under its own index
(ORCA keeps an agent per slot, a user's method whatever it keeps per trial), so the methods of a
batch share it without a Navigator per subset.

    initialize_episode(slots, methods)       # methods: the index of each slot's method
    command(state) -> (F (m, 2), v_des (m,), case (m,) int8, obstacle (m,))
    end_episode(slot)                        # the slot's trial ended
"""

from __future__ import annotations

import numpy as np

from ovruf.navigation import Navigator
from ovruf.navigation.fast import RingKernel, supports


class MethodNavigation:
    """Navigation by the registered methods the trials name (TrialSpec.method)."""

    name = "methods"

    def __init__(self, methods: list, nsim: int):
        self.methods = methods
        self.navigators = [Navigator(m, nsim) for m in methods]
        self.slot_method = np.full(nsim, -1, dtype=np.int64)
        self._active = None
        self._groups: list = []
        # every method a compiled ring method: all rows in one kernel call, each with its own method
        self.kernel = RingKernel(methods) if methods and all(supports(m) for m in methods) else None

    def initialize_episode(self, slots, methods) -> None:
        self.slot_method[slots] = methods
        for j, nav in enumerate(self.navigators):
            mine = slots[self.slot_method[slots] == j]
            if len(mine):
                nav.reset(mine)

    def end_episode(self, s: int) -> None:
        self.slot_method[s] = -1

    def _groups_of(self, active: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """(method, rows of active) for every method with active slots; the engine hands a new
        active array whenever the running slots change, so its identity keys the cache."""
        if active is not self._active:
            methods = self.slot_method[active]
            self._groups = [(j, np.flatnonzero(methods == j)) for j in range(len(self.methods))
                            if (methods == j).any()]
            self._active = active
        return self._groups

    def command(self, s):
        if self.kernel is not None and s.O.shape[1] > 0:
            v_max = self.navigators[0].v_max
            return self.kernel.step(self.slot_method[s.ids], s.H, s.T, s.O, s.Vo, s.theta, v_max)
        # check=False: the arrays are float64 of the right shapes by construction
        groups = self._groups_of(s.ids)
        if len(groups) == 1:
            j, _ = groups[0]
            nav = self.navigators[j]
            out = nav.step(s.H, s.theta, s.Vr, s.T, s.O, s.Vo, s.dt, ids=s.ids, check=False, omega=s.omega,
                           t=s.t if nav.needs_clock else None, teammate=s.teammate)
            return out.F, out.v_des, out.case, out.obstacle
        m = len(s.ids)  # a seen State has no m; a TrialState's m is len(ids) too
        F = np.empty((m, 2))
        v_des = np.empty(m)
        case = np.empty(m, dtype=np.int8)
        obstacle = np.empty(m, dtype=np.int8)
        for j, rows in groups:
            nav = self.navigators[j]
            out = nav.step(s.H[rows], s.theta[rows], s.Vr[rows], s.T[rows], s.O[rows], s.Vo[rows], s.dt,
                           ids=s.ids[rows], check=False, omega=s.omega[rows],
                           t=s.t[rows] if nav.needs_clock else None,
                           teammate=None if s.teammate is None else s.teammate[rows])
            F[rows] = out.F
            v_des[rows] = out.v_des
            case[rows] = out.case
            obstacle[rows] = out.obstacle
        return F, v_des, case, obstacle
