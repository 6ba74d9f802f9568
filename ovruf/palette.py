"""Colours and names of the navigation cases, shared by the field plots and the videos.

One table, so that a case reads the same colour in a PNG and in an MP4. Case numbers are those of
docs/methods.md: 1-4 the OV-RUF avoidance cases (RUF and FRUF label every step inside R as case 1), 5 the
free run to the target.
"""

from __future__ import annotations

import numpy as np

from .outcomes import colour as outcome_colour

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

def outcome_rgb(outcome: str) -> tuple[float, float, float]:
    """An outcome's colour, from the outcome registry (white for one it does not know)."""
    return outcome_colour(outcome, (1.0, 1.0, 1.0))


def case_rgb(case) -> np.ndarray:
    """RGB rows for case numbers (any shape); out-of-range cases are grey."""
    c = np.asarray(case, dtype=np.int64)
    return CASE_RGB[np.where((c >= 1) & (c <= 5), c, 0)]
