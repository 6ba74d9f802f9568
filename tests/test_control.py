"""The wheel-torque controller: its gains and limits against hand-worked numbers, and a 90-degree
heading step on real MuJoCo robots (the bundled ones, MuJoCo's car.xml and one written here)."""

import math
import subprocess
import sys
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from ovruf.sim.control import TOP_SPEED, Controller, ControllerParams, default_torque_limit, resolve_gains
from ovruf.sim.world import build_world

# A hand-sized robot: rho 0.05 m, b 0.2 m, m 2 kg, I_z 0.01 kg m^2, c_w 0.01 N m s/rad, 1 N m.
ROBOT = SimpleNamespace(wheel_radius=0.05, track_width=0.2, mass=2.0, yaw_inertia=0.01,
                        wheel_damping=0.01, torque_limit=1.0)


def test_gains_follow_the_protocol_formulas():
    g = resolve_gains(ROBOT)
    # K_theta = I_z rho omega_n^2 / b = 0.01 * 0.05 * 400 / 0.2 = 1.0
    assert g.K_theta == pytest.approx(1.0)
    # K_omega = 2 zeta omega_n I_z rho / b = 2 * 0.9 * 20 * 0.01 * 0.05 / 0.2 = 0.09
    assert g.K_omega == pytest.approx(0.09)
    # K_v = m rho / (2 tau_v) = 2 * 0.05 / 0.2 = 0.5; K_i = K_v / T_i = 1.0
    assert g.K_v == pytest.approx(0.5)
    assert g.K_i == pytest.approx(1.0)
    assert g.torque_limit == 1.0


def test_every_gain_can_be_overridden_and_the_rest_stay_derived():
    g = resolve_gains(ROBOT, ControllerParams(K_theta=3.0, K_i=0.0, omega_n=10.0))
    assert g.K_theta == 3.0
    assert g.K_i == 0.0
    assert g.K_omega == pytest.approx(2 * 0.9 * 10 * 0.01 * 0.05 / 0.2)
    assert g.K_v == pytest.approx(0.5)


def test_default_torque_limit_affords_3_m_s2_at_top_speed():
    no_limit = SimpleNamespace(**{**vars(ROBOT), "torque_limit": None})
    # m 3 rho / 2 + c_w 0.7 / rho = 2 * 3 * 0.05 / 2 + 0.01 * 0.7 / 0.05 = 0.15 + 0.14
    assert resolve_gains(no_limit).torque_limit == pytest.approx(0.29)
    assert default_torque_limit(2.0, 0.05, 0.01) == pytest.approx(0.29)


def test_top_speed_is_the_navigation_v_max():
    # control.py writes 0.7 out rather than import it (see the next test); the two must not drift
    from ovruf.navigation.speed import V_MAX
    assert TOP_SPEED == V_MAX


