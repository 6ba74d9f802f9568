"""OV-RUF, paper eq. 5, exactly as NAVIGATION.md fixes it: one obstacle, any broadcast batch shape."""

from __future__ import annotations

import numpy as np

from .params import OVRUFParams, check_params
from .terms import EPS, as_vectors, finish_xy, gamma_xy, ring_geometry, ring_side, stack, unit_xy

# Coefficients of A, RV and mu*OV in F, indexed by case (index 0 unused). Case 5 is F = A; it is
# patched in afterwards so that finish() never renormalises A.
_SIGN_RV = np.array([0.0, 1.0, -1.0, 1.0, -1.0, 0.0])  # RV' = -RV in cases 2 and 4
_SIGN_OV = np.array([0.0, 1.0, -1.0, 0.0, 0.0, 0.0])  # +mu OV in case 1, -mu OV in case 2


def ov_ruf(H, T, O, Vo, params: OVRUFParams | None = None):
    """OV-RUF heading for one obstacle.

    H robot centre, T target, O obstacle centre, Vo obstacle velocity: arrays of shape (..., 2) that
    broadcast. Returns F (..., 2), unit vectors (zero only where |HT| <= EPS), and case (...) int8 in
    1..5.
    """
    p = check_params(params, OVRUFParams)
    H, T, O, Vo = as_vectors(H, T, O, Vo)
    Tx, Ty, Ox, Oy = T[..., 0], T[..., 1], O[..., 0], O[..., 1]
    Vox, Voy = Vo[..., 0], Vo[..., 1]
    g = ring_geometry(H[..., 0], H[..., 1], Tx, Ty, Ox, Oy)

    s = ring_side(g, Vox, Voy)
    RVx = -s * g.ny  # RV = s t, t = rot90(n) = (-n_y, n_x)
    RVy = s * g.nx
    interfering = (RVx * Vox + RVy * Voy >= 0.0) & (np.hypot(Vox, Voy) >= p.interference_min_speed)
    on_path = np.abs(gamma_xy(g)) < p.gamma_threshold

    inner = g.d <= p.r
    ring = ~inner & (g.d <= p.R)
    case = np.where(
        inner,
        np.where(interfering, 4, 3),
        np.where(ring, np.where(on_path & interfering, 2, 1), 5),
    ).astype(np.int8)
    case[g.at_target] = 5

    # OV = unit(OT - HO), mu = |OT| / max(|HT|, EPS).
    OTx = Tx - Ox
    OTy = Ty - Oy
    OVx, OVy, _ = unit_xy(OTx - g.HOx, OTy - g.HOy)
    OTn = np.hypot(OTx, OTy)
    mu = OTn / np.maximum(g.HTn, EPS)

    weights = np.array((0.0, *p.weights, 1.0))
    wA = weights[case]
    sRV = _SIGN_RV[case]
    sOV = _SIGN_OV[case] * mu
    Fx, Fy = finish_xy(wA * g.Ax + sRV * RVx + sOV * OVx, wA * g.Ay + sRV * RVy + sOV * OVy, g.nx, g.ny)
    free = case == 5
    Fx = np.where(free, g.Ax, Fx)
    Fy = np.where(free, g.Ay, Fy)
    return stack(Fx, Fy), case
