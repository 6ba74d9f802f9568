"""Navigation methods, pure vectorised numpy (no mujoco): OV-RUF, its baselines and its peers.

The math follows the project's NAVIGATION spec to the letter; docs/internals.md fixes the names.
"""

from .fruf import fruf, fuzzy_gain, trap
from .ovruf import ov_ruf
from .params import OVRUFParams
from .ruf import ruf
from .terms import DEGEN, EPS, TIE, cross, finish, rot90, unit, wrap

__all__ = [
    "DEGEN", "EPS", "OVRUFParams", "TIE", "cross", "finish", "fruf", "fuzzy_gain", "ov_ruf", "rot90", "ruf",
    "trap", "unit", "wrap",
]
