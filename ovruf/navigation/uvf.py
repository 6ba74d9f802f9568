"""UVF, the univector field of the robot-soccer literature (Kim et al. 2001; Lim et al. 2008)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ovruf.navigation.params import check_params, nonnegative, positive, set_field, unit
from ovruf.navigation.terms import EPS, as_vectors, ring_geometry, stack, unit_xy


@dataclass(frozen=True)
class UVFParams:
    """k0: look-ahead of the virtual obstacle (s); d_min: full-avoidance radius (m, the ring's r);
    delta: width of the Gaussian blend (m); R: radius inside which the step is labelled case 1 (m)."""

    k0: float = field(default=0.5, metadata=unit("s"))
    d_min: float = field(default=0.25, metadata=unit("m"))
    delta: float = field(default=0.2, metadata=unit("m"))
    R: float = field(default=0.8, metadata=unit("m"))

    def __post_init__(self):
        set_field(self, "k0", nonnegative("k0", self.k0))
        set_field(self, "d_min", nonnegative("d_min", self.d_min))
        set_field(self, "delta", positive("delta", self.delta))
        set_field(self, "R", positive("R", self.R))


def uvf(H, T, O, Vo, Vr, params: UVFParams | None = None):
    """UVF heading for one obstacle (the caller picks the nearest: see answer_nearest).

    O' = O + s, s = k0 (Vo - Vr) shortened to length d when |s| > d; phi_AUF = angle(H - O');
    phi = phi_A + G wrap(phi_AUF - phi_A), G = 1 if d <= d_min else exp(-(d - d_min)^2 / (2 delta^2)).
    Returns F (..., 2) = (cos phi, sin phi) and case (...): 1 if d <= R, else 5 (5 and F = 0 at the
    target). Where H == O' the avoidance direction falls back to unit(H - O) (or -A on the obstacle).
    """
    p = check_params(params, UVFParams)
    H, T, O, Vo, Vr = as_vectors(H, T, O, Vo, Vr)
    Hx = H[..., 0]
    Hy = H[..., 1]
    g = ring_geometry(H, T, O)
    sx = p.k0 * (Vo[..., 0] - Vr[..., 0])
    sy = p.k0 * (Vo[..., 1] - Vr[..., 1])
    sn = np.hypot(sx, sy)
    long = sn > g.d
    scale = np.where(long, g.d / np.where(long, sn, 1.0), 1.0)
    qx = Hx - (O[..., 0] + sx * scale)  # H - O'
    qy = Hy - (O[..., 1] + sy * scale)
    bx, by, qn = unit_xy(qx, qy)
    bx = np.where(qn > EPS, bx, g.nx)
    by = np.where(qn > EPS, by, g.ny)
    # wrap(phi_AUF - phi_A) is the signed angle from A to b; atan2 gives it in [-pi, pi], and -pi
    # (from a signed zero) is moved to pi to keep the spec's (-pi, pi].
    turn = np.arctan2(g.Ax * by - g.Ay * bx, g.Ax * bx + g.Ay * by)
    turn = np.where(turn == -np.pi, np.pi, turn)
    gain = np.where(g.d <= p.d_min, 1.0, np.exp(-np.square(g.d - p.d_min) / (2.0 * p.delta**2)))
    # F = A turned by G * turn: the same as (cos phi, sin phi) without forming phi_A = angle(A).
    c = np.cos(gain * turn)
    s = np.sin(gain * turn)
    Fx = g.Ax * c - g.Ay * s
    Fy = g.Ay * c + g.Ax * s
    # A is unit to an ulp; keep F exactly as unit as the others. At the target A is zero, so F is
    # the zero vector of unit_xy, +0.0 in both components.
    Fx, Fy, _ = unit_xy(Fx, Fy)
    case = np.where((g.d <= p.R) & ~g.at_target, 1, 5).astype(np.int8)
    return stack(Fx, Fy), case
