"""The compiled hot path (each package's kernels module) against its numpy twin, to the bit.

Each test names the pair it holds: navigation.kernels (through navigation.fast.RingKernel) against
the ring methods and the speed law, sim.kernels against the controller and the contacts' reduction,
trial.kernels against the outcome rules and the metrics, opponents.kernels against the scenes'
opponent tables, util.jit's pairwise sum against np.sum.

Random batches (hypothesis) for the ring methods' kernel and the controller's law, degenerate rows
included (a robot on its target, on an obstacle, two obstacles at one distance, standing obstacles),
and real trials: run_trials with the compiled path on and off gives the same records and the same
log arrays. OVRUF_NUMBA=0 turns it off.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import mujoco.batch
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.navigation import Navigator, answer_nearest, fruf, ov_ruf, parse_method, ruf, speed_law
from ovruf.navigation.fast import RingKernel, supports
from ovruf.sim import kernels as sim_kernels
from ovruf.sim.control import Controller, ControllerParams
from ovruf.sim.world import build_world
from ovruf.trial import kernels as trial_kernels
from ovruf.trial import teamkernels
from ovruf.util import jit

pytestmark = pytest.mark.skipif(not jit.ENABLED, reason="the compiled path is off (OVRUF_NUMBA=0)")

FIELDS = {"ruf": ruf, "fruf": fruf, "ovruf": ov_ruf}
METHODS = [parse_method(m) for m in ("ruf", "fruf", "ovruf", "ovruf:weights=1/1/1/0.5",
                                     "fruf:r=0.2,R=1.0", "ovruf:interference_min_speed=0")]


def _scene(seed: int, m: int, k: int):
    rng = np.random.default_rng(seed)
    H = rng.uniform(-2.5, 2.5, (m, 2))
    T = rng.uniform(-2.5, 2.5, (m, 2))
    spread = rng.choice([0.02, 0.3, 1.0], size=(m, 1, 1))
    O = H[:, None] + rng.normal(size=(m, k, 2)) * spread
    Vo = rng.normal(size=(m, k, 2)) * 0.4
    theta = rng.uniform(-4.0, 4.0, m)
    q = max(m // 8, 1)
    T[:q] = H[:q]  # on the target
    O[q:2 * q, 0] = H[q:2 * q]  # on an obstacle
    Vo[2 * q:3 * q] = 0.0  # standing opponents
    if k > 1:
        O[3 * q:4 * q, 1] = O[3 * q:4 * q, 0]  # a tie for the nearest
    O[4 * q:5 * q, 0] = H[4 * q:5 * q] + (T[4 * q:5 * q] - H[4 * q:5 * q]) * 0.3  # dead ahead
    return H, T, O, Vo, theta


def _reference(method, H, T, O, Vo, theta, v_max=0.7):
    F, case, obstacle = answer_nearest(FIELDS[method.name], H, T, O, Vo, method.params)
    HTn = np.hypot(T[:, 0] - H[:, 0], T[:, 1] - H[:, 1])
    return F, speed_law(F, theta, HTn, v_max), case, obstacle


def _same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype
    assert a.tobytes() == b.tobytes()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 300), k=st.integers(1, 5))
def test_ring_kernel_gives_answer_nearest_and_speed_law_bits(seed, m, k):
    H, T, O, Vo, theta = _scene(seed, m, k)
    method = np.random.default_rng(seed).integers(0, len(METHODS), m)
    F, v_des, case, obstacle = RingKernel(METHODS).step(method, H, T, O, Vo, theta, 0.7)
    for j, me in enumerate(METHODS):
        rows = method == j
        ref = _reference(me, H[rows], T[rows], O[rows], Vo[rows], theta[rows])
        for mine, theirs in zip((F[rows], v_des[rows], case[rows], obstacle[rows]), ref, strict=True):
            _same(mine, theirs)


def test_navigator_on_ring_kernel_answers_as_on_the_field_functions(monkeypatch):
    H, T, O, Vo, theta = _scene(7, 400, 3)
    Vr = np.zeros_like(H)
    for me in METHODS:
        fast = Navigator(me, 400)
        assert fast.kernel is not None and supports(me)
        monkeypatch.setattr(jit, "ENABLED", False)
        plain = Navigator(me, 400)
        monkeypatch.setattr(jit, "ENABLED", True)
        assert plain.kernel is None
        a = fast.step(H, theta, Vr, T, O, Vo, 0.01)
        b = plain.step(H, theta, Vr, T, O, Vo, 0.01)
        for x, y in zip((a.F, a.v_des, a.case, a.obstacle), (b.F, b.v_des, b.case, b.obstacle), strict=True):
            _same(x, y)
    # no obstacles, other methods, a user's parameters type: the numpy path
    assert Navigator("apf", 2).kernel is None and Navigator("orca", 2).kernel is None
    out = Navigator("ruf", 2).step(H[:2], theta[:2], Vr[:2], T[:2], O[:2, :0], Vo[:2, :0], 0.01)
    assert (out.case == 5).all() and (out.obstacle == -1).all()


_ROBOT = []


def _robot():
    if not _ROBOT:
        _ROBOT.append(build_world(None, n_opponents=1).robot)
    return _ROBOT[0]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 200), steps=st.integers(1, 8),
       limit=st.sampled_from([None, 0.02, 0.5]))
def test_control_law_kernel_gives_the_controller_numpy_bits(seed, n, steps, limit):
    rng = np.random.default_rng(seed)
    robot = _robot()
    params = ControllerParams(torque_limit=limit)
    fast = Controller(robot, params, n)
    plain = Controller(robot, params, n)
    plain.compiled = False  # as OVRUF_NUMBA=0 builds it
    assert fast.compiled
    for _ in range(steps):
        m = int(rng.integers(1, n + 1))
        ids = None if m == n and rng.random() < 0.5 else np.sort(rng.choice(n, m, replace=False))
        m = n if ids is None else m
        F = rng.normal(size=(m, 2)) * rng.choice([1e-3, 1.0], size=(m, 1))
        F[rng.random(m) < 0.2] = 0.0  # no heading: hold and stop
        v_des = rng.uniform(0.0, 0.7, m)
        theta = rng.uniform(-4.0, 4.0, m)
        omega = rng.normal(size=m) * 6.0
        v = rng.normal(size=m) * 0.6
        e = rng.uniform(-np.pi, np.pi, m)
        dt = 0.01
        for call in ("torques", "torques_from_error"):
            first = F if call == "torques" else e
            rest = (v_des, theta, omega, v, dt, ids) if call == "torques" else (v_des, omega, v, dt, ids)
            a = getattr(fast, call)(first, *rest)
            b = getattr(plain, call)(first, *rest)
            _same(a[0], b[0])
            _same(a[1], b[1])
            _same(fast.integral, plain.integral)


def test_control_law_kernel_refuses_what_the_numpy_controller_refuses():
    robot = _robot()
    c = Controller(robot, None, 3)
    with pytest.raises(IndexError):
        c.torques(np.ones((2, 2)), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), 0.01, ids=[0, 3])
    # scalars broadcast on the numpy path, as before
    left, right = c.torques(np.ones((3, 2)), 0.5, np.zeros(3), 0.0, 0.0, 0.01)
    assert left.shape == right.shape == (3,)


def _trials(specs, log_dir):
    out = []
    for r in run_trials(specs, log_dir=log_dir, batch_size=7):
        log = np.load(r["log"])
        arrays = {k: log[k] for k in log.files if k != "meta"}
        meta = json.loads(str(log["meta"]))
        out.append(({k: v for k, v in r.items() if k != "log"}, arrays, meta))
    return out


def test_real_trials_are_the_same_on_every_kernel_and_on_numpy(tmp_path, monkeypatch):
    specs = [TrialSpec(parse_method(m), seed) for seed in (0, 5, 11) for m in
             ("ruf", "fruf", "ovruf", "apf", "ovruf:weights=1/1/1/0.5")]
    fast = _trials(specs, tmp_path / "fast")
    monkeypatch.setattr(jit, "ENABLED", False)
    plain = _trials(specs, tmp_path / "plain")
    for (ra, aa, ma), (rb, ab, mb) in zip(fast, plain, strict=True):
        assert json.dumps(ra, sort_keys=True) == json.dumps(rb, sort_keys=True)
        assert ma == mb
        assert aa.keys() == ab.keys()
        for k in aa:
            _same(aa[k], ab[k])
    assert {r["outcome"] for r, _, _ in fast} >= {"success"}


def _probe(env: dict) -> dict:
    code = ("import json, os; from ovruf.util import jit; "
            "print(json.dumps({'enabled': jit.ENABLED, 'cache': os.environ.get('NUMBA_CACHE_DIR')}))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_warm_up_runs_the_kernel_modules_warm_ups():
    from ovruf.navigation import kernels as navigation_kernels

    # each kernel module registers its own (util names no layer above it); the trial's are imported
    assert navigation_kernels._warm_up in jit._WARM_UPS and sim_kernels._warm_up in jit._WARM_UPS
    assert jit.warm_up() > 0.0


def test_ovruf_numba_0_turns_it_off_and_the_cache_goes_to_the_user_cache(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("OVRUF_NUMBA", "NUMBA_CACHE_DIR")}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    on = _probe(env)
    assert on == {"enabled": True, "cache": str(tmp_path / "ovruf" / "numba")}
    off = _probe({**env, "OVRUF_NUMBA": "0"})
    assert off["enabled"] is False
    mine = _probe({**env, "NUMBA_CACHE_DIR": str(tmp_path / "elsewhere")})
    assert mine["cache"] == str(tmp_path / "elsewhere")  # a cache the user set stays


class _State:
    """A TrialState's fields for the outcome rules, over m random rows."""

    def __init__(self, rng, m, k):
        self.m = m
        self.H = rng.uniform(-2, 2, (m, 2))
        self.T = self.H + rng.normal(size=(m, 2)) * rng.choice([0.05, 1.0], size=(m, 1))
        self.theta = rng.uniform(-np.pi, np.pi, m)
        self.omega = rng.normal(size=m)
        self.v = rng.normal(size=m)
        self.O = rng.normal(size=(m, k, 2))
        self.Vo = rng.normal(size=(m, k, 2))
        bad = rng.random(m) < 0.1
        if k:
            self.O[bad, 0, 0] = rng.choice([np.nan, np.inf, -np.inf])
        self.omega[rng.random(m) < 0.05] = np.nan
        self.k = rng.integers(1990, 2001, m)
        self.max_steps = 2000
        self.ids = np.arange(m)
        self.touched_opponent = rng.random(m) < 0.1
        self.touched_wall = rng.random(m) < 0.1
        self.warnings = (rng.random((m, 8)) < 0.02).astype(np.int32)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 200), k=st.integers(0, 5))
