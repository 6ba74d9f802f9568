"""The wheel carries everything: every subpackage of ovruf, found by discovery, and the models as
ovruf.models, each bundled robot in its own folder."""

import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
from setuptools.discovery import PackageFinder

import ovruf
from ovruf.sim.assets import MODELS, model_path
from ovruf.sim.robots import ROBOTS

REPO = Path(__file__).resolve().parent.parent


def _pyproject():
    return tomllib.loads((REPO / "pyproject.toml").read_text())


def _ovruf_folders() -> set[str]:
    """Every folder of ovruf/ with an __init__.py, as a dotted name; models/ is one through ovruf/models."""
    return {"ovruf"} | {
        "ovruf." + ".".join(p.parent.relative_to(REPO / "ovruf").parts)
        for p in (REPO / "ovruf").rglob("__init__.py") if p.parent != REPO / "ovruf"
    } | {"ovruf.models"}


def test_packages_are_found_not_listed_and_the_find_rule_sees_every_folder_of_ovruf():
    setuptools = _pyproject()["tool"]["setuptools"]
    assert "package-dir" not in setuptools and set(setuptools["packages"]) == {"find"}
    find = setuptools["packages"]["find"]
    assert find["namespaces"] is False  # so that __pycache__ or a robot's folder is no package
    found = set(PackageFinder.find(str(REPO), include=find["include"]))
    assert found == _ovruf_folders()


def test_models_are_package_data_found_through_importlib_resources():
    assert (REPO / "ovruf" / "models").is_symlink()
    assert (REPO / "ovruf" / "models").resolve() == (REPO / "models").resolve()
    patterns = _pyproject()["tool"]["setuptools"]["package-data"]["ovruf.models"]
    shipped = sorted(str(p.relative_to(REPO / "models")) for p in (REPO / "models").rglob("*")
                     if p.is_file() and p.suffix != ".py" and "__pycache__" not in p.parts)
    # a pattern matches a file at its own depth only (PurePath.match alone matches from the right)
    assert shipped and all(any(len(Path(name).parts) == len(Path(pat).parts) and Path(name).match(pat)
                               for pat in patterns) for name in shipped)
    # the installed package's models are the repository's files (an editable install maps them here)
    assert MODELS.resolve() == (REPO / "models").resolve()
    assert model_path("field.xml").read_bytes() == (REPO / "models" / "field.xml").read_bytes()


def test_each_bundled_robot_has_a_folder_of_its_own_with_its_mjcf_a_readme_and_a_licence():
    for name, robot in ROBOTS.items():
        folder = robot.path.parent
        assert folder.resolve() == (REPO / "models" / "robots" / name).resolve()
        assert sorted(p.name for p in folder.iterdir()) == sorted(["LICENSE", "README.md", robot.path.name])
        assert "Apache-2.0" in (folder / "LICENSE").read_text()
        readme = (folder / "README.md").read_text()
        assert readme.startswith(f"# {name}") and "## Where its numbers come from" in readme


def _wheel_files(wheel: Path) -> set[str]:
    with zipfile.ZipFile(wheel) as z:
        return {n for n in z.namelist() if ".dist-info/" not in n}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built from a copy of the checkout (so that the build leaves nothing in it)."""
    src = tmp_path_factory.mktemp("src")
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, src / name)
    for name in ("ovruf", "models"):
        shutil.copytree(REPO / name, src / name, symlinks=True, ignore=ignore)
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "-w", str(out), str(src)], check=True, capture_output=True, timeout=300)
    (whl,) = out.glob("ovruf-*.whl")
    return whl


def test_the_wheel_holds_every_module_and_every_model_file_and_nothing_else(wheel):
    expected = {str(p.relative_to(REPO)) for p in (REPO / "ovruf").rglob("*.py")}
    expected |= {"ovruf/models/" + str(p.relative_to(REPO / "models")) for p in (REPO / "models").rglob("*")
                 if p.is_file() and "__pycache__" not in p.parts}
    expected |= {"ovruf/py.typed", "ovruf/study/tuned_ovruf.json"}
    assert _wheel_files(wheel) == expected
    assert {f"ovruf/models/{r.file}" for r in ROBOTS.values()} <= expected


def test_the_installed_wheel_finds_its_robots_and_compiles_them(wheel, tmp_path):
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site),
                    str(wheel)], check=True, capture_output=True, timeout=300)
    script = ("import mujoco\n"
              "from ovruf.sim.assets import MODELS, model_path\n"
              "from ovruf.sim.robots import ROBOTS\n"
              "for r in ROBOTS.values(): mujoco.MjModel.from_xml_path(str(r.path))\n"
              "mujoco.MjModel.from_xml_path(str(model_path('field.xml')))\n"
              "print(MODELS)\n")
    env = {**os.environ, "PYTHONPATH": str(site)}
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env,
                          cwd=tmp_path, check=True, timeout=120)
    assert Path(done.stdout.strip()) == site / "ovruf" / "models"


def test_version_is_single_sourced():
    assert _pyproject()["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "ovruf.__version__"}
    assert "version" in _pyproject()["project"]["dynamic"]
    assert ovruf.__version__.count(".") == 2
