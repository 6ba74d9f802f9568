"""The camera's parameters, its presets, and a perception named by a flag or a file.

`PerceptionParams` holds every parameter of the built-in camera; `friendly` and `realistic` are its
presets, with the ER-Force simulator's published realism values (RoboCup SSL) at 60 Hz. A perception
is written as a method is, `NAME` or `NAME:key=value,...` (`realistic:delay=0.08,position_noise=0.005`),
and parsed into a `Perception`: its registry name, its parameters and the label its results go under.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

ESTIMATORS = ("kalman", "regression", "difference")


def _unit(unit: str, doc: str):
    return {"unit": unit, "doc": doc}


@dataclass(frozen=True)
class PerceptionParams:
    """The built-in camera (docs/protocol.md, "Perception"); the defaults are the `realistic` preset.

    rate: frames per second (Hz), the first at t = 0; delay: from a frame's time to its arrival, the
    vision delay and the processing together (s); position_noise, heading_noise: each coordinate's and
    the heading's standard deviation (m, rad); missing: the probability that an object is missing from
    a frame; command_loss: the probability that a control step's command does not reach the robot;
    estimator: how velocities come from the frames (kalman, regression or difference); accel_noise:
    the Kalman filter's white-acceleration spectral density (m^2/s^3); window: the frames of a
    regression.
    """

    rate: float = field(default=60.0, metadata=_unit("Hz", "frames per second"))
    delay: float = field(default=0.045, metadata=_unit("s", "from a frame's time to its arrival"))
    position_noise: float = field(default=0.0013, metadata=_unit("m", "sigma of each coordinate"))
    heading_noise: float = field(default=0.01, metadata=_unit("rad", "sigma of the robot's heading"))
    missing: float = field(default=0.02, metadata=_unit("", "probability of a missed detection"))
    command_loss: float = field(default=0.03, metadata=_unit("", "probability of a lost command"))
    estimator: str = field(default="kalman", metadata=_unit("", "kalman, regression or difference"))
    accel_noise: float = field(default=1.0, metadata=_unit("m^2/s^3", "the Kalman filter's process noise"))
    window: int = field(default=6, metadata=_unit("frames", "the regression's frames"))

    def __post_init__(self):
        for name in ("rate", "delay", "position_noise", "heading_noise", "missing", "command_loss",
                     "accel_noise"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"{name}: expected a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.rate <= 0:
            raise ValueError(f"rate: must be > 0 Hz, got {self.rate:g}")
        if self.rate > 10000:
            raise ValueError(f"rate: at most 10000 Hz, got {self.rate:g}")
        for name in ("delay", "position_noise", "heading_noise", "accel_noise"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name):g}")
        if self.delay > 5.0:
            raise ValueError(f"delay: at most 5 s, got {self.delay:g}")
        for name in ("missing", "command_loss"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name}: a probability in [0, 1], got {getattr(self, name):g}")
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"estimator: one of {', '.join(ESTIMATORS)}, got {self.estimator!r}")
        if isinstance(self.window, bool) or not isinstance(self.window, int) or self.window < 2:
            raise ValueError(f"window: an integer >= 2 frames, got {self.window!r}")


FRIENDLY = PerceptionParams(position_noise=0.0003, heading_noise=0.003, missing=0.02, delay=0.045,
                            command_loss=0.01)
REALISTIC = PerceptionParams()


@dataclass(frozen=True)
class NoPerception:
    """The parameters of `none` (there are none: the methods read the exact state)."""

