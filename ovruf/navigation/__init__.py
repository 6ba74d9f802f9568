"""Navigation methods, pure vectorised numpy (no mujoco): OV-RUF, its baselines and its peers.

The math follows docs/methods.md to the letter; docs/internals.md fixes the names.
"""

from . import builtin  # noqa: F401  (registers the six built-in methods)
from .apf import APFParams, apf
from .fruf import fruf, fuzzy_gain, trap
from .navigator import Navigator, NavOutput
from .nearest import answer_nearest, nearest_obstacle
from .obs import Obs
from .orca import OrcaAgent, OrcaParams
from .ovruf import ov_ruf
from .params import OVRUFParams
from .registry import (
    METHODS,
    Method,
    MethodInfo,
    method_info,
    parse_method,
    register_method,
    unregister_method,
)
from .ruf import ruf
from .speed import V_MAX, speed_law
from .terms import DEGEN, EPS, TIE, cross, finish, rot90, unit, wrap
from .uvf import UVFParams, uvf

__all__ = [
    "APFParams", "DEGEN", "EPS", "METHODS", "Method", "MethodInfo", "NavOutput", "Navigator", "OVRUFParams",
    "Obs", "OrcaAgent", "OrcaParams", "TIE", "UVFParams", "V_MAX", "answer_nearest", "apf", "cross",
    "finish", "fruf", "fuzzy_gain", "method_info", "nearest_obstacle", "ov_ruf", "parse_method",
    "register_method", "rot90", "ruf", "speed_law", "trap", "unit", "unregister_method", "uvf", "wrap",
]
