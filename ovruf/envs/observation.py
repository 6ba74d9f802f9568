"""The observation: the state a task read, in the robot's frame, as float32 (docs/envs.md).

Box layout, for K observed opponents (n = 4 + 5 K):

    0, 1     the target's position relative to the robot centre, in the robot's frame (m): x ahead, y left
    2        the robot's forward speed (m/s)
    3        its yaw rate (rad/s)
    4 + 5 j  opponent j (the j-th nearest by centre distance): position relative to the robot (x, y),
             velocity relative to the robot's (x, y), both in the robot's frame, and 1 (0 for padding)

The Dict layout holds the same numbers: target (2,), robot (2,) [speed, yaw rate], opponents (K, 4)
and opponent_mask (K,) (without the last two when K = 0).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ovruf.envs import kernels
from ovruf.util import jit

# Bounds of the Box (every value is clipped into them): the field's diagonal is 6.4 m, and no robot
# of the protocol comes near these speeds short of a diverged simulation
POSITION_BOUND = 10.0  # m
SPEED_BOUND = 10.0  # m/s
YAW_RATE_BOUND = 100.0  # rad/s
PER_OPPONENT = 5


def bounds(k: int) -> tuple[np.ndarray, np.ndarray]:
    high = np.concatenate([[POSITION_BOUND, POSITION_BOUND, SPEED_BOUND, YAW_RATE_BOUND],
                           np.tile([POSITION_BOUND, POSITION_BOUND, SPEED_BOUND, SPEED_BOUND, 1.0], k)])
    low = -high
    low[4 + PER_OPPONENT - 1::PER_OPPONENT] = 0.0  # the masks
    return low.astype(np.float32), high.astype(np.float32)


def box_space(k: int) -> spaces.Box:
    low, high = bounds(k)
    return spaces.Box(low, high, dtype=np.float32)


def dict_space(k: int) -> spaces.Dict:
    low, high = bounds(k)
    parts = {
        "target": spaces.Box(low[0:2], high[0:2], dtype=np.float32),
        "robot": spaces.Box(low[2:4], high[2:4], dtype=np.float32),
    }
    if k:
        opp_low = low[4:].reshape(k, PER_OPPONENT)
        opp_high = high[4:].reshape(k, PER_OPPONENT)
        parts["opponents"] = spaces.Box(opp_low[:, :4], opp_high[:, :4], dtype=np.float32)
        parts["opponent_mask"] = spaces.Box(opp_low[:, 4], opp_high[:, 4], dtype=np.float32)
    return spaces.Dict(parts)


def space(kind: str, k: int):
    return box_space(k) if kind == "box" else dict_space(k)


class Observer:
    """Builds the (m, n) observations of m rows of a TrialState at once."""

    def __init__(self, k: int):
        self.k = k
        self.low, self.high = bounds(k)

    def __call__(self, state) -> np.ndarray:
        if jit.ENABLED:  # the same bits in one call (ovruf.envs.kernels.observation)
            out = np.empty((state.m, self.low.shape[0]), dtype=np.float32)
            kernels.observation(state.H, state.theta, state.omega, state.v, state.Vr, state.T, state.O,
                                state.Vo, self.low, self.high, out)
            return out
        return self.numpy(state)

    def numpy(self, state) -> np.ndarray:
        """The observations with numpy: the reference of the compiled kernel."""
        m, k = state.m, self.k
        c, s = np.cos(state.theta), np.sin(state.theta)
        out = np.zeros((m, 4 + PER_OPPONENT * k))
        dx, dy = state.T[:, 0] - state.H[:, 0], state.T[:, 1] - state.H[:, 1]
        out[:, 0] = c * dx + s * dy
        out[:, 1] = c * dy - s * dx
        out[:, 2] = state.v
        out[:, 3] = state.omega
        seen = min(k, state.O.shape[1])
        if seen:
            rel = state.O - state.H[:, None, :]
            # stable: two opponents at one distance keep the world's order
            order = np.argsort(np.hypot(rel[..., 0], rel[..., 1]), axis=1, kind="stable")[:, :seen]
            rows = np.arange(m)[:, None]
            rel = rel[rows, order]
            vel = (state.Vo - state.Vr[:, None, :])[rows, order]
            cc, ss = c[:, None], s[:, None]
            opp = out[:, 4:4 + PER_OPPONENT * seen].reshape(m, seen, PER_OPPONENT)
            opp[..., 0] = cc * rel[..., 0] + ss * rel[..., 1]
            opp[..., 1] = cc * rel[..., 1] - ss * rel[..., 0]
            opp[..., 2] = cc * vel[..., 0] + ss * vel[..., 1]
            opp[..., 3] = cc * vel[..., 1] - ss * vel[..., 0]
            opp[..., 4] = 1.0
        if not np.isfinite(out).all():
            # a diverged simulation's NaN must not leave the space: its episode ends on this step
            np.nan_to_num(out, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        return np.minimum(np.maximum(out, self.low), self.high).astype(np.float32)


def as_dict(flat: np.ndarray, k: int) -> dict[str, np.ndarray]:
    """The Dict form of (..., n) Box observations (copies: each call returns arrays of its own)."""
    lead = flat.shape[:-1]
    out = {"target": flat[..., 0:2].copy(), "robot": flat[..., 2:4].copy()}
    if k:
        opp = flat[..., 4:].reshape(*lead, k, PER_OPPONENT)
        out["opponents"] = opp[..., :4].copy()
        out["opponent_mask"] = opp[..., 4].copy()
    return out
