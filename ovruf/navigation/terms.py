"""Helpers and the shared ring terms of docs/methods.md ("Helpers", "Terms").

Public helpers take vectors of shape (..., 2). The ring terms are computed on separate x and y
component arrays: for a thousand robots, numpy's per-call overhead dominates, and working on
components avoids the reductions and temporaries of `np.linalg.norm` and friends.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# wrap lives in ovruf.util.angles (the controller needs it without this package); re-exported here
from ovruf.util.angles import wrap as wrap

EPS = 1e-9  # below this a length is zero (unit() returns the zero vector)
TIE = 1e-9  # below this |t . A| (or |t . Vo|) is a tie in the choice of side
DEGEN = 1e-6  # below this a weighted sum has cancelled and finish() falls back


def as_vectors(*arrays) -> list[np.ndarray]:
    """float64 arrays of shape (..., 2), broadcast against each other."""
    out = [np.asarray(a, dtype=np.float64) for a in arrays]
    for a in out:
        if a.ndim == 0 or a.shape[-1] != 2:
            raise ValueError(f"expected 2-D vectors of shape (..., 2), got shape {a.shape}")
    shape = out[0].shape
    if all(a.shape == shape for a in out):
        return out  # the batch's equal shapes: broadcast_arrays would only make read-only views
    return list(np.broadcast_arrays(*out))


def unit_xy(x, y, eps=EPS):
    """(x, y) / |(x, y)| where the length exceeds eps, else the zero vector; also returns the length."""
    n = np.hypot(x, y)
    ok = n > eps
    safe = np.where(ok, n, 1.0)
    return np.where(ok, x / safe, 0.0), np.where(ok, y / safe, 0.0), n


def unit(v) -> np.ndarray:
    """v / |v| if |v| > EPS, else the zero vector."""
    (v,) = as_vectors(v)
    x, y, _ = unit_xy(v[..., 0], v[..., 1])
    return np.stack((x, y), axis=-1)


def rot90(v) -> np.ndarray:
    """The counter-clockwise quarter turn (-v_y, v_x)."""
    (v,) = as_vectors(v)
    return np.stack((-v[..., 1], v[..., 0]), axis=-1)


def cross(a, b) -> np.ndarray:
    """The scalar cross product a_x b_y - a_y b_x."""
    a, b = as_vectors(a, b)
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def finish(v, fallback) -> np.ndarray:
    """v / |v| if |v| > DEGEN, else the fallback (broadcast)."""
    v, fb = as_vectors(v, fallback)
    return finish_v(v, fb)


class Ring(NamedTuple):
    """The terms every ring method shares, for one broadcast batch shape: as components, which the
    case tests read, and as (..., 2) arrays, on which the methods blend and finish with one numpy
    call for both components."""

    HTn: np.ndarray  # |HT|
    at_target: np.ndarray  # |HT| <= EPS: F is zero and the case is 5
    Ax: np.ndarray  # A = unit(HT)
    Ay: np.ndarray
    HOx: np.ndarray  # HO = O - H
    HOy: np.ndarray
    d: np.ndarray  # |HO|
    nx: np.ndarray  # n = unit(H - O), or -A when the robot sits on the obstacle
    ny: np.ndarray
    A: np.ndarray  # (..., 2)
    N: np.ndarray  # (..., 2)
    HO: np.ndarray  # (..., 2)


def ring_geometry(H, T, O) -> Ring:
    """A, HO, d and the outward normal n (docs/methods.md "Terms") from (..., 2) arrays of one shape.

    Each unit vector is a division masked by its length test into the fallback: the same quotients
    as unit(), both components in one numpy call."""
    HT = T - H
    HTn = np.hypot(HT[..., 0], HT[..., 1])
    A = np.divide(HT, HTn[..., None], out=np.zeros(HT.shape), where=(HTn > EPS)[..., None])
    HO = O - H
    d = np.hypot(HO[..., 0], HO[..., 1])
    # H - O is exactly -(O - H) in IEEE arithmetic, so -HO / d is unit(H - O) to the bit.
    N = np.divide(-HO, d[..., None], out=-A, where=(d > EPS)[..., None])
    return Ring(HTn, HTn <= EPS, A[..., 0], A[..., 1], HO[..., 0], HO[..., 1], d, N[..., 0], N[..., 1],
                A, N, HO)


def finish_v(v, fallback) -> np.ndarray:
    """finish(v, fallback) on (..., 2) arrays of one shape: v / |v| if |v| > DEGEN, else the fallback."""
    n = np.hypot(v[..., 0], v[..., 1])
    return np.divide(v, n[..., None], out=np.array(fallback, dtype=np.float64), where=(n > DEGEN)[..., None])


def ring_side(g: Ring, Vox=None, Voy=None) -> np.ndarray:
    """s, the sign that turns the tangent t = rot90(n) toward the target.

    The tie (obstacle dead ahead or behind, |t . A| <= TIE) goes to the side away from the
    obstacle's motion when a velocity is given (OV-RUF), and clockwise (-1) otherwise. RUF and FRUF
    pass no velocity: their tie rule skips the velocity line.
    """
    # t = (-n_y, n_x); t . A = n_x A_y - n_y A_x (the same float as -n_y A_x + n_x A_y).
    tA = g.nx * g.Ay - g.ny * g.Ax
    if Vox is None:
        fallback = -1.0
    else:
        tV = g.nx * Voy - g.ny * Vox
        fallback = np.where(np.abs(tV) > TIE, -np.sign(tV), -1.0)
    return np.where(np.abs(tA) > TIE, np.sign(tA), fallback)


def ring_tangent(g: Ring, Vox=None, Voy=None) -> np.ndarray:
    """RV = s t, the ring tangent t = rot90(n) = (-n_y, n_x) turned toward the target by ring_side's
    s (..., 2)."""
    s = ring_side(g, Vox, Voy)
    return stack(-s * g.ny, s * g.nx)


def gamma_xy(g: Ring) -> np.ndarray:
    """gamma = atan2(cross(A, HO), A . HO), in (-pi, pi]."""
    return np.arctan2(g.Ax * g.HOy - g.Ay * g.HOx, g.Ax * g.HOx + g.Ay * g.HOy)


def stack(x, y) -> np.ndarray:
    """np.stack((x, y), axis=-1) for x, y of one shape, without np.stack's per-call overhead."""
    x = np.asarray(x)
    y = np.asarray(y)
    if x.shape != y.shape or x.dtype != y.dtype:
        return np.stack((x, y), axis=-1)
    out = np.empty((*x.shape, 2), dtype=x.dtype)
    out[..., 0] = x
    out[..., 1] = y
    return out
