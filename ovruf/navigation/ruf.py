"""Conventional RUF (baseline): the ring tangent blended in linearly, no velocity, no gamma gate, no mu."""

from __future__ import annotations

import numpy as np

from ovruf.navigation.params import OVRUFParams, check_params
from ovruf.navigation.terms import as_vectors, finish_v, ring_geometry, ring_tangent


def blend(g, w, R):
    """F = finish((1 - w) A + w RV, n) inside R, else A; case 1 inside R, else 5 (and 5 at the target).

    RV uses the tie rule without velocity (clockwise), as the velocity-blind baselines must.
    """
    inside = (g.d <= R) & ~g.at_target
    case = np.where(inside, 1, 5).astype(np.int8)
    RV = ring_tangent(g)
    w2 = w[..., None]
    F = finish_v((1.0 - w2) * g.A + w2 * RV, g.N)
    return np.where(inside[..., None], F, g.A), case


def ruf(H, T, O, Vo, params: OVRUFParams | None = None):
    """Conventional RUF heading for one obstacle; reads r and R from OVRUFParams. Vo is ignored.

    w = clip((R - d) / (R - r), 0, 1): 0 at R, 1 at r and inside. Returns (F (..., 2), case (...)).
    """
    p = check_params(params, OVRUFParams)
    H, T, O, Vo = as_vectors(H, T, O, Vo)
    g = ring_geometry(H, T, O)
    # minimum(maximum()) is np.clip without its per-call overhead; the same values (R - d is never
    # -0, the one input where the two could differ).
    w = np.minimum(np.maximum((p.R - g.d) / (p.R - p.r), 0.0), 1.0)
    return blend(g, w, p.R)
