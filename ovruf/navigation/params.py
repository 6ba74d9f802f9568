"""Parameters of the ring methods (OV-RUF, and r, R for RUF and FRUF), and shared validators.

Every parameter dataclass is frozen and checks itself in __post_init__, raising
ValueError("<field>: <why>") so that the CLI can name the flag or file it came from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ovruf.errors import clip, quote


def real(name: str, value) -> float:
    """value as a float, or ValueError naming the field."""
    if isinstance(value, bool):
        raise ValueError(f"{name}: expected a number, got {quote(value)}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {quote(value)}") from None
    except OverflowError:  # an int of 309 digits or more
        raise ValueError(f"{name}: too large for a number, got {quote(value)}") from None
    if math.isnan(x):
        raise ValueError(f"{name}: must not be NaN")
    return x


def _bounded(name: str, value, finite: bool, ok, rule: str) -> float:
    x = real(name, value)
    if finite and not math.isfinite(x):
        raise ValueError(f"{name}: must be finite, got {x}")
    if not ok(x):
        raise ValueError(f"{name}: must be {rule}, got {x}")
    return x


def positive(name: str, value, finite: bool = True) -> float:
    return _bounded(name, value, finite, lambda x: x > 0, "> 0")


def nonnegative(name: str, value, finite: bool = True) -> float:
    return _bounded(name, value, finite, lambda x: x >= 0, ">= 0")


C_INT_MAX = 2**31 - 1  # an integer parameter ends in C (pyrvo, MuJoCo) as a C int, or in numba's int64


def integer(name: str, value, minimum: int = 1, maximum: int = C_INT_MAX) -> int:
    """value as an int in minimum..maximum, or ValueError naming the field: an integer out of C's range
    would otherwise surface as an OverflowError or a pybind11 TypeError deep in a run."""
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise ValueError(f"{name}: expected an integer, got {quote(value)}")
    x = value
    if isinstance(value, str):  # from a command line: "10", or "1e3" as a float would be
        try:
            x = int(value)
        except ValueError:  # not an integer, or past Python's 4300-digit limit
            try:
                x = float(value)
            except ValueError:
                raise ValueError(f"{name}: expected an integer, got {quote(value)}") from None
    if isinstance(x, float):
        if not x.is_integer():
            raise ValueError(f"{name}: expected an integer, got {quote(value)}")
        x = int(x)
    if not minimum <= x <= maximum:
        bound = f">= {minimum}" if x < minimum and maximum == C_INT_MAX else f"{minimum}..{maximum}"
        shown = clip(value) if isinstance(value, str) else quote(value)
        raise ValueError(f"{name}: must be {bound}, got {shown}")
    return x


def unit(value: str) -> dict:
    """A dataclass field's metadata naming its unit, as `ovruf methods` lists it."""
    return {"unit": value}


def set_field(obj, name: str, value) -> None:
    # Frozen dataclasses normalise their own fields (ints to floats, lists to tuples) in __post_init__.
    object.__setattr__(obj, name, value)


@dataclass(frozen=True)
class OVRUFParams:
    """OV-RUF (paper eq. 5) and the ring radii shared by RUF and FRUF.

    r: danger radius (m); R: avoidance radius (m), 0 < r < R.
    gamma_threshold: |gamma| below it puts the obstacle "on the path" (rad), in (0, pi].
    weights: the weights of A in cases 1 to 4, four finite positive numbers.
    interference_min_speed: v_min (m/s); an obstacle slower than this never interferes. 0 gives the
      paper's literal test, under which every standing obstacle interferes; inf gives "never
      interferes" (OV-RUF without its velocity test, an ablation).
    """

    r: float = field(default=0.25, metadata=unit("m"))
    R: float = field(default=0.8, metadata=unit("m"))
    gamma_threshold: float = field(default=math.pi / 4, metadata=unit("rad"))
    weights: tuple[float, float, float, float] = (3.0, 2.0, 3.0, 1.0)
    interference_min_speed: float = field(default=0.05, metadata=unit("m/s"))

    def __post_init__(self):
        r = positive("r", self.r)
        R = positive("R", self.R)
        if not r < R:
            raise ValueError(f"R: must exceed r ({r}), got {R}")
        g = positive("gamma_threshold", self.gamma_threshold)
        if g > math.pi:
            raise ValueError(f"gamma_threshold: must be at most pi, got {g}")
        w = self.weights
        if isinstance(w, str) or not hasattr(w, "__len__") or len(w) != 4:
            raise ValueError(f"weights: expected 4 numbers (cases 1 to 4), got {quote(w)}")
        w = tuple(positive("weights", x) for x in w)
        set_field(self, "r", r)
        set_field(self, "R", R)
        set_field(self, "gamma_threshold", g)
        set_field(self, "weights", w)
        set_field(self, "interference_min_speed",
                  nonnegative("interference_min_speed", self.interference_min_speed, finite=False))


def check_params(params, cls):
    """The default parameters if None, else params itself if it is a cls."""
    if params is None:
        return cls()
    if not isinstance(params, cls):
        raise TypeError(f"expected {cls.__name__}, got {type(params).__name__}")
    return params
