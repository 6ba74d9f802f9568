"""Scenes: where the robot starts, where it goes, and the paths the opponents follow.

A scene is decided before the trial, from a seed alone (`protocol_scenario`) or from a file or a name
(`load_scenario`), so that every method meets the same opponents on the same paths. An opponent's path
is a list of constant-velocity segments from its start; after the last one it stands still. The paths
are exact piecewise-linear functions of time, which the opponents' servos then track in MuJoCo.

Pure numpy: no mujoco here.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ovruf.errors import UserError, quote
from ovruf.protocol import FIELD, GOAL_TOLERANCE, HOMES, OPPONENT_RADIUS, ROBOT_RADIUS, TIME_LIMIT, V_MAX
from ovruf.util.files import read_json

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
# the names ovruf.opponents.behaviors registers; whether one is registered is the commands' check
_BEHAVIOR_NAME = re.compile(r"^[a-z][a-z0-9_-]*$")
# A cap on redraws only so that an impossible request (too many opponents) fails instead of hanging;
# feasible requests never come near it, so it does not change any draw.
_MAX_REDRAWS = 10_000


@dataclass(frozen=True)
class Segment:
    """Constant velocity (m/s) for `duration` seconds."""

    duration: float
    velocity: tuple[float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "duration", float(self.duration))
        object.__setattr__(self, "velocity", _pair(self.velocity, "velocity"))
        if not math.isfinite(self.duration) or self.duration < 0:
            raise ValueError(f"duration: must be >= 0, got {_num(self.duration)}")


@dataclass(frozen=True)
class OpponentPath:
    """An opponent's start position (m) and its segments, followed in order from t = 0."""

    start: tuple[float, float]
    segments: tuple[Segment, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _pair(self.start, "start"))
        object.__setattr__(self, "segments", tuple(self.segments))

    def breakpoints(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Times (m+1,), positions (m+1, 2) at the segment ends and velocities (m+1, 2), the last zero.

        Positions are integrated one segment after another, the same float operations as the draw
        that reflected them, so a reloaded path is bit-identical to the drawn one.
        """
        m = len(self.segments)
        times = np.zeros(m + 1)
        pos = np.zeros((m + 1, 2))
        vel = np.zeros((m + 1, 2))
        pos[0] = self.start
        for i, seg in enumerate(self.segments):
            v = np.asarray(seg.velocity, dtype=float)
            vel[i] = v
            pos[i + 1] = pos[i] + v * seg.duration
            times[i + 1] = times[i] + seg.duration
        return times, pos, vel


@dataclass(frozen=True)
class Scenario:
    """A whole scene. Validates itself: a ValueError names the entry, e.g. `opponents[1].start`.

    opponent_behavior: the opponent behaviour the scene asks for (ovruf.opponents.behaviors; a scene file's
    "opponent_behavior"), None for the default; a flag or an experiment file wins over it."""

    start: tuple[float, float]
    target: tuple[float, float]
    opponents: tuple[OpponentPath, ...] = ()
    name: str = "custom"
    opponent_behavior: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _pair(self.start, "start"))
        object.__setattr__(self, "target", _pair(self.target, "target"))
        object.__setattr__(self, "opponents", tuple(self.opponents))
        _check_name(self.name)
        problem = _first_problem(self)
        if problem:
            raise ValueError(problem)
        b = self.opponent_behavior
        if b is not None and not (isinstance(b, str) and _BEHAVIOR_NAME.match(b)):
            raise ValueError(f"opponent_behavior: expected a behaviour's name or None, got {quote(b)}")

    @property
    def n_opponents(self) -> int:
        return len(self.opponents)

    @cached_property
    def breakpoint_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The opponents' breakpoints padded to one table: times (K, M), +inf past each one's last (so
        a lookup never lands on padding); positions (the last one repeated) and velocities (K, M, 2)."""
        k = self.n_opponents
        parts = [o.breakpoints() for o in self.opponents]
        m = max((len(p[0]) for p in parts), default=1)
        times = np.full((k, m), np.inf)
        pos = np.zeros((k, m, 2))
        vel = np.zeros((k, m, 2))
        for i, (t, p, v) in enumerate(parts):
            times[i, : len(t)] = t
            pos[i, : len(t)] = p
            pos[i, len(t):] = p[-1]
            vel[i, : len(t)] = v
        return times, pos, vel

    def opponent_states(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact positions and velocities at time(s) t: (K, 2) each for a scalar, (N, K, 2) for (N,).

        Before t = 0 an opponent is at its start; after its last segment it stands still.
        """
        tt = np.asarray(t, dtype=float)
        scalar = tt.ndim == 0
        tt = np.atleast_1d(tt)
        k = self.n_opponents
        if k == 0:
            empty = np.zeros((tt.shape[0], 0, 2))
            return (empty[0], empty[0].copy()) if scalar else (empty, empty.copy())
        times, pos, vel = self.breakpoint_tables
        # Index of the segment in force: the last breakpoint at or before t, i.e. the number of
        # breakpoints <= t, minus one. Each opponent's times are sorted (padding +inf last), so a
        # binary search per opponent counts them; a NaN t, which counts none, takes the comparison.
        if np.isnan(tt).any():
            idx = (times[None, :, :] <= tt[:, None, None]).sum(axis=-1) - 1
        else:
            idx = np.stack([np.searchsorted(row, tt, side="right") for row in times], axis=-1) - 1
        idx = np.maximum(idx, 0)
        rows = np.arange(k)[None, :]
        elapsed = np.maximum(tt[:, None] - times[rows, idx], 0.0)
        v = vel[rows, idx]
        p = pos[rows, idx] + v * elapsed[..., None]
        if scalar:
            return p[0], v[0]
        return p, v

    def to_json(self) -> dict:
        """The docs/protocol.md scene format; `Scenario.from_json(s.to_json())` gives back an equal scene."""
        return {
            "name": self.name,
            "start": list(self.start),
            "target": list(self.target),
            "opponents": [
                {
                    "start": list(o.start),
                    "segments": [
                        {"duration": s.duration, "velocity": list(s.velocity)} for s in o.segments
                    ],
                }
                for o in self.opponents
            ],
            **({} if self.opponent_behavior is None else {"opponent_behavior": self.opponent_behavior}),
        }

    @classmethod
    def from_json(cls, obj: object, source: str = "scenario") -> Scenario:
        """Build a scene from parsed JSON. Any bad entry raises UserError naming `source` and the entry."""
        try:
            return _parse(obj, source)
        except ValueError as exc:
            raise UserError(f"{source}: {exc}") from None
        except RecursionError:  # a structure nested past Python's limit, built by hand
            raise UserError(f"{source}: nested too deeply to be a scene") from None


# ---------------------------------------------------------------------------------------------------
# Validation


MAX_NAME = 200  # characters of a scene's name: a report's line and a table cell carry it


def _check_name(name) -> None:
    """A scene's name heads reports, table cells and records: one line of printable text. An empty one
    reads as "no scene" to a report (and broke its summary after the run)."""
    if not isinstance(name, str):
        raise ValueError(f"name: expected a string, got {quote(name)}")
    if not name.strip():
        raise ValueError(f"name: must not be empty, got {quote(name)}")
    if any(ord(ch) < 32 or ord(ch) == 127 for ch in name):
        raise ValueError(f"name: must be one line of printable text (no newline, tab or control "
                         f"character), got {quote(name)}")
    if len(name) > MAX_NAME:
        raise ValueError(f"name: at most {MAX_NAME} characters, got {quote(name)}")


def _num(x: float) -> str:
    return f"{x:g}"


def _short(value, limit: int = 60) -> str:
    """A user's value for a message, cut to a readable length (a hostile file may hold anything)."""
    try:
        text = json.dumps(value)
    except (TypeError, ValueError, RecursionError):
        text = type(value).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _pair(value: Sequence[float], what: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected two numbers, got {_short(value)}") from None
    except OverflowError:  # an integer too large for a float, e.g. 401 digits
        raise ValueError(f"{what}: a number is too large, got {_short(value)}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"{what}: must be finite, got [{a}, {b}]")
    return (a, b)


def _inside(p: Sequence[float], radius: float) -> bool:
    (x0, x1), (y0, y1) = FIELD
    return x0 + radius <= p[0] <= x1 - radius and y0 + radius <= p[1] <= y1 - radius


def _box_text(radius: float) -> str:
    (x0, x1), (y0, y1) = FIELD
    return f"x in [{x0 + radius:g}, {x1 - radius:g}], y in [{y0 + radius:g}, {y1 - radius:g}]"


def _first_problem(s: Scenario) -> str | None:
    """The first thing wrong with a scene, as '<entry>: <why>', or None."""
    if not _inside(s.start, ROBOT_RADIUS):
        return (f"start: the robot must be inside the field ({_box_text(ROBOT_RADIUS)}), "
                f"got [{_num(s.start[0])}, {_num(s.start[1])}]")
    if not _inside(s.target, ROBOT_RADIUS):
        return (f"target: must be reachable inside the field ({_box_text(ROBOT_RADIUS)}), "
                f"got [{_num(s.target[0])}, {_num(s.target[1])}]")
    if math.dist(s.start, s.target) <= GOAL_TOLERANCE:
        return f"target: must be more than {GOAL_TOLERANCE:g} m from start"
    for i, o in enumerate(s.opponents):
        if not isinstance(o, OpponentPath):
            return f"opponents[{i}]: expected an OpponentPath"
        if not _inside(o.start, OPPONENT_RADIUS):
            return (f"opponents[{i}].start: outside the field ({_box_text(OPPONENT_RADIUS)}), "
                    f"got [{_num(o.start[0])}, {_num(o.start[1])}]")
        gap = math.dist(o.start, s.start)
        if gap < ROBOT_RADIUS + OPPONENT_RADIUS:
            return (f"opponents[{i}].start: overlaps the robot at the start "
                    f"(centres {gap:.3g} m apart, need >= {ROBOT_RADIUS + OPPONENT_RADIUS:g})")
        for j in range(i):
            gap = math.dist(o.start, s.opponents[j].start)
            if gap < 2 * OPPONENT_RADIUS:
                return (f"opponents[{i}].start: overlaps opponents[{j}] at the start "
                        f"(centres {gap:.3g} m apart, need >= {2 * OPPONENT_RADIUS:g})")
        times, pos, _ = o.breakpoints()
        # Segments are straight, so the path stays in the (convex) field iff every segment end does.
        for n in range(1, len(times)):
            if not _inside(pos[n], OPPONENT_RADIUS):
                return (f"opponents[{i}].segments[{n - 1}]: the path leaves the field "
                        f"({_box_text(OPPONENT_RADIUS)}) at [{pos[n][0]:.3g}, {pos[n][1]:.3g}], "
                        f"t = {times[n]:.3g} s")
    return None


def _expect_number(value: object, where: str) -> float:
    # bool is an int in Python; `true` as a duration is a mistake, not 1.
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}: expected a number, got {_short(value)}")
    try:
        number = float(value)
    except OverflowError:  # an integer too large for a float, e.g. 401 digits
        raise ValueError(f"{where}: too large, got {_short(value)}") from None
    if not math.isfinite(number):
        raise ValueError(f"{where}: must be finite, got {value}")
    return number


def _expect_point(value: object, where: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ValueError(f"{where}: expected [x, y], got {_short(value)}")
    return (_expect_number(value[0], f"{where}[0]"), _expect_number(value[1], f"{where}[1]"))


def _expect_keys(obj: object, where: str, required: tuple[str, ...], optional: tuple[str, ...]) -> dict:
    label = where or "top level"
    if not isinstance(obj, dict):
        raise ValueError(f"{label}: expected an object, got {json.dumps(obj)[:40]}")
    for key in required:
        if key not in obj:
            raise ValueError(f"{label}: missing key '{key}'")
    for key in obj:
        if key not in required + optional:
            known = ", ".join(required + optional)
            raise ValueError(f"{where + '.' if where else ''}{key}: unknown key (known: {known})")
    return obj


def _parse(obj: object, source: str) -> Scenario:
    top = _expect_keys(obj, "", ("start", "target"), ("opponents", "name", "opponent_behavior"))
    start = _expect_point(top["start"], "start")
    target = _expect_point(top["target"], "target")
    name = top.get("name", Path(source).stem)
    _check_name(name)
    raw_opps = top.get("opponents", [])
    if not isinstance(raw_opps, list):
        raise ValueError(f"opponents: expected a list, got {json.dumps(raw_opps)[:40]}")
    opponents = []
    for i, raw in enumerate(raw_opps):
        where = f"opponents[{i}]"
        o = _expect_keys(raw, where, ("start", "segments"), ())
        o_start = _expect_point(o["start"], f"{where}.start")
        raw_segs = o["segments"]
        if not isinstance(raw_segs, list):
            raise ValueError(f"{where}.segments: expected a list, got {json.dumps(raw_segs)[:40]}")
        segments = []
        for n, rs in enumerate(raw_segs):
            sw = f"{where}.segments[{n}]"
            s = _expect_keys(rs, sw, ("duration", "velocity"), ())
            duration = _expect_number(s["duration"], f"{sw}.duration")
            velocity = _expect_point(s["velocity"], f"{sw}.velocity")
            try:
                segments.append(Segment(duration, velocity))
            except ValueError as exc:  # Segment's own checks ("duration: must be >= 0"), with the path
                raise ValueError(f"{sw}.{exc}") from None
        opponents.append(OpponentPath(o_start, tuple(segments)))
    behavior = top.get("opponent_behavior")
    if behavior is not None and not (isinstance(behavior, str) and _BEHAVIOR_NAME.match(behavior)):
        raise ValueError(f"opponent_behavior: expected a behaviour's name (scripted, pursue, orca or a "
                         f"plugin's), got {json.dumps(behavior)}")
    return Scenario(start, target, tuple(opponents), name, behavior)


# ---------------------------------------------------------------------------------------------------
# The seeded protocol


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
        raise UserError(f"{where}: unknown opponent motion {_short(motion)}; choose {' or '.join(MOTIONS)}")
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


# ---------------------------------------------------------------------------------------------------
# Named scenes: the same thing as a file, built in. The robot goes from (-2, 0) to (2, 0).

_S, _T = (-2.0, 0.0), (2.0, 0.0)


def crossing() -> Scenario:
    """The paper's Fig. 7: one opponent crosses the robot's path, timed to meet it midway.

    At its top speed the robot reaches the midpoint (0, 0) after 2 m / 0.7 m/s = 2.86 s; an opponent
    moving at 0.4 m/s straight down starts that far above the midpoint, so both arrive together.
    It carries on across the field and then stands.
    """
    speed = 0.4  # m/s
    meet = math.dist(_S, (0.0, 0.0)) / V_MAX
    y0 = speed * meet
    end_y = -1.6
    seg = Segment((y0 - end_y) / speed, (0.0, -speed))
    return Scenario(_S, _T, (OpponentPath((0.0, y0), (seg,)),), "crossing")


def head_on() -> Scenario:
    """An opponent comes straight at the robot along its line, 5 cm off it so no method sees an exact tie."""
    speed = 0.4  # m/s
    opp = OpponentPath((1.6, 0.05), (Segment(3.2 / speed, (-speed, 0.0)),))
    return Scenario(_S, _T, (opp,), "head_on")


def overtake() -> Scenario:
    """A slower opponent ahead on the same line, going the same way: the robot must pass it."""
    speed = 0.25  # m/s, well below the robot's 0.7
    opp = OpponentPath((-1.2, 0.0), (Segment(10.0, (speed, 0.0)),))
    return Scenario(_S, _T, (opp,), "overtake")


def static() -> Scenario:
    """Three standing opponents on and near the straight path."""
    opps = tuple(OpponentPath(p) for p in ((-0.6, 0.0), (0.4, 0.2), (1.2, -0.15)))
    return Scenario(_S, _T, opps, "static")


CROWD_SEED = 7


def crowd() -> Scenario:
    """Eight opponents moving by the protocol's rules (a fixed seed), from its start and target."""
    s = protocol_scenario(CROWD_SEED, n_opponents=8)
    return Scenario(s.start, s.target, s.opponents, "crowd")


NAMED_SCENARIOS: dict[str, Callable[[], Scenario]] = {
    "crossing": crossing,
    "head_on": head_on,
    "overtake": overtake,
    "static": static,
    "crowd": crowd,
}


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A named scene, or a JSON scene file. Bad input raises UserError naming the file and the entry."""
    text = str(name_or_path)
    if text in NAMED_SCENARIOS:
        return NAMED_SCENARIOS[text]()
    path = Path(text)
    if path.suffix.lower() != ".json" and not path.exists():
        names = ", ".join(NAMED_SCENARIOS)
        raise UserError(f"unknown scenario '{text}': choose one of {names}, or give a .json file")
    return Scenario.from_json(read_json(path, "scenario"), source=text)


__all__ = [
    "FIELD", "ROBOT_RADIUS", "OPPONENT_RADIUS", "TIME_LIMIT", "Segment", "OpponentPath", "Scenario",
    "protocol_scenario", "check_opponents", "check_motion", "MOTIONS", "NAMED_SCENARIOS", "load_scenario",
    "scene_caption",
]
