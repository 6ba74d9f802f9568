"""A team's scene: teammates' starts and targets (docs/protocol.md, "Teams"). Pure numpy.

Robot 0 keeps its scene's start and target. Teammates 1..N-1 draw theirs in order from their own
Generator, PCG64([seed, 3]), so that the scene's own draw (PCG64(seed)), the reactive opponents'
(PCG64([seed, 1])) and the camera's (PCG64([seed, 2])) stay what they are at N = 1:

    teammate j even: start (-2.0, U(-1.5, 1.5)), then target (2.0, U(-1.5, 1.5))  (left to right)
    teammate j odd:  start (2.0, U(-1.5, 1.5)), then target (-2.0, U(-1.5, 1.5))  (right to left)

each point redrawn (one uniform per attempt) until it is at least 0.5 m from every start and target
drawn before it: robot 0's, the opponents' starts and the teammates' before it (its own start, for
a target). N = 1 draws nothing from that stream.
"""

from __future__ import annotations

import math

import numpy as np

from ovruf.protocol import MAX_TEAM, TEAM_SEPARATION
from ovruf.scenes.draw import START_X, START_Y_RANGE, TARGET_X
from ovruf.scenes.model import Scenario

TEAM_STREAM = 3  # the fourth Generator of a seed: PCG64([seed, 3])
# A cap on redraws so that a scene with no room left fails instead of hanging: six robots fit the
# 3 m of a start line at 0.5 m with room to spare, and a feasible draw never comes near it.
_MAX_REDRAWS = 10_000


def draw_teammates(seed: int, team: int, scenario: Scenario) -> tuple[tuple, ...]:
    """Teammates 1..team-1 of scenario's robot on seed: ((start, target), ...), each a pair of
    floats, drawn as the module's docstring says. ValueError if a point finds no room."""
    if isinstance(team, bool) or not isinstance(team, int | np.integer) or not 1 <= team <= MAX_TEAM:
        raise ValueError(f"team: must be 1 to {MAX_TEAM} robots, got {team!r}")
    if team == 1:
        return ()
    rng = np.random.Generator(np.random.PCG64([int(seed), TEAM_STREAM]))
    taken = [tuple(scenario.start), tuple(scenario.target), *(tuple(o.start) for o in scenario.opponents)]

    def point(x: float, what: str) -> tuple[float, float]:
        for _ in range(_MAX_REDRAWS):
            p = (x, float(rng.uniform(*START_Y_RANGE)))
            if all(math.dist(p, q) >= TEAM_SEPARATION for q in taken):
                taken.append(p)
                return p
        raise ValueError(f"no room for {what} {TEAM_SEPARATION} m from the others (seed {seed})")

    mates = []
    for j in range(1, int(team)):
        sx, tx = (START_X, TARGET_X) if j % 2 == 0 else (TARGET_X, START_X)
        s = point(sx, f"teammate {j}'s start")
        t = point(tx, f"teammate {j}'s target")
        mates.append((s, t))
    return tuple(mates)


def team_of(seed: int, team: int, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Every robot's start and target, (team, 2) each, robot 0 first: the scene's own teammates if it
    lists them (a scene file's "robots"), else those drawn from the seed."""
    mates = scenario.teammates or draw_teammates(seed, team, scenario)
    if len(mates) + 1 != team:
        raise ValueError(f"team: the scene {scenario.name!r} has {len(mates) + 1} robots, not {team}")
    starts = np.array([scenario.start, *(m[0] for m in mates)], dtype=float)
    targets = np.array([scenario.target, *(m[1] for m in mates)], dtype=float)
    return starts, targets


def crossings(starts: np.ndarray, targets: np.ndarray) -> int:
    """How many pairs of robots' straight start-to-target paths cross (proper intersections of the
    segments: touching end points or collinear overlaps do not count)."""
    n = len(starts)
    count = 0
    for j in range(n):
        for k in range(j + 1, n):
            count += _cross(starts[j], targets[j], starts[k], targets[k])
    return count


def _cross(a, b, c, d) -> bool:
    def side(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    d1, d2 = side(c, d, a), side(c, d, b)
    d3, d4 = side(a, b, c), side(a, b, d)
    return bool(d1 * d2 < 0 and d3 * d4 < 0)


__all__ = ["draw_teammates", "team_of", "crossings", "TEAM_STREAM"]
