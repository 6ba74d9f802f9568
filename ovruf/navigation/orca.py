"""ORCA (van den Berg et al.) through `pyrvo`: one stateful simulator per trial.

The robot is agent 0 with preferred velocity v_des A; each obstacle is an agent whose position and
velocity are overwritten from the world every control step, so pyrvo's own integration never drifts
from the physics. Only the robot's new velocity is read back.

ORCA assumes that every agent takes half of the avoidance; the scripted opponents do not, so ORCA
here is the usual "reciprocal method against non-reciprocal movers" and results must say so.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pyrvo

from ovruf.navigation.params import check_params, integer, positive, set_field, unit

MAX_NEIGHBORS = 1000


@dataclass(frozen=True)
class OrcaParams:
    """ORCA settings. Defaults chosen for 0.1 m robots moving at up to 0.7 m/s among 0.5 m/s opponents.

    neighbor_dist (m): agents farther than this are ignored. 2.5 m covers a 1.5 s horizon at the
      1.2 m/s closing speed of a head-on meeting, plus the radii.
    max_neighbors: at most this many neighbours are considered (more than the opponents we run),
      1..1000: a world holds at most 28 opponents, and pyrvo takes it as a C int.
    time_horizon (s): ORCA avoids collisions within this time; 1.5 s lets a 0.7 m/s robot side-step
      an opponent met head-on without freezing in crowds.
    robot_radius, obstacle_radius (m): 0.1 m bodies plus a 0.05 m margin each, so ORCA keeps centres
      0.3 m apart, a little beyond the ring's danger radius r = 0.25 m and clear of contact at 0.2 m.
    max_speed (m/s): the robot's top speed, the paper's 0.7 m/s.
    obstacle_max_speed (m/s): only bounds the obstacles' own (discarded) answers.
    R (m): the step is labelled case 1 when an obstacle is within R, else case 5.
    """

    neighbor_dist: float = field(default=2.5, metadata=unit("m"))
    max_neighbors: int = 10
    time_horizon: float = field(default=1.5, metadata=unit("s"))
    robot_radius: float = field(default=0.15, metadata=unit("m"))
    obstacle_radius: float = field(default=0.15, metadata=unit("m"))
    max_speed: float = field(default=0.7, metadata=unit("m/s"))
    obstacle_max_speed: float = field(default=1.0, metadata=unit("m/s"))
    R: float = field(default=0.8, metadata=unit("m"))

    def __post_init__(self):
        for name in ("neighbor_dist", "time_horizon", "robot_radius", "obstacle_radius", "max_speed",
                     "obstacle_max_speed", "R"):
            set_field(self, name, positive(name, getattr(self, name)))
        set_field(self, "max_neighbors", integer("max_neighbors", self.max_neighbors, 1, MAX_NEIGHBORS))


class OrcaAgent:
    """One trial's pyrvo simulator: the robot (agent 0) and K obstacle agents.

    The simulator is built on the first call, and rebuilt after reset() or when K changes.
    """

    def __init__(self, params: OrcaParams | None = None):
        self.params = check_params(params, OrcaParams)
        self._sim = None
        self._k = -1
        self._dt = None

    def reset(self) -> None:
        """The trial starts again: the next call builds fresh agents."""
        self._sim = None

    def _build(self, k: int, dt: float) -> None:
        p = self.params
        sim = pyrvo.RVOSimulator()
        sim.set_time_step(dt)
        # No static obstacles: time_horizon_obst only sizes an empty search.
        sim.add_agent((0.0, 0.0), p.neighbor_dist, p.max_neighbors, p.time_horizon, p.time_horizon,
                      p.robot_radius, p.max_speed, (0.0, 0.0))
        for _ in range(k):
            sim.add_agent((0.0, 0.0), p.neighbor_dist, p.max_neighbors, p.time_horizon, p.time_horizon,
                          p.obstacle_radius, p.obstacle_max_speed, (0.0, 0.0))
        self._sim, self._k, self._dt = sim, k, dt

    def velocity(self, H, Vr, v_pref, O, Vo, dt: float) -> np.ndarray:
        """The robot's new ORCA velocity (2,) for robot position H, velocity Vr and preferred velocity
        v_pref (each (2,)), obstacles O, Vo (K, 2) and control period dt (s)."""
        O = np.asarray(O, dtype=np.float64).reshape(-1, 2)
        Vo = np.asarray(Vo, dtype=np.float64).reshape(-1, 2)
        k = O.shape[0]
        dt = float(dt)
        if self._sim is None or k != self._k:
            self._build(k, dt)
        sim = self._sim
        if dt != self._dt:
            sim.set_time_step(dt)
            self._dt = dt
        sim.set_agent_position(0, tuple(map(float, H)))
        sim.set_agent_velocity(0, tuple(map(float, Vr)))
        sim.set_agent_pref_velocity(0, tuple(map(float, v_pref)))
        for i, (o, v) in enumerate(zip(O.tolist(), Vo.tolist(), strict=True), start=1):
            sim.set_agent_position(i, o)
            sim.set_agent_velocity(i, v)
            sim.set_agent_pref_velocity(i, v)
        sim.do_step()
        v = sim.get_agent_velocity(0)
        return np.array((v.x, v.y))
