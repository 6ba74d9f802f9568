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

Needs the navground extra (pip install "ovruf[navground]"). A runner, not a test.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

if __package__ in (None, ""):
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import numpy as np  # noqa: E402

from ovruf.navigation.navground import BEHAVIORS, NavgroundOrcaParams, NavgroundParams, make_behavior  # noqa: E402
from ovruf.protocol import FIELD, GOAL_TOLERANCE, OPPONENT_RADIUS, ROBOT_RADIUS, TIME_LIMIT  # noqa: E402
from ovruf.scenes.draw import protocol_scenario  # noqa: E402
from ovruf.trial.metrics import wilson  # noqa: E402


def trial(kind: str, seed: int, dt: float, rotation_tau: float | None = None) -> str:
    """One protocol scene in navground.sim; the outcome, judged as ovruf judges it."""
    from navground import core, sim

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
    steps = int(round(TIME_LIMIT / dt))
    for k in range(steps + 1):
        pos, vel = scene.opponent_states(k * dt)
        for agent, p, v in zip(opponents, pos, vel, strict=True):
            agent.position = p
            agent.velocity = v
        H = np.asarray(robot.position, dtype=float)
        if len(pos) and np.hypot(*(pos - H).T).min() <= ROBOT_RADIUS + OPPONENT_RADIUS:
            return "collision"
        inside = x0 + ROBOT_RADIUS < H[0] < x1 - ROBOT_RADIUS and y0 + ROBOT_RADIUS < H[1] < y1 - ROBOT_RADIUS
        if not inside:
            return "wall"
        if math.dist(H, T) <= GOAL_TOLERANCE:
            return "success"
        if k == steps:
            return "timeout"
        world.update(dt)
    return "timeout"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100, help="protocol seeds 0..N-1 (default 100)")
    ap.add_argument("--dt", type=float, default=0.01, help="the simulator's time step (default 0.01 s)")
    ap.add_argument("--rotation-tau", type=float, default=None,
                    help="navground's rotation_tau (s; default: navground's own, 0.5)")
    ap.add_argument("--json", default=None, help="also write the outcomes as JSON")
    args = ap.parse_args(argv)
    out = {}
    for name, kind in BEHAVIORS.items():
        outcomes = [trial(kind, seed, args.dt, args.rotation_tau) for seed in range(args.seeds)]
        k = outcomes.count("success")
        lo, hi = wilson(k, len(outcomes))
        counts = {o: outcomes.count(o) for o in ("success", "collision", "wall", "timeout")}
        out[name] = {"outcomes": outcomes, **counts}
        print(f"{name} ({kind}): {k}/{len(outcomes)} succeeded ({100 * k / len(outcomes):.0f} %, "
              f"95 % interval {100 * lo:.0f}-{100 * hi:.0f} %); {counts}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
