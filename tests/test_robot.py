"""The custom-robot contract: derived values against hand-worked numbers and independent MuJoCo
measurements; custom robots of other shapes; every bad input gets its one-line message, exit 2."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ovruf.cli import main
from ovruf.errors import UserError
from ovruf.sim.robot import DEFAULT_ROBOT, load_robot
from ovruf.sim.world import build_world


def _kinetic_yaw_inertia(model: mujoco.MjModel, free_joint: str | int) -> float:
    """Oracle: I = 2 KE at a unit yaw rate about the body origin, wheels locked to the body.

    MuJoCo's own mass matrix does the sum (qvel' M qvel), not the parallel-axis code under test.
    """
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    qvel = np.zeros(model.nv)
    dof = model.joint(free_joint).dofadr[0]
    qvel[dof + 5] = 1.0  # free joint: angular velocity in the body frame, about its z axis
    qvel[dof:dof + 3] = 0.0  # and the body origin at rest
    Mq = np.zeros(model.nv)
    mujoco.mj_mulM(model, data, Mq, qvel)
    return float(qvel @ Mq)


# ------------------------------------------------------------------------------------------------
# The default robot, worked out by hand from models/robots/default/robot.xml


def test_default_robot_derived_values_by_hand():
    _, info = load_robot()
    rho, half_width = 0.03, 0.006  # tyre radius and half width (m)
    m_chassis, m_wheel, m_caster = 1.88, 0.05, 0.01  # kg
    r_chassis, r_caster = 0.1, 0.01
    y_wheel, x_caster = 0.075, 0.07
    mass = m_chassis + 2 * m_wheel + 2 * m_caster
    # chassis: a solid cylinder about its axis; wheels: a cylinder about a diameter, moved out by
    # y_wheel; casters: solid spheres moved out by x_caster
    iz = (m_chassis * r_chassis**2 / 2
          + 2 * (m_wheel * (3 * rho**2 + (2 * half_width) ** 2) / 12 + m_wheel * y_wheel**2)
          + 2 * (2 / 5 * m_caster * r_caster**2 + m_caster * x_caster**2))
    assert info.body == "robot"
    assert (info.left_wheel, info.right_wheel) == ("left_wheel", "right_wheel")
    assert info.wheel_radius == pytest.approx(rho, abs=1e-7)
    assert info.track_width == pytest.approx(2 * y_wheel, abs=1e-12)
    assert info.mass == pytest.approx(mass, abs=1e-12)
    assert info.yaw_inertia == pytest.approx(iz, rel=1e-9)
    assert info.body_radius == pytest.approx(r_chassis, abs=1e-12)
    assert info.wheel_damping == pytest.approx(0.002)
    assert info.torque_limit == pytest.approx(0.15)
    assert info.wheel_signs == (1.0, 1.0)


def test_default_robot_limits_reach_the_protocol():
    _, info = load_robot()
    # flat-out top speed where the torque limit meets the wheel damping; acceleration at rest
    assert info.torque_limit * info.wheel_radius / info.wheel_damping >= 0.7
    assert 2 * info.torque_limit / info.wheel_radius / info.mass >= 2.0
    assert 1.5 <= info.mass <= 2.5 and info.body_radius == pytest.approx(0.1)


def test_default_robot_inertia_matches_the_mass_matrix():
    spec, info = load_robot()
    model = spec.compile()
    assert info.yaw_inertia == pytest.approx(_kinetic_yaw_inertia(model, info.free_joint), rel=1e-9)


# ------------------------------------------------------------------------------------------------
# MuJoCo's car (beside the checkout only; tests/test_robots.py checks the same on the bundled robots)


def test_car_derived_values(car_xml):
    _, info = load_robot(car_xml)
    original = mujoco.MjModel.from_xml_path(str(car_xml))  # the untouched file, compiled directly
    # masses by hand: wheel cylinders (r 0.03, length 0.02) and the front sphere (r 0.015) at the
    # default density of 1000 kg/m^3; the mesh chassis from MuJoCo's compile of the original
    wheel = math.pi * 0.03**2 * 0.02 * 1000
    sphere = 4 / 3 * math.pi * 0.015**3 * 1000
    assert original.body("left wheel").mass[0] == pytest.approx(wheel)
    chassis = original.body("car").mass[0] - sphere
    assert chassis > 0
    assert info.body == "car"
    assert (info.left_wheel, info.right_wheel) == ("left", "right")
    assert info.free_joint == "root"  # the file's free joint has no name
    assert info.wheel_radius == pytest.approx(0.03, abs=1e-12)
    assert info.track_width == pytest.approx(0.12, abs=1e-12)
    assert info.mass == pytest.approx(chassis + sphere + 2 * wheel, rel=1e-9)
    # the farthest collision point: the wheel's outer rim at x = -0.07 - 0.03, y = 0.06 + 0.01
    assert info.body_radius == pytest.approx(math.hypot(0.1, 0.07), abs=1e-9)
    assert info.wheel_damping == pytest.approx(0.03)
    assert info.torque_limit == pytest.approx(0.5)  # the file's actuatorfrcrange
    # yaw inertia: the original file's own mass matrix, wheels locked
    oracle = _kinetic_yaw_inertia(original, original.joint(0).name or 0)
    assert info.yaw_inertia == pytest.approx(oracle, rel=1e-9)


def test_car_drops_the_scene_and_its_drive(car_xml):
    spec, info = load_robot(car_xml)
    model = spec.compile()
    # the floor is gone, the tendons and tendon actuators too; only our two motors remain
    assert model.ngeom == 4  # chassis, front wheel, two wheels
    assert model.ntendon == 0
    names = [model.actuator(i).name for i in range(model.nu)]
    assert names == ["left", "right"]
    for side, joint in (("left", "left"), ("right", "right")):
        act = model.actuator(side)
        assert act.trntype[0] == mujoco.mjtTrn.mjTRN_JOINT
        assert model.joint(act.trnid[0]).name == joint
        assert list(act.ctrlrange) == [-0.5, 0.5]
    assert model.nkey == 0
    sensors = {model.sensor(i).name for i in range(model.nsensor)}
    assert {"position", "orientation", "velocity", "gyro", "left_speed", "right_speed"} == sensors
    assert info.mass == pytest.approx(model.body("car").subtreemass[0])


def test_check_robot_json_for_the_car(car_xml, capsys):
    assert main(["check-robot", str(car_xml), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"wheel_radius", "track_width", "mass", "yaw_inertia", "body_radius",
                        "wheel_damping", "torque_limit", "left_wheel", "right_wheel", "drive_check",
                        "step_check"}
    _drives_within_kinematic_bounds(out["drive_check"])
    # MuJoCo's car at the default 2 ms: no divergence, ends as at 1 ms (the timestep study: 98.3 %)
    assert out["step_check"]["ok"] and out["step_check"]["diverged"] == 0
    assert out["left_wheel"] == "left" and out["right_wheel"] == "right"
    assert out["track_width"] == pytest.approx(0.12)


def test_check_robot_prints_units(capsys):
    assert main(["check-robot", str(DEFAULT_ROBOT), "--no-step-check"]) == 0
    out = capsys.readouterr().out
    assert "wheel_radius" in out and "0.03 m" in out and "kg m^2" in out and "top_speed" in out


# ------------------------------------------------------------------------------------------------
# The drive check: the trials' controller takes the robot to a target and turns it


def _linear_peak_yaw_rate(angle=math.pi / 2, omega_n=20.0, zeta=0.9):
    """The heading loop's design (docs/protocol.md: poles at omega_n, damping zeta) turning `angle`
    from rest: the peak of a second-order step response's rate, angle omega_n / sqrt(1 - zeta^2)
    e^(-zeta omega_n t) sin(omega_d t) at tan(omega_d t) = sqrt(1 - zeta^2) / zeta. The torque limit
    and the tyres' scrub only slow a real robot below it."""
    root = math.sqrt(1 - zeta * zeta)
    omega_d = omega_n * root
    t = math.atan2(root, zeta) / omega_d
    return angle * omega_n / root * math.exp(-zeta * omega_n * t) * math.sin(omega_d * t)


