"""The engine's two measurements for runners/bench.py: the bare physics and the closed loop.

- physics_limit(): physics steps per second of a bare `mujoco.batch.Batch.step` on the engine's
  model, with as many simulations and threads as the engine uses, every simulation at a protocol
  start with the constant controls of CONSTANT_CONTROLS (wall and CPU time per step);
- closed_loop(): physics steps per second of `run_trials` on protocol trials, everything included
  (scene draws, navigation, control, contact checks, logs, records, batch refills), and the wall
  time inside the physics calls, the navigation calls and each trial's start and end.

`python runners/bench.py --no-render` prints both and their ratio, as medians of repeats.
"""

from __future__ import annotations

import time

import mujoco.batch
import numpy as np

from ovruf.engine.batch import _BatchRunner, run_trials
from ovruf.navigation.navigator import Navigator
from ovruf.protocol import control_substeps
from ovruf.scenes.draw import protocol_scenario
from ovruf.sim.world import build_world

# The bare run's constant controls: every simulation starts at a protocol start facing its target;
# both wheels get the cruising torque (the damping feed-forward of 0.35 m/s, plus 2 % of the torque
# limit to accelerate), and the right wheel TURN_SHARE of the torque limit more than the left, the
# left that much less; the opponents' servos hold their start positions.
# Why this is fair: in a trial the heading loop never commands equal torques for long (it corrects the
# heading at every step and the fields swerve the robot), and a turning robot costs MuJoCo's solver
# a little more per step than one rolling straight. A gentle steady turn (the robot keeps a circle of
# a few metres, on the field, clear of the walls for the run's 2 s) is what a trial's physics looks
# like; bench.py prints straight driving (turn=0) beside it.
TURN_SHARE = 0.05
CONSTANT_CONTROLS = (f"wheels: cruise torque (damping feed-forward of 0.35 m/s + 2 % of the limit), "
                     f"right +{TURN_SHARE:.0%} / left -{TURN_SHARE:.0%} of the torque limit (a steady "
                     f"turn); opponents: servos holding their start positions")


def _cpu() -> float:
    # the process's user + system time, every thread, as os.times() gives it but to the nanosecond
    # rather than the 10 ms tick: short runs (bench_peers on a small budget) read 0 on the tick
    return time.process_time()


def physics_limit(nsim: int, threads: int | None = None, control_steps: int = 200, robot=None,
                  n_opponents: int = 3, turn: float = TURN_SHARE, world=None) -> dict:
    """Bare Batch.step with constant controls, from protocol starts: wall and CPU cost per step.

    turn: the constant difference torque, as a share of the torque limit (0: straight ahead).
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
    substeps = world.substeps  # a control step's physics steps: 5 at the default 2 ms
    b.step(nstep=substeps)  # warm up outside the clock
    cpu0, t0 = _cpu(), time.perf_counter()
    for _ in range(control_steps):
        b.step(nstep=substeps)
    wall, cpu = time.perf_counter() - t0, _cpu() - cpu0
    steps = nsim * control_steps * substeps
    return {"physics_limit_steps_per_s": steps / wall, "physics_limit_cpu_us_per_step": 1e6 * cpu / steps}


def closed_loop(specs, threads=None, batch_size=None, robot=None, log_dir=None) -> dict:
    """Run the trials; physics steps per second (wall and CPU), and where the wall time went: the
    share inside the physics calls (Batch.step, and Batch.rollout, which the engine steps with to see
    the contacts of every substep; the rest is the engine's own Python), the number of those calls
    (one per control step of the lock-stepped loop), and the time inside the navigation calls and
    inside each trial's start and end."""
    clocks = {"physics": [0.0, 0], "navigation": [0.0, 0], "trials": [0.0, 0]}  # seconds, calls
    # "trials": the work done once a trial, as it starts (its scene, tables, reset and forward) and
    # as it ends (its rows copied out, metrics, record, .npz log)
    patched = [(mujoco.batch.Batch, "step", "physics"), (mujoco.batch.Batch, "rollout", "physics"),
               (Navigator, "step", "navigation"), (_BatchRunner, "_start", "trials"),
               (_BatchRunner, "_gather", "trials"), (_BatchRunner, "_complete", "trials")]
    originals = [(owner, name, getattr(owner, name)) for owner, name, _ in patched]

    def timed(call, clock):
        def run(self, *args, **kwargs):
            t = time.perf_counter()
            try:
                return call(self, *args, **kwargs)
            finally:
                clock[0] += time.perf_counter() - t
                clock[1] += 1
        return run

    for (owner, name, call), (_, _, key) in zip(originals, patched, strict=True):
        setattr(owner, name, timed(call, clocks[key]))
    try:
        cpu0, t0 = _cpu(), time.perf_counter()
        records = run_trials(specs, robot=robot, threads=threads, batch_size=batch_size, log_dir=log_dir)
        wall, cpu = time.perf_counter() - t0, _cpu() - cpu0
    finally:
        for owner, name, call in originals:
            setattr(owner, name, call)
    # a log row per control step, + 1; each control step the physics steps of the record's timestep
    steps = sum((r["steps"] - 1) * control_substeps(r["timestep"]) for r in records)
    outcomes: dict[str, int] = {}
    for r in records:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    return {"closed_loop_steps_per_s": steps / wall, "closed_loop_cpu_us_per_step": 1e6 * cpu / steps,
            "wall_s": wall, "in_step_share": clocks["physics"][0] / wall, "physics_s": clocks["physics"][0],
            "physics_calls": clocks["physics"][1], "navigation_s": clocks["navigation"][0],
            "navigation_calls": clocks["navigation"][1], "per_trial_s": clocks["trials"][0],
            "physics_steps": steps,
            "trials": len(records), "outcomes": outcomes}
