"""The peers (APF, UVF, ORCA), the nearest-obstacle selection and the speed law.

Robot H = (0, 0), target T = (2, 0), so A = (1, 0), unless said.
"""

import math

import numpy as np
import pyrvo
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ovruf.navigation import (
    APFParams,
    OrcaAgent,
    OrcaParams,
    UVFParams,
    answer_nearest,
    apf,
    nearest_obstacle,
    ov_ruf,
    speed_law,
    uvf,
)
from ovruf.navigation.apf import apf_with_nearest

H0 = (0.0, 0.0)
T0 = (2.0, 0.0)


def unit2(x, y):
    m = math.hypot(x, y)
    return np.array([x / m, y / m])


def one(O, Vo=None):
    """A single obstacle as the (K=1, 2) arrays the several-obstacle functions take."""
    O = np.array([O], dtype=float)
    return O, np.zeros_like(O) if Vo is None else np.array([Vo], dtype=float)


# ---- APF ---------------------------------------------------------------------------------------

def test_apf_one_obstacle_by_hand():
    # O = (0.4, 0.3): d = 0.5 < R; unit(H - O) = (-0.8, -0.6);
    # eta (1/d - 1/R) / d^2 = 0.05 (2 - 1.25) / 0.25 = 0.15; A + 0.15 (-0.8, -0.6) = (0.88, -0.09).
    F, case = apf(H0, T0, *one((0.4, 0.3)))
    assert int(case) == 1
    np.testing.assert_allclose(F, unit2(0.88, -0.09), atol=1e-12)


def test_apf_sums_the_obstacles_within_R():
    # (0.4, 0.3) as above: 0.15 (-0.8, -0.6) = (-0.12, -0.09).
    # (0.3, -0.4): d = 0.5, unit(H - O) = (-0.6, 0.8): 0.15 (-0.6, 0.8) = (-0.09, 0.12).
    # (0, 1): d = 1 > R, ignored. Sum: A + (-0.21, 0.03) = (0.79, 0.03).
    O = np.array([[0.4, 0.3], [0.3, -0.4], [0.0, 1.0]])
    F, case = apf(H0, T0, O, np.zeros_like(O))
    assert int(case) == 1
    np.testing.assert_allclose(F, unit2(0.79, 0.03), atol=1e-12)


def test_apf_edges():
    # Nothing within R: F = A, case 5. d == R: no push (the sum is over d < R) but the label is 1.
    F, case = apf(H0, T0, *one((1.0, 1.0)))
    assert int(case) == 5 and F.tolist() == [1.0, 0.0]
    F, case = apf(H0, T0, *one((0.0, 0.8)))
    assert int(case) == 1 and F.tolist() == [1.0, 0.0]
    # K = 0: F = A, case 5.
    F, case = apf(H0, T0, np.zeros((0, 2)), np.zeros((0, 2)))
    assert int(case) == 5 and F.tolist() == [1.0, 0.0]
    # On the target: zero, case 5.
    F, case = apf((1.0, 1.0), (1.0, 1.0), *one((1.1, 1.0)))
    assert int(case) == 5 and F.tolist() == [0.0, 0.0]
    # Exact cancellation: eta = 1/3 at d = 0.5 dead ahead gives 1/3 * 0.75 / 0.25 = 1, A - A = 0:
    # F falls back to straight away from the nearest obstacle, (-1, 0).
    F, case = apf(H0, T0, *one((0.5, 0.0)), APFParams(eta=1 / 3))
    np.testing.assert_allclose(F, [-1.0, 0.0], atol=1e-12)
    # On the obstacle: pushed along -A.
    F, _ = apf(H0, T0, *one(H0))
    np.testing.assert_allclose(F, [-1.0, 0.0], atol=1e-12)


def test_apf_params():
    with pytest.raises(ValueError, match="^eta: "):
        APFParams(eta=-1)
    with pytest.raises(ValueError, match="^R: "):
        APFParams(R=0)


