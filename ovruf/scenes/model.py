"""The Scenario model: where the robot starts, where it goes, and the paths the opponents follow.

A scene is decided before the trial, from a seed alone (ovruf.scenes.draw), a name
(ovruf.scenes.named) or a file (ovruf.scenes.files), so that every method meets the same opponents on
the same paths. An opponent's path is a list of constant-velocity segments from its start; after the
last one it stands still. The paths are exact piecewise-linear functions of time, which the
opponents' servos then track in MuJoCo. A Scenario validates itself.

Pure numpy: no mujoco here.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ovruf.errors import quote
from ovruf.protocol import FIELD, GOAL_TOLERANCE, MAX_TEAM, OPPONENT_RADIUS, ROBOT_RADIUS
from ovruf.util.registry import NAME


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

    opponent_behavior: the opponent behavior the scene asks for (ovruf.opponents.behaviors; a scene file's
    "opponent_behavior"), None for the default; a flag or an experiment file wins over it. perception:
    what the methods see, as --perception takes it ("realistic", "realistic:delay=0.08"; a scene file's
    "perception", checked against the registry when a run is planned), None for the default (none)."""

    start: tuple[float, float]
    target: tuple[float, float]
    opponents: tuple[OpponentPath, ...] = ()
    name: str = "custom"
    opponent_behavior: str | None = None
    perception: str | None = None
    teammates: tuple = ()  # ((start, target), ...) of robots 1..N-1; () draws them (ovruf.scenes.team)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _pair(self.start, "start"))
        object.__setattr__(self, "target", _pair(self.target, "target"))
        object.__setattr__(self, "opponents", tuple(self.opponents))
        mates = []
        for j, mate in enumerate(self.teammates, start=1):
            try:
                s, t = mate
            except (TypeError, ValueError):
                raise ValueError(f"robots[{j}]: expected a start and a target, got {short(mate)}") from None
            mates.append((_pair(s, f"robots[{j}].start"), _pair(t, f"robots[{j}].target")))
        object.__setattr__(self, "teammates", tuple(mates))
        check_name(self.name)
        problem = _first_problem(self)
        if problem:
            raise ValueError(problem)
        b = self.opponent_behavior
        if b is not None and not (isinstance(b, str) and NAME.match(b)):
            raise ValueError(f"opponent_behavior: expected a behaviour's name or None, got {quote(b)}")
        seen = self.perception
        if seen is not None and not (isinstance(seen, str) and seen.strip() and seen.isprintable()):
            raise ValueError(f"perception: expected a perception such as 'realistic' or None, "
                             f"got {quote(seen)}")

    @property
    def n_opponents(self) -> int:
        return len(self.opponents)

    @property
    def n_robots(self) -> int:
        """Robots the scene lists: 1 plus its teammates (a scene without them may still run a team
        whose teammates are drawn)."""
        return 1 + len(self.teammates)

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
        """The docs/protocol.md scene format; `scene_from_json(s.to_json())` (ovruf.scenes.files) gives
        back an equal scene."""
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
            **({} if self.perception is None else {"perception": self.perception}),
            **({} if not self.teammates else {"robots": [
                {"start": list(p), "target": list(q)}
                for p, q in ((self.start, self.target), *self.teammates)]}),
        }


# ---------------------------------------------------------------------------------------------------
# Validation


MAX_NAME = 200  # characters of a scene's name: a report's line and a table cell carry it


def check_name(name) -> None:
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


def short(value, limit: int = 60) -> str:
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
        raise ValueError(f"{what}: expected two numbers, got {short(value)}") from None
    except OverflowError:  # an integer too large for a float, e.g. 401 digits
        raise ValueError(f"{what}: a number is too large, got {short(value)}") from None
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
    return _team_problem(s)


def _team_problem(s: Scenario) -> str | None:
    """The first thing wrong with a scene's teammates (robots[1], ...), or None."""
    robots = [(s.start, s.target), *s.teammates]
    if len(robots) > MAX_TEAM:
        return f"robots: at most {MAX_TEAM} robots, got {len(robots)}"
    for j, (start, target) in enumerate(s.teammates, start=1):
        where = f"robots[{j}]"
        if not _inside(start, ROBOT_RADIUS):
            return f"{where}.start: the robot must be inside the field ({_box_text(ROBOT_RADIUS)})"
        if not _inside(target, ROBOT_RADIUS):
            return f"{where}.target: must be reachable inside the field ({_box_text(ROBOT_RADIUS)})"
        if math.dist(start, target) <= GOAL_TOLERANCE:
            return f"{where}.target: must be more than {GOAL_TOLERANCE:g} m from its start"
        for i in range(j):
            gap = math.dist(start, robots[i][0])
            if gap < 2 * ROBOT_RADIUS:
                return (f"{where}.start: overlaps robots[{i}] at the start "
                        f"(centres {gap:.3g} m apart, need >= {2 * ROBOT_RADIUS:g})")
        for i, o in enumerate(s.opponents):
            gap = math.dist(start, o.start)
            if gap < ROBOT_RADIUS + OPPONENT_RADIUS:
                return (f"{where}.start: overlaps opponents[{i}] at the start "
                        f"(centres {gap:.3g} m apart, need >= {ROBOT_RADIUS + OPPONENT_RADIUS:g})")
    return None


__all__ = ["Segment", "OpponentPath", "Scenario", "MAX_NAME", "check_name", "short"]
