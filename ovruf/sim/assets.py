"""Where the bundled MJCF models are: the package data of `ovruf.models` (the repository's models/),
and how a --robot value that is a name is told from a file (`--robot vss`).

A leaf module: it imports nothing of ovruf, so every module that needs a model file can use it. The
robots a name stands for are a registry of their own (ovruf.sim.robots).
"""

from __future__ import annotations

import re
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


DEFAULT_ROBOT_NAME = "default"

# A bundled name is a bare word; anything with a path separator or a dot (robot.xml, ./vss,
# ~/bots/vss) is a file. The rule is by spelling alone, so that a typo in a name is reported as
# an unknown name rather than as a missing file, and a file is never mistaken for a name.
_NAME = re.compile(r"[A-Za-z0-9_-]+")


def is_robot_name(text: str) -> bool:
    """Whether `text` (a --robot value) means a bundled robot's name rather than a file path."""
    return bool(_NAME.fullmatch(str(text)))