# ---- UVF ---------------------------------------------------------------------------------------

def G(d, d_min=0.25, delta=0.2):
    return 1.0 if d <= d_min else math.exp(-((d - d_min) ** 2) / (2 * delta**2))


def test_uvf_static_obstacle_by_hand():
    # O = (0.4, 0.3), Vo = Vr = 0: s = 0, O' = O; H - O' = (-0.4, -0.3): phi_AUF = atan2(-0.3, -0.4).
    # phi_A = 0; d = 0.5 > d_min: G = exp(-0.25^2 / 0.08) = exp(-0.78125); phi = G phi_AUF.
    phi = G(0.5) * math.atan2(-0.3, -0.4)
    F, case = uvf(H0, T0, (0.4, 0.3), (0.0, 0.0), (0.0, 0.0))
    assert int(case) == 1
    np.testing.assert_allclose(F, [math.cos(phi), math.sin(phi)], atol=1e-12)


def test_uvf_moving_virtual_obstacle():
    # Vo = (0, -0.3), Vr = (0.5, 0): s = 0.5 (-0.5, -0.3) = (-0.25, -0.15), |s| = 0.29 < d = 0.5.
    # O' = (0.15, 0.15); H - O' = (-0.15, -0.15): phi_AUF = -3 pi / 4. phi = G(0.5) (-3 pi / 4).
    phi = G(0.5) * (-3 * math.pi / 4)
    F, _ = uvf(H0, T0, (0.4, 0.3), (0.0, -0.3), (0.5, 0.0))
    np.testing.assert_allclose(F, [math.cos(phi), math.sin(phi)], atol=1e-12)
    # Vo = (-2, 0), Vr = 0: s = (-1, 0), |s| = 1 > d = 0.5: shortened to (-0.5, 0). O' = (-0.1, 0.3),
    # H - O' = (0.1, -0.3): phi = G(0.5) atan2(-0.3, 0.1).
    phi = G(0.5) * math.atan2(-0.3, 0.1)
    F, _ = uvf(H0, T0, (0.4, 0.3), (-2.0, 0.0), (0.0, 0.0))
    np.testing.assert_allclose(F, [math.cos(phi), math.sin(phi)], atol=1e-12)


def test_uvf_inside_d_min_and_the_wrap():
    # d = 0.2 <= d_min: G = 1, F = unit(H - O') = (-0.6, -0.8).
    F, _ = uvf(H0, T0, (0.12, 0.16), (0.0, 0.0), (0.0, 0.0))
    np.testing.assert_allclose(F, [-0.6, -0.8], atol=1e-12)
    # Dead ahead: H - O' = -A, wrap(pi - 0) = pi (the spec's (-pi, pi]): phi = G(0.5) pi, above the line.
    phi = G(0.5) * math.pi
    F, _ = uvf(H0, T0, (0.5, 0.0), (0.0, 0.0), (0.0, 0.0))
    np.testing.assert_allclose(F, [math.cos(phi), math.sin(phi)], atol=1e-12)
    # Beyond R the label is 5 (the field still bends a little: G > 0); on the target F = 0.
    _, case = uvf(H0, T0, (1.0, 1.0), (0.0, 0.0), (0.0, 0.0))
    assert int(case) == 5
    F, case = uvf((1.0, 1.0), (1.0, 1.0), (1.2, 1.0), (0.0, 0.0), (0.0, 0.0))
    assert int(case) == 5 and F.tolist() == [0.0, 0.0]


def test_uvf_params():
    p = UVFParams()
    assert (p.k0, p.d_min, p.delta) == (0.5, 0.25, 0.2)
    with pytest.raises(ValueError, match="^delta: "):
        UVFParams(delta=0)
    with pytest.raises(ValueError, match="^k0: "):
        UVFParams(k0=-0.5)


# ---- several obstacles -------------------------------------------------------------------------

