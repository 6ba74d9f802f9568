"""OV-RUF against hand-worked scenes (the paper's Figs. 2 to 6), properties, and its parameters.

Every scene: robot H = (0, 0), target T = (2, 0), so HT = (2, 0), |HT| = 2, A = (1, 0), unless said.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_navigation_oracle import ov_ruf_case_and_F

from ovruf.navigation import OVRUFParams, ov_ruf

H0 = (0.0, 0.0)
T0 = (2.0, 0.0)


def unit2(x, y):
    m = math.hypot(x, y)
    return np.array([x / m, y / m])


def check(O, Vo, expected_case, expected_F, H=H0, T=T0, params=None):
    F, case = ov_ruf(H, T, O, Vo, params)
    assert int(case) == expected_case
    np.testing.assert_allclose(F, expected_F, rtol=0, atol=1e-12)


def test_case1_obstacle_off_the_path():  # Fig. 2
    # O = (0.3, 0.4): HO = (0.3, 0.4), d = 0.5 in (r, R]; gamma = atan2(0.4, 0.3) = 53.1 deg >= 45 deg.
    # n = unit(H - O) = (-0.6, -0.8); t = rot90(n) = (0.8, -0.6); t . A = 0.8 > 0, so s = +1, RV = t.
    # OT = T - O = (1.7, -0.4); OT - HO = (1.4, -0.8), |.| = sqrt(2.6); mu = |OT| / |HT| = sqrt(3.05) / 2.
    # F ~ 3A + RV + mu OV = (3 + 0.8 + mu 1.4 / sqrt(2.6), -0.6 - mu 0.8 / sqrt(2.6)) = (4.5582, -1.0332).
    mu = math.sqrt(3.05) / 2
    expected = unit2(3.8 + mu * 1.4 / math.sqrt(2.6), -0.6 - mu * 0.8 / math.sqrt(2.6))
    np.testing.assert_allclose(expected, [0.975258, -0.221070], atol=1e-6)
    check((0.3, 0.4), (0.0, 0.3), 1, expected)
    # |gamma| >= pi/4 makes it case 1 whatever the obstacle does: moving down (RV . Vo = 0.18 >= 0).
    check((0.3, 0.4), (0.0, -0.3), 1, expected)


def test_case1_on_the_path_moving_clear():  # Fig. 3
    # O = (0.4, 0.3): d = 0.5; gamma = atan2(0.3, 0.4) = 36.9 deg < 45 deg.
    # n = (-0.8, -0.6); t = (0.6, -0.8); t . A = 0.6 > 0: RV = (0.6, -0.8) (pass below).
    # Vo = (0, 0.3) (moving up, out of the way): RV . Vo = -0.24 < 0, no interference: case 1.
    # OT = (1.6, -0.3); OT - HO = (1.2, -0.6), |.| = sqrt(1.8); mu = sqrt(2.65) / 2.
    mu = math.sqrt(2.65) / 2
    expected = unit2(3.6 + mu * 1.2 / math.sqrt(1.8), -0.8 - mu * 0.6 / math.sqrt(1.8))
    np.testing.assert_allclose(expected, [0.965685, -0.259718], atol=1e-6)
    check((0.4, 0.3), (0.0, 0.3), 1, expected)


def test_case2_on_the_path_moving_into_the_detour():  # Fig. 4
    # Same geometry; Vo = (0, -0.3): RV . Vo = 0.24 >= 0 and |Vo| = 0.3 >= 0.05: interfering, case 2.
    # F ~ 2A + RV' - mu OV, RV' = (-0.6, 0.8): (2 - 0.6 - mu 1.2 / sqrt(1.8), 0.8 + mu 0.6 / sqrt(1.8)).
    mu = math.sqrt(2.65) / 2
    expected = unit2(1.4 - mu * 1.2 / math.sqrt(1.8), 0.8 + mu * 0.6 / math.sqrt(1.8))
    np.testing.assert_allclose(expected, [0.499972, 0.866041], atol=1e-6)
    check((0.4, 0.3), (0.0, -0.3), 2, expected)


def test_case3_close_moving_clear():  # Fig. 5
    # O = (0.12, 0.16): d = 0.2 <= r. n = (-0.6, -0.8), t = (0.8, -0.6), s = +1, RV = (0.8, -0.6).
    # Vo = (0, 0.3): RV . Vo = -0.18 < 0: case 3, F = unit(3A + RV) = unit(3.8, -0.6).
    check((0.12, 0.16), (0.0, 0.3), 3, unit2(3.8, -0.6))


def test_case4_close_moving_into_the_detour():  # Fig. 6
    # Vo = (0, -0.3): RV . Vo = 0.18 >= 0: case 4, F = unit(A + RV') = unit(1 - 0.8, 0 + 0.6).
    check((0.12, 0.16), (0.0, -0.3), 4, unit2(0.2, 0.6))


def test_case5_far_obstacle():
    # O = (1, 1): d = sqrt(2) > R: F = A exactly.
    F, case = ov_ruf(H0, T0, (1.0, 1.0), (0.3, -0.3))
    assert int(case) == 5 and F.tolist() == [1.0, 0.0]


def test_case4_cancelling_sum_falls_back_to_n():
    # O = (0, 0.2) alongside: n = (0, -1), t = (1, 0), t . A = 1: RV = (1, 0). Vo = (0.3, 0): RV . Vo > 0.
    # Case 4: A + RV' = (1, 0) + (-1, 0) = 0, so finish() falls back to n = (0, -1).
    check((0.0, 0.2), (0.3, 0.0), 4, [0.0, -1.0])


def test_dead_ahead_tie_goes_away_from_the_motion():
    # O = (0.5, 0) on the path: n = (-1, 0), t = (0, -1), t . A = 0: a tie.
    # Vo = (0, 0.3): t . Vo = -0.3, s = -sign(-0.3) = +1, RV = (0, -1): pass below, away from it.
    # RV . Vo = -0.3 < 0: case 1. OT = (1.5, 0), OT - HO = (1, 0): OV = (1, 0); mu = 1.5 / 2 = 0.75.
    # F ~ 3A + RV + 0.75 OV = (3.75, -1).
    check((0.5, 0.0), (0.0, 0.3), 1, unit2(3.75, -1.0))
    # Moving down instead: t . Vo = 0.3, s = -1, RV = (0, 1): pass above. F ~ (3.75, 1).
    check((0.5, 0.0), (0.0, -0.3), 1, unit2(3.75, 1.0))


def test_dead_ahead_standing_obstacle_and_the_minimum_speed():
    # Vo = 0: both ties, s = -1 (clockwise): RV = -t = (0, 1). |Vo| = 0 < v_min: no interference, case 1.
    check((0.5, 0.0), (0.0, 0.0), 1, unit2(3.75, 1.0))
    # v_min = 0 is the paper's literal test: RV . Vo = 0 >= 0 interferes; gamma = 0: case 2,
    # F ~ 2A + RV' - mu OV = (2, 0) + (0, -1) - 0.75 (1, 0) = (1.25, -1).
    check((0.5, 0.0), (0.0, 0.0), 2, unit2(1.25, -1.0), params=OVRUFParams(interference_min_speed=0.0))
    # On a tie the velocity rule never lets a moving obstacle interfere, so the minimum speed is shown
    # on the Fig. 4 scene: Vo = (0, -0.04) moves into the detour (RV . Vo > 0) but 0.04 < 0.05 m/s,
    # so it does not interfere: case 1, the Fig. 3 heading.
    mu = math.sqrt(2.65) / 2
    clear = unit2(3.6 + mu * 1.2 / math.sqrt(1.8), -0.8 - mu * 0.6 / math.sqrt(1.8))
    check((0.4, 0.3), (0.0, -0.04), 1, clear)


def test_infinite_minimum_speed_never_interferes():
    # interference_min_speed = inf: no obstacle is ever fast enough: the Fig. 4 and Fig. 6 scenes
    # become case 1 and case 3 (the Fig. 3 heading, and unit(3A + RV) = unit(3.8, -0.6)).
    p = OVRUFParams(interference_min_speed=math.inf)
    mu = math.sqrt(2.65) / 2
    fig3 = unit2(3.6 + mu * 1.2 / math.sqrt(1.8), -0.8 - mu * 0.6 / math.sqrt(1.8))
    check((0.4, 0.3), (0.0, -0.3), 1, fig3, params=p)
    check((0.12, 0.16), (0.0, -0.3), 3, unit2(3.8, -0.6), params=p)


def test_robot_on_obstacle():
    # H = O = (0, 0): d = 0 <= EPS, so n = -A = (-1, 0); t = (0, -1); t . A = 0: a tie.
    # Vo = (0, 0.3): t . Vo = -0.3, s = +1, RV = (0, -1); RV . Vo < 0: case 3, F = unit(3, -1).
    check((0.0, 0.0), (0.0, 0.3), 3, unit2(3.0, -1.0))
    # Vo = (0, -0.3): s = -1, RV = (0, 1): case 3, F = unit(3, 1).
    check((0.0, 0.0), (0.0, -0.3), 3, unit2(3.0, 1.0))


def test_robot_on_target():
    F, case = ov_ruf((1.0, 1.0), (1.0, 1.0), (1.1, 1.0), (0.0, -0.3))
    assert int(case) == 5 and F.tolist() == [0.0, 0.0]


def test_obstacle_on_target():
    # T = O = (0.5, 0): HT = (0.5, 0), A = (1, 0), d = 0.5, gamma = 0; OT = 0, so mu = 0.
    # Vo = (0, 0.3): tie on A, t = (0, -1), t . Vo = -0.3: RV = (0, -1); no interference: case 1,
    # F ~ 3A + RV = (3, -1).
    check((0.5, 0.0), (0.0, 0.3), 1, unit2(3.0, -1.0), T=(0.5, 0.0))
    # Vo = (0.3, 0) along the path: ties on A and on Vo, s = -1, RV = (0, 1); RV . Vo = 0 >= 0 and
    # |Vo| >= v_min: interfering, gamma = 0: case 2, F ~ 2A + RV' - 0 OV = (2, -1).
    check((0.5, 0.0), (0.3, 0.0), 2, unit2(2.0, -1.0), T=(0.5, 0.0))


def test_weights_are_the_weights_of_A():
    # Case 4 scene with weights (1, 1, 1, 0.5): F = unit(0.5 A + RV') = unit(0.5 - 0.8, 0.6).
    check((0.12, 0.16), (0.0, -0.3), 4, unit2(-0.3, 0.6), params=OVRUFParams(weights=(1, 1, 1, 0.5)))
    # Case 3 with weight 1: unit(A + RV) = unit(1.8, -0.6).
    check((0.12, 0.16), (0.0, 0.3), 3, unit2(1.8, -0.6), params=OVRUFParams(weights=(1, 1, 1, 0.5)))


def test_radii_boundaries():
    # d == r is inside (case 3 or 4), d == R is in the ring, just past R is case 5.
    for d, case in ((0.25, 3), (0.8, 1), (0.8000001, 5)):
        _, c = ov_ruf(H0, T0, (0.0, d), (0.0, 0.3))  # alongside, moving up: RV = (1, 0), RV . Vo = 0
        # RV . Vo = 0 >= 0 interferes: inside that is case 4; in the ring |gamma| = 90 deg gives case 1.
        assert int(c) == {3: 4, 1: 1, 5: 5}[case]


def test_broadcasting_one_robot_many_obstacles():
    O = np.array([[0.3, 0.4], [0.4, 0.3], [0.12, 0.16], [1.0, 1.0]])
    Vo = np.array([[0.0, 0.3], [0.0, -0.3], [0.0, -0.3], [0.0, 0.0]])
    F, case = ov_ruf(np.zeros(2), np.array([2.0, 0.0]), O, Vo)
    assert F.shape == (4, 2) and case.shape == (4,)
    assert case.tolist() == [1, 2, 4, 5]


def test_bad_shapes():
    with pytest.raises(ValueError, match="shape"):
        ov_ruf((0, 0, 0), T0, (1, 1), (0, 0))


# ---- parameters -------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"r": 0.0}, "r"),
        ({"r": -1}, "r"),
        ({"r": math.inf}, "r"),
        ({"R": 0.2}, "R"),
        ({"r": 0.9, "R": 0.8}, "R"),
        ({"R": math.nan}, "R"),
        ({"gamma_threshold": 0}, "gamma_threshold"),
        ({"gamma_threshold": 4.0}, "gamma_threshold"),
        ({"weights": (1, 2, 3)}, "weights"),
        ({"weights": (1, 2, 3, 0)}, "weights"),
        ({"weights": (1, 2, 3, math.inf)}, "weights"),
        ({"weights": "3231"}, "weights"),
        ({"interference_min_speed": -0.1}, "interference_min_speed"),
        ({"r": "x"}, "r"),
    ],
)
def test_params_validate_themselves(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}: "):
        OVRUFParams(**kwargs)


def test_params_are_frozen_and_normalised():
    p = OVRUFParams(weights=[1, 1, 1, 0.5], r=1, R=2)
    assert p.weights == (1.0, 1.0, 1.0, 0.5) and isinstance(p.r, float) and isinstance(p.R, float)
    with pytest.raises(AttributeError):
        p.r = 0.3
    assert OVRUFParams() == OVRUFParams(0.25, 0.8, math.pi / 4, (3, 2, 3, 1), 0.05)


# ---- properties -------------------------------------------------------------------------------

coord = st.floats(-3, 3, allow_nan=False, allow_infinity=False)
small = st.sampled_from([0.0, 0.1, 0.25, 0.5, 0.8, -0.25, 1.0])
value = st.one_of(coord, small)
point = st.tuples(value, value)
speed = st.one_of(st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6)), st.just((0.0, 0.0)),
                  st.tuples(small, small))


@st.composite
def scene(draw):
    """Random scenes, with the degenerate ones (H == T, H == O, O == T, O dead ahead) drawn often."""
    H = draw(point)
    T = draw(st.one_of(point, st.just(H)))
    kind = draw(st.sampled_from(["free", "on_robot", "on_target", "ahead"]))
    if kind == "free":
        O = draw(point)
    elif kind == "on_robot":
        O = H
    elif kind == "on_target":
        O = T
    else:
        lam = draw(st.floats(-0.5, 1.5))
        O = (H[0] + lam * (T[0] - H[0]), H[1] + lam * (T[1] - H[1]))
    Vo = draw(speed)
    return H, T, O, Vo


@settings(max_examples=300, deadline=None)
@given(scene())
def test_property_F_unit_finite_and_case_matches_the_spec(sc):
    H, T, O, Vo = sc
    F, case = ov_ruf(H, T, O, Vo)
    assert np.all(np.isfinite(F))
    norm = math.hypot(*F)
    if math.hypot(T[0] - H[0], T[1] - H[1]) <= 1e-9:
        assert norm == 0.0 and int(case) == 5
    else:
        assert abs(norm - 1.0) < 1e-12
    expected_case, expected_F = ov_ruf_case_and_F(H, T, O, Vo)
    assert int(case) == expected_case
    np.testing.assert_allclose(F, expected_F, rtol=0, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.lists(scene(), min_size=1, max_size=30))
def test_property_batch_equals_one_by_one(scenes):
    H, T, O, Vo = (np.array([s[i] for s in scenes]) for i in range(4))
    F, case = ov_ruf(H, T, O, Vo)
    for i, (h, t, o, v) in enumerate(scenes):
        f, c = ov_ruf(h, t, o, v)
        assert int(c) == int(case[i])
        assert f.tolist() == F[i].tolist()
