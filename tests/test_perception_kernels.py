"""The camera's compiled step (ovruf.perception.kernels) against its numpy twin (Camera.see with the
compiled path off), to the bit: two cameras fed the same random states, rows dropping out as trials
end, give the same States and the same arrays (frames, ring, estimator, counts), under cameras
chosen to reach the corners (several frames a step, no delay, a window long enough for numpy's
pairwise sums, a missed detection in every other frame); and real trials under `realistic` (Kalman)
and its regression give the same records and logs on both paths.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.navigation import parse_method
from ovruf.navigation.obs import State
from ovruf.perception import kernels
from ovruf.perception.camera import Camera
from ovruf.perception.params import PerceptionParams
from ovruf.perception.stage import PerceptionSetup, SceneState
from ovruf.util import jit

pytestmark = pytest.mark.skipif(not jit.ENABLED, reason="the compiled path is off (OVRUF_NUMBA=0)")

SEEN = ("H", "theta", "omega", "Vr", "T", "O", "Vo")
CAMERA = ("noise", "missed", "lost", "meas", "held", "start_pose", "prev_true", "n_arrived", "n_missed")
ESTIMATOR = ("p", "v", "P00", "P01", "P11", "t", "z", "n")


def _same(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype, what
    assert a.tobytes() == b.tobytes(), what


def _walk(params, monkeypatch, nsim=6, k=3, steps=150, seed=0, headings=False):
    """Two cameras through the same trials' states, the second on numpy; compared at every step.
    headings: SceneStates, whose obstacles' headings are measured (a team's teammates)."""
    dt = 0.01
    setup = PerceptionSetup(nsim, k, dt, np.round(np.arange(steps + 1) * dt, 10))
    fast, plain = Camera(params, setup), Camera(params, setup)
    assert kernels.serves(fast, Camera)
    rng = np.random.default_rng(seed)
    slots = np.arange(nsim)
    start = np.concatenate([rng.uniform(-2, 2, (nsim, k + 1, 2)), rng.uniform(-3, 3, (nsim, k + 1, 1))], -1)
    start[:, 1:, 2] = 0.0
    for cam in (fast, plain):
        cam.initialize_episode(slots, start, slots + 40)
    H, theta, O = start[:, 0, :2].copy(), start[:, 0, 2].copy(), start[:, 1:, :2].copy()
    step = np.zeros(nsim, dtype=np.int64)
    active = slots
    frames = 0
    for _ in range(steps + 3):  # past the time limit: k clipped
        # a heading that crosses pi now and then: the short arc's interpolation
        H += rng.normal(size=H.shape) * 0.004
        theta = theta + rng.normal(size=nsim) * 0.3
        O += rng.normal(size=O.shape) * 0.004
        s = State(H[active], theta[active], rng.normal(size=len(active)), rng.normal(size=(len(active), 2)),
                  np.ones((len(active), 2)), O[active], rng.normal(size=(len(active), k, 2)), active, dt,
                  step[active])
        if headings:
            s = SceneState(s.H, s.theta, s.omega, s.Vr, s.T, s.O, s.Vo, s.ids, dt, s.k,
                           O_theta=rng.uniform(-4, 4, (len(active), k)))
        a = fast.see(s)
        monkeypatch.setattr(jit, "ENABLED", False)
        b = plain.see(s)
        monkeypatch.setattr(jit, "ENABLED", True)
        assert type(a) is type(b) is (SceneState if headings else State)
        for name in SEEN + (("O_theta",) if headings else ()):
            _same(getattr(a, name), getattr(b, name), name)
            assert getattr(a, name).strides == getattr(b, name).strides, name
        assert a.ids is b.ids and a.k is b.k
        for name in CAMERA:
            _same(getattr(fast, name), getattr(plain, name), name)
        for name in ESTIMATOR:
            if hasattr(plain.estimator, name):
                _same(getattr(fast.estimator, name), getattr(plain.estimator, name), name)
        step[active] += 1
        if rng.random() < 0.1 and len(active) > 1:  # a trial ends: its slot leaves the rows
            active = np.delete(active, rng.integers(len(active)))
        frames = int(plain.n_arrived.max())
    assert frames > 10 and plain.n_missed.sum() > 0
    return plain


@pytest.mark.parametrize("params", [
    PerceptionParams(),
    PerceptionParams(estimator="regression"),
    PerceptionParams(estimator="difference", missing=0.5),
    PerceptionParams(estimator="regression", window=19, missing=0.3, rate=250.0, delay=0.0),
    PerceptionParams(rate=230.0, delay=0.013, missing=0.5, position_noise=0.05),
    PerceptionParams(rate=20.0, delay=0.2, heading_noise=1.0),
], ids=["realistic", "regression", "difference", "long_window_fast", "kalman_fast", "slow_late"])
def test_the_camera_kernel_gives_the_numpy_cameras_bits(params, monkeypatch):
    plain = _walk(params, monkeypatch)
    # the estimator did estimate: a velocity somewhere
    assert np.abs(plain.estimator.v).max() > 0.0


def test_the_camera_kernel_measures_the_obstacles_headings_where_given(monkeypatch):
    plain = _walk(PerceptionParams(missing=0.3, heading_noise=0.05), monkeypatch, headings=True)
    # the obstacles' frames hold headings (wrapped), not the opponents' zeros
    shown = plain.held[..., 1:, 2]
    assert np.abs(shown).max() > 1.0 and np.abs(shown).max() <= np.pi


def test_the_camera_kernel_with_no_opponents_and_one_slot(monkeypatch):
    plain = _walk(PerceptionParams(missing=0.3), monkeypatch, nsim=1, k=0, steps=80)
    assert plain.estimator.v.shape == (1, 1, 2)


def test_a_camera_whose_steps_differ_runs_the_numpy_code():
    class Mine(Camera):
        def _seen(self, s, slots, k):
            return super()._seen(s, slots, k)

    setup = PerceptionSetup(2, 1, 0.01, np.arange(5) * 0.01)
    assert kernels.serves(Camera(PerceptionParams(), setup), Camera)
    assert not kernels.serves(Mine(PerceptionParams(), setup), Camera)
    cam = Camera(PerceptionParams(), setup)
    cam.estimator = object()
    assert not kernels.serves(cam, Camera)


def _trials(perception, log_dir, team=1):
    out = []
    for method in ("ruf", "ovruf"):  # a Batch of one method each (the numpy path groups the rows by method)
        specs = [TrialSpec(parse_method(method), seed, perception=perception, team=team) for seed in (1, 6)]
        for r in run_trials(specs, log_dir=log_dir, batch_size=2):
            log = np.load(r["log"])
            out.append(({k: v for k, v in r.items() if k != "log"}, {k: log[k] for k in log.files}))
    return out


@pytest.mark.parametrize("perception, team", [("realistic", 1), ("realistic:estimator=regression", 1),
                                              ("realistic", 3)])
def test_trials_under_a_camera_are_the_same_compiled_and_on_numpy(perception, team, tmp_path, monkeypatch):
    fast = _trials(perception, tmp_path / "fast", team)
    monkeypatch.setattr(jit, "ENABLED", False)
    plain = _trials(perception, tmp_path / "plain", team)
    assert len(fast) == 4 * team
    for (ra, la), (rb, lb) in zip(fast, plain, strict=True):
        assert json.dumps(ra, sort_keys=True) == json.dumps(rb, sort_keys=True)
        assert la.keys() == lb.keys() and "seen_opp_vel" in la
        for name in la:
            _same(la[name], lb[name], name)
    assert all(r["frames"] > 10 and r["lost_commands"] >= 0 for r, _ in fast)


def test_the_warm_up_compiles_both_estimators_kernels():
    assert kernels._warm_up in jit._WARM_UPS
    kernels._warm_up()
    assert len(kernels.see.signatures) >= 1


def test_the_kernels_wrap_gives_numpys_bits():
    from ovruf.util.angles import wrap

    rng = np.random.default_rng(3)
    edges = np.array([k * np.pi for k in range(-9, 10)] + [k * 2 * np.pi for k in range(-5, 6)])
    near = np.concatenate([np.nextafter(edges, np.inf), np.nextafter(edges, -np.inf), edges])
    a = np.concatenate([near, np.pi - near, rng.normal(size=20000) * 4.0, rng.normal(size=2000) * 1e6,
                        [0.0, -0.0, np.inf, -np.inf, np.nan, 1e300, -1e300, 5e-324]])
    with np.errstate(invalid="ignore"):  # inf
        ref = wrap(a)
    _same(np.array([kernels.wrap(x) for x in a]), ref, "wrap")
    _same(np.array([jit.wrap(x) for x in a]), ref, "jit.wrap")
