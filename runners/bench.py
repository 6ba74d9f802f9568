"""The one benchmark: the engine and the renderer against bare MuJoCo, in one run, on one machine.

    python runners/bench.py [--quick] [--json FILE] [--repeats N] [--threads N] [--no-render]
                            [--timestep SECONDS] [--perception NAME]
    python runners/bench.py --team N [--quick] [--repeats N] [--threads N]

Everything runs on the same compiled 3-opponent world (one `build_world` call) and prints a table:

- physics_limit_steps_per_s: bare `mujoco.batch.Batch.step` (a control step's substeps a call, as the
  engine calls it: 5 at the default 2 ms, 2 at `--timestep 0.005`) with constant controls, with as
  many simulations and threads as the engine uses. The constant controls are printed with the table:
  see `bench_engine.CONSTANT_CONTROLS`;
- closed_loop_steps_per_s: physics steps per wall second of `run_trials` running the protocol trials
  (scene draws, navigation, control, contact checks, metrics, logs written as .npz, records);
- closed_loop_ratio: the second over the first;
- protocol_seconds, protocol_trials: the wall time of those trials (--quick: 3 methods x 20 seeds;
  a full run: 3 x 100, the paper's protocol);
- render_fps: composite frames per second of the `ovruf render` path (three panels, H.264 writer
  included) on three of those trials' logs;
- renderer_limit_fps: a bare `mujoco.Renderer` (update_scene + render) at one panel's size, divided
  by the number of panels; render_ratio: render_fps over it;
- navigation_us_per_robot: one `answer_nearest(ov_ruf, ...)` call on 1000 robots with 3 obstacles
  each, per robot;
- vector_env_steps_per_s: physics steps per wall second of the Gymnasium vector env (ovruf.envs,
  256 sub-envs in one Batch, driven by MethodPolicy with the same methods, next-step autoreset:
  `bench_envs.vector_env`), and vector_env_ratio: it over closed_loop_steps_per_s (NaN without the
  gym extra);
- single_env_ratio: process CPU per simulated second of one ovruf/Navigate-v0 env (`gymnasium.make`,
  its wrappers included) stepped with uniform random actions (reset on every end, as Gymnasium's
  Ant-v5 figure), over the bare physics of the same episodes: their controls replayed into one
  MjData with plain `mujoco.mj_step(model, data, nstep=5)` per 10 ms control step (5 substeps of
  2 ms), the two alternated in one process (`bench_envs.single_env`); target 2.0.
  single_env_method_ratio: the same with MethodPolicy("ovruf") choosing the actions, its own cost
  (navigation) included. NaN without the gym extra;
- cpu_ms_per_trial: the process's CPU time (time.process_time: every thread, the physics' too) over
  the protocol trials of the closed loop, per trial;
- navground_cpu_ms_per_trial: navground's own cost on the same protocol scenes: the CPU time inside
  its C++ `world.update`, ORCA in its kinematic simulator at 10 ms steps (runners/navground_kinematic),
  per trial, run beside the closed loop in every repeat. Our runner around it (its set-up, the
  opponents' replay, the outcome checks) is printed beside it, not counted in it;
  cpu_ratio_vs_navground: cpu_ms_per_trial over it. Different work, not a race: MuJoCo's dynamics
  at 2 ms against a kinematic step at 10 ms (both per simulated second are printed too). NaN
  without navground;
- numba_compile_s / numba_cached_s: what ovruf's compiled kernels (ovruf.util.jit.warm_up of the ring
  methods', the controller's and the contacts') cost a fresh process on its first call, compiling them
  into an empty cache, then loading them from it (each in a subprocess; NaN with OVRUF_NUMBA=0);
- perception_ratio: closed_loop_steps_per_s of the same protocol trials under a camera (--perception,
  default realistic: the frames, noise, delay, Kalman filter and lost commands) over the closed loop
  under none, each repeat's two loops side by side (the camera's after, then before, by turns),
  medians: what the camera costs.

`--team N` measures only what a team costs (`team_cost`): the process CPU per robot-trial of the
protocol trials (the same methods and seeds) with teams of N against one robot, the two alternated
in every repeat, medians, and their ratio (a team's trial is one slot of N robots: it should cost no
more per robot).

Beside the table (not in --json): where the closed loop's wall time goes, per control step: the
Python between the physics calls, the navigation calls' share of it, the ratio the loop would reach
if that Python took no time (the ceiling), and how much Python per control step a ratio of 0.9 allows.

Each timing is the median of --repeats runs after a warm-up; the physics limit and the closed loop
alternate, so that both see the same load on a shared machine. The load average is read before and
after each measurement: a figure measured at a load above the core count, and a ratio above its
ceiling, are flagged as not to be quoted (runners/bench_trust.py), in a line of the printout and
under "not_to_quote" in the JSON. It is a runner, never a test: tests call `bench()` with tiny sizes
and assert no timing.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco loads: the render bench draws offscreen

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

if __package__ in (None, ""):
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # the sibling bench modules
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import bench_engine  # noqa: E402
import bench_envs  # noqa: E402
import bench_navigation  # noqa: E402
import bench_trust  # noqa: E402

from ovruf.engine.batch import DEFAULT_BATCH_SIZE, TrialSpec  # noqa: E402
from ovruf.navigation import parse_method  # noqa: E402
from ovruf.perception.registry import parse_perception  # noqa: E402
from ovruf.protocol import control_substeps  # noqa: E402
from ovruf.sim.world import build_world  # noqa: E402
from ovruf.trial.navigation import MethodNavigation  # noqa: E402

KEYS = ("physics_limit_steps_per_s", "closed_loop_steps_per_s", "closed_loop_ratio", "protocol_seconds",
        "protocol_trials", "render_fps", "renderer_limit_fps", "render_ratio", "navigation_us_per_robot",
        "vector_env_steps_per_s", "vector_env_ratio", "cpu_ms_per_trial", "navground_cpu_ms_per_trial",
        "cpu_ratio_vs_navground", "numba_compile_s", "numba_cached_s", "perception_ratio", "single_env_ratio",
        "single_env_method_ratio")
METHODS = ("ruf", "fruf", "ovruf")
PERCEPTION = "realistic"  # the camera whose cost perception_ratio measures
TARGET_RATIO = 0.9  # the closed_loop_ratio the engine is held to (docs/performance.md)
TARGET_ENV_RATIO = 0.7  # the vector_env_ratio the vector env is held to, with 256 sub-envs
TARGET_SINGLE_ENV_RATIO = 2.0  # the single_env_ratio a single env is held to (Gymnasium's Ant-v5: 1.5)
VECTOR_ENVS = 256


def _median(xs):
    return float(statistics.median(xs))


def closed_loop(specs, **kw) -> dict:
    """bench_engine.closed_loop, with the process CPU time over the trials (cpu_s) and the navigation
    clock on the task's navigation part (MethodNavigation.command: its one compiled call for the ring
    methods, or its Navigator calls), which bench_engine's Navigator.step clock no longer sees."""
    clock = [0.0, 0]
    step = MethodNavigation.command

    def timed(self, state):
        t = time.perf_counter()
        try:
            return step(self, state)
        finally:
            clock[0] += time.perf_counter() - t
            clock[1] += 1

    MethodNavigation.command = timed
    try:
        cpu0 = time.process_time()
        out = bench_engine.closed_loop(specs, **kw)
        out["cpu_s"] = time.process_time() - cpu0
    finally:
        MethodNavigation.command = step
    out["navigation_s"], out["navigation_calls"] = clock
    return out