def test_judge_builtin_kernel_gives_the_outcome_rules_codes(seed, m, k):
    from ovruf.protocol import GOAL_TOLERANCE
    from ovruf.trial import outcomes
    from ovruf.trial.task import _judge

    s = _State(np.random.default_rng(seed), m, k)
    registered = outcomes.registered()
    assert tuple(o.rule for o in registered) == outcomes.BUILT_IN_RULES
    order = np.array(sorted(range(5), key=lambda i: registered[i].priority), dtype=np.int64)
    codes, done = trial_kernels.judge_builtin(s.H, s.T, s.theta, s.omega, s.v, s.O, s.Vo, s.k, s.max_steps,
                                              s.touched_opponent, s.touched_wall, s.warnings, GOAL_TOLERANCE,
                                              order)
    ref = _judge(registered, s)
    if ref is None:
        assert not done and not codes.any()
    else:
        assert done
        _same(codes, ref)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 300), nstep=st.integers(1, 10), k=st.integers(0, 5))
def test_touches_kernel_is_the_world_numpy_reduction(seed, m, nstep, k):
    # contact sensors' "found" counts: mostly 0, some touches, and junk (negative, NaN) in the columns
    # that are not contacts and in some that are
    rng = np.random.default_rng(seed)
    ns = k + 1 + int(rng.integers(0, 6))
    sd = rng.choice([0.0, 0.0, 0.0, 0.0, 1.0, 2.0, -1.0, np.nan], size=(m, nstep, ns))
    cols = rng.permutation(ns)
    opp_cols, wall_col = cols[:k].astype(np.int64), int(cols[k])
    opponent, wall = np.empty(m, dtype=bool), np.empty(m, dtype=bool)
    sim_kernels.touches(sd, opp_cols, wall_col, opponent, wall)
    # world.WorldView.step_watching_contacts' numpy path
    np.testing.assert_array_equal(opponent, (sd[:, :, opp_cols] > 0).any(axis=(1, 2)))
    np.testing.assert_array_equal(wall, (sd[:, :, wall_col] > 0).any(axis=1))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 700), k=st.integers(0, 4))
