"""runners/bench.py: the smallest configuration runs end to end and reports every key, its figures
holding together: each ratio the quotient of the figures it names, the closed loop below the bare
physics' ceiling, counts equal to the trials run."""

import importlib.util
import json
import math
import subprocess
import sys

import pytest
from conftest import REPO

BENCH = REPO / "runners" / "bench.py"


def _load():
    sys.path.insert(0, str(REPO / "runners"))  # bench.py imports its sibling bench modules
    spec = importlib.util.spec_from_file_location("bench", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bench_reports_every_key_positive_and_finite():
    mod = _load()
    out = mod.bench(trials=2, methods=("ruf", "fruf", "ovruf"), repeats=1, control_steps=2,
                    panel=(64, 64), render_frames=3, nav_robots=10, nav_obstacles=3, nav_repeats=3,
                    vector_envs=4, vector_steps=3, compile=False, single_env_steps=30)
    figures = out["figures"]
    assert tuple(figures) == mod.KEYS
    assert set(mod.KEYS) == {
        "physics_limit_steps_per_s", "closed_loop_steps_per_s", "closed_loop_ratio", "protocol_seconds",
        "protocol_trials", "render_fps", "renderer_limit_fps", "render_ratio", "navigation_us_per_robot",
        "vector_env_steps_per_s", "vector_env_ratio", "cpu_ms_per_trial", "navground_cpu_ms_per_trial",
        "cpu_ratio_vs_navground", "numba_compile_s", "numba_cached_s", "perception_ratio", "single_env_ratio",
        "single_env_method_ratio"}
    compile_keys = ("numba_compile_s", "numba_cached_s")
    ng_keys = () if mod.navground_available() else ("navground_cpu_ms_per_trial", "cpu_ratio_vs_navground")
    for key, value in figures.items():
        if key in compile_keys + ng_keys:
            assert math.isnan(value), key
        else:
            assert math.isfinite(value) and value > 0, key
    if not ng_keys:
        assert math.isclose(figures["cpu_ratio_vs_navground"],
                            figures["cpu_ms_per_trial"] / figures["navground_cpu_ms_per_trial"])
        assert sum(out["details"]["navground_outcomes"].values()) == 2  # ORCA on the same two seeds
    assert figures["protocol_trials"] == 6
    # the closed loop does what the bare physics does and more: it cannot run faster (a margin for
    # the noise of runs this short on a shared machine)
    assert figures["closed_loop_steps_per_s"] <= 1.5 * figures["physics_limit_steps_per_s"]
    assert figures["render_fps"] <= 1.5 * figures["renderer_limit_fps"]
    # the ratios are the quotients of the figures they name
    assert math.isclose(figures["closed_loop_ratio"],
                        figures["closed_loop_steps_per_s"] / figures["physics_limit_steps_per_s"])
    assert math.isclose(figures["render_ratio"], figures["render_fps"] / figures["renderer_limit_fps"])
    assert math.isclose(figures["vector_env_ratio"],
                        figures["vector_env_steps_per_s"] / figures["closed_loop_steps_per_s"])
    assert out["details"]["vector_envs"] == 4
    # the single env's reference replays its episodes' controls: the same physics, to the bit
    assert out["details"]["single_env"]["replay_is_the_env_physics"] is True
    assert out["trust"]["floors"] == {"single_env_ratio": 1.0, "single_env_method_ratio": 1.0}
    assert out["details"]["nsim"] == 6  # the bare run had as many simulations as the engine
    assert out["details"]["render"]["panels"] == 3
    # where the closed loop's time went: physics inside wall, navigation inside the rest
    b = out["details"]["python_budget"]
    assert b["ceiling_ratio"] >= figures["closed_loop_ratio"]
    assert 0 < b["navigation_us"] and 0 < b["per_trial_us"]
    assert b["navigation_us"] + b["per_trial_us"] <= b["python_us"]
    # one call of the task's navigation part per control step (and at the last, which ends them all)
    assert 1 <= b["navigation_calls"] < 2
    assert b["control_steps"] >= 1
    text = mod.table(out)
    for key in mod.KEYS:
        assert key in text
    assert "constant controls" in text and "turn" in text
    assert "with none at all the ratio would be" in text


def test_python_budget_by_hand():
    mod = _load()
    # 100 control steps moved 50,000 physics steps in 0.5 s of physics calls and 0.6 s of wall
    # time, 0.03 s of it in 300 navigation calls; the bare run did 125,000 steps/s
    loop = {"physics_calls": 100, "physics_steps": 50_000, "physics_s": 0.5, "wall_s": 0.6,
            "navigation_s": 0.03, "navigation_calls": 300, "per_trial_s": 0.02}
    b = mod.python_budget(loop, 125_000.0, target=0.7)
    assert math.isclose(b["ceiling_ratio"], 0.8)  # 100,000 steps/s inside the calls
    assert math.isclose(b["python_us"], 1000.0)
    assert math.isclose(b["navigation_us"], 300.0) and b["navigation_calls"] == 3
    assert math.isclose(b["per_trial_us"], 200.0)
    # 0.7 allows 50,000 / 87,500 = 0.5714 s in all, 0.0714 s of it Python: 714 us a step
    assert math.isclose(b["budget_us"], 1e6 * (50_000 / 87_500 - 0.5) / 100)
    # 0.9 is above the 0.8 ceiling: no Python budget at all
    assert mod.python_budget(loop, 125_000.0, target=0.9)["budget_us"] < 0
    assert "out of reach" in mod._budget_line(mod.python_budget(loop, 125_000.0, target=0.9))


def test_bench_help_explains_every_flag():
    res = subprocess.run([sys.executable, str(BENCH), "--help"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    for flag in ("--quick", "--json", "--repeats", "--threads", "--no-render"):
        assert flag in res.stdout
    assert res.stdout.count("--") >= 6


def test_bench_json_file_has_exactly_the_keys(tmp_path, monkeypatch):
    mod = _load()
    real = mod.bench

    def tiny(**kw):  # main's sizes shrunk: the CLI path, not the timings, is under test
        return real(trials=1, methods=("ovruf",), repeats=1, threads=kw["threads"], render=kw["render"],
                    control_steps=2, nav_robots=5, nav_repeats=2, vector_envs=2, vector_steps=2,
                    single_env_steps=10, navground=False, compile=False)

    monkeypatch.setattr(mod, "bench", tiny)
    out = tmp_path / "bench.json"
    assert mod.main(["--quick", "--no-render", "--json", str(out), "--threads", "1"]) == 0
    data = json.loads(out.read_text())
    assert tuple(data) == (*mod.KEYS, "not_to_quote")
    assert data["protocol_trials"] == 1
    assert all(math.isnan(data[k]) for k in ("render_fps", "renderer_limit_fps", "render_ratio"))
    assert math.isclose(data["closed_loop_ratio"],
                        data["closed_loop_steps_per_s"] / data["physics_limit_steps_per_s"])
    assert data["closed_loop_steps_per_s"] <= 1.5 * data["physics_limit_steps_per_s"]
    assert math.isclose(data["vector_env_ratio"],
                        data["vector_env_steps_per_s"] / data["closed_loop_steps_per_s"])


def test_the_vector_env_bench_counts_the_physics_steps_of_the_sub_envs_that_stepped():
    _load()
    import bench_envs

    out = bench_envs.vector_env(3, control_steps=4, warmup=1)
    # no episode ends within 5 steps of the protocol's: every sub-env stepped, 5 substeps each time
    assert out["episodes_ended"] == 0
    assert out["physics_steps"] == 3 * 4 * 5 and out["env_steps"] == 12
    assert out["vector_env_steps_per_s"] == out["physics_steps"] / out["wall_s"]



@pytest.mark.slow  # numba compiles every kernel cold in a fresh process: 16 s of CPU
def test_the_compile_cost_is_measured_in_fresh_processes_cold_then_cached():
    mod = _load()
    from ovruf.util import jit

    out = mod.compile_cost()
    if not jit.ENABLED:
        assert all(math.isnan(v) for v in out.values())
        return
    assert out["numba_compile_s"] > 0 and out["numba_cached_s"] > 0
    # loading compiled code is cheaper than compiling it (a generous margin: the machine is shared)
    assert out["numba_cached_s"] < out["numba_compile_s"]


def test_the_bench_counts_the_physics_steps_taken_at_any_timestep(monkeypatch):
    # the oracle: the steps MuJoCo was asked for, counted at the Batch itself
    import mujoco.batch

    mod = _load()
    import bench_engine

    from ovruf.engine.batch import TrialSpec
    from ovruf.navigation import parse_method
    from ovruf.sim.world import build_world

    taken = [0]
    step, rollout = mujoco.batch.Batch.step, mujoco.batch.Batch.rollout

    def counted_step(self, nstep=1, **kw):
        taken[0] += int(nstep) * self.nsim
        return step(self, nstep=nstep, **kw)

    def counted_rollout(self, nstep, *args, ids=None, **kw):
        taken[0] += int(nstep) * (self.nsim if ids is None else len(ids))
        return rollout(self, nstep, *args, ids=ids, **kw)

    monkeypatch.setattr(mujoco.batch.Batch, "step", counted_step)
    monkeypatch.setattr(mujoco.batch.Batch, "rollout", counted_rollout)
    specs = [TrialSpec(parse_method(m), seed) for m in ("ruf", "uvf") for seed in (0, 1)]
    for timestep, substeps in ((0.002, 5), (0.005, 2)):
        world = build_world(timestep=timestep)
        taken[0] = 0
        limit = bench_engine.physics_limit(3, control_steps=4, world=world)
        assert taken[0] == 3 * (4 + 1) * substeps  # a warm-up call, then the timed ones
        taken[0] = 0
        loop = bench_engine.closed_loop(specs, robot=world)
        assert loop["physics_steps"] == taken[0] > 0
        assert limit["physics_limit_steps_per_s"] > 0
    out = mod.bench(trials=1, methods=("ruf",), repeats=1, control_steps=2, render=False, nav_robots=10,
                    nav_repeats=3, vector_envs=0, navground=False, compile=False, timestep=0.005)
    assert out["details"]["timestep"] == 0.005 and out["details"]["substeps_per_call"] == 2
    assert "physics step 5 ms, 2 a control step" in mod.table(out)
