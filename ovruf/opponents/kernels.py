"""numba kernels beside their numpy twins in ovruf.opponents: the scripted opponents' setpoints
(scripted.ScriptedOpponents.command_into) and their tables (the scene's opponent_states on the
control grid and the commanded velocities), each giving the numpy code's bits
(tests/test_compiled.py).
"""

from __future__ import annotations

import numpy as np

from ovruf.util.jit import jit, maximum


@jit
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


@jit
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
            e = maximum(t - times[j, idx], 0.0)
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
