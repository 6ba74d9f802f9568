"""The `pursue` opponents (docs/protocol.md, "Opponent behaviour"): each heads for the robot (in a
team's trial, for the nearest of our robots, judged afresh every control step).

Each opponent moves at its first segment's speed (the scene's own draw) along a heading that turns
toward the robot's current centre, read from MuJoCo, at up to 2 rad/s; it starts along its first
segment's heading. Where its next setpoint would leave the box the scripted paths keep to (0.15 m
inside the field), the velocity's outward component is removed. Pursuers do not avoid each other.

An opponent's own position is its servo setpoint, which moves on at the commanded velocity between
control steps (WorldView.set_opponent_targets), so it is integrated here: the body tracks it within
about a centimetre, and the speed and turn-rate limits hold exactly for what the servos are told.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ovruf.protocol import FIELD
from ovruf.scenes.draw import REFLECT_MARGIN
from ovruf.util.angles import wrap


@dataclass(frozen=True)
class PursueParams:
    """turn_rate (rad/s): the heading's largest change per second; margin (m): the box's distance
    inside the field's edges."""

    turn_rate: float = field(default=2.0, metadata={"unit": "rad/s"})
    margin: float = field(default=REFLECT_MARGIN, metadata={"unit": "m"})

    def __post_init__(self):
        if not (math.isfinite(self.turn_rate) and self.turn_rate > 0):
            raise ValueError(f"turn_rate: must be > 0, got {self.turn_rate}")
        if not (math.isfinite(self.margin) and self.margin >= 0):
            raise ValueError(f"margin: must be >= 0, got {self.margin}")


def opening_moves(scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each opponent's start (K, 2), speed (K,) and heading (K,), from its first segment (a path
    with none stands: speed 0)."""
    k = scenario.n_opponents
    start = np.zeros((k, 2))
    speed = np.zeros(k)
    heading = np.zeros(k)
    for i, path in enumerate(scenario.opponents):
        start[i] = path.start
        if path.segments:
            vx, vy = path.segments[0].velocity
            speed[i] = math.hypot(vx, vy)
            heading[i] = math.atan2(vy, vx)
    return start, speed, heading


def keep_inside(pos: np.ndarray, vel: np.ndarray, dt: float, lo, hi) -> np.ndarray:
    """vel without its components that would carry pos + vel dt out of the box [lo, hi] (in place)."""
    nxt = pos + vel * dt
    for axis in (0, 1):
        v = vel[..., axis]
        out = ((nxt[..., axis] > hi[axis]) & (v > 0)) | ((nxt[..., axis] < lo[axis]) & (v < 0))
        v[out] = 0.0
    return vel


class PursueOpponents:
    """Turn-rate-limited pursuit of the robot, over every active slot at once."""

    name = "pursue"

    def __init__(self, setup, params: PursueParams | None = None):
        self.params = params or PursueParams()
        self.dt = setup.dt
        nsim, k = setup.nsim, setup.k
        self.setpoint = np.zeros((nsim, k, 2))
        self.heading = np.zeros((nsim, k))
        self.speed = np.zeros((nsim, k))
        m = self.params.margin
        (x0, x1), (y0, y1) = FIELD
        self.lo, self.hi = (x0 + m, y0 + m), (x1 - m, y1 - m)
        self.max_turn = self.params.turn_rate * setup.dt  # rad per control step

    def initialize_episode(self, slots, scenes, seeds) -> np.ndarray:
        start = np.zeros((len(slots), self.setpoint.shape[1], 2))
        for j, (s, scene) in enumerate(zip(slots.tolist(), scenes, strict=True)):
            moves = scene.parts.get(self.name)
            if moves is None:
                moves = scene.parts[self.name] = opening_moves(scene.scenario)
            start[j], self.speed[s], self.heading[s] = moves
        self.setpoint[slots] = start
        return start

    def command(self, state):
        sel = state.sel
        pos = self.setpoint[sel].copy()  # sel may be a slice: a view the update below would move on
        d = state.H[:, None, :] - pos
        team = getattr(state, "team_H", None)  # a team's trial: each opponent chases its nearest robot
        if team is not None:
            to = team[:, None, :, :] - pos[:, :, None, :]  # (m, K, N, 2)
            nearest = np.argmin(np.hypot(to[..., 0], to[..., 1]), axis=2)  # (m, K), ties to the lower index
            d = np.take_along_axis(to, nearest[..., None, None], axis=2)[:, :, 0]
        turn = wrap(np.arctan2(d[..., 1], d[..., 0]) - self.heading[sel])
        heading = wrap(self.heading[sel] + np.clip(turn, -self.max_turn, self.max_turn))
        speed = self.speed[sel]
        vel = np.stack((speed * np.cos(heading), speed * np.sin(heading)), axis=-1)
        keep_inside(pos, vel, self.dt, self.lo, self.hi)
        self.heading[sel] = heading
        self.setpoint[sel] = pos + vel * self.dt
        return pos, vel

    def end_episode(self, slot: int) -> None:
        pass