def navground_available() -> bool:
    return importlib.util.find_spec("navground") is not None


def navground_orca(seeds: int, dt: float = 0.01) -> dict:
    """navground's ORCA in its kinematic simulator on protocol seeds 0..seeds-1: CPU ms per trial
    and per simulated second inside navground's world.update (navground's own cost) and of the
    whole runner, and the outcomes (runners/navground_kinematic.cost)."""
    import navground_kinematic

    c = navground_kinematic.cost("ORCA", seeds, dt)
    return {"cpu_ms_per_trial": c["update_ms_per_trial"], "cpu_ms_per_sim_s": c["update_ms_per_sim_s"],
            "runner_ms_per_trial": c["runner_ms_per_trial"], "runner_ms_per_sim_s": c["runner_ms_per_sim_s"],
            "outcomes": {o: c["outcomes"].count(o) for o in sorted(set(c["outcomes"]))}}


_COMPILE_PROBE = ("import json, time; t = time.perf_counter(); from ovruf.util import jit; "
                  "import ovruf.navigation.kernels, ovruf.sim.kernels; "
                  "w = jit.warm_up(); print(json.dumps({'enabled': jit.ENABLED, "
                  "'seconds': time.perf_counter() - t, 'kernels': w}))")


def compile_cost() -> dict:
    """The compiled kernels' first-call cost in a fresh process (the kernel modules' import and
    warm_up), compiling into an empty numba cache, then loading from it: seconds each, NaN when the
    compiled path is off."""
    out = {"numba_compile_s": math.nan, "numba_cached_s": math.nan}
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache,
               "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
        for key in ("numba_compile_s", "numba_cached_s"):
            res = subprocess.run([sys.executable, "-c", _COMPILE_PROBE], env=env, capture_output=True,
                                 text=True, timeout=600)
            if res.returncode != 0:
                return out  # no ovruf.util.jit (an older checkout): NaN
            probe = json.loads(res.stdout.strip().splitlines()[-1])
            if not probe["enabled"]:
                return out
            out[key] = probe["kernels"]
    return out


