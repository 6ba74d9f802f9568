"""Navigation methods, pure vectorised numpy (no mujoco): OV-RUF, its baselines and its peers.

The math follows docs/methods.md to the letter; docs/internals.md fixes the names.
"""

from ovruf.navigation import builtin  # noqa: F401  (registers the six built-in methods)
from ovruf.navigation.apf import APFParams, apf
from ovruf.navigation.fruf import fruf, fuzzy_gain, trap
from ovruf.navigation.navigator import Navigator, NavOutput
from ovruf.navigation.nearest import answer_nearest, nearest_obstacle
from ovruf.navigation.obs import Obs
from ovruf.navigation.orca import OrcaAgent, OrcaParams
from ovruf.navigation.ovruf import ov_ruf
from ovruf.navigation.params import OVRUFParams
from ovruf.navigation.registry import (
    METHODS,
    Method,
    MethodInfo,
    method_info,
    parse_method,
    register_method,
    unregister_method,
)
from ovruf.navigation.ruf import ruf
from ovruf.navigation.speed import V_MAX, speed_law
from ovruf.navigation.terms import DEGEN, EPS, TIE, cross, finish, rot90, unit, wrap
from ovruf.navigation.uvf import UVFParams, uvf

__all__ = [
    "APFParams", "DEGEN", "EPS", "METHODS", "Method", "MethodInfo", "NavOutput", "Navigator", "OVRUFParams",
    "Obs", "OrcaAgent", "OrcaParams", "TIE", "UVFParams", "V_MAX", "answer_nearest", "apf", "cross",
    "finish", "fruf", "fuzzy_gain", "method_info", "nearest_obstacle", "ov_ruf", "parse_method",
    "register_method", "rot90", "ruf", "speed_law", "trap", "unit", "unregister_method", "uvf", "wrap",
]