def _drives_within_kinematic_bounds(drive):
    assert drive["ok"] and drive["reason"] is None and drive["fix"] is None
    # the methods ask at most 0.7 m/s; the speed loop overshoots it by a few per cent at most (MuJoCo's
    # car tops out at 0.5 m/s, where its torque limit meets its wheels' damping: 0.5 x 0.03 / 0.03)
    assert 0.45 <= drive["top_speed"] <= 0.7 * 1.05
    # 0.9 m to the goal circle cannot take less than at the top speed throughout
    assert 0.9 / drive["top_speed"] <= drive["time_to_reach"] <= drive["reach_limit"] == 5.0
    assert drive["moved"] >= 0.9 - 1e-9
    # settled within 5 % of 90 degrees; 85.5 degrees cannot take less than at the peak yaw rate
    assert drive["turned"] == pytest.approx(math.pi / 2, rel=0.05)
    assert 0.95 * (math.pi / 2) / drive["yaw_rate"] <= drive["time_to_turn"] <= drive["turn_limit"] == 2.0
    assert drive["yaw_rate"] <= 1.05 * _linear_peak_yaw_rate()


def test_the_default_robot_drives_within_kinematic_bounds():
    from ovruf.study.drivecheck import drive_check

    check = drive_check()
    assert check.draggers == ()  # its casters are frictionless: condim 1 with priority 1
    _drives_within_kinematic_bounds(check.summary())


