"""Angle helpers shared by the navigation methods and the controller.

A module of its own, with no ovruf imports, so that the controller (and the robot loader above it)
can wrap a heading error without importing ovruf.navigation, whose package import loads every
method and pyrvo.
"""

from __future__ import annotations

import numpy as np


def wrap(angle):
    """An angle wrapped into (-pi, pi] (docs/methods.md's wrap)."""
    a = np.asarray(angle, dtype=np.float64)
    w = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return w