def test_the_metrics_norm_is_numpys(seed, n, k):
    from ovruf.trial.metrics import _norm2

    x = np.random.default_rng(seed).normal(size=(n, k, 2)) * 3.0
    _same(_norm2(x), np.linalg.norm(x, axis=-1))


def test_npz_bytes_load_as_np_savez_writes_them():
    import io
    import zipfile

    from ovruf.engine.logwrite import _savez, npz_bytes
    from ovruf.trial.records import meta_array

    rng = np.random.default_rng(3)
    meta = {"label": "a\u00e9b", "scenario": {"x": [1.5, 2.0]}, "r": 0.25}
    arrays = {"t": np.arange(50) * 0.01, "robot_pose": rng.normal(size=(50, 3)),
              "opp_pos": rng.normal(size=(50, 3, 2)), "case": rng.integers(1, 6, 50).astype(np.int8),
              "empty": np.zeros((0, 3, 2)), "target": np.zeros(2),
              "fortran": np.asfortranarray(rng.random((3, 4))),
              "meta": meta_array(meta, json.dumps(meta["scenario"]))}
    data = npz_bytes(arrays)
    assert zipfile.ZipFile(io.BytesIO(data)).testzip() is None
    mine, theirs = np.load(io.BytesIO(data)), np.load(io.BytesIO(_savez(arrays)))
    assert mine.files == theirs.files == list(arrays)
    for key in arrays:
        _same(mine[key], theirs[key])
    assert str(mine["meta"]) == json.dumps(meta)
    assert npz_bytes(arrays) == data  # no clock in the archive


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 2500), k=st.integers(0, 4),
       nan=st.booleans())
