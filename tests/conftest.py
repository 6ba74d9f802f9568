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
    if not CAR_XML.exists():
        pytest.fail(f"{CAR_XML} is missing: CI lays ../shared beside the checkout")
    return CAR_XML
