"""When a figure of runners/bench.py is not to be quoted: the load around it, and ratios above ceilings.

A shared machine moves the figures by up to 2x. Two signs say a figure was measured under conditions
that make it meaningless, and bench.py flags the figure on either:

- the load average (the first figure of /proc/loadavg: runnable threads, averaged over a minute),
  read before and after each measurement, went above the machine's core count at any reading of
  the figure's measurements: other work then had the cores, and the physics and the Python slow
  down by different amounts;
- a ratio came out above its ceiling, the value it cannot exceed when measured in quiet: the closed
  loop against the same loop with no Python at all, the render path against the bare renderer. Such
  a ratio is the load's doing, not ours (one loaded run read a closed_loop_ratio of 1.206 against a
  ceiling of 1.016). Likewise a cost over part of its own work below its floor of 1 (the single env
  over the bare physics of its episodes).

The load reader is a parameter, so that a test can hand the bench any reading it likes.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable

LOADAVG = "/proc/loadavg"

# Each figure of bench.KEYS, and the measurements it comes from (a ratio: both of its own). A count
# (protocol_trials) is not a measurement.
SOURCES = {
    "physics_limit_steps_per_s": ("physics_limit",),
    "closed_loop_steps_per_s": ("closed_loop",),
    "closed_loop_ratio": ("physics_limit", "closed_loop"),
    "protocol_seconds": ("closed_loop",),
    "render_fps": ("render",),
    "renderer_limit_fps": ("renderer_limit",),
    "render_ratio": ("render", "renderer_limit"),
    "navigation_us_per_robot": ("navigation",),
    "vector_env_steps_per_s": ("vector_env",),
    "vector_env_ratio": ("vector_env", "closed_loop"),
    "cpu_ms_per_trial": ("closed_loop",),
    "navground_cpu_ms_per_trial": ("navground",),
    "cpu_ratio_vs_navground": ("closed_loop", "navground"),
    "numba_compile_s": ("compile",),
    "numba_cached_s": ("compile",),
    "perception_ratio": ("closed_loop", "closed_loop_perception"),
    "single_env_ratio": ("single_env", "single_env_bare"),
    "single_env_method_ratio": ("single_env", "single_env_bare"),
}


def read_load(path: str = LOADAVG) -> float:
    """The one-minute load average: /proc/loadavg's first field, or os.getloadavg() without it."""
    try:
        with open(path, encoding="ascii") as fh:
            return float(fh.read().split()[0])
    except OSError:
        return os.getloadavg()[0]


class LoadLog:
    """The load read before and after each measurement, by the measurement's name."""

    def __init__(self, reader: Callable[[], float] | None = None) -> None:
        self.reader = reader or read_load
        self.readings: dict[str, list[float]] = {}

    def around(self, name: str, fn: Callable, *args, **kwargs):
        """fn(*args, **kwargs), with a load reading on each side of it; its result."""
        readings = self.readings.setdefault(name, [])
        readings.append(float(self.reader()))
        try:
            return fn(*args, **kwargs)
        finally:
            readings.append(float(self.reader()))

    def peak(self, *names: str) -> float:
        """The highest reading of those measurements (NaN: none of them ran)."""
        values = [x for n in names for x in self.readings.get(n, ())]
        return max(values) if values else math.nan

    def span(self, *names: str) -> list[float]:
        """[lowest, highest] reading of those measurements ([] when none ran), for the JSON."""
        values = [x for n in names for x in self.readings.get(n, ())]
        return [min(values), max(values)] if values else []


def not_to_quote(figures: dict, loads: LoadLog, cores: int, ceilings: dict,
                 sources: dict = SOURCES, floors: dict | None = None) -> dict[str, str]:
    """The figures not to be quoted, each with why, in the order of figures.

    ceilings: {ratio key: (ceiling, what the ceiling is)}; floors: the same for a ratio of a cost over
    the cost of part of its work, which cannot come out below its floor; a NaN figure (not measured),
    ceiling or floor is not judged.
    cores: the core count a load may reach (the bench's own threads are part of the load).
    """
    flags = {}
    for key, value in figures.items():
        if not math.isfinite(value):
            continue  # not measured: nothing to quote
        reasons = []
        if key in ceilings:
            ceiling, what = ceilings[key]
            if math.isfinite(ceiling) and value > ceiling:
                reasons.append(f"{value:.3f} is above its ceiling {ceiling:.3f} ({what})")
        if floors and key in floors:
            floor, what = floors[key]
            if math.isfinite(floor) and value < floor:
                reasons.append(f"{value:.3f} is below its floor {floor:.3f} ({what})")
        peak = loads.peak(*sources.get(key, ()))
        if peak > cores:  # NaN: not measured, nothing to judge
            reasons.append(f"load average {peak:.2f} above the {cores} cores")
        if reasons:
            flags[key] = "; ".join(reasons)
    return flags


def lines(flags: dict[str, str]) -> list[str]:
    """The printout's lines: one per flagged figure, or one saying every figure may be quoted."""
    if not flags:
        return ["every figure may be quoted: no load above the core count, no ratio above its ceiling"]
    return [f"NOT TO BE QUOTED: {key}: {why}" for key, why in flags.items()]
