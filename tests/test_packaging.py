"""The wheel carries everything: every subpackage of ovruf, and the models as ovruf.models."""

import tomllib
from pathlib import Path

import ovruf
from ovruf.sim.assets import MODELS, model_path

REPO = Path(__file__).resolve().parent.parent


def _pyproject():
    return tomllib.loads((REPO / "pyproject.toml").read_text())


def test_package_list_names_every_folder_of_ovruf_and_the_models():
    listed = set(_pyproject()["tool"]["setuptools"]["packages"])
    found = {"ovruf"} | {
        "ovruf." + ".".join(p.parent.relative_to(REPO / "ovruf").parts)
        for p in (REPO / "ovruf").rglob("__init__.py") if p.parent != REPO / "ovruf"
    }
    assert listed == found | {"ovruf.models"}


def test_models_are_package_data_found_through_importlib_resources():
    setuptools = _pyproject()["tool"]["setuptools"]
    assert setuptools["package-dir"]["ovruf.models"] == "models"
    patterns = setuptools["package-data"]["ovruf.models"]
    xml = sorted(p.name for p in (REPO / "models").iterdir() if p.suffix == ".xml")
    assert xml and all(any(Path(name).match(pat) for pat in patterns) for name in xml)
    # the installed package's models are the repository's files (an editable install maps them here)
    assert MODELS.resolve() == (REPO / "models").resolve()
    assert model_path("robot.xml").read_bytes() == (REPO / "models" / "robot.xml").read_bytes()


def test_version_is_single_sourced():
    assert _pyproject()["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "ovruf.__version__"}
    assert "version" in _pyproject()["project"]["dynamic"]
    assert ovruf.__version__.count(".") == 2
