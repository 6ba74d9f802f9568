"""RUF and FRUF, the velocity-blind baselines: hand-worked scenes, the fuzzy gain against scikit-fuzzy,
and properties. Robot H = (0, 0), target T = (2, 0), so A = (1, 0), unless said."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_navigation_oracle import ruf_F
from test_navigation_ovruf import scene

from ovruf.navigation import OVRUFParams, fruf, ov_ruf, ruf
from ovruf.navigation.fruf import fuzzy_gain, trap

H0 = (0.0, 0.0)
T0 = (2.0, 0.0)


def unit2(x, y):
    m = math.hypot(x, y)
    return np.array([x / m, y / m])


# ---- RUF ---------------------------------------------------------------------------------------

def test_ruf_ramp_dead_ahead_ignores_the_velocity():
    # O = (0.5, 0): d = 0.5, w = (0.8 - 0.5) / (0.8 - 0.25) = 0.3 / 0.55.
    # n = (-1, 0), t = (0, -1), t . A = 0: a tie; RUF skips the velocity line: s = -1, RV = (0, 1).
    # F = unit((1 - w) A + w RV) = unit(1 - w, w), whichever way the obstacle moves.
    w = 0.3 / 0.55
    for Vo in ((0.0, 0.3), (0.0, -0.3), (0.0, 0.0)):
        F, case = ruf(H0, T0, (0.5, 0.0), Vo)
        assert int(case) == 1
        np.testing.assert_allclose(F, unit2(1 - w, w), atol=1e-12)
    # OV-RUF, which reads the velocity, passes below an obstacle moving up: the two differ here.
    assert ov_ruf(H0, T0, (0.5, 0.0), (0.0, 0.3))[0][1] < 0


def test_ruf_inside_r_follows_the_tangent():
    # O = (0.12, 0.16): d = 0.2 <= r, w = 1: F = finish(RV, n) = RV = t = (0.8, -0.6) (t . A = 0.8 > 0).
    F, case = ruf(H0, T0, (0.12, 0.16), (0.0, -0.3))
    assert int(case) == 1
    np.testing.assert_allclose(F, [0.8, -0.6], atol=1e-12)


def test_ruf_ring_and_outside():
    # O = (0.3, 0.4): d = 0.5, w = 0.3 / 0.55, RV = (0.8, -0.6): F = unit((1 - w) + 0.8 w, -0.6 w).
    w = 0.3 / 0.55
    F, case = ruf(H0, T0, (0.3, 0.4), (0.0, 0.0))
    assert int(case) == 1
    np.testing.assert_allclose(F, unit2(1 - w + 0.8 * w, -0.6 * w), atol=1e-12)
    # d = R exactly: w = 0, F = unit(A) = A, still case 1; beyond R: case 5, F = A.
    F, case = ruf(H0, T0, (0.0, 0.8), (0.0, 0.0))
    assert int(case) == 1 and np.allclose(F, [1.0, 0.0], atol=1e-15)
    F, case = ruf(H0, T0, (1.0, 1.0), (0.0, 0.0))
    assert int(case) == 5 and F.tolist() == [1.0, 0.0]


def test_ruf_degenerate_scenes():
    # On the target: F = 0, case 5.
    F, case = ruf((1.0, 1.0), (1.0, 1.0), (1.1, 1.0), (0.0, 0.0))
    assert int(case) == 5 and F.tolist() == [0.0, 0.0]
    # On the obstacle: n = -A = (-1, 0), t = (0, -1), tie: s = -1, RV = (0, 1), w = 1: F = (0, 1).
    F, case = ruf(H0, T0, H0, (0.0, 0.3))
    assert int(case) == 1
    np.testing.assert_allclose(F, [0.0, 1.0], atol=1e-15)
    # Obstacle on the target (0.5, 0), T = (0.5, 0): as the dead-ahead scene: unit(1 - w, w).
    w = 0.3 / 0.55
    F, _ = ruf(H0, (0.5, 0.0), (0.5, 0.0), (0.0, 0.0))
    np.testing.assert_allclose(F, unit2(1 - w, w), atol=1e-12)


def test_ruf_reads_r_and_R():
    # R = 1.0, r = 0.5: at d = 0.5 (dead ahead) w = 1: F = RV = (0, 1).
    F, _ = ruf(H0, T0, (0.5, 0.0), (0.0, 0.0), OVRUFParams(r=0.5, R=1.0))
    np.testing.assert_allclose(F, [0.0, 1.0], atol=1e-15)


# ---- FRUF: the fuzzy gain ------------------------------------------------------------------------

def test_trap_shoulders_and_infinity():
    x = np.array([-0.1, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5])
    # Left shoulder a == b == 0: 1 from 0 on (0 below); right ramp from 1 to 2.
    assert trap(x, 0.0, 0.0, 1.0, 2.0).tolist() == [0.0, 1.0, 1.0, 1.0, 0.5, 0.0, 0.0]
    # Right shoulder at infinity: 0 up to 1, ramp to 2, then 1 for ever.
    assert trap(np.array([0.5, 1.5, 2.0, 1e12]), 1.0, 2.0, math.inf, math.inf).tolist() == [0, 0.5, 1, 1]
    # A triangle (b == c).
    assert trap(np.array([0.25, 0.375, 0.5, 0.75]), 0.25, 0.5, 0.5, 0.75).tolist() == [0, 0.5, 1, 0]
    # The spec's low term, trap(0, 0, 0, 0.5), is 1 at w = 0.
    assert trap(np.array([0.0, 0.25, 0.5]), 0.0, 0.0, 0.0, 0.5).tolist() == [1.0, 0.5, 0.0]


def test_fuzzy_gain_single_rule_centroids_by_hand():
    # d <= r and g <= pi/8: near = front = 1 and nothing else fires: w's set is "high" itself,
    # high(w_k) = (w_k - 0.5) / 0.5 on w_k = k/100, k = 50..100, i.e. j/50 with j = k - 50 = 0..50.
    # sum mu = sum j/50 = 25.5; sum w mu = sum (50 + j)/100 * j/50 = (50*1275 + 42925) / 5000 = 21.335.
    # Discrete centroid: 21.335 / 25.5 = 251/300.
    assert fuzzy_gain(0.1, 0.2) == pytest.approx(251 / 300, abs=1e-12)
    # d >= R and g >= pi/2: far and side only: "low", the mirror image of "high": 1 - 251/300.
    assert fuzzy_gain(2.0, 2.0) == pytest.approx(49 / 300, abs=1e-12)
    # d = m = 0.525 and g = pi/3: medium = oblique = 1 alone: "mid", symmetric about 0.5.
    assert fuzzy_gain(0.525, math.pi / 3) == pytest.approx(0.5, abs=1e-12)


def test_fuzzy_gain_broadcasts():
    d = np.array([[0.1], [0.525], [2.0]])
    g = np.array([0.2, math.pi / 3, 2.0])
    w = fuzzy_gain(d, g)
    assert w.shape == (3, 3)
    assert w[0, 0] == pytest.approx(251 / 300) and w[2, 2] == pytest.approx(49 / 300)


def _skfuzzy_system(r=0.25, R=0.8):
    """The FRUF system of docs/methods.md built in skfuzzy.control, the oracle for the numpy version."""
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    m = (r + R) / 2
    # Universes that hold every breakpoint, so skfuzzy's interpolated memberships are exact.
    du = np.union1d(np.linspace(0.0, 3.0, 3001), [r, m, R])
    gu = np.union1d(np.linspace(0.0, math.pi, 1801), [math.pi / 8, math.pi / 3, math.pi / 2])
    d = ctrl.Antecedent(du, "d")
    g = ctrl.Antecedent(gu, "g")
    w = ctrl.Consequent(np.linspace(0.0, 1.0, 101), "w")  # default defuzzification: centroid
    d["near"] = fuzz.trapmf(du, [0, 0, r, m])
    d["medium"] = fuzz.trimf(du, [r, m, R])
    d["far"] = fuzz.trapmf(du, [m, R, du[-1], du[-1]])
    g["front"] = fuzz.trapmf(gu, [0, 0, math.pi / 8, math.pi / 3])
    g["oblique"] = fuzz.trimf(gu, [math.pi / 8, math.pi / 3, math.pi / 2])
    g["side"] = fuzz.trapmf(gu, [math.pi / 3, math.pi / 2, math.pi, math.pi])
    w["low"] = fuzz.trapmf(w.universe, [0, 0, 0, 0.5])
    w["mid"] = fuzz.trimf(w.universe, [0.25, 0.5, 0.75])
    w["high"] = fuzz.trapmf(w.universe, [0.5, 1, 1, 1])
    table = {
        ("near", "front"): "high", ("near", "oblique"): "high", ("near", "side"): "mid",
        ("medium", "front"): "high", ("medium", "oblique"): "mid", ("medium", "side"): "low",
        ("far", "front"): "mid", ("far", "oblique"): "low", ("far", "side"): "low",
    }
    rules = [ctrl.Rule(d[a] & g[b], w[c]) for (a, b), c in table.items()]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # skfuzzy's own use of np.maximum
@pytest.mark.parametrize("r, R", [(0.25, 0.8), (0.3, 1.2)])
def test_fuzzy_gain_agrees_with_skfuzzy(r, R):
    sim = _skfuzzy_system(r, R)
    ds = np.linspace(0.0, 1.4 * R, 19)
    gs = np.linspace(0.0, math.pi, 17)
    ours = fuzzy_gain(ds[:, None], gs[None, :], r, R)
    worst = 0.0
    for i, dv in enumerate(ds):
        for j, gv in enumerate(gs):
            sim.input["d"] = dv
            sim.input["g"] = gv
            sim.compute()
            worst = max(worst, abs(sim.output["w"] - ours[i, j]))
    assert worst < 0.005
    # The two are different defuzzifiers (discrete and continuous centroid): not equal everywhere.
    assert worst > 0


def test_fruf_heading_uses_the_gain():
    # Dead ahead at d = 0.5 (g = 0): F = unit((1 - w) A + w RV), RV = (0, 1) (tie, no velocity).
    w = float(fuzzy_gain(0.5, 0.0))
    F, case = fruf(H0, T0, (0.5, 0.0), (0.0, 0.3))
    assert int(case) == 1
    np.testing.assert_allclose(F, unit2(1 - w, w), atol=1e-12)
    # Beyond R: F = A, case 5; on the target: zero, case 5.
    F, case = fruf(H0, T0, (1.0, 1.0), (0.0, 0.3))
    assert int(case) == 5 and F.tolist() == [1.0, 0.0]
    F, case = fruf((1.0, 1.0), (1.0, 1.0), (1.0, 1.2), (0.0, 0.3))
    assert int(case) == 5 and F.tolist() == [0.0, 0.0]


# ---- properties --------------------------------------------------------------------------------

@settings(max_examples=150, deadline=None)
@given(scene())
def test_property_ruf_fruf_unit_finite_and_match_the_spec(sc):
    H, T, O, Vo = sc
    at_target = math.hypot(T[0] - H[0], T[1] - H[1]) <= 1e-9
    for method, w_of in ((ruf, None), (fruf, lambda d, g: float(fuzzy_gain(d, g)))):
        F, case = method(H, T, O, Vo)
        assert np.all(np.isfinite(F))
        assert (math.hypot(*F) == 0.0) if at_target else abs(math.hypot(*F) - 1.0) < 1e-12
        expected_case, expected_F = ruf_F(H, T, O, w_of)
        assert int(case) == expected_case
        np.testing.assert_allclose(F, expected_F, rtol=0, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.lists(scene(), min_size=1, max_size=25))
def test_property_ruf_fruf_batch_equals_one_by_one(scenes):
    H, T, O, Vo = (np.array([s[i] for s in scenes]) for i in range(4))
    for method in (ruf, fruf):
        F, case = method(H, T, O, Vo)
        for i, (h, t, o, v) in enumerate(scenes):
            f, c = method(h, t, o, v)
            assert int(c) == int(case[i]) and f.tolist() == F[i].tolist()


def _fuzzy_gain_term_by_term(d, g, r, R):
    """The Mamdani system written out one trap() and one min/max at a time, on one row per input."""
    m = 0.5 * (r + R)
    near, medium, far = trap(d, 0.0, 0.0, r, m), trap(d, r, m, m, R), trap(d, m, R, math.inf, math.inf)
    front = trap(g, 0.0, 0.0, math.pi / 8, math.pi / 3)
    oblique = trap(g, math.pi / 8, math.pi / 3, math.pi / 3, math.pi / 2)
    side = trap(g, math.pi / 3, math.pi / 2, math.pi, math.pi)
    mn, mx = np.minimum, np.maximum
    high = mx(mx(mn(near, front), mn(near, oblique)), mn(medium, front))
    mid = mx(mx(mn(near, side), mn(medium, oblique)), mn(far, front))
    low = mx(mx(mn(medium, side), mn(far, oblique)), mn(far, side))
    u = np.linspace(0.0, 1.0, 101)
    out = []
    for i in range(len(d)):
        agg = mx(mx(mn(low[i], trap(u, 0.0, 0.0, 0.0, 0.5)), mn(mid[i], trap(u, 0.25, 0.5, 0.5, 0.75))),
                 mn(high[i], trap(u, 0.5, 1.0, 1.0, 1.0)))
        den = agg.sum()
        out.append((agg * u).sum() / den if den > 0.0 else 0.0)
    return np.array(out)


@pytest.mark.parametrize("r, R", [(0.25, 0.8), (0.1, 2.0), (0.5, 0.5), (0.0, 1.0)])
def test_fuzzy_gain_is_the_term_by_term_system_to_the_bit(r, R):
    # The batched memberships and rules must be the same floating-point operations as the system
    # written out term by term (records are compared byte for byte), also for degenerate radii
    # (r == R, r == 0) where other terms become shoulders.
    rng = np.random.default_rng(3)
    m = 0.5 * (r + R)
    d = np.concatenate(([0.0, r, m, R, 1.5 * R + 0.1], rng.uniform(0.0, 1.5 * R + 0.1, 60)))
    g = np.concatenate(([0.0, math.pi / 8, math.pi / 3, math.pi / 2, math.pi], rng.uniform(0.0, math.pi, 60)))
    ours = fuzzy_gain(d, g, r, R)
    assert ours.tobytes() == _fuzzy_gain_term_by_term(d, g, r, R).tobytes()
