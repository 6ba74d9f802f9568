"""ovruf: the Obstacle's Velocity-Informed Ring Univector Field (OV-RUF) in MuJoCo.

Trials from Python, the code path of `ovruf trials` (README, "From Python"):

    results = ovruf.run(["ruf", "ovruf"], seeds=range(100))   # Results: .records, .summary(), .paired_tests()
    study = ovruf.sweep("runners/sweep_weights.toml", out="results/sweep")   # `ovruf sweep`'s
    paper = ovruf.reproduce(out="results/reproduce", trials=20)             # `ovruf reproduce`'s

A user's method, outcome, opponent behavior, perception, robot or scene is a registration, not an edit
(docs/internals.md); every kind has one shape, register_x(name, factory, *, summary="", replace=False, ...):

    ovruf.register_method(name, factory, params=None)     # a navigation method
    ovruf.register_outcome(name, rule, colour=(r, g, b))  # a way a trial ends
    ovruf.register_behavior(name, factory)                # what the opponents do
    ovruf.register_perception(name, factory, params)      # what the methods see (a sensor model)
    ovruf.register_robot(name, file)                      # a robot's MJCF, as --robot NAME
    ovruf.register_scene(name, factory)                   # a named scene, as --scenario NAME
"""

import importlib
import os
import sys

__version__ = "0.1.0"

# ovruf renders only offscreen (mujoco.Renderer), and MuJoCo picks its OpenGL backend when it is
# first imported, which any command does long before it renders. On Linux EGL works with a GPU or
# with Mesa's software EGL and needs no display; elsewhere MuJoCo's own default stays.
if sys.platform.startswith("linux"):
    os.environ.setdefault("MUJOCO_GL", "egl")

from ovruf.errors import UserError  # noqa: E402

# Attributes loaded on first use (PEP 562): importing ovruf, as every submodule does, must not pull
# in the navigation package and pyrvo, which scenes, robots and the controller do without.
_LAZY = {"register_method": "ovruf.navigation.registry", "register_behavior": "ovruf.opponents.behaviors",
         "register_outcome": "ovruf.trial.outcomes", "register_robot": "ovruf.sim.robots",
         "register_scene": "ovruf.scenes.named", "register_perception": "ovruf.perception.registry",
         "Perception": "ovruf.perception.registry",
         "run": "ovruf.api", "sweep": "ovruf.api", "reproduce": "ovruf.api", "Results": "ovruf.api",
         "Method": "ovruf.navigation.registry"}


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ovruf' has no attribute {name!r}")


__all__ = ["__version__", "run", "sweep", "reproduce", "Results", "Method", "Perception", "UserError",
           "register_method", "register_outcome", "register_behavior", "register_perception",
           "register_robot", "register_scene"]
