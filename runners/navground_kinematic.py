"""navground's HL, HRVO and ORCA in navground's own kinematic simulator, on ovruf's protocol scenes.

    python runners/navground_kinematic.py [--seeds 100] [--dt 0.01] [--rotation-tau S] [--json FILE]

The baseline the README sets beside the same behaviours in MuJoCo (`ovruf trials --methods
ng-hl,ng-hrvo,ng-orca`). Each protocol scene (ovruf.scenes.draw.protocol_scenario(seed)) becomes a
navground.sim World: the robot an agent with the behaviour ovruf.navigation.navground.make_behavior
builds (2WDiff kinematics, 0.1 m safety margin, ORCA's 1.5 s time horizon), a waypoint task to the
target, a 5 m bounded state estimation; each opponent an agent placed at its path's position and given
its path's velocity before every step (so the robot perceives both), and idle otherwise. The robot's
command is actuated exactly: no torques, inertia or contacts. Collisions are judged here as ovruf
judges them, and navground's own collision handling is off:

- success: the robot's centre within 0.1 m of the target, before anything else;
- collision: a centre distance of 0.2 m (the two radii) or less to an opponent;
- wall: the robot's centre outside the field less its radius; timeout: 20 s.

--rotation-tau sets navground's rotation_tau (default 0.5 s: a 2WDiff robot turns toward the desired
velocity at error / rotation_tau), the one setting that separates these figures from MuJoCo's, where
ovruf's heading loop does the turning (docs: README, "navground's planners in MuJoCo").

Each behaviour's line is followed by what it cost, in CPU ms per simulated second: navground's own
`world.update` alone, and the whole runner (its Python: the world's set-up, the opponents' replay from
tables drawn once a trial, the outcome checks). The first is navground's cost; the second is ours.

Needs the navground extra (pip install "ovruf[navground]"). A runner, not a test.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass

if __package__ in (None, ""):
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import numpy as np  # noqa: E402

from ovruf.navigation.navground import BEHAVIORS, NavgroundOrcaParams, NavgroundParams, make_behavior  # noqa: E402
from ovruf.protocol import FIELD, GOAL_TOLERANCE, OPPONENT_RADIUS, ROBOT_RADIUS, TIME_LIMIT  # noqa: E402
from ovruf.scenes.draw import protocol_scenario  # noqa: E402
from ovruf.study.stats import wilson  # noqa: E402


@dataclass(frozen=True)
class KinematicTrial:
    """One trial's outcome and what it cost this thread, in CPU seconds.

    update_s: inside navground's own `world.update` calls (the timer's own cost taken out);
    runner_s: the whole trial, this runner's Python included (the world's set-up, the opponents'
    replay, the outcome checks). updates: the calls, each one step of dt.
    """

    outcome: str
    updates: int
    update_s: float
    runner_s: float


def _clock_cost(n: int = 2000) -> float:
    """What an empty bracket of two thread_time_ns reads measures, in seconds (the median, so that
    an interrupt during the calibration does not count): each update's bracket measures that much
    more than the update, so it is taken out."""
    clock = time.thread_time_ns
    spans = []
    for _ in range(n):
        t = clock()
        spans.append(clock() - t)
    return 1e-9 * float(np.median(spans))


def timed_trial(kind: str, seed: int, dt: float, rotation_tau: float | None = None,
                clock_cost: float = 0.0) -> KinematicTrial:
    """One protocol scene in navground.sim, judged as ovruf judges it, with its cost.

    navground steps on the calling thread, so the thread's CPU clock times it (a process clock
    would also count any other thread of the process, such as MuJoCo's). clock_cost: what an
    empty bracket of clock reads measures (_clock_cost), taken out of each update's figure.
    """
    from navground import core, sim

    clock = time.thread_time_ns
    begin = clock()
    scene = protocol_scenario(seed)
    params = NavgroundOrcaParams() if kind == "ORCA" else NavgroundParams()
    world = sim.World()
    world.ignore_collisions = True
    behavior = make_behavior(kind, params)
    if rotation_tau is not None:
        behavior.rotation_tau = rotation_tau
    S, T = np.array(scene.start), np.array(scene.target)
    robot = sim.Agent(radius=params.radius, behavior=behavior, kinematics=behavior.kinematics,
                      task=sim.tasks.WaypointsTask([T], loop=False, tolerance=params.target_tolerance),
                      state_estimations=[sim.state_estimations.BoundedStateEstimation(range=params.horizon)])
    robot.position = S
    robot.orientation = math.atan2(T[1] - S[1], T[0] - S[0])
    world.add_agent(robot)
    opponents = []
    for path in scene.opponents:
        agent = sim.Agent(radius=OPPONENT_RADIUS, behavior=core.Behavior.make_type("Dummy"),
                          kinematics=core.kinematics.OmnidirectionalKinematics(1.0))
        agent.position = path.start
        world.add_agent(agent)
        opponents.append(agent)
    (x0, x1), (y0, y1) = FIELD
    tx, ty = scene.target
    steps = int(round(TIME_LIMIT / dt))
    # The opponents' paths at every step, drawn once: the same numbers opponent_states(k * dt)
    # gives one step at a time (the times are the same products), at a fraction of the cost.
    pos, vel = scene.opponent_states(np.arange(steps + 1) * dt)
    near = ROBOT_RADIUS + OPPONENT_RADIUS
    rows = pos.tolist()
    agents = list(enumerate(opponents))
    update_ns = updates = 0
    outcome = "timeout"
    for k in range(steps + 1):
        for j, agent in agents:
            agent.position = pos[k, j]
            agent.velocity = vel[k, j]
        hx, hy = robot.position.tolist()
        if any(math.hypot(px - hx, py - hy) <= near for px, py in rows[k]):
            outcome = "collision"
            break
        if not (x0 + ROBOT_RADIUS < hx < x1 - ROBOT_RADIUS and y0 + ROBOT_RADIUS < hy < y1 - ROBOT_RADIUS):
            outcome = "wall"
            break
        if math.dist((hx, hy), (tx, ty)) <= GOAL_TOLERANCE:
            outcome = "success"
            break
        if k == steps:
            break
        t = clock()
        world.update(dt)
        update_ns += clock() - t
        updates += 1
    runner_s = 1e-9 * (clock() - begin)
    return KinematicTrial(outcome, updates, max(1e-9 * update_ns - updates * clock_cost, 0.0), runner_s)


def trial(kind: str, seed: int, dt: float, rotation_tau: float | None = None) -> str:
    """One protocol scene in navground.sim; the outcome, judged as ovruf judges it."""
    return timed_trial(kind, seed, dt, rotation_tau).outcome


def cost(kind: str, seeds: int, dt: float = 0.01, rotation_tau: float | None = None) -> dict:
    """Seeds 0..seeds-1 of one behaviour: the outcomes, and CPU ms per trial and per simulated
    second of navground's update alone and of the whole runner (KinematicTrial)."""
    clock_cost = _clock_cost()
    trials = [timed_trial(kind, seed, dt, rotation_tau, clock_cost) for seed in range(seeds)]
    outcomes = [t.outcome for t in trials]
    simulated = dt * sum(t.updates for t in trials)
    update = sum(t.update_s for t in trials)
    runner = sum(t.runner_s for t in trials)
    return {"outcomes": outcomes, "updates": sum(t.updates for t in trials), "simulated_s": simulated,
            "update_s": update, "runner_s": runner,
            "update_ms_per_trial": 1e3 * update / seeds, "runner_ms_per_trial": 1e3 * runner / seeds,
            "update_ms_per_sim_s": 1e3 * update / simulated if simulated else math.nan,
            "runner_ms_per_sim_s": 1e3 * runner / simulated if simulated else math.nan,
            "update_us": 1e6 * update / max(sum(t.updates for t in trials), 1)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100, help="protocol seeds 0..N-1 (default 100)")
    ap.add_argument("--dt", type=float, default=0.01, help="the simulator's time step (default 0.01 s)")
    ap.add_argument("--rotation-tau", type=float, default=None,
                    help="navground's rotation_tau (s; default: navground's own, 0.5)")
    ap.add_argument("--json", default=None, help="also write the outcomes and costs as JSON")
    args = ap.parse_args(argv)
    out = {}
    for name, kind in BEHAVIORS.items():
        c = cost(kind, args.seeds, args.dt, args.rotation_tau)
        outcomes = c["outcomes"]
        k = outcomes.count("success")
        lo, hi = wilson(k, len(outcomes))
        counts = {o: outcomes.count(o) for o in ("success", "collision", "wall", "timeout")}
        out[name] = {**c, **counts}
        print(f"{name} ({kind}): {k}/{len(outcomes)} succeeded ({100 * k / len(outcomes):.0f} %, "
              f"95 % interval {100 * lo:.0f}-{100 * hi:.0f} %); {counts}")
        print(f"  CPU per simulated second: navground's world.update {c['update_ms_per_sim_s']:.2f} ms "
              f"({c['update_us']:.1f} us a step), with this runner {c['runner_ms_per_sim_s']:.2f} ms")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
