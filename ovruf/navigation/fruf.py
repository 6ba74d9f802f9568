"""FRUF (baseline): RUF with the gain w from a Mamdani fuzzy system of d and |gamma|.

The system is evaluated in vectorised numpy, with the spec's discrete centroid over the 101 points
of linspace(0, 1, 101). skfuzzy.control builds the same system; the tests use it as the oracle.
"""

from __future__ import annotations

import math

import numpy as np

from ovruf.navigation.params import OVRUFParams, check_params
from ovruf.navigation.ruf import blend
from ovruf.navigation.terms import as_vectors, gamma_xy, ring_geometry

W_UNIVERSE = np.linspace(0.0, 1.0, 101)


def trap(x, a, b, c, d):
    """trap(a, b, c, d)(x) = max(0, min((x - a)/(b - a), 1, (d - x)/(d - c))).

    a == b is a left shoulder (1 from a on, 0 below); c == d a right shoulder (1 up to d, 0 above).
    Either may be inf. tri(a, b, c) is trap(a, b, b, c).
    """
    x = np.asarray(x, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        left = np.where(x >= a, 1.0, 0.0) if a == b else (x - a) / (b - a)
        right = np.where(x <= d, 1.0, 0.0) if c == d else (d - x) / (d - c)
    return np.maximum(0.0, np.minimum(np.minimum(left, 1.0), right))


# Output terms on the discrete universe; they do not depend on r and R.
_LOW = trap(W_UNIVERSE, 0.0, 0.0, 0.0, 0.5)
_MID = trap(W_UNIVERSE, 0.25, 0.5, 0.5, 0.75)
_HIGH = trap(W_UNIVERSE, 0.5, 1.0, 1.0, 1.0)


# The six input terms as rows: near, medium, far of d; front, oblique, side of g = |gamma|. Each row
# is trap(a, b, c, d) as in trap(), evaluated for all six rows at once (one numpy call per step of
# trap instead of six). Shoulder rows (a == b: near, front; c == d: far, side) take the 0/1 branch;
# their ramp denominators are set to 1 (and far's infinite ends to 0) only so that the unused
# ramp values stay finite and warning-free: they are overwritten.
# Rule table (AND = min), aggregated per output term (max):
#            front  oblique  side
#   near     high   high     mid
#   medium   high   mid      low
#   far      mid    low      low
# Row pairs (input term, angle term) of each rule, three per output term (high, mid, low), in the
# order they are folded with max.
_RULE_D = np.array([0, 0, 1, 0, 1, 2, 1, 2, 2])
_RULE_G = np.array([3, 4, 3, 5, 4, 3, 5, 4, 5])


def _term_table(r, R):
    m = 0.5 * (r + R)
    third = math.pi / 3
    terms = ((0.0, 0.0, r, m), (r, m, m, R), (m, R, math.inf, math.inf),
             (0.0, 0.0, math.pi / 8, third), (math.pi / 8, third, third, math.pi / 2),
             (third, math.pi / 2, math.pi, math.pi))
    a = np.array([[t[0]] for t in terms])
    ba = np.array([[t[1] - t[0] if t[0] != t[1] else 1.0] for t in terms])
    d = np.array([[t[3] if t[2] != t[3] else 0.0] for t in terms])
    dc = np.array([[t[3] - t[2] if t[2] != t[3] else 1.0] for t in terms])
    lo = [(i, t[0]) for i, t in enumerate(terms) if t[0] == t[1]]  # left shoulders
    hi = [(i, t[3]) for i, t in enumerate(terms) if t[2] == t[3]]  # right shoulders
    return a, ba, d, dc, lo, hi


_TABLES: dict[tuple, tuple] = {}


def _memberships(d, g, r, R) -> np.ndarray:
    """The six input terms' memberships, (6, N): trap() of each row's (a, b, c, d), the same
    operations in the same order (the shoulder's min with 1 is of 0 or 1, so it changes nothing)."""
    table = _TABLES.get((r, R))
    if table is None:
        table = _TABLES[(r, R)] = _term_table(r, R)
    a, ba, dd, dc, lo, hi = table
    X = np.empty((6, d.shape[0]))
    X[:3] = d
    X[3:] = g
    left = (X - a) / ba
    for i, edge in lo:
        left[i] = X[i] >= edge
    right = (dd - X) / dc
    for i, edge in hi:
        right[i] = X[i] <= edge
    return np.maximum(0.0, np.minimum(np.minimum(left, 1.0), right))


def fuzzy_gain(d, g, r: float = 0.25, R: float = 0.8) -> np.ndarray:
    """The FRUF gain w in [0, 1] for distances d and angles g = |gamma| (arrays that broadcast)."""
    d = np.asarray(d, dtype=np.float64)
    g = np.asarray(g, dtype=np.float64)
    if d.shape != g.shape:
        d, g = np.broadcast_arrays(d, g)
    shape = d.shape
    d = d.reshape(-1)
    g = g.reshape(-1)
    M = _memberships(d, g, float(r), float(R))
    mn = np.minimum
    mx = np.maximum
    rules = mn(M[_RULE_D], M[_RULE_G])  # (9, N): high's three rules, then mid's, then low's
    rules = rules.reshape(3, 3, -1)
    high, mid, low = mx(mx(rules[:, 0], rules[:, 1]), rules[:, 2])
    # Implication = min (clip each output term at its strength), aggregation = max: (N, 101), in
    # two preallocated buffers (the (N, 101) temporaries are most of the cost at a few hundred rows).
    agg = mn(low[:, None], _LOW)
    tmp = mn(mid[:, None], _MID)
    mx(agg, tmp, out=agg)
    mn(high[:, None], _HIGH, out=tmp)
    mx(agg, tmp, out=agg)
    # Row-wise numpy sums, not a BLAS matmul: the same bits for a row whatever the batch size or the
    # number of BLAS threads (repeatable records).
    den = agg.sum(axis=1)
    num = np.multiply(agg, W_UNIVERSE, out=tmp).sum(axis=1)
    fired = den > 0.0
    w = np.where(fired, num / np.where(fired, den, 1.0), 0.0)  # w = 0 if nothing fires
    return w.reshape(shape)


def fruf(H, T, O, Vo, params: OVRUFParams | None = None):
    """FRUF heading for one obstacle; reads r and R from OVRUFParams. Vo is ignored.

    Returns (F (..., 2), case (...)): case 1 inside R, else 5, as for RUF.
    """
    p = check_params(params, OVRUFParams)
    H, T, O, Vo = as_vectors(H, T, O, Vo)
    g = ring_geometry(H, T, O)
    inside = g.d <= p.R
    w = np.zeros_like(g.d)
    if inside.any():
        # Only the robots inside R need the fuzzy system; outside it F = A whatever w is.
        w[inside] = fuzzy_gain(g.d[inside], np.abs(gamma_xy(g)[inside]), p.r, p.R)
    return blend(g, w, p.R)