def test_trial_sums_kernel_gives_trial_metrics_numpy_bits(seed, n, k, nan):
    from ovruf.trial.metrics import trial_metrics

    rng = np.random.default_rng(seed)
    log = {"robot_pose": np.cumsum(rng.normal(size=(n, 3)) * 0.01, axis=0),
           "opp_pos": rng.normal(size=(n, k, 2)), "case": rng.integers(1, 6, n).astype(np.int8),
           "omega": rng.normal(size=n) * 3,
           "power": rng.random(n) * 5, "target": np.array([2.0, 0.5]), "start": np.array([-2.0, 0.1])}
    if nan and k:
        log["opp_pos"][rng.integers(0, n), rng.integers(0, k), 0] = np.nan
    fast = trial_metrics(log, "success", 1.0, radii=0.2)
    jit.ENABLED = False
    try:
        plain = trial_metrics(log, "success", 1.0, radii=0.2)
    finally:
        jit.ENABLED = True
    assert json.dumps(fast, sort_keys=True) == json.dumps(plain, sort_keys=True)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 20000))
def test_jit_pairwise_sum_is_np_sum(seed, n):
    a = np.random.default_rng(seed).normal(size=n) * 10.0 ** np.random.default_rng(seed).integers(-8, 8, n)
    assert jit.pairwise_sum(a, n) == np.sum(a)


def test_opponent_table_kernel_gives_the_scenarios_own_tables():
    from ovruf.opponents.scripted import ScriptedOpponents
    from ovruf.scenes.draw import protocol_scenario
    from ovruf.scenes.named import NAMED_SCENARIOS, make_scene
    from ovruf.trial.provider import Scene

    dt = 0.01
    t_grid = np.arange(2001) * dt
    part = ScriptedOpponents(1, 3, 2001, dt, t_grid)
    scenes = [protocol_scenario(seed) for seed in range(40)]
    scenes += [protocol_scenario(seed, motion="random") for seed in range(40)]
    scenes += [protocol_scenario(seed, n_opponents=k) for seed in range(5) for k in (1, 5)]
    scenes += [make_scene(name) for name in NAMED_SCENARIOS]
    for sc in scenes:
        if not sc.n_opponents:
            continue
        fast = part.tabulate(Scene(0, sc, None, None, 0.0))
        jit.ENABLED = False
        try:
            plain = part.tabulate(Scene(0, sc, None, None, 0.0))
        finally:
            jit.ENABLED = True
        _same(fast[0], plain[0])
        _same(fast[1], plain[1])