def test_nearest_obstacle_ties_and_empty():
    H = np.array([[0.0, 0.0], [1.0, 1.0]])
    O = np.array([[[0.0, 1.0], [1.0, 0.0], [0.5, 0.0]],    # d = 1, 1, 0.5: index 2
                  [[1.0, 2.0], [2.0, 1.0], [1.0, 0.0]]])   # d = 1, 1, 1: a tie, lowest index 0
    Vo = np.arange(12, dtype=float).reshape(2, 3, 2)
    O_n, Vo_n, index = nearest_obstacle(H, O, Vo)
    assert index.tolist() == [2, 0]
    assert O_n.tolist() == [[0.5, 0.0], [1.0, 2.0]] and Vo_n.tolist() == [[4.0, 5.0], [6.0, 7.0]]
    _, _, index = nearest_obstacle(H, np.zeros((2, 0, 2)), np.zeros((2, 0, 2)))
    assert index.tolist() == [-1, -1]
    # One robot, K obstacles; and a leading batch of (2, 3) robots.
    _, _, index = nearest_obstacle((0.0, 0.0), O[0], Vo[0])
    assert int(index) == 2
    Hb = np.zeros((2, 3, 2))
    Ob = np.broadcast_to(O[0], (2, 3, 3, 2))
    _, _, index = nearest_obstacle(Hb, Ob, np.zeros_like(Ob))
    assert index.shape == (2, 3) and np.all(index == 2)


def test_answer_nearest_uses_the_nearest_and_K0_gives_A():
    O = np.array([[1.5, 1.5], [0.12, 0.16], [0.3, 0.4]])
    Vo = np.array([[0.0, 0.0], [0.0, -0.3], [0.0, 0.3]])
    F, case, obstacle = answer_nearest(ov_ruf, H0, T0, O, Vo)
    F1, case1 = ov_ruf(H0, T0, O[1], Vo[1])
    assert int(case) == int(case1) == 4 and int(obstacle) == 1 and F.tolist() == F1.tolist()
    F, case, obstacle = answer_nearest(ov_ruf, H0, T0, np.zeros((0, 2)), np.zeros((0, 2)))
    assert F.tolist() == [1.0, 0.0] and int(case) == 5 and int(obstacle) == -1
    # Case 5 answers to no obstacle: -1.
    F, case, obstacle = answer_nearest(ov_ruf, H0, T0, O[:1], Vo[:1])
    assert int(case) == 5 and int(obstacle) == -1
    # UVF takes the robot velocity.
    F, case, obstacle = answer_nearest(uvf, H0, T0, O, Vo, Vr=np.zeros(2))
    assert F.tolist() == uvf(H0, T0, O[1], Vo[1], (0.0, 0.0))[0].tolist() and int(obstacle) == 1


coord = st.floats(-3, 3, allow_nan=False)
vec = st.tuples(coord, coord)
vel = st.one_of(st.just((0.0, 0.0)), st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6)))


@settings(max_examples=100, deadline=None)
@given(vec, st.one_of(vec, st.just(None)), st.lists(st.tuples(vec, vel), max_size=4), vel)
def test_property_peers_unit_and_finite(H, T, obstacles, Vr):
    T = H if T is None else T
    O = np.array([o for o, _ in obstacles], dtype=float).reshape(-1, 2)
    Vo = np.array([v for _, v in obstacles], dtype=float).reshape(-1, 2)
    at_target = math.hypot(T[0] - H[0], T[1] - H[1]) <= 1e-9
    results = [apf(H, T, O, Vo), answer_nearest(uvf, H, T, O, Vo, Vr=Vr)[:2]]
    for F, case in results:
        assert np.all(np.isfinite(F)) and int(case) in (1, 5)
        assert (math.hypot(*F) == 0.0) if at_target else abs(math.hypot(*F) - 1.0) < 1e-12


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(vec, vec, vec, vec, vel, vel, vel), min_size=1, max_size=20))
def test_property_peers_batch_equals_one_by_one(rows):
    H = np.array([r[0] for r in rows])
    T = np.array([r[1] for r in rows])
    O = np.array([[r[2], r[3]] for r in rows])
    Vo = np.array([[r[4], r[5]] for r in rows])
    Vr = np.array([r[6] for r in rows])
    Fa, ca = apf(H, T, O, Vo)
    Fu, cu, iu = answer_nearest(uvf, H, T, O, Vo, Vr=Vr)
    for i in range(len(rows)):
        f, c = apf(H[i], T[i], O[i], Vo[i])
        assert f.tolist() == Fa[i].tolist() and int(c) == int(ca[i])
        f, c, k = answer_nearest(uvf, H[i], T[i], O[i], Vo[i], Vr=Vr[i])
        assert f.tolist() == Fu[i].tolist() and int(c) == int(cu[i]) and int(k) == int(iu[i])