def _dragging_robot(tmp_path: Path) -> Path:
    """The issue's robot: the default one with plain condim="1" casters, no priority, so the floor's
    condim 3 wins the contact and they drag."""
    text = DEFAULT_ROBOT.read_text()
    assert text.count('condim="1" priority="1"') == 1
    path = tmp_path / "dragging.xml"
    path.write_text(text.replace('condim="1" priority="1"', 'condim="1"'))
    return path


def test_a_robot_whose_casters_drag_fails_the_drive_check_and_is_told_why(tmp_path, capsys):
    robot = _dragging_robot(tmp_path)
    assert main(["check-robot", str(robot)]) == 1
    out = capsys.readouterr().out
    assert "drive check: a target 1 m ahead not reached in 5 s" in out
    assert "'caster_front', 'caster_rear' touch the floor with friction (contact condim 3)" in out
    assert 'fix: make casters and skids frictionless: condim="1" and priority="1"' in out
    # twenty timeouts at 2 ms and at 1 ms agree: the step check is not run to call that fine
    assert out.splitlines()[-1] == "step check: not run, as the robot does not drive"
    assert main(["check-robot", str(robot), "--json"]) == 1
    drive = json.loads(capsys.readouterr().out)["drive_check"]
    assert not drive["ok"] and drive["time_to_reach"] is None and drive["moved"] < 0.2
    assert "priority" in drive["fix"] and "caster_front" in drive["reason"]


def test_a_robot_without_the_torque_to_drive_is_told_to_give_its_wheels_more(tmp_path):
    from ovruf.study.drivecheck import drive_check

    text = DEFAULT_ROBOT.read_text()
    assert text.count('actuatorfrcrange="-0.15 0.15"') == 1
    weak = tmp_path / "weak.xml"  # 2 mN m a wheel: 0.13 N on 2 kg, where 10 N is the design
    weak.write_text(text.replace('actuatorfrcrange="-0.15 0.15"', 'actuatorfrcrange="-0.002 0.002"'))
    check = drive_check(weak)
    assert not check.ok and check.time_to_reach is None and check.draggers == ()
    # from rest at 2 tau / (rho m) = 0.067 m/s^2 at most, 5 s cover at most 0.83 m
    assert check.moved <= 0.5 * 0.067 * 5.0**2
    why, fix = check.reason()
    assert why.startswith("the wheels barely turn") and "actuatorfrcrange: 0.002 N m now" in fix