EPISODE = """
import json
import gymnasium as gym
from ovruf.envs import MethodPolicy

env = gym.make("ovruf.envs:ovruf/Navigate-v0")
policy = MethodPolicy("ovruf", env)
obs, _ = env.reset(seed=3)
done = False
while not done:
    obs, reward, terminated, truncated, info = env.step(policy(obs))
    done = terminated or truncated
record = {k: v for k, v in info["record"].items() if k not in ("log",)}
print(json.dumps(record, sort_keys=True))
"""


def test_the_single_env_runs_without_numba_and_gives_the_compiled_episode():
    # the single env's lean step is compiled; without numba it steps on the numpy code, the same record
    env = {k: v for k, v in os.environ.items() if k != "OVRUF_NUMBA"}
    runs = [subprocess.run([sys.executable, "-c", EPISODE], env={**env, **extra}, capture_output=True,
                           text=True, timeout=600) for extra in ({}, {"OVRUF_NUMBA": "0"})]
    for r in runs:
        assert r.returncode == 0, r.stderr[-2000:]
    on, off = (json.loads(r.stdout.strip().splitlines()[-1]) for r in runs)
    assert on == off and on["steps"] > 100


def test_the_single_env_takes_a_plugin_outcome_off_the_compiled_judge():
    import gymnasium as gym

    import ovruf
    from ovruf.trial.outcomes import unregister_outcome

    # a plugin rule: the episode ends at 1 s (the compiled judge knows the built-in rules only)
    ovruf.register_outcome("one_second", lambda s: s.t >= 1.0, colour=(0.5, 0.5, 0.5), priority=5)
    try:
        env = gym.make("ovruf.envs:ovruf/Navigate-v0")
        env.reset(seed=0)
        steps, done = 0, False
        while not done:
            _, _, terminated, truncated, info = env.step(env.action_space.sample() * 0)
            steps, done = steps + 1, terminated or truncated
        assert info["record"]["outcome"] == "one_second" and steps == 100
        env.close()
    finally:
        unregister_outcome("one_second")


# -- a team's kernels (ovruf.trial.teamkernels, sim.kernels.team_touches) ----------------------------

def test_team_trials_are_the_same_on_every_kernel_and_on_numpy(tmp_path, monkeypatch):
    # 7 slots for 12 trials: slots refill, robots end and are held while their teammates run
    specs = [TrialSpec(parse_method(m), seed, team=3) for seed in (0, 5, 11)
             for m in ("ruf", "fruf", "ovruf", "orca")]
    specs += [TrialSpec(parse_method("ovruf"), seed, team=2, opponent_behavior="pursue") for seed in (1, 2)]
    fast = _trials(specs, tmp_path / "fast")
    monkeypatch.setattr(jit, "ENABLED", False)
    plain = _trials(specs, tmp_path / "plain")
    assert len(fast) == 12 * 3 + 2 * 2
    for (ra, aa, ma), (rb, ab, mb) in zip(fast, plain, strict=True):
        assert json.dumps(ra, sort_keys=True) == json.dumps(rb, sort_keys=True)
        assert ma == mb
        assert aa.keys() == ab.keys()
        for k in aa:
            _same(aa[k], ab[k])
    assert {r["outcome"] for r, _, _ in fast} >= {"success"}


def _team_ring(n, nsim, seeds):
    """A team's slot ring with trials started and stepped under random torques, some robots ended."""
    from ovruf.engine.slots import SlotRing
    from ovruf.trial.team import TeamTask

    world = build_world(None, team=n)
    specs = [TrialSpec(parse_method("ovruf"), int(seed), team=n) for seed in seeds]
    ring = SlotRing(world, nsim, 1, lambda view: TeamTask(world, view, specs, nsim))
    ring.task.initialize_episode(np.arange(nsim), np.arange(nsim))
    ring.started(np.arange(nsim))
    return ring


