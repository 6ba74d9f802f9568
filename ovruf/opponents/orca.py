"""The `orca` opponents (docs/protocol.md, "Opponent behaviour"): goals of their own, and ORCA.

Each opponent walks through goals drawn uniformly in the area the protocol's opponents start in
(x in [-1.5, 1.5], y in [-1.8, 1.8]), each at a preferred speed U(0.2, 0.5); within 0.1 m of its goal
it draws the next. It avoids the other opponents and the robot through pyrvo: one simulator per trial,
the robot an agent whose position and velocity are set from MuJoCo every control step and whose
answer is never read (ORCA does not steer it, so it takes no share of the avoidance in fact, though
ORCA assumes it does); in a team's trial every robot of the team is such an agent. The draws
come from the trial's PCG64([seed, 1]): per opponent in index order x, y, speed at the start, and
again for each opponent that reaches its goal, at that control step and in index order.

As for `pursue`, an opponent's own position is its servo setpoint, integrated at the commanded
velocity; a setpoint about to leave the box the scripted paths keep to loses its outward component
(goals lie well inside it, so this only guards against an avoidance toward a wall).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pyrvo

from ovruf.opponents.pursue import keep_inside
from ovruf.protocol import FIELD, V_MAX
from ovruf.scenes.draw import OPPONENT_SPEED_RANGE, OPPONENT_X_RANGE, OPPONENT_Y_RANGE, REFLECT_MARGIN

STREAM = 1  # PCG64([seed, STREAM]): the behaviours' Generator, apart from the scene's PCG64(seed)


@dataclass(frozen=True)
class OrcaOpponentParams:
    """The protocol's values (docs/protocol.md, "Opponent behaviour"). radius: every agent's, the robot's
    too: a 0.1 m body and a 0.02 m margin."""

    neighbor_dist: float = field(default=2.5, metadata={"unit": "m"})
    time_horizon: float = field(default=1.5, metadata={"unit": "s"})
    radius: float = field(default=0.12, metadata={"unit": "m"})
    max_speed: float = field(default=0.5, metadata={"unit": "m/s"})
    goal_tolerance: float = field(default=0.1, metadata={"unit": "m"})
    speed_range: tuple[float, float] = OPPONENT_SPEED_RANGE
    goal_x: tuple[float, float] = OPPONENT_X_RANGE
    goal_y: tuple[float, float] = OPPONENT_Y_RANGE
    margin: float = field(default=REFLECT_MARGIN, metadata={"unit": "m"})

    def __post_init__(self):
        for name in ("neighbor_dist", "time_horizon", "radius", "max_speed", "goal_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0, got {value}")
        for name in ("speed_range", "goal_x", "goal_y"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"{name}: expected (low, high) with low <= high, got {(lo, hi)}")


def behaviour_rng(seed: int) -> np.random.Generator:
    """The Generator of a trial's behaviour draws: PCG64([seed, 1]), apart from the scene's."""
    return np.random.Generator(np.random.PCG64([int(seed), STREAM]))


def draw_goal(rng: np.random.Generator, params: OrcaOpponentParams) -> tuple[tuple[float, float], float]:
    """One goal and its preferred speed: x, y, speed, in that order."""
    x = rng.uniform(*params.goal_x)
    y = rng.uniform(*params.goal_y)
    return (x, y), rng.uniform(*params.speed_range)


class OrcaOpponents:
    """ORCA opponents over the active slots: goals in numpy, one pyrvo simulator per trial."""

    name = "orca"

    def __init__(self, setup, params: OrcaOpponentParams | None = None):
        self.params = p = params or OrcaOpponentParams()
        self.dt, self.k = setup.dt, setup.k
        nsim, k = setup.nsim, setup.k
        self.setpoint = np.zeros((nsim, k, 2))
        self.velocity = np.zeros((nsim, k, 2))  # the last command: each agent's current velocity
        self.goal = np.zeros((nsim, k, 2))
        self.pref_speed = np.zeros((nsim, k))
        self.goals_reached = np.zeros((nsim, k), dtype=np.int64)
        self.sims: list = [None] * nsim
        self.rngs: list = [None] * nsim
        (x0, x1), (y0, y1) = FIELD
        self.lo, self.hi = (x0 + p.margin, y0 + p.margin), (x1 - p.margin, y1 - p.margin)

    def initialize_episode(self, slots, scenes, seeds) -> np.ndarray:
        p, k = self.params, self.k
        start = np.zeros((len(slots), k, 2))
        for j, (s, scene, seed) in enumerate(zip(slots.tolist(), scenes, np.asarray(seeds).tolist(),
                                                 strict=True)):
            for i, path in enumerate(scene.scenario.opponents):
                start[j, i] = path.start
            rng = self.rngs[s] = behaviour_rng(seed)
            for i in range(k):
                self.goal[s, i], self.pref_speed[s, i] = draw_goal(rng, p)
            sim = pyrvo.RVOSimulator()
            sim.set_time_step(self.dt)
            # a team's trial (ovruf.trial.team): every robot an agent, k, k + 1, ...; one robot: agent k
            team = scene.parts.get("team")
            robots = [scene.S] if team is None else list(team[0])
            neighbours = k + len(robots) - 1
            for i in range(k):
                sim.add_agent(tuple(start[j, i].tolist()), p.neighbor_dist, neighbours, p.time_horizon,
                              p.time_horizon, p.radius, p.max_speed, (0.0, 0.0))
            for at in robots:
                sim.add_agent(tuple(map(float, at)), p.neighbor_dist, neighbours, p.time_horizon,
                              p.time_horizon, p.radius, V_MAX, (0.0, 0.0))
            self.sims[s] = sim
        self.setpoint[slots] = start
        self.velocity[slots] = 0.0
        self.goals_reached[slots] = 0
        return start

    def _next_goals(self, state, pos: np.ndarray) -> None:
        """Opponents within the tolerance of their goal draw the next one, trial by trial and in
        index order (np.nonzero's row-major order)."""
        sel = state.sel
        gap = self.goal[sel] - pos
        reached = np.hypot(gap[..., 0], gap[..., 1]) <= self.params.goal_tolerance
        if not reached.any():
            return
        for row, i in zip(*np.nonzero(reached), strict=True):
            s = int(state.ids[row])
            self.goal[s, i], self.pref_speed[s, i] = draw_goal(self.rngs[s], self.params)
            self.goals_reached[s, i] += 1

    def command(self, state):
        sel, k = state.sel, self.k
        pos = self.setpoint[sel].copy()  # sel may be a slice: a view the update below would move on
        if k == 0:
            return pos, pos.copy()
        self._next_goals(state, pos)
        gap = self.goal[sel] - pos
        dist = np.hypot(gap[..., 0], gap[..., 1])
        pref = gap * (self.pref_speed[sel] / np.maximum(dist, 1e-9))[..., None]
        vel = np.empty_like(pos)
        P, Q, V = pos.tolist(), pref.tolist(), self.velocity[sel].tolist()
        team = getattr(state, "team_H", None)  # a team's trial: every robot, (m, N, 2)
        if team is None:
            H, Vr = state.H[:, None].tolist(), state.Vr[:, None].tolist()
        else:
            H, Vr = team.tolist(), state.team_V.tolist()
        for row, s in enumerate(state.ids.tolist()):
            sim = self.sims[s]
            for i in range(k):
                sim.set_agent_position(i, P[row][i])
                sim.set_agent_velocity(i, V[row][i])
                sim.set_agent_pref_velocity(i, Q[row][i])
            for j, (h, vr) in enumerate(zip(H[row], Vr[row], strict=True)):  # the robots: not steered
                sim.set_agent_position(k + j, h)
                sim.set_agent_velocity(k + j, vr)
                sim.set_agent_pref_velocity(k + j, vr)
            sim.do_step()
            for i in range(k):
                v = sim.get_agent_velocity(i)
                vel[row, i] = (v.x, v.y)
        keep_inside(pos, vel, self.dt, self.lo, self.hi)
        self.velocity[sel] = vel
        self.setpoint[sel] = pos + vel * self.dt
        return pos, vel

    def end_episode(self, slot: int) -> None:
        self.sims[slot] = None
        self.rngs[slot] = None