def test_trials_warn_when_most_trials_time_out_having_barely_moved(tmp_path, capsys):
    robot = _dragging_robot(tmp_path)
    assert main(["trials", "--methods", "ruf", "--trials", "2", "--robot", str(robot), "--out",
                 str(tmp_path / "run"), "--no-logs", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "warning: ruf: 2 of 2 trials timed out having barely moved" in err
    assert f"`ovruf check-robot {robot}` drives it" in err


def test_the_stalled_warning_needs_most_trials_stalled():
    from ovruf.cli.common import STALLED_SHARE, stalled_warnings

    def rec(method, outcome, ratio):
        return {"method": method, "outcome": outcome, "path_ratio": ratio, "path_length": 4 * ratio}

    low = STALLED_SHARE / 2
    records = [rec("half", "timeout", low), rec("half", "success", 1.1),  # one of two: not most
               rec("circling", "timeout", 2.0), rec("circling", "timeout", 3.0),  # moved a lot
               rec("stuck", "timeout", low), rec("stuck", "timeout", low), rec("stuck", "wall", 0.9)]
    lines = stalled_warnings(records, {"robot": "my bot.xml", "left_wheel": "l"})
    assert len(lines) == 1 and lines[0].startswith("stuck: 2 of 3 trials timed out having barely moved")
    assert "`ovruf check-robot 'my bot.xml' --left-wheel=l`" in lines[0]


# ------------------------------------------------------------------------------------------------
# Robots of other shapes, written here


ROBOT_TEMPLATE = """
<mujoco model="{model}">
  <compiler angle="degree"/>
  <worldbody>
    <light pos="0 0 3"/>
    <geom name="ground" type="plane" size="2 2 0.1"/>
    {before}
    <body name="{body}" pos="0.3 -0.2 {z}" euler="0 0 {yaw}">
      <freejoint name="base"/>
      <geom name="shell" type="box" size="{half} {half} 0.03" pos="0 0 0.05" mass="{mass}"/>
      <geom name="skid" type="sphere" size="0.01" pos="{skid} 0 {skidz}" condim="1" priority="1"
        mass="0.01"/>
      <geom name="tail" type="sphere" size="0.01" pos="-{skid} 0 {skidz}" condim="1" priority="1"
        mass="0.01"/>
      <body name="{left_body}" pos="0 {y} 0">
        <joint name="{left}" type="hinge" axis="0 {axis} 0" damping="0.01"/>
        {left_geom}
      </body>
      <body name="{right_body}" pos="0 -{y} 0">
        <joint name="{right}" type="hinge" axis="0 {axis} 0" damping="0.01"/>
        <geom type="cylinder" size="{rho} 0.008" euler="90 0 0" mass="0.08"/>
      </body>
      {extra}
    </body>
  </worldbody>
  {actuators}
</mujoco>
"""


def robot_xml(tmp_path: Path, name="bot.xml", **kw) -> Path:
    values = dict(model="bot", before="", body="bot", z=0.04, yaw=0, half=0.12, mass=2.5, skid=0.1,
                  skidz=-0.03, left_body="left hub", right_body="right hub", left="l_drive",
                  right="r_drive", y=0.09, axis=1, rho=0.04, extra="", actuators="",
                  left_geom='<geom type="cylinder" size="0.04 0.008" euler="90 0 0" mass="0.08"/>')
    values.update(kw)
    path = tmp_path / name
    path.write_text(ROBOT_TEMPLATE.format(**values))
    return path


def test_robot_with_velocity_servos_other_names_and_size(tmp_path):
    servos = """<actuator>
    <velocity name="vl" joint="l_drive" kv="2"/>
    <velocity name="vr" joint="r_drive" kv="2"/>
  </actuator>
  <sensor><jointvel name="js" joint="l_drive"/></sensor>"""
    path = robot_xml(tmp_path, actuators=servos)
    spec, info = load_robot(path)
    model = spec.compile()
    assert (info.left_wheel, info.right_wheel) == ("l_drive", "r_drive")
    assert info.free_joint == "base"
    assert info.wheel_radius == pytest.approx(0.04, abs=1e-9)
    assert info.track_width == pytest.approx(0.18, abs=1e-12)
    assert info.mass == pytest.approx(2.5 + 2 * 0.01 + 2 * 0.08)
    # the box's corner is the farthest: half diagonal of a 0.24 m square
    assert info.body_radius == pytest.approx(0.12 * math.sqrt(2), abs=1e-9)
    # no actuatorfrcrange: the protocol's default, m 3 rho / 2 + c_w 0.7 / rho
    assert info.torque_limit == pytest.approx(info.mass * 3 * 0.04 / 2 + 0.01 * 0.7 / 0.04)
    # the velocity servos are gone: our motors only, with no bias (no velocity feedback)
    assert [model.actuator(i).name for i in range(model.nu)] == ["left", "right"]
    assert not model.actuator_biasprm.any()
    assert info.yaw_inertia == pytest.approx(_kinetic_yaw_inertia(model, "base"), rel=1e-9)


def test_robot_that_is_not_the_first_body_and_is_turned(tmp_path):
    table = '<body name="table" pos="1 1 0.2"><geom type="box" size="0.2 0.2 0.2"/></body>'
    path = robot_xml(tmp_path, before=table, yaw=90)
    spec, info = load_robot(path)
    model = spec.compile()
    assert info.body == "bot"
    assert model.nbody == 4  # world, bot and its two wheels: the table is gone
    # the robot's own frame decides left and right, not the world's
    assert (info.left_wheel, info.right_wheel) == ("l_drive", "r_drive")
    assert info.track_width == pytest.approx(0.18)


def test_wheel_axes_pointing_along_minus_y_still_drive_forward(tmp_path):
    path = robot_xml(tmp_path, axis=-1)
    world = build_world(path, n_opponents=0)
    assert world.robot.wheel_signs == (-1.0, -1.0)
    data = mujoco.MjData(world.model)
    view = world.view(data)
    view.set_initial_state(None, [[-1.0, 0.0]], [0.0], np.zeros((1, 0, 2)))
    for _ in range(100):
        view.set_wheel_torques(0.1, 0.1)
        mujoco.mj_step(world.model, data, 5)
    assert view.robot_forward_speed()[0] > 0.2
    # both wheels turn forward, each against its joint's own axis: read through the named joints
    wheels = (world.robot.left_wheel, world.robot.right_wheel)
    speeds = [data.joint(f"robot/{name}").qvel[0] for name in wheels]
    assert (np.array(speeds) * world.robot.wheel_signs > 0).all() and all(q < 0 for q in speeds)
    assert view.robot_position()[0, 0] > -0.9


def test_unnamed_free_joint_and_unnamed_wheels_get_names(tmp_path):
    xml = """<mujoco><worldbody>
      <body name="b" pos="0 0 0.03"><freejoint/>
        <geom type="cylinder" size="0.1 0.02" pos="0 0 0.04"/>
        <geom type="sphere" size="0.01" pos="0.08 0 -0.02" condim="1" priority="1"/>
        <body name="wl" pos="0 0.07 0"><joint type="hinge" axis="0 1 0"/>
          <geom type="sphere" size="0.03"/></body>
        <body name="wr" pos="0 -0.07 0"><joint type="hinge" axis="0 1 0"/>
          <geom type="sphere" size="0.03"/></body>
      </body></worldbody></mujoco>"""
    path = tmp_path / "anon.xml"
    path.write_text(xml)
    _, info = load_robot(path)
    assert (info.left_wheel, info.right_wheel) == ("wl_joint", "wr_joint")
    assert info.free_joint == "root"
    assert info.wheel_radius == pytest.approx(0.03, abs=1e-12)


def test_named_wheels_and_named_body(tmp_path):
    # a third horizontal hinge (a kicker arm) makes the wheels ambiguous until they are named
    kicker = """<body name="kicker" pos="0.1 0 0.02"><joint name="kick" type="hinge" axis="0 1 0"/>
        <geom type="box" size="0.01 0.03 0.01" mass="0.02"/></body>"""
    path = robot_xml(tmp_path, extra=kicker)
    with pytest.raises(UserError, match=r"found 3: 'l_drive', 'r_drive', 'kick'"):
        load_robot(path)
    _, info = load_robot(path, left_wheel="l_drive", right_wheel="r_drive", body="bot")
    assert (info.left_wheel, info.right_wheel) == ("l_drive", "r_drive")
    # naming one wheel is not enough with three parallel candidates
    with pytest.raises(UserError, match="exactly one other wheel candidate"):
        load_robot(path, left_wheel="l_drive")
    # swapped names are caught: left must be at +y
    with pytest.raises(UserError, match="not at \\+y"):
        load_robot(path, left_wheel="r_drive", right_wheel="l_drive")


# ------------------------------------------------------------------------------------------------
# Bad input: one line naming the file and the element, exit 2, no traceback


def _fails(argv, capsys, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.startswith("ovruf check-robot: error: ")
    assert err.count("\n") == 1, err
    for needle in needles:
        assert needle in err, (needle, err)
    return err


def test_missing_file(tmp_path, capsys):
    missing = tmp_path / "nope.xml"
    _fails(["check-robot", str(missing)], capsys, str(missing), "no such robot file")


def test_xml_error_gives_mujocos_message_with_its_line(tmp_path, capsys):
    path = tmp_path / "typo.xml"
    path.write_text('<mujoco>\n<worldbody>\n<body name="a">\n<geom size="0.1" colour="red"/>\n'
                    "</body>\n</worldbody>\n</mujoco>\n")
    _fails(["check-robot", str(path)], capsys, str(path), "unrecognized attribute", "'colour'", "line 4")


def test_xml_parse_error(tmp_path, capsys):
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco>\n<worldbody>\n</world>\n</mujoco>\n")
    _fails(["check-robot", str(path)], capsys, str(path), "XML parse error")


def test_no_free_jointed_body(tmp_path, capsys):
    path = tmp_path / "bolted.xml"
    path.write_text('<mujoco><worldbody><body name="a"><joint type="hinge"/><geom size="0.1"/></body>'
                    "</worldbody></mujoco>")
    _fails(["check-robot", str(path)], capsys, str(path), "free joint")


def test_named_body_missing_or_not_free(tmp_path, capsys):
    path = robot_xml(tmp_path)
    _fails(["check-robot", str(path), "--body", "robot"], capsys, "--body 'robot'", "no such body", "'bot'")
    _fails(["check-robot", str(path), "--body", "left hub"], capsys, "not a free-jointed body")


def test_wrong_number_of_wheel_candidates_lists_them(tmp_path, capsys):
    one = robot_xml(tmp_path, "one.xml", right_body="strut",
                    extra="")
    text = one.read_text().replace('<joint name="r_drive" type="hinge" axis="0 1 0" damping="0.01"/>', "")
    one.write_text(text)
    _fails(["check-robot", str(one)], capsys, str(one), "exactly two wheel candidates", "found 1: 'l_drive'",
           "the robot has no other hinge joint (body 'strut' has no joint: it is welded to the robot)")
    three = robot_xml(tmp_path, "three.xml", extra='<body name="k" pos="0.1 0 0"><joint name="kick" '
                      'type="hinge" axis="0 1 0"/><geom size="0.01" mass="0.01"/></body>')
    _fails(["check-robot", str(three)], capsys, "found 3: 'l_drive', 'r_drive', 'kick'")


@pytest.mark.parametrize("axis, what", [("0 0 1", "[0.0, 0.0, 1.0] is vertical"),
                                        ("0 1 0.5", "[0.0, 0.894, 0.447] is 27 degrees from horizontal")])
def test_a_hinge_that_is_no_wheel_is_named_with_its_axis(tmp_path, capsys, axis, what):
    joint = '<joint name="r_drive" type="hinge" axis='
    path = tmp_path / "tilted.xml"
    path.write_text(robot_xml(tmp_path).read_text().replace(f'{joint}"0 1 0"', f'{joint}"{axis}"'))
    _fails(["check-robot", str(path)], capsys, "found 1: 'l_drive'",
           f"hinge 'r_drive' is no wheel: its axis {what}",
           "a wheel's axis is horizontal, along the robot's y axis (within 5 degrees)")


def _wide_robot(tmp_path: Path, radius: str) -> Path:
    text = DEFAULT_ROBOT.read_text()
    old = 'name="chassis" type="cylinder" size="0.1 0.045"'
    assert text.count(old) == 1
    path = tmp_path / f"wide_{radius}.xml"
    path.write_text(text.replace(old, f'name="chassis" type="cylinder" size="{radius} 0.045"'))
    return path


def test_a_robot_that_cannot_fit_on_the_field_is_refused(tmp_path, capsys):
    # the protocol's start is 0.5 m from the nearest wall: a chassis of that radius touches it at t = 0
    _fails(["check-robot", str(_wide_robot(tmp_path, "1e6"))], capsys, "geom 'chassis' reaches 1e+06 m",
           "must fit within 0.5 m")
    _fails(["check-robot", str(_wide_robot(tmp_path, "0.5"))], capsys, "geom 'chassis' reaches 0.5 m")
    assert load_robot(_wide_robot(tmp_path, "0.45"))[1].body_radius == pytest.approx(0.45)


def test_unknown_named_wheel_lists_the_hinges(tmp_path, capsys):
    path = robot_xml(tmp_path)
    _fails(["check-robot", str(path), "--left-wheel", "left"], capsys, str(path), "--left-wheel 'left'",
           "hinges: 'l_drive', 'r_drive'")


def test_wheel_with_no_geom(tmp_path, capsys):
    bare = '<inertial pos="0 0 0" mass="0.08" diaginertia="1e-4 1e-4 1e-4"/>'
    path = robot_xml(tmp_path, left_geom=bare)
    _fails(["check-robot", str(path)], capsys, str(path), "'l_drive'", "'left hub'", "no collision geom")


def test_wheel_axis_not_across_the_robot(tmp_path, capsys):
    path = robot_xml(tmp_path).read_text().replace('axis="0 1 0"', 'axis="1 0 0"')
    bad = tmp_path / "sideways.xml"
    bad.write_text(path)
    _fails(["check-robot", str(bad)], capsys, "not along the robot's y axis")


def test_console_script_exits_2_without_traceback(tmp_path):
    missing = tmp_path / "absent.xml"
    proc = subprocess.run([sys.executable, "-m", "ovruf.cli", "check-robot", str(missing)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "no such robot file" in proc.stderr


def test_wheels_that_are_not_parallel(tmp_path, capsys):
    text = robot_xml(tmp_path).read_text().replace(
        '<joint name="r_drive" type="hinge" axis="0 1 0"', '<joint name="r_drive" type="hinge" axis="1 0 0"')
    path = tmp_path / "splayed.xml"
    path.write_text(text)
    _fails(["check-robot", str(path)], capsys, "'l_drive', 'r_drive'", "not parallel")


def test_tendons_that_only_served_actuators_go_springs_stay(tmp_path):
    tendons = """<tendon>
    <fixed name="drive"><joint joint="l_drive" coef="0.5"/><joint joint="r_drive" coef="0.5"/></fixed>
    <fixed name="spring" stiffness="0.1">
      <joint joint="l_drive" coef="1"/><joint joint="r_drive" coef="-1"/>
    </fixed>
  </tendon>
  <actuator>
    <motor name="go" tendon="drive"/>
    <motor name="twist" tendon="spring"/>
  </actuator>
  <keyframe><key name="home" qpos="0 0 0.04 1 0 0 0 0 0"/></keyframe>"""
    spec, _ = load_robot(robot_xml(tmp_path, actuators=tendons))
    model = spec.compile()
    assert [model.tendon(i).name for i in range(model.ntendon)] == ["spring"]
    assert model.nkey == 0
    assert [model.actuator(i).name for i in range(model.nu)] == ["left", "right"]


def test_robot_with_mesh_files_and_its_own_options(tmp_path, monkeypatch):
    meshes = tmp_path / "assets"
    meshes.mkdir()
    # a 0.2 m square, 0.05 m tall shell as an OBJ file, found through the robot's meshdir
    corners = [(x, y, z) for z in (0, 0.05) for x, y in ((-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1))]
    faces = [(1, 3, 2), (1, 4, 3), (5, 6, 7), (5, 7, 8), (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6),
             (3, 4, 8), (3, 8, 7), (4, 1, 5), (4, 5, 8)]
    (meshes / "shell.obj").write_text("".join(f"v {x} {y} {z}\n" for x, y, z in corners)
                                      + "".join(f"f {a} {b} {c}\n" for a, b, c in faces))
    xml = robot_xml(tmp_path).read_text()
    xml = xml.replace('<compiler angle="degree"/>', '<compiler angle="degree" meshdir="assets"/>\n'
                      '  <option timestep="0.01" integrator="RK4"/>\n'
                      '  <asset><mesh name="shell" file="shell.obj"/></asset>')
    xml = xml.replace('<geom name="shell" type="box" size="0.12 0.12 0.03" pos="0 0 0.05" mass="2.5"/>',
                      '<geom name="shell" type="mesh" mesh="shell" pos="0 0 0.02" mass="2.5"/>')
    path = tmp_path / "meshy.xml"
    path.write_text(xml)
    monkeypatch.chdir(meshes)  # the mesh is found from the file's folder, not the working one
    with pytest.warns(UserWarning, match="keeping parent value"):
        world = build_world(path, n_opponents=1)
    # mesh vertices are single precision
    assert world.robot.body_radius == pytest.approx(0.1 * math.sqrt(2), abs=1e-7)
    assert world.model.opt.timestep == pytest.approx(0.002)  # the field's options win
    assert world.model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_robot_inside_a_frame_beside_other_free_bodies(tmp_path, capsys):
    xml = """<mujoco><worldbody>
      <frame pos="1 0 0"><geom name="ground" type="plane" size="2 2 .1"/><light pos="0 0 2"/>
        <body name="ball" pos="0 1 0.2"><freejoint/><geom size="0.05"/></body></frame>
      <frame pos="0 0 0.03">
        <body name="b"><freejoint/>
          <geom type="cylinder" size="0.1 0.02" pos="0 0 0.04"/>
          <geom type="sphere" size="0.01" pos="0.08 0 -0.02" condim="1" priority="1"/>
          <body name="wl" pos="0 0.07 0"><joint name="l" type="hinge" axis="0 1 0"/>
            <geom type="sphere" size="0.03"/></body>
          <body name="wr" pos="0 -0.07 0"><joint name="r" type="hinge" axis="0 1 0"/>
            <geom type="sphere" size="0.03"/></body>
        </body>
      </frame></worldbody></mujoco>"""
    path = tmp_path / "framed.xml"
    path.write_text(xml)
    # the ball comes first: it has no wheels, and the message points at --body
    _fails(["check-robot", str(path)], capsys, "in body 'ball'", "found 0: none", "'b'; pick with --body")
    spec, info = load_robot(path, body="b")
    model = spec.compile()
    assert (model.nbody, model.ngeom, model.nlight) == (4, 4, 0)  # world, b, two wheels; no floor
    assert model.qpos0[2] == pytest.approx(0.03)  # the frame's offset is kept
    assert info.track_width == pytest.approx(0.14)


def test_contact_rules_and_equalities_inside_the_robot_are_kept(tmp_path):
    rules = """<contact>
    <exclude body1="bot" body2="left hub"/>
    <exclude body1="left hub" body2="table"/>
    <pair geom1="shell" geom2="skid"/>
    <pair geom1="shell" geom2="ground"/>
  </contact>
  <equality>
    <joint joint1="l_drive" joint2="r_drive"/>
    <weld body1="table"/>
    <weld body1="bot"/>
  </equality>"""
    table = '<body name="table" pos="1 1 0.2"><geom type="box" size="0.2 0.2 0.2"/></body>'
    spec, _ = load_robot(robot_xml(tmp_path, before=table, actuators=rules))
    model = spec.compile()
    assert model.nexclude == 1 and model.npair == 1
    assert model.neq == 1 and model.eq_type[0] == mujoco.mjtEq.mjEQ_JOINT


@pytest.mark.parametrize("geom, radius", [
    ('<geom type="sphere" size="0.035" mass="0.08"/>', 0.035),
    ('<geom type="ellipsoid" size="0.04 0.01 0.04" mass="0.08"/>', 0.04),
    ('<geom type="capsule" size="0.03 0.005" euler="90 0 0" mass="0.08"/>', 0.03),
    ('<geom type="box" size="0.03 0.01 0.03" mass="0.08"/>', math.hypot(0.03, 0.03)),
], ids=["sphere", "ellipsoid", "capsule", "box"])
def test_wheel_radius_of_each_geom_type(tmp_path, geom, radius):
    # the largest distance of the left wheel's geom from its axis; the right wheel is a 0.04 cylinder
    _, info = load_robot(robot_xml(tmp_path, left_geom=geom))
    assert info.wheel_radius == pytest.approx((radius + 0.04) / 2, abs=1e-9)


def test_track_width_ignores_where_a_wheel_joint_sits_on_its_axis(tmp_path):
    # A hinge is the same joint wherever its anchor sits on its axis line: moving the anchors 2 cm
    # along the axles changes nothing in the physics, so it must not change the track width or the
    # gains. The oracle is the lateral distance between the compiled tyre geoms' centres.
    text = DEFAULT_ROBOT.read_text()
    for side, dy in (("left", 0.02), ("right", -0.01)):
        old = f'<joint name="{side}_wheel" class="wheel"/>'
        assert old in text
        text = text.replace(old, f'<joint name="{side}_wheel" class="wheel" pos="0 {dy} 0"/>')
    path = tmp_path / "robot_shifted_joints.xml"
    path.write_text(text)
    _, moved = load_robot(path)
    _, default = load_robot()
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    tyres = data.geom("left_tyre").xpos - data.geom("right_tyre").xpos
    anchors = data.joint("left_wheel").xanchor - data.joint("right_wheel").xanchor
    assert np.linalg.norm(anchors) == pytest.approx(0.18)  # the anchors did move apart
    assert moved.track_width == pytest.approx(abs(tyres[1]), abs=1e-12)
    assert moved.track_width == pytest.approx(default.track_width, abs=1e-12)
