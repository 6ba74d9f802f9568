"""Model tests in the MuJoCo Menagerie style: every model, and the assembled world, steps under random
controls with no MuJoCo warning; plus the field's geometry the protocol relies on."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from ovruf.sim.assets import MODELS
from ovruf.sim.robots import ROBOTS
from ovruf.sim.world import HOMES, build_world

MODEL_FILES = sorted([*MODELS.glob("*.xml"), *MODELS.glob("robots/*/*.xml")])
DURATION = 2.0  # s


def _step_random(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> None:
    rng = np.random.default_rng(seed)
    lo, hi = model.actuator_ctrlrange.T
    limited = model.actuator_ctrllimited.astype(bool)
    lo = np.where(limited, lo, -1.0)
    hi = np.where(limited, hi, 1.0)
    # Controls are held for 10 steps (the 100 Hz control rate), as the trials do.
    for _ in range(int(DURATION / model.opt.timestep) // 10):
        # ctrl inputs are addressed through each actuator's ctrladr (model.nu counts inputs)
        data.ctrl[model.actuator_ctrladr] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data, 10)


def _assert_quiet(data: mujoco.MjData, what: str) -> None:
    warned = {mujoco.mjtWarning(i).name: int(n) for i, n in enumerate(data.warning.number) if n}
    assert not warned, f"{what}: MuJoCo warnings {warned}"
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all(), what


def test_models_directory_holds_the_field_the_opponent_and_a_folder_per_bundled_robot():
    files = {str(p.relative_to(MODELS)) for p in MODEL_FILES}
    assert files == {"field.xml", "opponent.xml"} | {r.file for r in ROBOTS.values()}
    assert {p.name for p in (MODELS / "robots").iterdir()} == set(ROBOTS)


@pytest.mark.parametrize("path", MODEL_FILES, ids=lambda p: p.name)
def test_model_compiles_and_steps_without_warnings(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.opt.timestep == pytest.approx(0.002)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    if path in {r.path for r in ROBOTS.values()}:
        # a robot file has no floor: stepped alone it would only fall. The tests below step each
        # robot in the world, on the field's floor, and check it stays on its wheels.
        assert model.nbody > 1 and model.njnt > 2
        return
    data = mujoco.MjData(model)
    _step_random(model, data, seed=1)
    _assert_quiet(data, path.name)


@pytest.mark.parametrize("k", [0, 3, 8])
def test_world_steps_under_random_controls_without_warnings(k):
    world = build_world(n_opponents=k)
    data = mujoco.MjData(world.model)
    _step_random(world.model, data, seed=k)
    _assert_quiet(data, f"world with {k} opponents")
    # the robot stayed on its wheels: still upright, still at axle height
    z = data.body("robot/robot").xmat.reshape(3, 3)[:, 2]
    assert z[2] > 0.9
    assert data.joint("robot/root").qpos[2] == pytest.approx(0.03, abs=0.005)


@pytest.mark.parametrize("robot", [name for name in ROBOTS if name != "default"])
def test_a_bundled_robots_world_steps_under_random_controls_without_warnings(robot):
    world = build_world(robot, n_opponents=3)
    data = mujoco.MjData(world.model)
    _step_random(world.model, data, seed=7)
    _assert_quiet(data, f"{robot} world")


@pytest.mark.parametrize("robot", [name for name in ROBOTS if name != "default"])
def test_a_bundled_robot_stays_on_its_wheels_under_its_own_random_torques(robot):
    # The opponents hold their homes (random opponent setpoints, as above, send them across the
    # field, and a 2 kg opponent knocks a light robot over); the robot's own torques must not tip it.
    world = build_world(robot, n_opponents=3)
    model, data = world.model, mujoco.MjData(world.model)
    view = world.view(data)
    view.set_initial_state(None, [[0.0, 0.0]], [0.0], [HOMES[:3]])  # the servos' setpoints too
    tau = world.robot.torque_limit
    rng = np.random.default_rng(3)
    for _ in range(int(DURATION / model.opt.timestep) // 10):
        view.set_wheel_torques(*rng.uniform(-tau, tau, 2))
        mujoco.mj_step(model, data, 10)
        body = data.body(f"robot/{world.robot.body}")
        assert body.xmat.reshape(3, 3)[2, 2] > math.cos(math.radians(2))  # level
    _assert_quiet(data, f"{robot} world")
    assert body.xpos[2] == pytest.approx(world.robot.wheel_radius, abs=0.002)  # on its wheels


def test_car_world_steps_under_random_controls_without_warnings(car_xml):
    world = build_world(car_xml, n_opponents=3)
    data = mujoco.MjData(world.model)
    _step_random(world.model, data, seed=7)
    _assert_quiet(data, "car world")


def test_field_geometry():
    model = mujoco.MjModel.from_xml_path(str(MODELS / "field.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    # inner faces of the walls on the field boundary x = +-2.5, y = +-2
    faces = {
        "wall_north": (1, -1, 2.0), "wall_south": (1, +1, -2.0),
        "wall_east": (0, -1, 2.5), "wall_west": (0, +1, -2.5),
    }
    for name, (axis, side, where) in faces.items():
        g = model.geom(name)
        inner = data.geom(name).xpos[axis] + side * g.size[axis]
        assert inner == pytest.approx(where, abs=1e-9), name
        assert g.contype and g.conaffinity, name
    # only the floor and the walls collide; the markings are for looks
    colliding = {model.geom(g).name for g in range(model.ngeom)
                 if model.geom_contype[g] or model.geom_conaffinity[g]}
    assert colliding == {"floor", *faces}
    assert model.ngeom > 20  # lines and the centre circle's arcs
    assert model.vis.global_.offwidth >= 1920 and model.vis.global_.offheight >= 1080
    assert model.nlight >= 1


def test_top_camera_frames_the_whole_field():
    model = mujoco.MjModel.from_xml_path(str(MODELS / "field.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = data.camera("top")
    pos, rot = cam.xpos, cam.xmat.reshape(3, 3)
    fovy = np.radians(model.camera("top").fovy[0])
    aspect = 16 / 9
    # project the outer corners of the walls; the camera looks along its -z axis
    for x in (-2.55, 2.55):
        for y in (-2.05, 2.05):
            local = rot.T @ (np.array([x, y, 0.1]) - pos)
            depth = -local[2]
            assert depth > 0
            assert abs(local[1] / depth) <= np.tan(fovy / 2)
            assert abs(local[0] / depth) <= np.tan(fovy / 2) * aspect

