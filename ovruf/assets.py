"""Where the bundled MJCF models are: the package data of `ovruf.models` (the repository's models/).

A leaf module: it imports nothing of ovruf, so every module that needs a model file can use it.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def model_path(name: str) -> Path:
    """The file of a bundled model, e.g. model_path("field.xml").

    MuJoCo's parser opens files by path, and pip installs a wheel unzipped, so the resource is a
    plain file on disk (a zipped install would fail here, loudly, rather than later in the parser).
    """
    path = Path(str(files("ovruf.models").joinpath(name)))
    if not path.is_file():
        raise FileNotFoundError(f"bundled model {name!r} is missing from the installed package ({path})")
    return path


MODELS = Path(str(files("ovruf.models")))
