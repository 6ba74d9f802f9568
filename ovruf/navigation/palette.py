"""Colours and names of the navigation cases, shared by the field plots and the videos.

Every method's cases are its own (register_method's `cases`): their names and colours come from its
registry entry, never from OV-RUF's table for the same number. The tables here are the built-ins'
(docs/methods.md: OV-RUF's cases 1-4 and 5 the free run; the others' 1 "inside R" and 5 "free" take
OV-RUF's colours of cases 1 and 5) and the palette a user's method gets when it names no colours.
"""

from __future__ import annotations

import colorsys
import math
import re

import numpy as np

from ovruf.errors import quote

# OV-RUF's cases: what a log older than the case tables in its meta shows
CASE_NAMES = {
    1: "1 reactive",
    2: "2 reactive, interfering",
    3: "3 danger",
    4: "4 danger, interfering",
    5: "5 free",
}

# RGB in [0, 1]; colour-blind-safe Okabe-Ito hues, grey for the free run.
CASE_RGB = np.array(
    [
        [0.50, 0.50, 0.50],  # index 0 unused: an unknown case draws grey
        [0.00, 0.45, 0.70],  # 1 blue
        [0.90, 0.60, 0.00],  # 2 orange
        [0.00, 0.62, 0.45],  # 3 green
        [0.84, 0.37, 0.00],  # 4 vermilion
        [0.60, 0.60, 0.60],  # 5 grey
    ]
)
UNKNOWN_RGB = (0.50, 0.50, 0.50)  # a case number the method did not declare

# A user's method's cases, in their order, when it names no colours: hues that none of the built-in
# cases, the target (gold) or the opponents' trails (red) use, dark enough for white text on them,
# so that its case 2 never reads as OV-RUF's "reactive, interfering"
PLUGIN_CASE_RGB = (
    (0.58, 0.40, 0.74),  # purple
    (0.80, 0.35, 0.62),  # pink
    (0.55, 0.34, 0.29),  # brown
    (0.45, 0.47, 0.05),  # olive (faint on the field's green: after the others)
    (0.09, 0.55, 0.60),  # teal (nearest to OV-RUF's blue: late)
    (0.22, 0.23, 0.47),  # navy
)

_HEX = re.compile(r"^#([0-9a-fA-F]{6})$")


def builtin_case_colours(cases: dict[int, str]) -> dict[int, tuple[float, float, float]]:
    """The built-in methods' colours: OV-RUF's table by number (RUF's "inside R" is case 1's blue)."""
    return {c: tuple(float(v) for v in CASE_RGB[c]) for c in cases}


def default_case_colours(numbers) -> dict[int, tuple[float, float, float]]:
    """Colours for a user's cases that named none: PLUGIN_CASE_RGB in the cases' order, then hues a
    golden angle apart (distinct for any number of cases, the same on every machine)."""
    out = {}
    for i, c in enumerate(sorted(numbers)):
        if i < len(PLUGIN_CASE_RGB):
            out[c] = PLUGIN_CASE_RGB[i]
        else:
            hue = math.fmod(0.8 + 0.381966 * (i - len(PLUGIN_CASE_RGB)), 1.0)
            out[c] = tuple(round(v, 4) for v in colorsys.hsv_to_rgb(hue, 0.7, 0.6))
    return out


def rgb_triple(value) -> tuple[float, float, float] | None:
    """Three numbers in [0, 1] as an RGB tuple, or None: an outcome's colour, and a case's
    (parse_colour), each caller saying in its own message what it expected."""
    try:
        rgb = tuple(float(c) for c in value)
    except (TypeError, ValueError):
        return None
    if len(rgb) != 3 or not all(math.isfinite(c) and 0.0 <= c <= 1.0 for c in rgb):
        return None
    return rgb  # type: ignore[return-value]


def parse_colour(value) -> tuple[float, float, float]:
    """'#rrggbb' or three numbers in [0, 1] -> RGB; ValueError saying what a colour is otherwise."""
    if isinstance(value, str):
        m = _HEX.match(value.strip())
        if not m:
            raise ValueError(f"expected '#rrggbb' or 3 numbers in [0, 1], got {quote(value)}")
        h = m.group(1)
        return tuple(int(h[i:i + 2], 16) / 255.0 for i in (0, 2, 4))  # type: ignore[return-value]
    rgb = rgb_triple(value)
    if rgb is None:
        raise ValueError(f"expected '#rrggbb' or 3 numbers in [0, 1], got {quote(value)}")
    return rgb


def hex_colour(rgb) -> str:
    """(r, g, b) in [0, 1] -> '#rrggbb'."""
    return "#" + "".join(f"{round(255 * float(v)):02x}" for v in rgb)


def case_rgb(case, colours: dict | None = None) -> np.ndarray:
    """RGB rows for case numbers (any shape), from a method's own `colours` {number: rgb} (None:
    OV-RUF's table); a case it does not name is grey."""
    c = np.asarray(case, dtype=np.int64)
    if colours is None:
        return CASE_RGB[np.where((c >= 1) & (c <= 5), c, 0)]
    numbers = sorted(colours)
    table = np.array([UNKNOWN_RGB] + [colours[n] for n in numbers], dtype=float)
    index = np.searchsorted(numbers, c)
    known = (index < len(numbers)) & (np.asarray(numbers + [0])[np.minimum(index, len(numbers))] == c)
    return table[np.where(known, index + 1, 0)]