@pytest.mark.parametrize("n", [2, 3, 5])
def test_team_observe_kernel_gives_the_numpy_reads_bits(n):
    from ovruf.trial.team import _take

    rng = np.random.default_rng(n)
    nsim = 6
    ring = _team_ring(n, nsim, range(nsim))
    task, ctx = ring.task, ring.ctx
    assert task._columns is not None
    for step in range(12):
        ring.begin_iteration()
        ctx.active = np.arange(nsim) if step % 3 == 0 else np.sort(rng.choice(nsim, 3, replace=False))
        ctx.sel = slice(None) if len(ctx.active) == nsim else ctx.active
        ctx.touched_team[:] = rng.random((nsim, n)) < 0.3
        ctx.touched_opponent[:] = rng.random((nsim, n)) < 0.3
        task.tau[:] = rng.normal(size=task.tau.shape)
        before = ({k: v.copy() for k, v in ctx.log.items()}, task.wheel_angle.copy())
        fast = task._read_compiled(ctx)
        logs_fast, angle_fast = {k: v.copy() for k, v in ctx.log.items()}, task.wheel_angle.copy()
        for k, v in before[0].items():
            ctx.log[k][...] = v
        task.wheel_angle = before[1]
        plain = task._read(ctx)
        assert len(fast) == len(plain) == 15
        for a, b in zip(fast, plain, strict=True):
            _same(a, b)
        for k in logs_fast:
            _same(logs_fast[k], ctx.log[k])
        _same(angle_fast, task.wheel_angle)
        # the held robots' servo, on the rows of the state just read
        task.code[:] = rng.random((nsim, n)) < 0.5
        task.hold[:] = rng.normal(size=task.hold.shape)
        task.hold[:, 0, :2] = task.view.team_positions()[:, 0]  # on the spot: a zero offset
        state = task.observe(ctx)
        held = state.held
        m = len(state.robots.ids)
        F, v_des = np.full((2, m, 2), np.nan), np.full((2, m), np.nan)
        for i, on in enumerate((True, False)):
            jit.ENABLED = on
            try:
                task._hold(ctx.sel, state.robots, held, F[i], v_des[i])
            finally:
                jit.ENABLED = True
        _same(F[0], F[1])
        _same(v_des[0], v_des[1])
        # the running robots' rows
        taken = []
        for on in (True, False):
            jit.ENABLED = on
            try:
                taken.append(_take(state.robots, state.go))
            finally:
                jit.ENABLED = True
        for name in ("H", "theta", "omega", "v", "Vr", "T", "O", "Vo", "k", "ids", "sel", "touched_opponent",
                     "touched_wall", "touched_team", "warnings", "teammate"):
            _same(getattr(taken[0], name), getattr(taken[1], name))
        ring.physics(None)
        ring.g += 1
        ctx.step[:] += 1


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 200), k=st.integers(0, 5), n=st.integers(2, 6))
def test_judge_team_kernel_gives_the_team_outcome_codes(seed, m, k, n):
    from ovruf.protocol import GOAL_TOLERANCE
    from ovruf.trial import outcomes
    from ovruf.trial.task import _judge

    rng = np.random.default_rng(seed)
    s = _State(rng, m, k + n - 1)
    s.touched_team = rng.random(m) < 0.1
    big = rng.random(m) < 0.1  # finite values whose sum overflows in some orders only
    s.O[big] = rng.choice([1e308, -1e308, 7e307], size=s.O[big].shape)
    ours = (*outcomes.registered(), outcomes.COLLISION_TEAM)
    order = np.array(sorted(range(6), key=lambda i: ours[i].priority), dtype=np.int64)
    codes, done = teamkernels.judge_team(s.H, s.T, s.theta, s.omega, s.v, s.O.reshape(m, -1),
                                         s.Vo.reshape(m, -1), s.k, s.max_steps, s.touched_opponent,
                                         s.touched_wall, s.warnings, s.touched_team, GOAL_TOLERANCE, order)
    with np.errstate(over="ignore", invalid="ignore"):
        ref = _judge(ours, s)
    if ref is None:
        assert not done and not codes.any()
    else:
        assert done
        _same(codes, ref)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 100), nstep=st.integers(1, 10), k=st.integers(0, 4),
       n=st.integers(2, 6))
def test_team_touches_kernel_is_the_world_numpy_reduction(seed, m, nstep, k, n):
    rng = np.random.default_rng(seed)
    world = build_world(None, n_opponents=k, team=n)
    view = world.view(mujoco.batch.Batch(world.model, 1, nthread=1))
    ns = world.model.nsensordata
    sd = rng.choice([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 2.0, -1.0, np.nan], size=(m, nstep, ns))
    fast = view._team_touches(sd)
    jit.ENABLED = False
    try:
        plain = view._team_touches(sd)
    finally:
        jit.ENABLED = True
    for a, b in zip(fast, plain, strict=True):
        _same(a, b)
