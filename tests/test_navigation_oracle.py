"""A scalar, plain-Python reading of docs/methods.md, written apart from ovruf.navigation, for the tests.

It uses numpy only for hypot and atan2 (on scalars), so that its floats are the library's floats and
cases can be compared exactly; the logic (branches, tie rules, fallbacks) is written out again here.
"""

import math

import numpy as np

EPS = 1e-9
TIE = 1e-9
DEGEN = 1e-6


def hyp(x, y):
    return float(np.hypot(x, y))


def sgn(x):
    return (x > 0) - (x < 0)


def terms(H, T, O, Vo, use_velocity=True):
    """A, d, HO, n, RV and gamma for one scene, with the spec's tie rules."""
    H, T, O, Vo = ((float(v[0]), float(v[1])) for v in (H, T, O, Vo))
    HTx, HTy = T[0] - H[0], T[1] - H[1]
    nHT = hyp(HTx, HTy)
    A = (HTx / nHT, HTy / nHT) if nHT > EPS else (0.0, 0.0)
    HO = (O[0] - H[0], O[1] - H[1])
    d = hyp(*HO)
    if d > EPS:
        n = ((H[0] - O[0]) / d, (H[1] - O[1]) / d)
    else:
        n = (-A[0], -A[1])
    t = (-n[1], n[0])
    tA = t[0] * A[0] + t[1] * A[1]
    tV = t[0] * Vo[0] + t[1] * Vo[1]
    if abs(tA) > TIE:
        s = sgn(tA)
    elif use_velocity and abs(tV) > TIE:
        s = -sgn(tV)
    else:
        s = -1
    RV = (s * t[0], s * t[1])
    gamma = float(np.arctan2(A[0] * HO[1] - A[1] * HO[0], A[0] * HO[0] + A[1] * HO[1]))
    return nHT, A, HO, d, n, RV, gamma


def finish(v, fb):
    m = hyp(*v)
    return (v[0] / m, v[1] / m) if m > DEGEN else fb


def ov_ruf_case_and_F(H, T, O, Vo, r=0.25, R=0.8, thr=math.pi / 4, weights=(3, 2, 3, 1), vmin=0.05):
    H, T, O, Vo = ((float(v[0]), float(v[1])) for v in (H, T, O, Vo))
    nHT, A, HO, d, n, RV, gamma = terms(H, T, O, Vo)
    if nHT <= EPS:
        return 5, (0.0, 0.0)
    interfering = RV[0] * Vo[0] + RV[1] * Vo[1] >= 0 and hyp(*Vo) >= vmin
    OT = (T[0] - O[0], T[1] - O[1])
    q = (OT[0] - HO[0], OT[1] - HO[1])
    m = hyp(*q)
    OV = (q[0] / m, q[1] / m) if m > EPS else (0.0, 0.0)
    mu = hyp(*OT) / max(nHT, EPS)
    if r < d <= R and (abs(gamma) >= thr or not interfering):
        c, v = 1, (weights[0] * A[0] + RV[0] + mu * OV[0], weights[0] * A[1] + RV[1] + mu * OV[1])
    elif r < d <= R:
        c, v = 2, (weights[1] * A[0] - RV[0] - mu * OV[0], weights[1] * A[1] - RV[1] - mu * OV[1])
    elif d <= r and not interfering:
        c, v = 3, (weights[2] * A[0] + RV[0], weights[2] * A[1] + RV[1])
    elif d <= r:
        c, v = 4, (weights[3] * A[0] - RV[0], weights[3] * A[1] - RV[1])
    else:
        return 5, A
    return c, finish(v, n)


def ruf_F(H, T, O, w_of=None, r=0.25, R=0.8):
    """RUF (w_of None: the linear ramp) or FRUF (w_of(d, |gamma|)), with the velocity-blind tie rule."""
    nHT, A, HO, d, n, RV, gamma = terms(H, T, O, (0.0, 0.0), use_velocity=False)
    if nHT <= EPS:
        return 5, (0.0, 0.0)
    if d > R:
        return 5, A
    w = min(max((R - d) / (R - r), 0.0), 1.0) if w_of is None else w_of(d, abs(gamma))
    return 1, finish(((1 - w) * A[0] + w * RV[0], (1 - w) * A[1] + w * RV[1]), n)


def test_oracle_reproduces_a_hand_worked_scene():
    # Fig. 5 scene (see test_navigation_ovruf): case 3, F = unit(3.8, -0.6).
    case, F = ov_ruf_case_and_F((0.0, 0.0), (2.0, 0.0), (0.12, 0.16), (0.0, 0.3))
    m = math.hypot(3.8, -0.6)
    assert case == 3 and abs(F[0] - 3.8 / m) < 1e-12 and abs(F[1] + 0.6 / m) < 1e-12


def test_oracle_ruf_ramp():
    # d = 0.5: w = (0.8 - 0.5) / 0.55; dead ahead without velocity: RV = (0, 1) (clockwise).
    case, F = ruf_F((0.0, 0.0), (2.0, 0.0), (0.5, 0.0))
    w = 0.3 / 0.55
    m = math.hypot(1 - w, w)
    assert case == 1 and abs(F[0] - (1 - w) / m) < 1e-12 and abs(F[1] - w / m) < 1e-12


def test_library_helpers():
    from ovruf import navigation
    from ovruf.navigation import cross, finish, rot90, unit, wrap

    assert unit((3.0, 4.0)).tolist() == [0.6, 0.8]
    assert unit((1e-10, 0.0)).tolist() == [0.0, 0.0]  # |v| <= EPS: the zero vector
    assert unit((2e-9, 0.0)).tolist() == [1.0, 0.0]
    assert rot90((1.0, 2.0)).tolist() == [-2.0, 1.0]
    assert float(cross((1.0, 0.0), (0.0, 1.0))) == 1.0 and float(cross((0.0, 1.0), (1.0, 0.0))) == -1.0
    assert finish((1e-7, 0.0), (0.0, -1.0)).tolist() == [0.0, -1.0]  # |v| <= DEGEN: the fallback
    assert finish((2e-6, 0.0), (0.0, -1.0)).tolist() == [1.0, 0.0]
    np.testing.assert_allclose(wrap([math.pi, -math.pi, 1.5 * math.pi, -0.25]),
                               [math.pi, math.pi, -0.5 * math.pi, -0.25], atol=1e-15)
    assert (navigation.EPS, navigation.TIE, navigation.DEGEN) == (EPS, TIE, DEGEN) == (1e-9, 1e-9, 1e-6)
