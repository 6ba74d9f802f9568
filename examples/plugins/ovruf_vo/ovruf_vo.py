"""A velocity-obstacle navigation method for ovruf, installed as a package (an example plugin).

Each control step the robot considers `samples` headings spread over +-`spread` about the target
direction A. Driving at top speed along a heading u, it would meet opponent k (assumed to keep its
velocity Vo) within `horizon` seconds if the relative motion (H - O) + (v_max u - Vo) t, t in
[0, horizon], comes within the two bodies' radii plus `margin`: u is then inside that opponent's
velocity obstacle. The method takes the free heading closest to A (case 1 "clear" when that is A
itself, 2 "deviating" otherwise); when every heading is blocked (case 3) it takes the one whose
meeting comes latest and slows to `blocked_speed` of the speed law.

    ovruf methods                                  # lists vo, once the package is installed
    ovruf trials --methods vo,vo:horizon=2.5,ovruf --trials 50
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import ovruf
from ovruf.navigation import speed_law

RADII = 0.2  # m: the robot's and an opponent's radius, 0.1 m each (docs/protocol.md)
CLEAR, DEVIATING, BLOCKED = 1, 2, 3


@dataclass(frozen=True)
class VOParams:
    horizon: float = field(default=1.5, metadata={"unit": "s"})
    margin: float = field(default=0.05, metadata={"unit": "m"})
    spread: float = field(default=2.0, metadata={"unit": "rad"})
    samples: int = 41
    blocked_speed: float = 0.3

    def __post_init__(self):
        for name in ("horizon", "spread"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)}")
        if not self.margin >= 0:
            raise ValueError(f"margin: must be >= 0, got {self.margin}")
        if self.samples < 3 or self.samples % 2 == 0:
            raise ValueError(f"samples: must be an odd number >= 3 (A itself among them), got {self.samples}")
        if not 0 <= self.blocked_speed <= 1:
            raise ValueError(f"blocked_speed: must be within 0..1, got {self.blocked_speed}")


def meeting_time(H, U, O, Vo, v, horizon, reach):
    """(m, J) earliest time in [0, horizon] at which a robot at H (m, 2) moving at v (m,) along each
    heading U (m, J, 2) comes within `reach` of any opponent O, Vo (m, K, 2); inf if none does."""
    d = (H[:, None, :] - O)[:, None, :, :]  # (m, 1, K, 2) opponent to robot
    w = v[:, None, None, None] * U[:, :, None, :] - Vo[:, None, :, :]  # (m, J, K, 2) relative velocity
    a = np.sum(w * w, axis=-1)
    b = 2.0 * np.sum(d * w, axis=-1)
    c = np.sum(d * d, axis=-1) - reach * reach
    disc = b * b - 4.0 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(c <= 0, 0.0, (-b - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * a))
    hit = (c <= 0) | ((disc >= 0) & (a > 0) & (t >= 0) & (t <= horizon))
    times = np.where(hit, t, np.inf)
    return times.min(axis=-1) if times.shape[-1] else np.full(times.shape[:2], np.inf)


class VO:
    """Stateless, but written as a factory's object: factory(params, n) -> an object with step."""

    def __init__(self, params: VOParams, n: int):
        self.params = params
        self.offsets = np.linspace(-params.spread, params.spread, params.samples)  # 0 in the middle

    def reset(self, ids):
        pass

    def step(self, obs):
        p = self.params
        HT = obs.T - obs.H
        dist = np.maximum(obs.HT_norm, 1e-12)[:, None]
        A = HT / dist
        c, s = np.cos(self.offsets), np.sin(self.offsets)
        U = np.stack((A[:, None, 0] * c - A[:, None, 1] * s, A[:, None, 1] * c + A[:, None, 0] * s), axis=-1)
        v = np.full(obs.m, obs.v_max)
        when = meeting_time(obs.H, U, obs.O, obs.Vo, v, p.horizon, RADII + p.margin)  # (m, J)
        free = np.isinf(when)
        # the free heading closest to A: the smallest |offset|; none free: the latest meeting
        cost = np.where(free, np.abs(self.offsets)[None, :], np.inf)
        blocked = ~free.any(axis=1)
        pick = np.where(blocked, when.argmax(axis=1), cost.argmin(axis=1))
        rows = np.arange(obs.m)
        F = U[rows, pick]
        F[obs.HT_norm <= 1e-9] = 0.0  # on the target: no heading
        middle = p.samples // 2
        case = np.where(blocked, BLOCKED, np.where(pick == middle, CLEAR, DEVIATING))
        v_des = speed_law(F, obs.theta, obs.HT_norm, obs.v_max)
        v_des = np.where(blocked, p.blocked_speed * v_des, v_des)
        return F, v_des, case


ovruf.register_method("vo", VO, params=VOParams,
                      summary="velocity obstacles: the free heading closest to the target (an installed "
                      "plugin example)",
                      cases={CLEAR: "clear", DEVIATING: "deviating", BLOCKED: "blocked"}, replace=True)
