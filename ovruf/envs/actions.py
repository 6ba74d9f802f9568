"""What an env step's action means: its space, the normalised form, and the action held over a
control period of several control steps (EnvConfig's normalize_actions and action_repeat).

The engine (EnvCore, SingleCore) takes native actions, one per control step: a heading relative to the
robot's (rad) and a speed share in [0, 1], or two torque shares in [-1, 1]. An env step's action is
turned into those here, so that the engine's path, and with it every record and observation, is the
same whatever the options.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from ovruf.util.angles import wrap


def action_space(action_type: str, normalized: bool = False) -> spaces.Box:
    if action_type == "heading" and not normalized:
        # [heading relative to the robot's (rad), speed as a share of the top speed 0.7 m/s]
        low, high = np.array([-math.pi, 0.0], np.float32), np.array([math.pi, 1.0], np.float32)
        return spaces.Box(low, high, dtype=np.float32)
    # normalised heading and speed, or [left, right] wheel torque / limit
    return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


def shown_heading(core) -> np.ndarray:
    """(nsim,) the heading a policy was shown in the state just read (the camera's, under a perception),
    the one a heading action is relative to (EnvCore._commands)."""
    if core.single and core.task.stage is None:
        return core.now[0:1]  # SingleCore keeps the state's theta there, on either of its paths
    state = core.state
    return state.theta if state.seen is None else state.seen.theta


class ActionMap:
    """An env's actions as the engine takes them.

    native(a): the control step's action of an env step's action (n, 2) float64: under
    normalize_actions the heading's [-1, 1] onto [-pi, pi] and the speed's onto [0, 1] (each clipped
    first); where the action is an attached MethodPolicy's offer as the env gave it, the offer itself,
    so that the reference's command still applies unrounded. held(a, core): the native action of the
    next control step within the period: the same heading in the field's frame (relative to the
    heading now shown), the same speed or torques.
    """

    def __init__(self, action_type: str, normalized: bool):
        self.heading = action_type == "heading"
        self.normalized = normalized and self.heading  # torque shares are in [-1, 1] already
        self.direction = None  # (nsim,) the held heading in the field's frame, heading actions only

    def offered(self, native: np.ndarray) -> np.ndarray:
        """A MethodPolicy's offer (float32, native) as the env's action (float32)."""
        if not self.normalized:
            return native
        out = np.empty_like(native)
        out[..., 0] = native[..., 0] / np.float32(math.pi)
        out[..., 1] = native[..., 1] * np.float32(2.0) - np.float32(1.0)
        return out

    def native(self, a: np.ndarray, core) -> np.ndarray:
        if not self.normalized:
            return a
        out = np.empty_like(a)
        out[..., 0] = np.clip(a[..., 0], -1.0, 1.0) * math.pi
        out[..., 1] = (np.clip(a[..., 1], -1.0, 1.0) + 1.0) * 0.5
        ref = core.reference
        if ref.policy is not None and ref.tick == core.tick:
            rows = a.reshape(-1, 2)
            same = (rows == self.offered(ref.offered)).all(axis=1) & ref.driven
            if same.any():
                out.reshape(-1, 2)[same] = ref.offered[same]
        return out

    def hold(self, native: np.ndarray, core) -> None:
        """The period starts with this native action: remember its heading in the field's frame."""
        if self.heading:
            self.direction = shown_heading(core) + wrap(native.reshape(-1, 2)[:, 0])

    def held(self, native: np.ndarray, core) -> np.ndarray:
        if not self.heading:
            return native
        out = native.copy()
        out.reshape(-1, 2)[:, 0] = wrap(self.direction - shown_heading(core))
        return out
