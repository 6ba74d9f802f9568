"""A navigation method as a plugin file: OV-RUF's heading, braking when an opponent is close ahead.

    ovruf trials --plugin examples/plugins/brake.py --methods brake,brake:distance=0.4,ovruf --trials 50
    ovruf methods --plugin examples/plugins/brake.py

The heading is OV-RUF's (the nearest opponent's ring field); the speed is the usual speed law, cut
to `factor` of it while any opponent is within `distance` of the robot and within `cone` of its
heading. With factor = 1 it never brakes and drives exactly as ovruf does.
"""

from dataclasses import dataclass, field

import numpy as np

import ovruf
from ovruf.navigation import answer_nearest, ov_ruf, speed_law


@dataclass(frozen=True)
class BrakeParams:
    distance: float = field(default=0.6, metadata={"unit": "m"})
    cone: float = field(default=0.6, metadata={"unit": "rad"})
    factor: float = 0.2

    def __post_init__(self):
        # the same kind of message as the built-in methods' parameters: "<field>: <why>"
        if not self.distance > 0:
            raise ValueError(f"distance: must be > 0, got {self.distance}")
        if not 0 < self.cone <= np.pi:
            raise ValueError(f"cone: must be in (0, pi], got {self.cone}")
        if not 0 <= self.factor <= 1:
            raise ValueError(f"factor: must be within 0..1, got {self.factor}")


BRAKING, CRUISING = 1, 2


def brake(obs, params):
    """F from OV-RUF; v_des from the speed law, times `factor` where an opponent is close ahead."""
    F, _, _ = answer_nearest(ov_ruf, obs.H, obs.T, obs.O, obs.Vo)
    ahead_x, ahead_y = np.cos(obs.theta), np.sin(obs.theta)
    rel = obs.O - obs.H[:, None, :]  # (m, K, 2) robot to each opponent
    d = np.hypot(rel[..., 0], rel[..., 1])
    along = rel[..., 0] * ahead_x[:, None] + rel[..., 1] * ahead_y[:, None]
    ahead = along >= np.cos(params.cone) * d
    braking = (ahead & (d <= params.distance)).any(axis=1)
    v_des = speed_law(F, obs.theta, obs.HT_norm, obs.v_max)
    v_des = np.where(braking, params.factor * v_des, v_des)
    return F, v_des, np.where(braking, BRAKING, CRUISING)


ovruf.register_method("brake", brake, params=BrakeParams,
                      summary="OV-RUF's heading, braking when an opponent is close ahead (a plugin example)",
                      cases={BRAKING: "braking", CRUISING: "cruising"}, replace=True)
