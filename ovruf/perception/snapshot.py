"""What a perception shows of a scene's scripted opponents at one instant, for a picture of that
instant (`ovruf field --perception`): the stage run over the control steps up to it.

The opponents move along their paths whatever the robot does, so what the methods see of them at a
control step depends on the scene, the perception and the seed alone: the same frames, noise and
estimates as in every trial of that seed. The robot stands at its start, facing the target (the
picture imagines it at every grid point; its own pose is not drawn).
"""

from __future__ import annotations

import math

import numpy as np

from ovruf.errors import UserError
from ovruf.navigation.obs import State
from ovruf.perception.registry import make_stage
from ovruf.perception.stage import PerceptionSetup
from ovruf.protocol import TIME_LIMIT

CONTROL_DT = 0.01  # s, the protocol's control period, at every physics step


def seen_opponents(perception, scenario, seed: int, time: float, dt: float = CONTROL_DT,
                   where: str = "--time") -> tuple[np.ndarray, np.ndarray]:
    """(O, Vo), (K, 2) each: the opponents' positions and velocities as `perception` shows them at
    the last control step at or before `time` (s) in a trial of `seed` on `scenario` (its
    opponent_states(t) give the truth). The exact state where the perception is none."""
    max_steps = int(round(TIME_LIMIT / dt))
    t_grid = np.arange(max_steps + 1) * dt
    if not 0.0 <= time <= t_grid[-1] + 1e-9:
        raise UserError(f"{where}: a trial lasts {TIME_LIMIT:g} s; what a perception shows is defined within "
                        f"it, got {time:g} s")
    step = min(int(math.floor(time / dt + 1e-9)), max_steps)
    K = scenario.n_opponents
    pos, vel = scenario.opponent_states(t_grid[: step + 1])
    pos = np.asarray(pos, dtype=float).reshape(step + 1, K, 2)
    vel = np.asarray(vel, dtype=float).reshape(step + 1, K, 2)
    stage = make_stage(perception, PerceptionSetup(1, K, dt, t_grid))
    if stage is None:
        return pos[-1], vel[-1]
    S = np.asarray(scenario.start, dtype=float).reshape(1, 2)
    T = np.asarray(scenario.target, dtype=float).reshape(1, 2)
    yaw = math.atan2(T[0, 1] - S[0, 1], T[0, 0] - S[0, 0])
    start = np.zeros((1, K + 1, 3))
    start[0, 0, :2], start[0, 0, 2], start[0, 1:, :2] = S[0], yaw, pos[0]
    ids = np.zeros(1, dtype=np.int64)
    stage.initialize_episode(ids, start, np.array([int(seed)], dtype=np.int64))
    seen = None
    for k in range(step + 1):  # one trial's steps, in order: the stage keeps its frames and estimates
        state = State(S.copy(), np.array([yaw]), np.zeros(1), np.zeros((1, 2)), T.copy(), pos[k:k + 1].copy(),
                      vel[k:k + 1].copy(), ids, dt, np.array([k], dtype=np.int64))
        seen = stage.see(state)
    return np.asarray(seen.O, dtype=float)[0], np.asarray(seen.Vo, dtype=float)[0]
