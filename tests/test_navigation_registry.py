"""The method registry, parse_method / Method.from_mapping, and the Navigator."""

import math
import subprocess
import sys

import numpy as np
import pytest

from ovruf.navigation import (
    METHODS,
    APFParams,
    Method,
    Navigator,
    NavOutput,
    OrcaAgent,
    OrcaParams,
    OVRUFParams,
    UVFParams,
    answer_nearest,
    apf,
    fruf,
    ov_ruf,
    parse_method,
    ruf,
    speed_law,
    uvf,
)


def test_the_six_methods():
    # the built-in ones: installed plugins (the navground extra's, say) may have added others
    assert {name for name, info in METHODS.items() if info.built_in} == {"ovruf", "ruf", "fruf", "apf", "uvf",
                                                                         "orca"}
    assert METHODS["ruf"].keys == ("r", "R") and METHODS["fruf"].params_type is OVRUFParams


def test_parse_method_defaults_and_label():
    m = parse_method("ovruf")
    assert m == Method("ovruf", OVRUFParams(), "ovruf") and m.label == "ovruf"
    m = parse_method("ovruf:weights=1/1/1/0.5,R=1.0")
    assert m.label == "ovruf:weights=1/1/1/0.5,R=1.0"
    assert m.params == OVRUFParams(weights=(1, 1, 1, 0.5), R=1.0)
    m = parse_method(" ovruf : gamma_threshold = pi/8 , interference_min_speed=0 ")
    assert m.params.gamma_threshold == math.pi / 8 and m.params.interference_min_speed == 0.0
    three_eighths = parse_method("ovruf:gamma_threshold=3*pi/8").params.gamma_threshold
    assert three_eighths == pytest.approx(3 * math.pi / 8)
    assert parse_method("ovruf:gamma_threshold=pi").params.gamma_threshold == math.pi
    assert parse_method("apf:eta=1e-2").params == APFParams(eta=0.01)
    assert parse_method("uvf:k0=0").params == UVFParams(k0=0.0)
    orca = parse_method("orca:max_neighbors=4,time_horizon=2").params
    assert orca == OrcaParams(max_neighbors=4, time_horizon=2) and isinstance(orca.max_neighbors, int)
    assert parse_method("ruf:r=0.2,R=0.9").params == OVRUFParams(r=0.2, R=0.9)


@pytest.mark.parametrize(
    "text, pattern",
    [
        # the built-in six first; installed plugins' methods (the navground extra's) may follow
        ("nope", r"^method: unknown method 'nope'; known methods: ovruf, ruf, fruf, apf, uvf, orca"
                 r"(, [a-z-]+)*; a plugin may provide it: --plugin FILE.py or MODULE, or an installed "
                 r"package's 'ovruf.methods' entry point \(installed: [^()]+\)$"),
        ("", r"^method: .*known methods"),
        ("ovruf:speed=1", r"^speed: not a parameter of ovruf; valid keys: r, R, gamma_threshold, weights, "
                          r"interference_min_speed$"),
        ("ruf:weights=1/1/1/1", r"^weights: not a parameter of ruf; valid keys: r, R$"),
        ("ovruf:weights=1/1", r"^weights: expected 4 numbers"),
        ("ovruf:weights=1/1/x/1", r"^weights: expected a number, got 'x'"),
        ("ovruf:R=abc", r"^R: expected a number, got 'abc'"),
        ("ovruf:R=0.1", r"^R: must exceed r"),
        ("ovruf:r", r"^r: expected key=value"),
        ("ovruf:r=", r"^r: expected key=value"),
        ("ovruf:r=0.2,r=0.3", r"^r: given twice"),
        ("apf:R=inf", r"^R: must be finite"),
        ("ruf:r=nan", r"^r: must not be NaN"),
        ("ovruf:gamma_threshold=pi/0", r"^gamma_threshold: division by zero"),
        ("orca:max_neighbors=2.5", r"^max_neighbors: expected an integer"),
    ],
)
def test_parse_method_errors_name_the_key(text, pattern):
    with pytest.raises(ValueError, match=pattern):
        parse_method(text)


def test_from_mapping():
    m = Method.from_mapping("ovruf", {"weights": [1, 1, 1, 0.5], "R": 1})
    assert m.label == "ovruf:weights=1/1/1/0.5,R=1" and m.params == OVRUFParams(weights=(1, 1, 1, 0.5), R=1.0)
    assert Method.from_mapping("ovruf", {}, label="plain").label == "plain"
    assert Method.from_mapping("ovruf", None).label == "ovruf"
    assert Method.from_mapping("ovruf", {"gamma_threshold": "pi/3"}).params.gamma_threshold == math.pi / 3
    assert Method.from_mapping("apf", {"eta": 0.1}).params.eta == 0.1
    with pytest.raises(ValueError, match=r"^R: must be finite"):
        Method.from_mapping("apf", {"R": math.inf})
    with pytest.raises(ValueError, match=r"^delta: not a parameter of ovruf; valid keys: r, R"):
        Method.from_mapping("ovruf", {"delta": 1})
    with pytest.raises(ValueError, match=r"^method: unknown method 'rvo'"):
        Method.from_mapping("rvo", {})
    with pytest.raises(ValueError, match=r"^weights: "):
        Method.from_mapping("ovruf", {"weights": 3})


