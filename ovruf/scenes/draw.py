"""The protocol's seeded draw: the scene of one protocol trial from its seed alone.

docs/protocol.md, "A trial, from its seed", is the specification; protocol_scenario draws it exactly,
so that a seed gives the same scene on any machine. Pure numpy: no mujoco here.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ovruf.errors import UserError, quote
from ovruf.protocol import FIELD, HOMES, TIME_LIMIT
from ovruf.scenes.model import OpponentPath, Scenario, Segment, short

# Constants of the seeded draw (docs/protocol.md, "A trial, from its seed").
START_Y_RANGE = (-1.5, 1.5)
START_X, TARGET_X = -2.0, 2.0
OPPONENT_X_RANGE = (-1.5, 1.5)
OPPONENT_Y_RANGE = (-1.8, 1.8)
OPPONENT_MIN_SEPARATION = 0.5  # m between opponents' starts
OPPONENT_MIN_FROM_START = 0.8  # m, the reactive-zone radius R: no opponent starts inside it
OPPONENT_MIN_FROM_TARGET = 0.3  # m
SEGMENT_DURATION_RANGE = (1.0, 3.0)  # s
OPPONENT_SPEED_RANGE = (0.2, 0.5)  # m/s
HEADING_NOISE = math.radians(30.0)  # standard deviation of the heading about the aim point
REFLECT_MARGIN = 0.15  # m: the centres of protocol opponents stay this far inside the field
# How protocol opponents choose each segment's heading (docs/protocol.md, "Opponent motion"): "aimed"
# at a point of the start-target line (the default, what the protocol has always drawn), or "random".
MOTIONS = ("aimed", "random")
# A cap on redraws only so that an impossible request (too many opponents) fails instead of hanging;
# feasible requests never come near it, so it does not change any draw.
_MAX_REDRAWS = 10_000


def _hit_time(p: float, v: float, lo: float, hi: float) -> float:
    """When a coordinate moving at v from p meets lo or hi (inf if it does not move), >= 0."""
    if v > 0:
        t = (hi - p) / v
    elif v < 0:
        t = (lo - p) / v
    else:
        return math.inf
    return t if t > 0.0 else 0.0  # a centre a rounding error past the wall bounces at once


def _reflect(pos: tuple[float, float], velocity: tuple[float, float], duration: float,
             lo: tuple[float, float], hi: tuple[float, float]) -> tuple[list[Segment], tuple[float, float]]:
    """Split one straight move into pieces that bounce off the box [lo, hi] (mirror reflection).

    Plain floats, one coordinate at a time: the same IEEE operations as numpy's on 2-vectors, at a
    fraction of the cost (a protocol scene draws some 30 moves).
    """
    pieces: list[Segment] = []
    px, py = pos
    vx, vy = velocity
    remaining = duration
    while remaining > 0:
        hx = _hit_time(px, vx, lo[0], hi[0])
        hy = _hit_time(py, vy, lo[1], hi[1])
        th = hx if hx < hy else hy
        if th >= remaining:
            pieces.append(Segment(remaining, (vx, vy)))
            px, py = px + vx * remaining, py + vy * remaining
            break
        if th > 0:
            pieces.append(Segment(th, (vx, vy)))
            # the same operation as OpponentPath.breakpoints, so both agree bit for bit
            px, py = px + vx * th, py + vy * th
            remaining -= th
        # Flip every component that meets a wall now (both at a corner).
        if hx <= th:
            vx = -vx
        if hy <= th:
            vy = -vy
    return pieces, (px, py)


def check_opponents(n: int, where: str) -> None:
    """UserError naming `where` when n opponents do not fit the world (its home grid)."""
    if n > len(HOMES):
        raise UserError(f"{where}: at most {len(HOMES)} opponents fit the world, got {quote(n)}")


def check_motion(motion, where: str) -> str:
    """The opponent motion's name, or a UserError naming `where`."""
    if motion not in MOTIONS:
        raise UserError(f"{where}: unknown opponent motion {short(motion)}; choose {' or '.join(MOTIONS)}")
    return motion