# ---- speed law ---------------------------------------------------------------------------------

def test_speed_law_by_hand():
    # Facing the heading, far away: v_max. e = 60 deg: 0.7 cos 60 = 0.35. e >= 90 deg: 0.
    assert speed_law((1.0, 0.0), 0.0, 2.0) == pytest.approx(0.7)
    assert speed_law((1.0, 0.0), math.pi / 3, 2.0) == pytest.approx(0.35)
    assert speed_law((0.0, 1.0), -math.pi / 3, 2.0) == pytest.approx(0.0, abs=1e-15)  # e = 150 deg
    assert speed_law((1.0, 0.0), math.pi, 2.0) == 0.0
    # Near the target: clip(0.25 / 0.5, 0.3, 1) = 0.5 -> 0.35; clip(0.1 / 0.5) = 0.2 -> 0.3 -> 0.21.
    assert speed_law((1.0, 0.0), 0.0, 0.25) == pytest.approx(0.35)
    assert speed_law((1.0, 0.0), 0.0, 0.1) == pytest.approx(0.21)
    # The yaw wraps: theta = 2 pi + 60 deg is 60 deg.
    assert speed_law((1.0, 0.0), 2 * math.pi + math.pi / 3, 2.0) == pytest.approx(0.35)
    # On the target (F = 0): stop. Batch and v_max.
    assert speed_law((0.0, 0.0), 0.0, 0.0) == 0.0
    v = speed_law(np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([0.0, math.pi / 2]), np.array([2.0, 2.0]), 1.0)
    np.testing.assert_allclose(v, [1.0, 1.0])


# ---- ORCA --------------------------------------------------------------------------------------

def _direct_orca(p, dt, steps):
    """pyrvo driven by hand, with the defaults-constructor path (not the wrapper's add_agent)."""
    sim = pyrvo.RVOSimulator(dt, p.neighbor_dist, p.max_neighbors, p.time_horizon, p.time_horizon,
                             p.robot_radius, p.max_speed)
    out = []
    for k, (H, Vr, pref, O, Vo) in enumerate(steps):
        if k == 0:
            sim.add_agent(tuple(H))
            for o in O:
                a = sim.add_agent(tuple(o))
                sim.set_agent_radius(a, p.obstacle_radius)
                sim.set_agent_max_speed(a, p.obstacle_max_speed)
        sim.set_agent_position(0, tuple(H))
        sim.set_agent_velocity(0, tuple(Vr))
        sim.set_agent_pref_velocity(0, tuple(pref))
        for i, (o, v) in enumerate(zip(O, Vo, strict=True), start=1):
            sim.set_agent_position(i, tuple(o))
            sim.set_agent_velocity(i, tuple(v))
            sim.set_agent_pref_velocity(i, tuple(v))
        sim.do_step()
        v = sim.get_agent_velocity(0)
        out.append((v.x, v.y))
    return np.array(out)