def test_method_is_frozen_and_checked():
    m = Method("uvf")
    assert m.params == UVFParams() and m.label == "uvf"
    with pytest.raises(AttributeError):
        m.label = "x"
    with pytest.raises(ValueError, match="^params: ovruf takes OVRUFParams"):
        Method("ovruf", APFParams())
    with pytest.raises(ValueError, match="^label: "):
        Method("ovruf", None, " ")
    assert Method("ovruf").params_dict()["weights"] == [3.0, 2.0, 3.0, 1.0]


def test_navigation_imports_no_mujoco():
    code = "import sys, ovruf.navigation; sys.exit('mujoco' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


# ---- Navigator ---------------------------------------------------------------------------------

def _batch(n=5, K=3, seed=0):
    rng = np.random.default_rng(seed)
    H = rng.uniform(-1, 1, (n, 2))
    T = rng.uniform(-2, 2, (n, 2))
    O = H[:, None, :] + rng.uniform(-0.6, 0.6, (n, K, 2))
    Vo = rng.uniform(-0.5, 0.5, (n, K, 2))
    Vr = rng.uniform(-0.5, 0.5, (n, 2))
    theta = rng.uniform(-math.pi, math.pi, n)
    return H, theta, Vr, T, O, Vo


@pytest.mark.parametrize("name, fn", [("ovruf", ov_ruf), ("ruf", ruf), ("fruf", fruf)])
def test_navigator_ring_methods_answer_to_the_nearest(name, fn):
    H, theta, Vr, T, O, Vo = _batch()
    out = Navigator(name, 5).step(H, theta, Vr, T, O, Vo, 0.01)
    assert isinstance(out, NavOutput)
    assert out.F.shape == (5, 2) and out.v_des.shape == (5,) and out.case.shape == (5,)
    d = np.hypot(*(O - H[:, None, :]).transpose(2, 0, 1))
    k = d.argmin(axis=1)
    rows = np.arange(5)
    F, case = fn(H, T, O[rows, k], Vo[rows, k])
    np.testing.assert_array_equal(out.F, F)
    np.testing.assert_array_equal(out.case, case)
    np.testing.assert_array_equal(out.obstacle, np.where(case == 5, -1, k))
    np.testing.assert_array_equal(out.v_des, speed_law(F, theta, np.hypot(*(T - H).T)))


def test_navigator_apf_uvf_and_empty_field():
    H, theta, Vr, T, O, Vo = _batch()
    out = Navigator("apf:eta=0.1", 5).step(H, theta, Vr, T, O, Vo, 0.01)
    F, case = apf(H, T, O, Vo, APFParams(eta=0.1))
    np.testing.assert_array_equal(out.F, F)
    np.testing.assert_array_equal(out.case, case)
    out = Navigator(Method("uvf"), 5).step(H, theta, Vr, T, O, Vo, 0.01)
    F, case, obstacle = answer_nearest(uvf, H, T, O, Vo, Vr=Vr)
    np.testing.assert_array_equal(out.F, F)
    np.testing.assert_array_equal(out.obstacle, obstacle)
    for name in [m for m, info in METHODS.items() if info.built_in]:  # an installed plugin's are its own
        out = Navigator(name, 5).step(H, theta, Vr, T, np.zeros((5, 0, 2)), np.zeros((5, 0, 2)), 0.01)
        A = (T - H) / np.hypot(*(T - H).T)[:, None]
        np.testing.assert_allclose(out.F, A, atol=1e-6 if name == "orca" else 0)
        assert np.all(out.case == 5) and np.all(out.obstacle == -1)


