"""`ovruf view`: MuJoCo's interactive viewer on a trial, live or replayed (docs/viewer.md).

    window   the window (mujoco.viewer.launch_passive), its keys, overlays and pacing; a stored
             trial's replay (below ovruf.envs, whose render_mode="human" opens it)
    live     a trial stepped live, as ovruf/Navigate-v0 steps it (over ovruf.envs)
    session  the viewer's loop over methods and seeds: `watch`, and `view`, `ovruf view`'s code path

This package's own import pulls in nothing, so that ovruf.envs can use the window without the rest.
"""

import importlib

_LAZY = {"view": "ovruf.viewer.session", "watch": "ovruf.viewer.session", "KEYS": "ovruf.viewer.window"}


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ovruf.viewer' has no attribute {name!r}")


__all__ = ["view", "watch", "KEYS"]