def _orca_steps(n=6, dt=0.01):
    """A robot heading along +x toward an opponent met head-on, a crossing one and a far one."""
    steps = []
    H = np.array([0.0, 0.0])
    Vr = np.array([0.5, 0.0])
    O = np.array([[0.8, 0.02], [0.5, -0.6], [2.0, 1.5]])
    Vo = np.array([[-0.4, 0.0], [0.0, 0.3], [0.1, 0.1]])
    for _ in range(n):
        steps.append((H.copy(), Vr.copy(), np.array([0.7, 0.0]), O.copy(), Vo.copy()))
        H = H + Vr * dt
        O = O + Vo * dt
    return steps


def test_orca_wrapper_matches_pyrvo_called_directly():
    p = OrcaParams()
    steps = _orca_steps()
    agent = OrcaAgent(p)
    ours = np.array([agent.velocity(H, Vr, pref, O, Vo, 0.01) for H, Vr, pref, O, Vo in steps])
    direct = _direct_orca(p, 0.01, steps)
    np.testing.assert_array_equal(ours, direct)
    # ORCA does avoid: head-on, it does not keep the preferred (0.7, 0).
    assert np.linalg.norm(ours[0] - [0.7, 0.0]) > 0.05
    # After reset the agents are built again: the same first answer.
    agent.reset()
    np.testing.assert_array_equal(agent.velocity(*steps[0], 0.01), ours[0])


def test_orca_free_field_gives_the_preferred_velocity():
    agent = OrcaAgent()
    v = agent.velocity((0.0, 0.0), (0.0, 0.0), (0.3, 0.4), np.array([[2.0, 2.0]]), np.zeros((1, 2)), 0.01)
    np.testing.assert_allclose(v, [0.3, 0.4], atol=1e-6)
    # No obstacle at all, and a preferred speed above max_speed is capped at 0.7.
    v = agent.velocity((0.0, 0.0), (0.0, 0.0), (1.0, 0.0), np.zeros((0, 2)), np.zeros((0, 2)), 0.01)
    np.testing.assert_allclose(v, [0.7, 0.0], atol=1e-6)


def test_orca_params():
    with pytest.raises(ValueError, match="^max_neighbors: "):
        OrcaParams(max_neighbors=0)
    with pytest.raises(ValueError, match="^time_horizon: "):
        OrcaParams(time_horizon=-1)
    with pytest.raises(ValueError, match="^max_neighbors: "):
        OrcaParams(max_neighbors=2.5)


def test_uvf_one_robot_is_the_batch_row_to_the_bit():
    # (d - d_min)^2 as np.square: on a numpy scalar, ** 2 goes through the C library's pow, which can
    # be an ulp off the batch's exact x * x (1 row of these 3000 was, before)
    rng = np.random.default_rng(7)
    n = 3000
    H = rng.uniform(-2, 2, (n, 2))
    T = rng.uniform(-2, 2, (n, 2))
    O = H + rng.uniform(-1.5, 1.5, (n, 2))
    Vo = rng.uniform(-0.5, 0.5, (n, 2))
    Vr = rng.uniform(-0.7, 0.7, (n, 2))
    F, case = uvf(H, T, O, Vo, Vr)
    for i in range(n):
        f, c = uvf(H[i], T[i], O[i], Vo[i], Vr[i])
        assert np.array_equal(f, F[i]) and c == case[i], i


def test_apf_reports_the_nearest_obstacle_as_nearest_obstacle_picks_it():
    rng = np.random.default_rng(3)
    H = rng.uniform(-1, 1, (400, 2))
    O = H[:, None, :] + rng.uniform(-0.5, 0.5, (400, 3, 2))
    O[::7, 1] = O[::7, 0]  # exact ties: the lowest index
    T = rng.uniform(-2, 2, (400, 2))
    Vo = np.zeros_like(O)
    F, case, index = apf_with_nearest(H, T, O, Vo)
    np.testing.assert_array_equal(index, nearest_obstacle(H, O, Vo)[2])
    np.testing.assert_array_equal(F, apf(H, T, O, Vo)[0])
    _, _, none = apf_with_nearest(H, T, O[:, :0], Vo[:, :0])
    assert (none == -1).all()
