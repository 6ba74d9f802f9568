"""Shared test setup. Rendering happens offscreen through Mesa's software EGL, chosen before mujoco loads."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"
CAR_XML = SHARED / "third_party" / "mujoco_car" / "car.xml"


@pytest.fixture(scope="session")
def car_xml() -> Path:
    # MuJoCo's own car is a third-party robot kept beside the repository, not in it: a user's clone
    # has none, and the bundled robots cover the same contract (tests/test_robots.py).
    if not CAR_XML.exists():
        pytest.skip("MuJoCo's car.xml is not beside this checkout (../shared/third_party/mujoco_car)")
    return CAR_XML


@pytest.fixture(autouse=True)
def _registries_as_they_were():
    """A test that registers a method, an outcome or an opponent behaviour, or loads a plugin
    (main(["--plugin", ...]) does), leaves the registries as it found them: a later test must not see,
    say, a `brake` method among the built-in six."""
    from ovruf.navigation import registry
    from ovruf.opponents import behaviors
    from ovruf.trial import outcomes
    from ovruf.util import plugins

    saved = (dict(registry.METHODS), dict(outcomes._REGISTRY), dict(plugins._LOADED),
             dict(behaviors.BEHAVIORS), plugins._ENTRY_POINTS_LOADED)
    yield
    for live, before in zip((registry.METHODS, outcomes._REGISTRY, plugins._LOADED, behaviors.BEHAVIORS),
                            saved, strict=False):
        live.clear()
        live.update(before)
    plugins._ENTRY_POINTS_LOADED = saved[4]
