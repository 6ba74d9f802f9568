"""The bundled MJCF models, installed as the package data of `ovruf.models` (see `ovruf.sim.assets`)."""
