"""How fast the engine runs the protocol, against the physics alone.

    python runners/bench_engine.py [--trials 100] [--methods ruf,fruf,ovruf] [--threads N] [--batch-size B]

Prints three figures:
- physics_limit_steps_per_s: physics steps per second of a bare `mujoco.batch.Batch.step` on the
  same model, with as many simulations and threads as the engine uses, every simulation at a protocol
  start with constant controls (wheels at a steady cruising torque, opponents holding their starts);
  also with a constant turn (physics_limit_turning_*), which costs MuJoCo more per step;
- closed_loop_steps_per_s: physics steps per second of `run_trials` on the protocol trials, everything
  included (scene draws, navigation, control, contact checks, logs, records, batch refills);
- their ratio (wall clock), the same ratio in CPU time (steadier on a shared machine), the share of
  the run's wall time spent inside the physics calls, and the wall time of the whole run.

Timings on a shared machine are noisy: run it twice. It is a runner, never a test.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import mujoco.batch
import numpy as np

from ovruf.engine import CONTROL_SUBSTEPS, DEFAULT_BATCH_SIZE, TrialSpec, run_trials
from ovruf.navigation import parse_method
from ovruf.scenarios import protocol_scenario
from ovruf.world import build_world


def _cpu() -> float:
    t = os.times()
    return t.user + t.system


def physics_limit(nsim: int, threads: int | None = None, control_steps: int = 200, robot=None,
                  n_opponents: int = 3, turn: float = 0.0, world=None) -> dict:
    """Bare Batch.step with constant controls, from protocol starts: wall and CPU cost per step.

    turn: a constant difference torque, as a share of the torque limit (0: straight ahead). A robot
    that turns costs MuJoCo more per step (its wheels scrub) than one that drives straight, and a
    trial does both, so the straight run is the strict reference and a steady turn the other bound.
    world: an already built World (then robot and n_opponents are ignored), so that the limit and the
    closed loop run on the same compiled model.
    """
    if world is None:
        world = build_world(robot, n_opponents=n_opponents)
    n_opponents = world.n_opponents
    b = mujoco.batch.Batch(world.model, nsim, nthread=0 if threads is None else threads)
    view = world.view(b)
    scenes = [protocol_scenario(seed, n_opponents) for seed in range(nsim)]
    start = np.array([s.start for s in scenes])
    target = np.array([s.target for s in scenes])
    yaw = np.arctan2(target[:, 1] - start[:, 1], target[:, 0] - start[:, 0])
    opp = np.array([s.opponent_states(0.0)[0] for s in scenes]).reshape(nsim, n_opponents, 2)
    view.set_initial_state(None, start, yaw, opp)
    info = world.robot
    # the damping feed-forward of 0.35 m/s plus a little to accelerate: the robot cruises, not races
    cruise = info.wheel_damping * 0.35 / info.wheel_radius + 0.02 * info.torque_limit
    diff = turn * info.torque_limit
    view.set_wheel_torques(np.full(nsim, cruise - diff), np.full(nsim, cruise + diff))
    view.set_opponent_targets(opp, np.zeros_like(opp))
    b.step(nstep=CONTROL_SUBSTEPS)  # warm up outside the clock
    cpu0, t0 = _cpu(), time.perf_counter()
    for _ in range(control_steps):
        b.step(nstep=CONTROL_SUBSTEPS)
    wall, cpu = time.perf_counter() - t0, _cpu() - cpu0
    steps = nsim * control_steps * CONTROL_SUBSTEPS
    return {"physics_limit_steps_per_s": steps / wall, "physics_limit_cpu_us_per_step": 1e6 * cpu / steps}


def physics_limit_steps_per_s(nsim: int, threads: int | None = None, control_steps: int = 200,
                              robot=None, n_opponents: int = 3) -> float:
    """Physics steps per second of bare Batch.step with constant controls, from protocol starts."""
    return physics_limit(nsim, threads, control_steps, robot, n_opponents)["physics_limit_steps_per_s"]


def closed_loop(specs, threads=None, batch_size=None, robot=None, log_dir=None) -> dict:
    """Run the trials; physics steps per second (wall and CPU), and the share of the wall time spent
    inside the physics calls (Batch.step, and Batch.rollout, which the engine steps with to see the
    contacts of every substep; the rest is the engine's own Python)."""
    in_step = [0.0]
    originals = {name: getattr(mujoco.batch.Batch, name) for name in ("step", "rollout")}

    def timed(call):
        def run(self, *args, **kwargs):
            t = time.perf_counter()
            try:
                return call(self, *args, **kwargs)
            finally:
                in_step[0] += time.perf_counter() - t
        return run

    for name, call in originals.items():
        setattr(mujoco.batch.Batch, name, timed(call))
    try:
        cpu0, t0 = _cpu(), time.perf_counter()
        records = run_trials(specs, robot=robot, threads=threads, batch_size=batch_size, log_dir=log_dir)
        wall, cpu = time.perf_counter() - t0, _cpu() - cpu0
    finally:
        for name, call in originals.items():
            setattr(mujoco.batch.Batch, name, call)
    steps = sum(r["steps"] - 1 for r in records) * CONTROL_SUBSTEPS  # a log row per control step, + 1
    outcomes: dict[str, int] = {}
    for r in records:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    return {"closed_loop_steps_per_s": steps / wall, "closed_loop_cpu_us_per_step": 1e6 * cpu / steps,
            "wall_s": wall, "in_step_share": in_step[0] / wall, "physics_steps": steps,
            "trials": len(records), "outcomes": outcomes}


def closed_loop_steps_per_s(specs, threads=None, batch_size=None, robot=None) -> float:
    return closed_loop(specs, threads, batch_size, robot)["closed_loop_steps_per_s"]


def bench(trials=100, methods=("ruf", "fruf", "ovruf"), threads=None, batch_size=None, robot=None,
          logs=True) -> dict:
    """The figures of the module docstring, for trials protocol seeds of each method."""
    specs = [TrialSpec(parse_method(m), seed) for m in methods for seed in range(trials)]
    nsim = min(batch_size or DEFAULT_BATCH_SIZE, len(specs))  # what the engine will use
    limit = physics_limit(nsim, threads=threads, robot=robot)
    with tempfile.TemporaryDirectory() as tmp:
        loop = closed_loop(specs, threads=threads, batch_size=batch_size, robot=robot,
                           log_dir=tmp if logs else None)
    # again after the run: the machine is shared, so take the faster of the two
    again = physics_limit(nsim, threads=threads, robot=robot)
    limit = {k: max(limit[k], again[k]) if "per_s" in k else min(limit[k], again[k]) for k in limit}
    turning = physics_limit(nsim, threads=threads, robot=robot, turn=0.15)
    return {"methods": list(methods), "trials_per_method": trials, "nsim": nsim,
            "threads": threads or os.cpu_count(), **limit,
            "physics_limit_turning_steps_per_s": turning["physics_limit_steps_per_s"],
            "physics_limit_turning_cpu_us_per_step": turning["physics_limit_cpu_us_per_step"], **loop,
            "ratio": loop["closed_loop_steps_per_s"] / limit["physics_limit_steps_per_s"],
            "ratio_cpu": limit["physics_limit_cpu_us_per_step"] / loop["closed_loop_cpu_us_per_step"],
            "ratio_cpu_vs_turning": (turning["physics_limit_cpu_us_per_step"]
                                     / loop["closed_loop_cpu_us_per_step"])}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=100, help="protocol trials (seeds) per method")
    parser.add_argument("--methods", default="ruf,fruf,ovruf", help="comma-separated method names")
    parser.add_argument("--threads", type=int, default=None, help="batch threads (default: all CPUs)")
    parser.add_argument("--batch-size", type=int, default=None, help="simulations per Batch")
    parser.add_argument("--robot", default=None, help="robot MJCF (default: models/robot.xml)")
    parser.add_argument("--no-logs", action="store_true", help="do not write the trial logs")
    args = parser.parse_args(argv)
    result = bench(args.trials, tuple(args.methods.split(",")), args.threads, args.batch_size, args.robot,
                   logs=not args.no_logs)
    json.dump(result, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
