"""Several obstacles: the ring methods and UVF answer to the nearest one (docs/methods.md)."""

from __future__ import annotations

import numpy as np

from ovruf.navigation.terms import as_vectors, stack, unit_xy


def _obstacles(H, O, Vo):
    H = np.asarray(H, dtype=np.float64)
    O = np.asarray(O, dtype=np.float64)
    Vo = np.asarray(Vo, dtype=np.float64)
    if (H.ndim == 2 and O.ndim == 3 and O.shape == Vo.shape and O.shape[0] == H.shape[0]
            and H.shape[1] == 2 and O.shape[2] == 2):
        return H, O, Vo  # the batch's (n, 2), (n, K, 2), (n, K, 2): nothing to broadcast
    if H.ndim < 1 or H.shape[-1] != 2:
        raise ValueError(f"H: expected shape (..., 2), got {H.shape}")
    for name, a in (("O", O), ("Vo", Vo)):
        if a.ndim < 2 or a.shape[-1] != 2:
            raise ValueError(f"{name}: expected shape (..., K, 2), got {a.shape}")
    lead = np.broadcast_shapes(H.shape[:-1], O.shape[:-2], Vo.shape[:-2])
    K = np.broadcast_shapes(O.shape[-2:-1], Vo.shape[-2:-1])
    O = np.broadcast_to(O, (*lead, *K, 2))
    Vo = np.broadcast_to(Vo, (*lead, *K, 2))
    H = np.broadcast_to(H, (*lead, 2))
    return H, O, Vo


def nearest_obstacle(H, O, Vo):
    """The nearest obstacle (smallest d; ties to the lowest index).

    H (..., 2); O, Vo (..., K, 2). Returns O_n (..., 2), Vo_n (..., 2) and index (...) int. With
    K == 0 the index is -1 and O_n, Vo_n are NaN: callers must treat -1 as "no obstacle"
    (answer_nearest does: F = A, case 5).
    """
    return _nearest(*_obstacles(H, O, Vo))


def _nearest(H, O, Vo):
    """nearest_obstacle on inputs that _obstacles has already checked and broadcast."""
    lead = H.shape[:-1]
    if O.shape[-2] == 0:
        nan = np.full((*lead, 2), np.nan)
        return nan, nan.copy(), np.full(lead, -1, dtype=np.int64)
    # hypot, as in the terms: squared distances could order two near-equal d differently.
    d = np.hypot(O[..., 0] - H[..., None, 0], O[..., 1] - H[..., None, 1])
    index = np.argmin(d, axis=-1)  # argmin returns the first minimum: ties go to the lowest index
    if len(lead) == 1:
        # The picked rows by flat index: take() on (n K, 2) is cheaper than O[rows, index].
        K = O.shape[1]
        flat = index + K * np.arange(lead[0])
        return O.reshape(-1, 2).take(flat, axis=0), Vo.reshape(-1, 2).take(flat, axis=0), index
    pick = index[..., None, None]
    O_n = np.take_along_axis(O, pick, axis=-2)[..., 0, :]
    Vo_n = np.take_along_axis(Vo, pick, axis=-2)[..., 0, :]
    return O_n, Vo_n, index


def answer_nearest(method, H, T, O, Vo, params=None, Vr=None):
    """Run a one-obstacle method (ov_ruf, ruf, fruf, or uvf when Vr is given) on the nearest obstacle.

    H, T (..., 2); O, Vo (..., K, 2). Returns F (..., 2), case (...) and obstacle (...): the index of
    the obstacle answered to, -1 where the case is 5 (none). K == 0 gives F = A and case 5.
    """
    H, O, Vo = _obstacles(H, O, Vo)
    T = np.asarray(T, dtype=np.float64)
    if T.shape != H.shape:  # as_vectors returns equal shapes as they are: skip its checks then
        H, T = as_vectors(H, T)
    lead = H.shape[:-1]
    if O.shape[-2] == 0:
        Ax, Ay, _ = unit_xy(T[..., 0] - H[..., 0], T[..., 1] - H[..., 1])
        return stack(Ax, Ay), np.full(lead, 5, dtype=np.int8), np.full(lead, -1, dtype=np.int64)
    O_n, Vo_n, index = _nearest(H, O, Vo)
    if Vr is None:
        F, case = method(H, T, O_n, Vo_n, params)
    else:
        F, case = method(H, T, O_n, Vo_n, Vr, params)
    return F, case, np.where(case == 5, -1, index)
