"""OV-RUF, paper eq. 5, exactly as docs/methods.md fixes it: one obstacle, any broadcast batch shape."""

from __future__ import annotations

import numpy as np

from ovruf.navigation.params import OVRUFParams, check_params
from ovruf.navigation.terms import EPS, as_vectors, finish_v, gamma_xy, ring_geometry, ring_tangent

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
    Vox, Voy = Vo[..., 0], Vo[..., 1]
    # The terms on (..., 2) arrays: both components in one numpy call, the same element operations.
    g = ring_geometry(H, T, O)

    RV = ring_tangent(g, Vox, Voy)
    RVVo = RV * Vo
    interfering = (RVVo[..., 0] + RVVo[..., 1] >= 0.0) & (np.hypot(Vox, Voy) >= p.interference_min_speed)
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
    OT = T - O
    V = OT - g.HO
    Vn = np.hypot(V[..., 0], V[..., 1])
    OV = np.divide(V, Vn[..., None], out=np.zeros(V.shape), where=(Vn > EPS)[..., None])
    mu = np.hypot(OT[..., 0], OT[..., 1]) / np.maximum(g.HTn, EPS)

    wA = _weights(p.weights)[case][..., None]
    sRV = _SIGN_RV[case][..., None]
    sOV = (_SIGN_OV[case] * mu)[..., None]
    F = finish_v(wA * g.A + sRV * RV + sOV * OV, g.N)
    return np.where((case == 5)[..., None], g.A, F), case


def _weights(w) -> np.ndarray:
    """The weights of A indexed by case, (0, w1..w4, 1), built once per distinct weights tuple."""
    table = _WEIGHTS.get(w)
    if table is None:
        table = _WEIGHTS[w] = np.array((0.0, *w, 1.0))
    return table


_WEIGHTS: dict[tuple, np.ndarray] = {}
