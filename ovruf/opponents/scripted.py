"""The opponents part of a task: what the opponents' servos are told at each control step.

`scripted` (the protocol's, docs/protocol.md): each opponent follows its scene's pre-drawn path. The
setpoints of a scene are tabulated once, at every control step of the time limit, and the methods
compared on one seed share its table (a third of the memory and of the copies in the protocol).

An opponents part has the hooks a task calls on all active slots at once:

    initialize_episode(slots, scenes, seeds) -> (m, K, 2) start positions   # before the reset
    command(state) -> (pos, vel), each (m, K, 2)                             # every control step
    end_episode(slot)                                                        # its trial ended

`seeds` are the trials' seeds (a behaviour draws from PCG64([seed, 1])). `command` sees the current
state (TrialState: the robot's and the opponents' positions and velocities, the trials' times), so
an opponent that reacts to the robot fits the same hook: ovruf.opponents.behaviors registers `pursue` and
`orca` beside this one.
"""

from __future__ import annotations

import numpy as np

from ovruf.opponents import kernels
from ovruf.scenes.model import Scenario
from ovruf.util import jit


class ScriptedOpponents:
    """Pre-tabulated setpoints: the path's position at each control step and its mean velocity over
    the hold that follows, so that the servos' setpoint is back on the path at every step."""

    name = "scripted"

    def __init__(self, nsim: int, k: int, rows: int, dt: float, t_grid: np.ndarray):
        self.dt = dt
        self.t_grid = t_grid
        # one table per scene in use: slot_table is each slot's, scene_table key -> [table, slots]
        self.table_pos = np.zeros((nsim, rows, k, 2))
        self.table_vel = np.zeros((nsim, rows, k, 2))
        self.free_tables = list(range(nsim))[::-1]
        self.scene_table: dict = {}
        self.slot_table = np.zeros(nsim, dtype=np.int64)
        self.slot_key: list = [None] * nsim

    def tabulate(self, scene) -> tuple[np.ndarray, np.ndarray]:
        """The scene's setpoint tables, computed once per scene (scene.parts caches them)."""
        tables = scene.parts.get(self.name)
        if tables is None and jit.ENABLED and _plain(scene.scenario) and scene.scenario.n_opponents:
            # the same tables from one compiled pass over the grid (kernels.opponent_table)
            tables = kernels.opponent_table(*scene.scenario.breakpoint_tables, self.t_grid, float(self.dt))
            scene.parts[self.name] = tables
        if tables is None:
            pos, vel = scene.scenario.opponent_states(self.t_grid)
            # the servos' setpoint moves on at the commanded velocity between control steps: the
            # path's mean velocity over each hold puts it back on the path at every step
            cmd_vel = np.empty_like(pos)
            cmd_vel[:-1] = np.diff(pos, axis=0) / self.dt
            cmd_vel[-1] = vel[-1]
            tables = scene.parts[self.name] = (pos, cmd_vel)
        return tables

    def initialize_episode(self, slots, scenes, seeds=None) -> np.ndarray:
        start = np.zeros((len(slots), self.table_pos.shape[2], 2))
        for j, (s, scene) in enumerate(zip(slots.tolist(), scenes, strict=True)):
            pos, cmd_vel = self.tabulate(scene)
            self._hold_table(s, scene.key, pos, cmd_vel)
            start[j] = pos[0]
        return start

    def _hold_table(self, s: int, key, pos, cmd_vel) -> None:
        """Slot s reads the setpoint table of scene key, written now if no running slot holds it."""
        held = self.scene_table.get(key)
        if held is None:
            table = self.free_tables.pop()  # never empty: each held table has a slot of its own
            self.table_pos[table] = pos
            self.table_vel[table] = cmd_vel
            held = self.scene_table[key] = [table, 0]
        held[1] += 1
        self.slot_table[s] = held[0]
        self.slot_key[s] = key

    def command(self, state):
        tables = self.slot_table[state.sel]
        return self.table_pos[tables, state.k], self.table_vel[tables, state.k]

    def command_into(self, state, pos, vel) -> bool:
        """command(state) written straight into the task's (nsim, K, 2) setpoints at the active
        slots, in one compiled call; False (nothing written) where the compiled path is off."""
        if not jit.ENABLED:
            return False
        all_rows = not isinstance(state.sel, np.ndarray)
        kernels.scripted_command(self.table_pos, self.table_vel, self.slot_table,
                                  _NO_ROWS if all_rows else state.sel, all_rows, state.k, pos, vel)
        return True

    def end_episode(self, s: int) -> None:
        held = self.scene_table[self.slot_key[s]]
        held[1] -= 1
        if held[1] == 0:
            del self.scene_table[self.slot_key[s]]
            self.free_tables.append(held[0])
        self.slot_key[s] = None


_NO_ROWS = np.zeros(0, dtype=np.int64)


def _plain(scenario) -> bool:
    """A Scenario whose opponent_states is Scenario's own, which the kernel repeats."""
    return type(scenario).opponent_states is Scenario.opponent_states
