"""A team's scene: teammates' starts and targets (docs/protocol.md, "Teams"). Pure numpy.

Robot 0 keeps its scene's start and target. Teammates 1..N-1 draw theirs in order from their own
Generator, PCG64([seed, 3]), so that the scene's own draw (PCG64(seed)), the reactive opponents'
(PCG64([seed, 1])) and the camera's (PCG64([seed, 2])) stay what they are at N = 1:

    teammate j even: start (-2.0, U(-1.5, 1.5)), then target (2.0, U(-1.5, 1.5))  (left to right)
    teammate j odd:  start (2.0, U(-1.5, 1.5)), then target (-2.0, U(-1.5, 1.5))  (right to left)

each point redrawn (one uniform per attempt) until it is at least 0.5 m from every start and target
drawn before it: robot 0's, the opponents' starts and the teammates' before it (its own start, for
a target). N = 1 draws nothing from that stream.

Five or six robots can leave a start line with no room: points 0.5 m apart block up to 1 m each of
its 3 m, so the redraw would never end. Where a point's line has no room left (or _MAX_REDRAWS draws
find none), the teammates' draw starts over from teammate 1, the stream going on from where it
stands. A draw that never runs out of room is the rule's own, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from ovruf.protocol import MAX_TEAM, TEAM_SEPARATION
from ovruf.scenes.draw import START_X, START_Y_RANGE, TARGET_X
from ovruf.scenes.model import Scenario

TEAM_STREAM = 3  # the fourth Generator of a seed: PCG64([seed, 3])
# A cap on one point's redraws, for room left only as slivers (a draw that never finds room starts
# the teammates' draw over, as one whose line has none); a draw with room to speak of never nears it.
_MAX_REDRAWS = 10_000
# Starting over ends at five robots after a few tries (seeds 0 to 999 all find room). Six robots
# put six points on each 3 m line, 0.5 m apart, with 0.5 m to spare: robot 0's own start often leaves
# no draw that fits, and the cap ends those seeds' search in about a tenth of a second.
_MAX_RESTARTS = 200


class _NoRoom(Exception):
    pass


def free_length(x: float, taken, separation: float = TEAM_SEPARATION) -> float:
    """How much of the start line at x (y in START_Y_RANGE) lies at least `separation` from every
    point of taken (m): the line less the open intervals the points block."""
    lo, hi = START_Y_RANGE
    blocked = []
    for qx, qy in taken:
        dx2 = (x - qx) ** 2
        if dx2 < separation**2:
            h = math.sqrt(separation**2 - dx2)
            a, b = max(qy - h, lo), min(qy + h, hi)
            if a < b:
                blocked.append((a, b))
    free, at = 0.0, lo
    for a, b in sorted(blocked):
        if a > at:
            free += a - at
        at = max(at, b)
    return free + max(hi - at, 0.0)


def draw_teammates(seed: int, team: int, scenario: Scenario) -> tuple[tuple, ...]:
    """Teammates 1..team-1 of scenario's robot on seed: ((start, target), ...), each a pair of
    floats, drawn as the module's docstring says. ValueError if no draw finds room for them all."""
    if isinstance(team, bool) or not isinstance(team, int | np.integer) or not 1 <= team <= MAX_TEAM:
        raise ValueError(f"team: must be 1 to {MAX_TEAM} robots, got {team!r}")
    if team == 1:
        return ()
    rng = np.random.Generator(np.random.PCG64([int(seed), TEAM_STREAM]))
    fixed = [tuple(scenario.start), tuple(scenario.target), *(tuple(o.start) for o in scenario.opponents)]

    def point(x: float, taken: list) -> tuple[float, float]:
        if free_length(x, taken) <= 0.0:
            raise _NoRoom
        for _ in range(_MAX_REDRAWS):
            p = (x, float(rng.uniform(*START_Y_RANGE)))
            if all(math.dist(p, q) >= TEAM_SEPARATION for q in taken):
                taken.append(p)
                return p
        raise _NoRoom

    for _ in range(_MAX_RESTARTS):
        taken = list(fixed)
        mates = []
        try:
            for j in range(1, int(team)):
                sx, tx = (START_X, TARGET_X) if j % 2 == 0 else (TARGET_X, START_X)
                s = point(sx, taken)
                mates.append((s, point(tx, taken)))
        except _NoRoom:
            continue
        return tuple(mates)
    raise ValueError(f"no room for {int(team) - 1} teammates {TEAM_SEPARATION} m from the others and "
                     f"each other (seed {seed}, {_MAX_RESTARTS} draws)")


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


__all__ = ["draw_teammates", "free_length", "team_of", "crossings", "TEAM_STREAM"]
