"""ovruf: the Obstacle's Velocity-Informed Ring Univector Field (OV-RUF) in MuJoCo.

A user's method or outcome is a registration, not an edit (docs/internals.md):

    ovruf.register_method(name, factory, params=None, summary="")   # a navigation method
    ovruf.register_outcome(name, rule, colour)                      # a way a trial ends
"""

__version__ = "0.1.0"

from .navigation.registry import register_method  # noqa: E402
from .outcomes import register_outcome  # noqa: E402

__all__ = ["__version__", "register_method", "register_outcome"]
