"""APF (Khatib's artificial potential field), summed over every obstacle within R."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ovruf.navigation.nearest import _obstacles
from ovruf.navigation.params import check_params, nonnegative, positive, set_field, unit
from ovruf.navigation.terms import EPS, as_vectors, stack, unit_xy


@dataclass(frozen=True)
class APFParams:
    """eta: repulsive gain (m^3, since the term is eta (1/d - 1/R) / d^2); R: influence radius (m)."""

    eta: float = field(default=0.05, metadata=unit("m^3"))
    R: float = field(default=0.8, metadata=unit("m"))

    def __post_init__(self):
        set_field(self, "eta", nonnegative("eta", self.eta))
        set_field(self, "R", positive("R", self.R))


def apf(H, T, O, Vo, params: APFParams | None = None):
    """F = unit(A + sum_i eta (1/d_i - 1/R) / d_i^2 unit(H - O_i)) over the obstacles with d_i < R.

    H, T (..., 2); O, Vo (..., K, 2) (Vo is unused: APF sees positions only). Returns F (..., 2) and
    case (...): 1 if any obstacle has d <= R, else 5 (and 5, F = 0, at the target).

    Degenerate inputs, which the spec leaves open: a robot on an obstacle (d_i <= EPS) is pushed along
    -A with d_i taken as EPS; a sum that cancels exactly (|v| <= EPS) falls back to straight away from
    the nearest obstacle, so that F stays a unit vector.
    """
    F, case, _ = apf_with_nearest(H, T, O, Vo, params)
    return F, case


def apf_with_nearest(H, T, O, Vo, params: APFParams | None = None):
    """apf(), and the index of the nearest obstacle (smallest d, ties to the lowest; -1 with no
    obstacles), which the fallback of a cancelled sum already picks."""
    p = check_params(params, APFParams)
    H, O, Vo = _obstacles(H, O, Vo)
    H, T = as_vectors(H, T)
    Hx = H[..., 0]
    Hy = H[..., 1]
    Ax, Ay, HTn = unit_xy(T[..., 0] - Hx, T[..., 1] - Hy)
    at_target = HTn <= EPS
    lead = Hx.shape
    if O.shape[-2] == 0:
        return stack(Ax, Ay), np.full(lead, 5, dtype=np.int8), np.full(lead, -1, dtype=np.int64)
    Dx = Hx[..., None] - O[..., 0]  # H - O_i, (..., K)
    Dy = Hy[..., None] - O[..., 1]
    d = np.hypot(Dx, Dy)
    apart = d > EPS
    dd = np.where(apart, d, EPS)
    nx = np.where(apart, Dx / dd, -Ax[..., None])
    ny = np.where(apart, Dy / dd, -Ay[..., None])
    active = d < p.R
    coef = np.where(active, p.eta * (1.0 / dd - 1.0 / p.R) / (dd * dd), 0.0)
    vx = Ax + (coef * nx).sum(axis=-1)
    vy = Ay + (coef * ny).sum(axis=-1)
    Ux, Uy, vn = unit_xy(vx, vy)
    near = np.argmin(d, axis=-1)[..., None]
    cancelled = vn <= EPS
    Ux = np.where(cancelled, np.take_along_axis(nx, near, axis=-1)[..., 0], Ux)
    Uy = np.where(cancelled, np.take_along_axis(ny, near, axis=-1)[..., 0], Uy)
    any_active = active.any(axis=-1) & ~at_target
    Fx = np.where(any_active, Ux, Ax)
    Fy = np.where(any_active, Uy, Ay)
    case = np.where((d <= p.R).any(axis=-1) & ~at_target, 1, 5).astype(np.int8)
    return stack(Fx, Fy), case, near[..., 0]