def test_controller_and_robot_load_without_the_navigation_package():
    # ovruf.navigation's import loads every method and pyrvo; the controller needs only wrap
    code = ("import sys, ovruf.sim.robot, ovruf.sim.control; "
            "sys.exit(sorted({'ovruf.navigation', 'pyrvo'} & set(sys.modules)) or None)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


@pytest.mark.parametrize("field, value", [
    ("omega_n", 0.0), ("zeta", -1.0), ("tau_v", float("nan")), ("T_i", float("inf")),
    ("K_theta", -0.1), ("integral_limit", 0.0), ("torque_limit", -2.0), ("omega_n", "fast"),
])
def test_bad_parameters_name_their_field(field, value):
    with pytest.raises(ValueError, match=f"^{field}:"):
        ControllerParams(**{field: value})


def test_a_robot_without_mass_is_refused_by_name():
    with pytest.raises(ValueError, match="^mass:"):
        resolve_gains(SimpleNamespace(**{**vars(ROBOT), "mass": 0.0}))


def test_torques_hand_worked_without_saturation():
    c = Controller(ROBOT, ControllerParams(), 1)
    # heading error 0.1 rad, omega 0.2 rad/s, v 0.3 m/s, v_des 0.5 m/s, dt 0.01 s
    F = np.array([[math.cos(0.1), math.sin(0.1)]])
    left, right = c.torques(F, np.array([0.5]), np.array([0.0]), np.array([0.2]), np.array([0.3]), 0.01)
    tau_d = 1.0 * 0.1 - 0.09 * 0.2 + 0.01 * 0.2 * 0.2 / (2 * 0.05)
    integral = 0.2 * 0.01
    tau_s = 0.5 * 0.2 + 1.0 * integral + 0.01 * 0.5 / 0.05
    assert right[0] == pytest.approx(tau_s + tau_d, rel=1e-12)
    assert left[0] == pytest.approx(tau_s - tau_d, rel=1e-12)
    assert c.integral[0] == pytest.approx(integral)


def test_turning_is_kept_first_when_the_torques_saturate():
    c = Controller(ROBOT, ControllerParams(), 3)
    theta = np.zeros(3)
    F = np.array([[0.0, 1.0], [0.0, 1.0], [1.0, 0.0]])  # 90-degree errors, then none
    v_des = np.array([0.7, 0.7, 0.7])
    v = np.zeros(3)
    omega = np.zeros(3)
    left, right = c.torques(F, v_des, theta, omega, v, 0.01)
    # K_theta * pi/2 = 1.57 > 1 N m: the whole limit turns, nothing is left for speed
    assert right[0] == pytest.approx(1.0) and left[0] == pytest.approx(-1.0)
    # no heading error: all of the limit may drive forward
    assert left[2] == pytest.approx(right[2])
    assert np.all(np.abs(left) <= 1.0 + 1e-12) and np.all(np.abs(right) <= 1.0 + 1e-12)
    # partly saturated: turning torque intact, speed torque shrunk to what is left
    c2 = Controller(ROBOT, ControllerParams(), 1)
    e = 0.6  # tau_d = 0.6 N m, room 0.4 N m; the speed loop asks for 0.35 + 0.014 + 0.14 > 0.4
    left, right = c2.torques(np.array([[math.cos(e), math.sin(e)]]), np.array([0.7]), np.zeros(1),
                             np.zeros(1), np.zeros(1), 0.01)
    assert (right[0] - left[0]) / 2 == pytest.approx(0.6)
    assert (right[0] + left[0]) / 2 == pytest.approx(0.4)


def test_integral_is_clamped_and_does_not_wind_up_while_saturated():
    p = ControllerParams(integral_limit=0.05)
    c = Controller(ROBOT, p, 1)
    for _ in range(1000):  # a robot held still while asked for 0.7 m/s
        c.torques(np.array([[1.0, 0.0]]), np.array([0.7]), np.zeros(1), np.zeros(1), np.zeros(1), 0.01)
    assert abs(c.integral[0]) <= 0.05
    # speed torque alone 0.35 + 0.14 < 1, so the integral grows to its clamp, not past it
    assert c.integral[0] == pytest.approx(0.05)
    # a saturating robot (tiny limit) stops integrating once the torque saturates
    tiny = SimpleNamespace(**{**vars(ROBOT), "torque_limit": 0.1})
    c = Controller(tiny, ControllerParams(), 1)
    for _ in range(1000):
        c.torques(np.array([[1.0, 0.0]]), np.array([0.7]), np.zeros(1), np.zeros(1), np.zeros(1), 0.01)
    assert c.integral[0] == pytest.approx(0.0)


def test_zero_field_holds_the_heading_and_stops():
    c = Controller(ROBOT, ControllerParams(), 1)
    left, right = c.torques(np.zeros((1, 2)), np.array([0.7]), np.array([1.0]), np.zeros(1), np.zeros(1),
                            0.01)
    assert left[0] == 0.0 and right[0] == 0.0
    assert c.integral[0] == 0.0


def test_vectorised_rows_match_single_trials_and_reset_touches_only_its_ids():
    rng = np.random.default_rng(3)
    n = 7
    F = rng.normal(size=(n, 2))
    v_des, theta = rng.uniform(0, 0.7, n), rng.uniform(-3, 3, n)
    omega, v = rng.normal(size=n), rng.normal(size=n)
    batch = Controller(ROBOT, ControllerParams(), n)
    for _ in range(3):
        bl, br = batch.torques(F, v_des, theta, omega, v, 0.01)
    for i in range(n):
        one = Controller(ROBOT, ControllerParams(), 1)
        for _ in range(3):
            row = slice(i, i + 1)
            ol, orr = one.torques(F[row], v_des[row], theta[row], omega[row], v[row], 0.01)
        assert ol[0] == bl[i] and orr[0] == br[i]
    before = batch.integral.copy()
    batch.reset([1, 4])
    assert batch.integral[1] == 0 and batch.integral[4] == 0
    keep = [0, 2, 3, 5, 6]
    assert np.array_equal(batch.integral[keep], before[keep])
    # ids: only those trials advance
    sub = batch.torques(F[[2, 5]], v_des[[2, 5]], theta[[2, 5]], omega[[2, 5]], v[[2, 5]], 0.01, ids=[2, 5])
    assert len(sub[0]) == 2
    assert batch.integral[0] == before[0] and batch.integral[1] == 0


def test_heading_error_wraps_into_minus_pi_pi_closed_above():
    # e = wrap(angle(F) - theta) in (-pi, pi], docs/methods.md's wrap: a target straight behind is
    # e = +pi (turn counter-clockwise: tau_R > tau_L), and 3/2 pi either way is a quarter turn back.
    # K_theta 0.1 N m/rad, the other terms off: tau_d = 0.1 e, under the 1 N m limit
    c = Controller(ROBOT, ControllerParams(K_theta=0.1, K_omega=0.0, damping_feedforward=False), 1)
    for F, theta, e in (((-1.0, 0.0), 0.0, math.pi), ((-1.0, 0.0), math.pi, 0.0),
                        ((0.0, -1.0), math.pi, math.pi / 2), ((0.0, 1.0), -math.pi, -math.pi / 2)):
        left, right = c.torques(np.array([F]), np.zeros(1), np.array([theta]), np.zeros(1), np.zeros(1), 0.01)
        assert (right[0] - left[0]) / 2 == pytest.approx(0.1 * e, abs=1e-12), (F, theta)


# ---------------------------------------------------------------------------------------------
# Step response on real robots

# A third robot: heavier and larger than the default (4.6 kg, 0.16 m radius, 0.045 m wheels, a
# 0.26 m track), no torque limit in the file (the controller's default applies).
BIG_ROBOT = """
<mujoco model="big_test_robot">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <!-- 0.004 N m s/rad wheel damping; no actuatorfrcrange: the default limit applies. -->
    <joint type="hinge" axis="0 1 0" damping="0.004" armature="5e-5"/>
  </default>
  <worldbody>
    <body name="base" pos="0 0 0.045">
      <freejoint/>
      <!-- chassis: 0.16 m radius, 4.2 kg -->
      <geom name="chassis" type="cylinder" size="0.16 0.05" pos="0 0 0.07" mass="4.2"/>
      <!-- frictionless casters 0.12 m fore and aft, 0.015 m radius -->
      <geom type="sphere" size="0.015" pos="0.12 0 -0.03" mass="0.05" condim="1" priority="1"/>
      <geom type="sphere" size="0.015" pos="-0.12 0 -0.03" mass="0.05" condim="1" priority="1"/>
      <body name="wl" pos="0 0.13 0">
        <joint name="wheel_l"/>
        <!-- 0.045 m radius tyre, 0.15 kg -->
        <geom type="cylinder" size="0.045 0.01" euler="1.5707963 0 0" mass="0.15"/>
      </body>
      <body name="wr" pos="0 -0.13 0">
        <joint name="wheel_r"/>
        <geom type="cylinder" size="0.045 0.01" euler="1.5707963 0 0" mass="0.15"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _heading_step(world, seconds=1.0):
    """Yaw trace of a 90-degree heading step in place (v_des 0), controlled at 100 Hz."""
    model = world.model
    data = mujoco.MjData(model)
    view = world.view(data)
    view.set_initial_state([0], np.zeros((1, 2)), np.zeros(1), np.zeros((1, 0, 2)))
    controller = Controller(world.robot, ControllerParams(), 1)
    substeps = round(0.01 / model.opt.timestep)
    F = np.array([[0.0, 1.0]])
    times, yaws = [], []
    for k in range(round(seconds / 0.01)):
        left, right = controller.torques(F, np.zeros(1), view.robot_yaw(), view.robot_yaw_rate(),
                                         view.robot_forward_speed(), 0.01)
        view.set_wheel_torques(left, right)
        for _ in range(substeps):
            mujoco.mj_step(model, data)
        times.append((k + 1) * 0.01)
        yaws.append(view.robot_yaw()[0])
    assert not data.warning.number.any()
    return np.array(times), np.unwrap(np.array(yaws)), np.hypot(*view.robot_position()[0])


@pytest.fixture(scope="module")
def big_robot(tmp_path_factory):
    path = tmp_path_factory.mktemp("robots") / "big.xml"
    path.write_text(BIG_ROBOT)
    return path


@pytest.mark.parametrize("which", ["default", "vss", "burger", "car", "big"])
def test_ninety_degree_heading_step_settles_fast_without_overshoot(which, request, big_robot):
    # the car only where MuJoCo's file is beside the checkout; the bundled robots cover the rest
    robot = {"default": None, "big": big_robot}.get(which, which)
    if which == "car":
        robot = request.getfixturevalue("car_xml")
    world = build_world(robot, n_opponents=0)
    if which == "big":  # the third robot really is a different size
        assert world.robot.mass > 4 and world.robot.body_radius > 0.15 and world.robot.torque_limit > 0
    t, yaw, drift = _heading_step(world)
    goal = math.pi / 2
    outside = np.flatnonzero(np.abs(yaw - goal) > 0.05 * goal)
    settle = t[outside[-1] + 1] if len(outside) else t[0]
    overshoot = max(0.0, (yaw.max() - goal) / goal)
    assert outside[-1] + 1 < len(t), f"{which}: never settled"
    assert settle < 0.6, f"{which}: settles in {settle:.2f} s"
    assert overshoot < 0.15, f"{which}: overshoot {overshoot:.1%}"
    assert yaw[0] < 0.5 * goal  # it starts from the step, not already there
    if which == "burger":  # its mass centre sits 0.029 m behind the axle: the tyres let it swing a little
        assert drift < 0.1
    elif which != "car":  # car.xml's body origin sits 0.07 m ahead of its axle, so it swings round
        assert drift < 0.05  # a turn in place stays in place


def test_damping_feedforward_keeps_a_high_damping_robot_at_speed(car_xml):
    # car.xml's wheels have 0.03 N m s/rad of damping, 0.5 N m of torque: without the c_w terms the
    # speed loop alone (plus its clamped integral) leaves the car far slower
    from ovruf.engine.batch import TrialSpec, run_trials
    from ovruf.navigation import parse_method
    from ovruf.scenes.model import Scenario

    scene = Scenario((-2.0, 0.0), (2.0, 0.0), (), "free")
    spec = [TrialSpec(parse_method("ovruf"), 0, scene)]
    (with_ff,) = run_trials(spec, robot=car_xml)
    no_ff = ControllerParams(damping_feedforward=False)
    (without,) = run_trials(spec, robot=car_xml, controller_params=no_ff)
    assert with_ff["outcome"] == "success"
    assert without["outcome"] != "success" or without["time_to_goal"] > 1.5 * with_ff["time_to_goal"]


def _cruise(world, params, seconds=4.0):
    """Forward speed after cruising at v_des = 0.7 m/s straight ahead, started at that speed."""
    model, info = world.model, world.robot
    data = mujoco.MjData(model)
    view = world.view(data)
    view.set_initial_state(None, [[-2.3, 0.0]], [0.0], np.zeros((1, 0, 2)))
    data.joint("robot/root").qvel[0] = TOP_SPEED
    for wheel, sign in zip((info.left_wheel, info.right_wheel), info.wheel_signs, strict=True):
        data.joint(f"robot/{wheel}").qvel[0] = sign * TOP_SPEED / info.wheel_radius
    controller = Controller(info, params, 1)
    for _ in range(round(seconds / 0.01)):
        left, right = controller.torques(np.array([[1.0, 0.0]]), np.array([TOP_SPEED]), view.robot_yaw(),
                                         view.robot_yaw_rate(), view.robot_forward_speed(), 0.01)
        view.set_wheel_torques(left, right)
        mujoco.mj_step(model, data, 5)
    assert not data.warning.number.any()
    return view.robot_forward_speed()[0], controller


def test_damping_feedforward_holds_the_vss_at_top_speed():
    # The bundled VSS robot needs c_w v / rho = 0.0001 * 0.7 / 0.025 = 0.0028 N m per wheel against
    # its damping at 0.7 m/s; the speed integral may command half its 0.005 N m limit, 0.0025 N m.
    # With the feed-forward it cruises at 0.7 m/s; without, the clamped integral leaves it where
    # K_v e + 0.0025 = c_w (0.7 - e) / rho: e = (0.0028 - 0.0025) / (K_v + c_w / rho).
    world = build_world("vss", n_opponents=0)
    info = world.robot
    assert info.wheel_damping * TOP_SPEED / info.wheel_radius > 0.5 * info.torque_limit  # not vacuous
    v, _ = _cruise(world, ControllerParams())
    assert v == pytest.approx(TOP_SPEED, abs=2e-4)
    v, controller = _cruise(world, ControllerParams(damping_feedforward=False))
    K_v, c_rho = controller.gains.K_v, info.wheel_damping / info.wheel_radius
    assert controller.integral[0] == pytest.approx(controller.gains.integral_limit)  # clamped
    e = (c_rho * TOP_SPEED - 0.5 * info.torque_limit) / (K_v + c_rho)
    assert v == pytest.approx(TOP_SPEED - e, abs=1e-3)