def test_navigator_orca_matches_its_agents():
    H, theta, Vr, T, O, Vo = _batch(n=3)
    nav = Navigator("orca", 3)
    agents = [OrcaAgent() for _ in range(3)]
    for _ in range(3):
        out = nav.step(H, theta, Vr, T, O, Vo, 0.01)
        HTn = np.hypot(*(T - H).T)
        A = (T - H) / HTn[:, None]
        pref = speed_law(A, theta, HTn)[:, None] * A  # preferred velocity: v_des(F = A) along A
        V = np.array([agents[i].velocity(H[i], Vr[i], pref[i], O[i], Vo[i], 0.01) for i in range(3)])
        speed = np.hypot(*V.T)
        np.testing.assert_allclose(out.v_des, speed, rtol=0, atol=0)
        np.testing.assert_allclose(out.F, V / speed[:, None], atol=1e-15)
        d = np.hypot(*(O - H[:, None, :]).transpose(2, 0, 1))
        assert out.case.tolist() == np.where((d <= 0.8).any(axis=1), 1, 5).tolist()
        H = H + V * 0.01
        O = O + Vo * 0.01
    nav.reset([1])
    # the reset reaches the ORCA method's agent of trial 1 only: its simulator is built again
    orca = nav._impl.agents
    assert orca[1]._sim is None and orca[0]._sim is not None


def test_navigator_steps_a_subset_of_its_trials_by_ids():
    # a batch's trials come and go: rows given with ids answer as those trials, ORCA with their agents
    H, theta, Vr, T, O, Vo = _batch(n=5, seed=3)
    ids = np.array([1, 3, 4])
    for name in ("ovruf", "fruf", "orca"):
        whole, part = Navigator(name, 5), Navigator(name, 5)
        alone = [Navigator(name, 1) for _ in range(5)]
        for step in range(3):
            rows = ids if step % 2 else np.array([0, 3])  # different subsets, each agent its own
            out = part.step(H[rows], theta[rows], Vr[rows], T[rows], O[rows], Vo[rows], 0.01, ids=rows)
            for j, i in enumerate(rows):
                one = alone[i].step(H[i:i + 1], theta[i:i + 1], Vr[i:i + 1], T[i:i + 1], O[i:i + 1],
                                    Vo[i:i + 1], 0.01)
                np.testing.assert_array_equal(out.F[j], one.F[0])
                np.testing.assert_array_equal(out.v_des[j], one.v_des[0])
                assert out.case[j] == one.case[0] and out.obstacle[j] == one.obstacle[0]
            if step == 0 and name != "orca":  # stateless: the rows of a full step
                full = whole.step(H, theta, Vr, T, O, Vo, 0.01)
                np.testing.assert_array_equal(out.F, full.F[rows])
            H, O = H + Vr * 0.01, O + Vo * 0.01
    nav = Navigator("ovruf", 5)
    for bad in (np.array([5]), np.array([-1]), np.array([[1]]), np.array([0.5])):
        with pytest.raises(ValueError, match="^ids: "):
            nav.step(H[:1], theta[:1], Vr[:1], T[:1], O[:1], Vo[:1], 0.01, ids=bad)
    with pytest.raises(ValueError, match="^H: "):  # rows and ids disagree
        nav.step(H[:2], theta[:2], Vr[:2], T[:2], O[:2], Vo[:2], 0.01, ids=np.array([0, 1, 2]))


def test_navigator_checks_shapes():
    H, theta, Vr, T, O, Vo = _batch()
    nav = Navigator("ovruf", 5)
    with pytest.raises(ValueError, match="^theta: "):
        nav.step(H, theta[:4], Vr, T, O, Vo, 0.01)
    with pytest.raises(ValueError, match="^O: "):
        nav.step(H, theta, Vr, T, O[:, :, 0], Vo, 0.01)
    with pytest.raises(ValueError, match="^n: "):
        Navigator("ovruf", 0)


def test_navigator_unchecked_step_is_the_checked_step():
    # the engine's path (check=False) skips only the checks: the same answers, to the bit, ORCA's
    # agents included, on subsets given by ids
    H, theta, Vr, T, O, Vo = _batch(n=6, seed=5)
    for name in METHODS:
        checked, unchecked = Navigator(name, 6), Navigator(name, 6)
        for rows in (np.arange(6), np.array([0, 2, 5]), np.array([2, 5])):
            a = checked.step(H[rows], theta[rows], Vr[rows], T[rows], O[rows], Vo[rows], 0.01, ids=rows)
            b = unchecked.step(H[rows], theta[rows], Vr[rows], T[rows], O[rows], Vo[rows], 0.01, ids=rows,
                               check=False)
            for field in ("F", "v_des", "case", "obstacle"):
                np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=f"{name} {field}")
            H, O = H + Vr * 0.01, O + Vo * 0.01


def test_rings_are_the_methods_own_radii_else_ovrufs():
    # what logs, videos and field plots draw: apf and uvf have an R of their own, no r
    assert parse_method("ovruf:r=0.3").rings == (0.3, 0.8)
    assert parse_method("apf:R=1.2").rings == (0.25, 1.2)
    assert parse_method("uvf:R=1.1").rings == (0.25, 1.1)
    assert parse_method("ruf").rings == (OVRUFParams().r, OVRUFParams().R)
