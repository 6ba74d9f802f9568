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
    """A test that registers a method, an outcome, an opponent behavior, a perception, a robot or a scene,
    or loads a plugin (main(["--plugin", ...]) does), leaves the registries as it found them: a later
    test must not see, say, a `brake` method among the built-in six."""
    from ovruf.navigation import registry  # noqa: F401  (each kind's module makes its registry)
    from ovruf.opponents import behaviors  # noqa: F401
    from ovruf.perception import registry as perceptions  # noqa: F401
    from ovruf.scenes import named  # noqa: F401
    from ovruf.sim import robots  # noqa: F401
    from ovruf.trial import outcomes  # noqa: F401
    from ovruf.util import plugins
    from ovruf.util.registry import registries

    saved = [(r, r.snapshot()) for r in registries()]
    loaded = plugins.snapshot()
    yield
    for r, state in saved:
        r.restore(state)
    plugins.restore(loaded)