def protocol_scenario(seed: int, n_opponents: int = 3, motion: str = "aimed") -> Scenario:
    """The scene of one protocol trial, drawn exactly as docs/protocol.md says, from PCG64(seed).

    Draw order (each a scalar draw of the one Generator):
      1. S_y ~ U(-1.5, 1.5), then T_y ~ U(-1.5, 1.5); S = (-2, S_y), T = (2, T_y).
      2. For each opponent in turn: x ~ U(-1.5, 1.5), y ~ U(-1.8, 1.8), both redrawn until the point
         is >= 0.5 m from every opponent already placed, >= 0.8 m from S and >= 0.3 m from T.
      3. For each opponent in turn, segments until 20 s are covered; per segment: duration ~ U(1, 3)
         (the last one cut to end at 20 s), speed ~ U(0.2, 0.5), u ~ U(0, 1), noise ~ N(0, 30 deg).
         The heading points from the opponent's position at the segment's start to S + u (T - S), plus
         the noise. A move that would take the centre closer than 0.15 m to the field's edge reflects
         off that edge; the drawn segment is then stored as its pieces between bounces.
    motion "random" draws three numbers per segment instead of four: duration, speed and a heading
    ~ U(-pi, pi), aimed at nothing. Steps 1 and 2 are the same draws, so a seed keeps its start, target
    and opponent starts; the scene is named "protocol:SEED:random".
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed: must be an integer >= 0, got {quote(seed)}")
    if isinstance(n_opponents, bool) or not isinstance(n_opponents, int | np.integer) or n_opponents < 0:
        raise ValueError(f"n_opponents: must be an integer >= 0, got {quote(n_opponents)}")
    if motion not in MOTIONS:
        raise ValueError(f"motion: expected one of {', '.join(MOTIONS)}, got {quote(motion)}")
    aimed = motion == "aimed"
    rng = np.random.Generator(np.random.PCG64(int(seed)))
    # plain floats throughout: the same IEEE operations as on numpy 2-vectors, without their overhead
    s = (START_X, float(rng.uniform(*START_Y_RANGE)))
    t = (TARGET_X, float(rng.uniform(*START_Y_RANGE)))

    starts: list[tuple[float, float]] = []
    for i in range(n_opponents):
        for _ in range(_MAX_REDRAWS):
            p = (float(rng.uniform(*OPPONENT_X_RANGE)), float(rng.uniform(*OPPONENT_Y_RANGE)))
            if (math.dist(p, s) >= OPPONENT_MIN_FROM_START
                    and math.dist(p, t) >= OPPONENT_MIN_FROM_TARGET
                    and all(math.dist(p, q) >= OPPONENT_MIN_SEPARATION for q in starts)):
                starts.append(p)
                break
        else:
            raise ValueError(f"n_opponents: cannot place opponent {i} of {n_opponents} "
                             f"{OPPONENT_MIN_SEPARATION} m apart in the protocol's start area")

    (x0, x1), (y0, y1) = FIELD
    lo = (x0 + REFLECT_MARGIN, y0 + REFLECT_MARGIN)
    hi = (x1 - REFLECT_MARGIN, y1 - REFLECT_MARGIN)
    paths = []
    for start in starts:
        p = start
        elapsed = 0.0
        segments: list[Segment] = []
        while elapsed < TIME_LIMIT:
            duration = float(rng.uniform(*SEGMENT_DURATION_RANGE))
            speed = float(rng.uniform(*OPPONENT_SPEED_RANGE))
            if aimed:
                u = float(rng.uniform())
                noise = float(rng.normal(0.0, HEADING_NOISE))
                aim = (s[0] + u * (t[0] - s[0]), s[1] + u * (t[1] - s[1]))
                heading = math.atan2(aim[1] - p[1], aim[0] - p[0]) + noise
            else:
                heading = float(rng.uniform(-math.pi, math.pi))
            duration = min(duration, TIME_LIMIT - elapsed)
            velocity = (speed * math.cos(heading), speed * math.sin(heading))
            pieces, p = _reflect(p, velocity, duration, lo, hi)
            segments.extend(pieces)
            elapsed += duration
        paths.append(OpponentPath(start, tuple(segments)))
    return Scenario(s, t, tuple(paths), f"protocol:{int(seed)}" + ("" if aimed else ":random"))


_PROTOCOL_NAME = re.compile(r"^protocol:(\d+)(:random)?$")


def scene_caption(name: str | None, seed: int | None = None, seeded: bool = False) -> str:
    """How a video panel or a field plot names its scene: "protocol seed 7" (", random motion" for
    random opponent motion), or a fixed scene's name, with ", seed S" when `seeded` (opponents that
    react draw from the trial's seed; scripted ones on a fixed scene draw nothing)."""
    m = _PROTOCOL_NAME.match(name or "")
    if m:
        return f"protocol seed {m.group(1)}" + (", random motion" if m.group(2) else "")
    if not name:
        return "" if seed is None else f"seed {seed}"
    return name + (f", seed {seed}" if seeded and seed is not None else "")



__all__ = ["protocol_scenario", "check_opponents", "check_motion", "scene_caption", "MOTIONS"]