def physics_and_closed_loop(world, trials: int, methods=METHODS, repeats: int = 3, threads=None,
                            batch_size=None, control_steps: int = 200, log_dir=None,
                            vector_envs: int = VECTOR_ENVS, vector_steps: int = 600,
                            navground: bool = True, loads=None, perception: str | None = PERCEPTION) -> dict:
    """The engine figures: medians of `repeats` alternating bare and closed-loop runs, after a warm-up,
    and of the vector env's runs, navground's ORCA and the closed loop under `perception` beside them
    (vector_envs 0, navground False or not installed, perception None: none).

    log_dir: where the last repeat's trial logs stay (the render bench replays them); the others
    write theirs to a temporary directory, as the protocol would. loads: the bench_trust.LoadLog
    that reads the load around each timed run (None: a fresh one on /proc/loadavg).
    """
    loads = loads or bench_trust.LoadLog()
    envs = vector_envs > 0 and bench_envs.available()
    ng = navground and navground_available()
    specs = [TrialSpec(parse_method(m), seed) for m in methods for seed in range(trials)]
    seen_specs = [TrialSpec(sp.method, sp.seed, perception=perception) for sp in specs] if perception else []
    nsim = min(batch_size or DEFAULT_BATCH_SIZE, len(specs))  # what the engine uses
    limit_kw = dict(threads=threads, control_steps=control_steps, world=world)
    # warm-up: first calls (imports, allocators, the threads of a Batch) outside every clock
    bench_engine.physics_limit(nsim, control_steps=max(1, control_steps // 10), threads=threads, world=world)
    closed_loop(specs[: min(len(specs), 2)], threads=threads, batch_size=batch_size, robot=world)
    if seen_specs:  # the camera's kernels too
        closed_loop(seen_specs[: min(len(specs), 2)], threads=threads, batch_size=batch_size, robot=world)
    if envs:
        bench_envs.vector_env(min(vector_envs, 8), methods, control_steps=2, threads=threads,
                              timestep=world.timestep)
    if ng:
        navground_orca(1)
    limits, straights, loops, vectors, ngs, seens = [], [], [], [], [], []
    def under_camera():
        with tempfile.TemporaryDirectory() as tmp:
            seens.append(loads.around("closed_loop_perception", closed_loop, seen_specs, threads=threads,
                                      batch_size=batch_size, robot=world, log_dir=tmp))

    for rep in range(repeats):
        # the loop under the camera beside the loop under none, after it and before it by turns (the
        # bare run and the loop under none stay a pair): a load that drifts favours neither
        if seen_specs and rep % 2:
            under_camera()
        # the steady gentle turn
        limits.append(loads.around("physics_limit", bench_engine.physics_limit, nsim, **limit_kw))
        with tempfile.TemporaryDirectory() as tmp:
            last = rep == repeats - 1 and log_dir is not None
            loops.append(loads.around("closed_loop", closed_loop, specs, threads=threads,
                                      batch_size=batch_size, robot=world, log_dir=log_dir if last else tmp))
        if seen_specs and not rep % 2:
            under_camera()
        if ng:
            ngs.append(loads.around("navground", navground_orca, trials))
        straights.append(loads.around("straight_limit", bench_engine.physics_limit, nsim, turn=0.0,
                                      **limit_kw))
        if envs:
            vectors.append(loads.around("vector_env", bench_envs.vector_env, vector_envs, methods,
                                        vector_steps, threads=threads, timestep=world.timestep))
    limit = _median([x["physics_limit_steps_per_s"] for x in limits])
    loop = _median([x["closed_loop_steps_per_s"] for x in loops])
    straight = _median([x["physics_limit_steps_per_s"] for x in straights])
    # each closed loop against the bare run beside it
    budgets = [python_budget(lo, li["physics_limit_steps_per_s"])
               for lo, li in zip(loops, limits, strict=True)]
    vector = _median([x["vector_env_steps_per_s"] for x in vectors]) if vectors else math.nan
    cpu_ms = _median([1e3 * x["cpu_s"] / x["trials"] for x in loops])
    ng = {k: _median([x[k] for x in ngs]) if ngs else math.nan
          for k in ("cpu_ms_per_trial", "cpu_ms_per_sim_s", "runner_ms_per_trial", "runner_ms_per_sim_s")}
    ng_ms = ng.pop("cpu_ms_per_trial")
    seen = _median([x["closed_loop_steps_per_s"] for x in seens]) if seens else math.nan
    # the Python per control step that the camera adds (its loop's, less the loop's under none)
    seen_us = (_median([python_budget(x, 1.0)["python_us"] for x in seens])
               - _median([b["python_us"] for b in budgets])) if seens else math.nan
    return {
        "cpu_ms_per_trial": cpu_ms,
        "navground_cpu_ms_per_trial": ng_ms,
        "cpu_ratio_vs_navground": cpu_ms / ng_ms,
        "navground_outcomes": ngs[-1]["outcomes"] if ngs else None,
        # per simulated second: the unit in which different trial lengths compare
        "cpu_ms_per_sim_s": _median([1e3 * x["cpu_s"] / (x["physics_steps"] * world.timestep)
                                     for x in loops]),
        "navground": ng,
        "physics_limit_steps_per_s": limit,
        "closed_loop_steps_per_s": loop,
        "closed_loop_ratio": loop / limit,
        "vector_env_steps_per_s": vector,
        "vector_env_ratio": vector / loop,
        "vector_envs": vector_envs if vectors else 0,
        "protocol_seconds": _median([x["wall_s"] for x in loops]),
        "protocol_trials": len(specs),
        "perception_ratio": seen / loop,
        "perception": perception if seens else None,
        "perception_python_us": seen_us,
        "perception_outcomes": seens[-1]["outcomes"] if seens else None,
        # beside the table, not in the JSON
        "nsim": nsim,
        "straight_limit_steps_per_s": straight,
        "in_step_share": _median([x["in_step_share"] for x in loops]),
        "budget": {k: _median([b[k] for b in budgets]) for k in budgets[0]},
        "outcomes": loops[-1]["outcomes"],
    }


def team_cost(trials: int, methods=METHODS, team: int = 3, repeats: int = 3, threads=None,
              batch_size=None, loads=None) -> dict:
    """Process CPU per robot-trial (ms) of the protocol trials of `methods` on seeds 0 .. trials-1,
    with teams of `team` and with one robot, alternated in every repeat after a warm-up; medians,
    their ratio, and the outcomes of the last repeat of each."""
    loads = loads or bench_trust.LoadLog()
    one = [TrialSpec(parse_method(m), seed) for m in methods for seed in range(trials)]
    many = [TrialSpec(sp.method, sp.seed, team=team) for sp in one]
    for specs in (one, many):  # warm-up
        closed_loop(specs[:2], threads=threads, batch_size=batch_size)
    runs: dict[int, list] = {1: [], team: []}
    for rep in range(repeats):
        order = ((1, one), (team, many)) if rep % 2 == 0 else ((team, many), (1, one))
        for n, specs in order:
            runs[n].append(loads.around(f"team_{n}", closed_loop, specs, threads=threads,
                                        batch_size=batch_size))
    # closed_loop's trials count records: a team's trial gives one per robot
    per = {n: _median([1e3 * x["cpu_s"] / x["trials"] for x in runs[n]]) for n in runs}
    return {"team": team, "trials": len(one), "cpu_ms_per_robot_trial_one": per[1],
            "cpu_ms_per_robot_trial_team": per[team], "ratio": per[team] / per[1],
            "outcomes_one": runs[1][-1]["outcomes"], "outcomes_team": runs[team][-1]["outcomes"]}


def python_budget(loop: dict, limit: float, target: float = TARGET_RATIO) -> dict:
    """What the closed loop's Python costs, and what the target ratio would allow it, per control step.

    ceiling_ratio: the ratio if the Python between the physics calls took no time at all (the
    physics in the loop against the bare limit: its robots turn and come near opponents, and it
    steps with rollout). python_us / navigation_us / per_trial_us: the wall time outside the
    physics calls, and inside the navigation calls and the trials' starts and ends (scenes, resets,
    records, logs), per control step. budget_us: the Python per control step that would just reach
    `target` (negative: not even free Python would).
    """
    calls = max(loop["physics_calls"], 1)
    steps = loop["physics_steps"]
    return {
        "ceiling_ratio": steps / loop["physics_s"] / limit,
        "control_steps": loop["physics_calls"],
        "python_us": 1e6 * (loop["wall_s"] - loop["physics_s"]) / calls,
        "navigation_us": 1e6 * loop["navigation_s"] / calls,
        "navigation_calls": loop["navigation_calls"] / calls,
        "per_trial_us": 1e6 * loop["per_trial_s"] / calls,
        "budget_us": 1e6 * (steps / (target * limit) - loop["physics_s"]) / calls,
        "target": target,
    }


def _longest_seed(log_dir, methods) -> list[str]:
    """The logs of the seed all of whose methods' trials last longest: no panel is held early."""
    import numpy as np

    from ovruf.trial.logfiles import log_name
    from ovruf.trial.records import label

    labels = [label(parse_method(m)) for m in methods]
    seeds = sorted({int(name[:-4].rpartition("_")[2]) for name in os.listdir(log_dir)
                    if name.endswith(".npz")})
    best, best_len = None, -1
    for seed in seeds:
        paths = [os.path.join(log_dir, log_name(lb, seed)) for lb in labels]
        if not all(os.path.exists(p) for p in paths):
            continue
        n = min(len(np.load(p)["t"]) for p in paths)
        if n > best_len:
            best, best_len = seed, n
    if best is None:
        raise SystemExit("bench: no seed ran every method")
    return [os.path.join(log_dir, log_name(lb, best)) for lb in labels]


def render_figures(world, log_paths, panel=(480, 384), frames: int = 60, repeats: int = 3,
                   fps: float = 30.0, loads=None) -> dict:
    """render_fps, renderer_limit_fps and render_ratio: medians of alternating runs after a warm-up,
    over frames where every trial still runs (a held panel costs nothing and would flatter us)."""
    import bench_render
    import numpy as np

    from ovruf.video.render import TrialLog

    logs = [TrialLog.load(p) for p in log_paths]
    frames = int(min(frames, np.floor(min(lg.t_end for lg in logs) * fps) - 1))
    if frames < 2:
        raise SystemExit("bench: the trials end too soon for a render measurement")
    n = len(logs)
    loads = loads or bench_trust.LoadLog()
    bench_render.bare_fps(world, panel, 2)  # warm-up: GL context, shaders
    bench_render.composite_fps(world, logs, panel, 2, fps, encode=True)
    bare, comp = [], []
    for _ in range(repeats):
        bare.append(loads.around("renderer_limit", bench_render.bare_fps, world, panel, frames * n)[0])
        comp.append(loads.around("render", bench_render.composite_fps, world, logs, panel, frames, fps,
                                 encode=True)[0])
    limit = _median(bare) / n
    composite = _median(comp)
    return {"render_fps": composite, "renderer_limit_fps": limit, "render_ratio": composite / limit,
            "render_frames": frames, "panel": f"{panel[0]}x{panel[1]}", "panels": n}


def bench(trials: int = 100, methods=METHODS, repeats: int = 3, threads=None, batch_size=None, robot=None,
          control_steps: int = 200, render: bool = True, panel=(480, 384), render_frames: int = 60,
          nav_robots: int = 1000, nav_obstacles: int = 3, nav_repeats: int = 300,
          vector_envs: int = VECTOR_ENVS, vector_steps: int = 600, navground: bool = True,
          compile: bool = True, timestep: float | None = None, load_reader=None,
          perception: str | None = PERCEPTION, single_env_steps: int = 2000) -> dict:
    """Every figure of the module docstring: {"figures": the JSON keys, "trust": what is not to be
    quoted and the loads, "details": the rest}.
    navground False: no navground runs; compile False: no compile-cost subprocesses; perception None:
    no closed loop under a camera (NaN figures).
    timestep: the physics step of the world (None: the default 2 ms), the bare run's and the engine's
    alike; navground keeps its own 10 ms. load_reader: a callable returning the load average (None:
    /proc/loadavg's), read before and after each measurement. single_env_steps: the control steps of
    each single env run (0: none, NaN figures)."""
    loads = bench_trust.LoadLog(load_reader)
    # first, in fresh processes, before this one's kernels are loaded
    numba_cost = (loads.around("compile", compile_cost) if compile
                  else {"numba_compile_s": math.nan, "numba_cached_s": math.nan})
    world = build_world(robot, n_opponents=3, timestep=timestep)
    with tempfile.TemporaryDirectory() as logs:
        engine = physics_and_closed_loop(world, trials, methods, repeats, threads, batch_size,
                                         control_steps, log_dir=logs, vector_envs=vector_envs,
                                         vector_steps=vector_steps, navground=navground, loads=loads,
                                         perception=perception)
        if render:
            rend = render_figures(world, _longest_seed(logs, methods), panel, render_frames, repeats,
                                  loads=loads)
        else:
            rend = {"render_fps": math.nan, "renderer_limit_fps": math.nan, "render_ratio": math.nan}
    nav = loads.around("navigation", bench_navigation.bench_navigation, nav_robots, nav_obstacles,
                       nav_repeats)
    single = {"single_env_ratio": math.nan, "single_env_method_ratio": math.nan}
    if single_env_steps > 0 and bench_envs.available():
        single = bench_envs.single_env(single_env_steps, repeats, timestep=timestep, loads=loads)
    figures = {**{k: engine[k] for k in KEYS if k in engine}, **{k: rend[k] for k in KEYS if k in rend},
               "navigation_us_per_robot": nav["median_us_per_robot"], **numba_cost,
               **{k: single[k] for k in KEYS if k in single}}
    figures = {k: figures[k] for k in KEYS}
    cores = os.cpu_count() or 1
    ceilings = {"closed_loop_ratio": (engine["budget"]["ceiling_ratio"], "the loop with no Python at all"),
                "render_ratio": (1.0, "the bare renderer, doing only part of the render's work")}
    # the env steps the same physics and more
    floors = {k: (1.0, "the bare physics of the same episodes") for k in ("single_env_ratio",
                                                                         "single_env_method_ratio")}
    trust = {"not_to_quote": bench_trust.not_to_quote(figures, loads, cores, ceilings, floors=floors),
             "loads": {k: loads.span(*bench_trust.SOURCES[k]) for k in KEYS if k in bench_trust.SOURCES},
             "ceilings": {k: c for k, (c, _) in ceilings.items()},
             "floors": {k: c for k, (c, _) in floors.items()}, "cores": cores}
    details = {
        "methods": list(methods), "trials_per_method": trials, "repeats": repeats, "nsim": engine["nsim"],
        "vector_envs": engine["vector_envs"], "vector_steps": vector_steps,
        "threads": threads or os.cpu_count(), "substeps_per_call": world.substeps,
        "timestep": world.timestep,
        "constant_controls": bench_engine.CONSTANT_CONTROLS,
        "straight_limit_steps_per_s": engine["straight_limit_steps_per_s"],
        "closed_loop_ratio_vs_straight": (engine["closed_loop_steps_per_s"]
                                          / engine["straight_limit_steps_per_s"]),
        "in_step_share": engine["in_step_share"], "python_budget": engine["budget"],
        "outcomes": engine["outcomes"], "navground_outcomes": engine["navground_outcomes"],
        "perception": engine["perception"], "perception_outcomes": engine["perception_outcomes"],
        "perception_python_us": engine["perception_python_us"],
        "cpu_ms_per_sim_s": engine["cpu_ms_per_sim_s"], "navground": engine["navground"],
        "compiled": compiled_path(),
        "render": {k: v for k, v in rend.items() if k not in KEYS},
        "navigation": {"robots": nav_robots, "obstacles": nav_obstacles, "repeats": nav_repeats},
        "single_env": {k: v for k, v in single.items() if k not in KEYS},
        "machine": machine(),
    }
    return {"figures": figures, "trust": trust, "details": details}


def compiled_path() -> str:
    """Which per-step path this process runs (ovruf.util.jit, OVRUF_NUMBA)."""
    try:
        from ovruf.util import jit
    except ImportError:
        return "numpy (no ovruf.util.jit)"
    return "numba" if jit.ENABLED else "numpy (OVRUF_NUMBA=0 or no numba)"


def machine() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"cpus": os.cpu_count(), "cpu": cpu, "python": platform.python_version(),
            "load_average": [round(x, 2) for x in os.getloadavg()]}


def table(result: dict) -> str:
    f, d = result["figures"], result["details"]
    rows = [
        ("physics_limit_steps_per_s", f"{f['physics_limit_steps_per_s']:,.0f}",
         f"bare Batch.step, nsim {d['nsim']}, {d['threads']} threads, constant controls (below)"),
        ("closed_loop_steps_per_s", f"{f['closed_loop_steps_per_s']:,.0f}",
         "run_trials on the protocol, logs included"),
        ("closed_loop_ratio", f"{f['closed_loop_ratio']:.3f}", f"target >= {TARGET_RATIO}"),
        ("protocol_seconds", f"{f['protocol_seconds']:.2f}", "target <= 30 s for 300 trials"),
        ("protocol_trials", f"{f['protocol_trials']}",
         f"{len(d['methods'])} x {d['trials_per_method']} ({', '.join(d['methods'])})"),
        ("render_fps", f"{f['render_fps']:.2f}", f"ovruf render, {d['render'].get('panels', 3)} panels "
         f"{d['render'].get('panel', '')}, H.264 included"),
        ("renderer_limit_fps", f"{f['renderer_limit_fps']:.2f}",
         "bare mujoco.Renderer at one panel / panels"),
        ("render_ratio", f"{f['render_ratio']:.3f}", "target >= 0.85"),
        ("navigation_us_per_robot", f"{f['navigation_us_per_robot']:.3f}",
         f"ov_ruf on {d['navigation']['robots']} robots x {d['navigation']['obstacles']} obstacles"),
        ("vector_env_steps_per_s", f"{f['vector_env_steps_per_s']:,.0f}",
         f"ovruf.envs vector env, {d['vector_envs']} sub-envs, MethodPolicy, {d['vector_steps']} steps"
         if d["vector_envs"] else "not measured (pip install \"ovruf[gym]\")"),
        ("vector_env_ratio", f"{f['vector_env_ratio']:.3f}",
         f"over closed_loop_steps_per_s; target >= {TARGET_ENV_RATIO} with 256 sub-envs"),
        ("cpu_ms_per_trial", f"{f['cpu_ms_per_trial']:.2f}",
         f"process CPU over the protocol trials, per trial (every thread; {d['compiled']} path)"),
        ("navground_cpu_ms_per_trial", f"{f['navground_cpu_ms_per_trial']:.2f}",
         f"navground's own world.update, ORCA, kinematic, 10 ms steps, seeds 0-{d['trials_per_method'] - 1},"
         f" per trial" if d["navground_outcomes"] else "not measured (pip install \"ovruf[navground]\")"),
        ("cpu_ratio_vs_navground", f"{f['cpu_ratio_vs_navground']:.3f}",
         "cpu_ms_per_trial over navground's: different work (dynamics at the physics step against "
         "kinematics at 10 ms), not a race"),
        ("single_env_ratio", f"{f['single_env_ratio']:.3f}",
         f"one env (gymnasium.make), random actions, over the bare mj_step of its episodes; target <= "
         f"{TARGET_SINGLE_ENV_RATIO}" if d["single_env"] else "not measured (pip install \"ovruf[gym]\")"),
        ("single_env_method_ratio", f"{f['single_env_method_ratio']:.3f}",
         "the same, MethodPolicy(\"ovruf\") choosing the actions (its navigation included)"),
        ("numba_compile_s", f"{f['numba_compile_s']:.2f}",
         "compiled kernels' first call in a fresh process, empty numba cache"),
        ("numba_cached_s", f"{f['numba_cached_s']:.2f}", "the same, loaded from the cache"),
        ("perception_ratio", f"{f['perception_ratio']:.3f}",
         f"closed loop under {d['perception']} over the same under none, alternated"
         if d["perception"] else "not measured"),
    ]
    flags = result["trust"]["not_to_quote"]
    rows = [(k, v + (" !" if k in flags else "  "), note) for k, v, note in rows]
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    lines = [f"{k:<{w0}}  {v:>{w1}}  {note}" for k, v, note in rows]
    m = d["machine"]
    lines += [
        "",
        f"medians of {d['repeats']} repeats after a warm-up; {m['cpus']} CPUs, {m['cpu']}, "
        f"load average {m['load_average']}",
        f"physics step {1e3 * d['timestep']:g} ms, {d['substeps_per_call']} a control step",
        f"constant controls of the bare run: {d['constant_controls']}",
        f"straight driving instead (equal torques, the cheapest physics): "
        f"{d['straight_limit_steps_per_s']:,.0f} steps/s, ratio {d['closed_loop_ratio_vs_straight']:.3f}",
        f"share of the closed loop's wall time inside the physics calls (Batch.rollout): "
        f"{d['in_step_share']:.3f}; "
        f"outcomes {d['outcomes']}",
        _budget_line(d["python_budget"]),
    ]
    if d["single_env"]:
        lines.append(bench_envs.single_env_line(d["single_env"]))
    if d["navground_outcomes"]:
        ng = d["navground"]
        lines.append(f"CPU ms per simulated second: ovruf's trials {d['cpu_ms_per_sim_s']:.2f}; navground's "
                     f"world.update {ng['cpu_ms_per_sim_s']:.2f}, with our runner around it "
                     f"{ng['runner_ms_per_sim_s']:.2f} ({ng['runner_ms_per_trial']:.2f} ms a trial)")
    if d["perception"]:
        lines.append(f"under {d['perception']}: {d['perception_python_us']:.0f} us more Python per control "
                     f"step than under none; outcomes {d['perception_outcomes']}")
    lines += ["", *bench_trust.lines(flags)]
    return "\n".join(lines)


def _budget_line(b: dict) -> str:
    budget = (f"a ratio of {b['target']} allows {b['budget_us']:.0f} us" if b["budget_us"] > 0
              else f"a ratio of {b['target']} is out of reach even with none")
    return (f"Python between the physics calls: {b['python_us']:.0f} us per control step "
            f"({b['control_steps']:.0f} steps): navigation {b['navigation_us']:.0f} us "
            f"({b['navigation_calls']:.2f} calls), trials' starts and ends {b['per_trial_us']:.0f} us; "
            f"with none at all the ratio would be "
            f"{b['ceiling_ratio']:.3f}; {budget}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                epilog="The figures are medians of --repeats runs after a warm-up. "
                                       "Never assert on them in tests: the machine may be shared.")
    p.add_argument("--quick", action="store_true",
                   help="3 methods x 20 protocol trials instead of the full 3 x 100, 200 vector "
                   "env steps instead of 600, and 500 single env steps instead of 2000")
    p.add_argument("--json", metavar="FILE", default=None,
                   help="also write the figures to FILE as JSON, under the keys of the table, and "
                   "under not_to_quote those measured at a load above the core count or above "
                   "their ceiling, with why")
    p.add_argument("--repeats", type=int, default=3, help="timed runs of each measurement (default 3)")
    p.add_argument("--threads", type=int, default=None,
                   help="threads of the Batch, for the bare run and the engine alike (default: one per CPU)")
    p.add_argument("--no-render", action="store_true",
                   help="skip the render figures (they are then NaN)")
    p.add_argument("--timestep", type=float, default=None, metavar="SECONDS",
                   help="the physics step of the bare run and the engine (default 0.002); it must "
                   "divide the 10 ms control period, as ovruf trials --timestep")
    p.add_argument("--team", type=int, default=None, metavar="N",
                   help="measure only what a team of N robots (2 to 6) costs: CPU per robot-trial against "
                   "one robot on the same protocol trials (--quick: 20 seeds a method, else 100)")
    p.add_argument("--perception", default=PERCEPTION, metavar="NAME",
                   help=f"the camera whose cost perception_ratio measures (default {PERCEPTION}; a "
                   "perception as ovruf trials --perception takes it; none: not measured, NaN)")
    a = p.parse_args(argv)
    if a.repeats < 1:
        p.error("--repeats: must be >= 1")
    if a.threads is not None and a.threads < 1:
        p.error("--threads: must be >= 1")
    if a.timestep is not None:
        try:
            control_substeps(a.timestep, "--timestep")
        except ValueError as exc:
            p.error(str(exc))
    try:
        perception = parse_perception(a.perception)
    except ValueError as exc:
        p.error(f"--perception: {exc}")
    if a.team is not None:
        if not 2 <= a.team <= 6:
            p.error("--team: must be 2 to 6 robots")
        t = team_cost(20 if a.quick else 100, team=a.team, repeats=a.repeats, threads=a.threads)
        print(f"team of {t['team']}: {t['cpu_ms_per_robot_trial_team']:.2f} ms CPU per robot-trial, "
              f"one robot {t['cpu_ms_per_robot_trial_one']:.2f} ms, ratio {t['ratio']:.3f} "
              f"({t['trials']} trials each, "
              f"{', '.join(METHODS)}; medians of {a.repeats})")
        return 0
    result = bench(trials=20 if a.quick else 100, repeats=a.repeats, threads=a.threads,
                   render=not a.no_render, vector_steps=200 if a.quick else 600, timestep=a.timestep,
                   perception=None if perception.exact else a.perception,
                   single_env_steps=500 if a.quick else 2000)
    print(table(result))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({**result["figures"], "not_to_quote": result["trust"]["not_to_quote"]}, fh, indent=2)
            fh.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
