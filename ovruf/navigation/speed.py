"""The speed law shared by every method but ORCA (docs/methods.md "Speed law")."""

from __future__ import annotations

import numpy as np

from ovruf.protocol import V_MAX

SLOW_RADIUS = 0.5  # m: inside it the robot slows down toward the target
MIN_FRACTION = 0.3  # the slow-down never goes below 30 % of v_max


def speed_law(F, theta, HT_norm, v_max: float = V_MAX) -> np.ndarray:
    """v_des = v_max * clip(|HT| / 0.5, 0.3, 1) * max(cos e, 0), e = wrap(angle(F) - theta).

    F (..., 2) unit (or zero), theta (...) robot yaw (rad), HT_norm (...) distance to target (m).
    cos e is computed as F . (cos theta, sin theta), the same number for a unit F without an atan2;
    a zero F (robot on its target) gives v_des = 0, where angle(F) would be undefined.
    """
    F = np.asarray(F, dtype=np.float64)
    theta = np.asarray(theta, dtype=np.float64)
    cos_e = F[..., 0] * np.cos(theta) + F[..., 1] * np.sin(theta)
    # np.clip without its per-call overhead (the same values: the lower bound is not zero).
    slow = np.minimum(np.maximum(np.asarray(HT_norm, dtype=np.float64) / SLOW_RADIUS, MIN_FRACTION), 1.0)
    return v_max * slow * np.maximum(cos_e, 0.0)
