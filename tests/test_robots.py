"""The bundled robots (models/robots/vss, models/robots/burger beside the default): their derived figures
against hand-worked numbers from their MJCF, their physics against closed-form bounds, protocol
trials within the top speed, and `--robot NAME` in every command that takes a robot."""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ovruf.cli import main
from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.errors import UserError
from ovruf.navigation import parse_method
from ovruf.sim.assets import MODELS, is_robot_name
from ovruf.sim.robot import load_robot, resolve_robot, robot_ref
from ovruf.sim.robots import ROBOTS
from ovruf.sim.world import build_world

BUNDLED = ("vss", "burger")  # the default robot has its own hand-worked test in tests/test_robot.py
V_CAP = 0.7 * 1.05  # m/s: the protocol's top speed plus 5 %


def _box_iz(m, a, b):
    """A uniform box's moment about its vertical axis, sides a and b (m)."""
    return m * (a * a + b * b) / 12


def _wheel_iz(m, r, width):
    """A uniform cylinder about a diameter (a wheel's axis is horizontal, the yaw axis vertical)."""
    return m * (3 * r * r + width * width) / 12


def _ball_iz(m, r):
    return 2 / 5 * m * r * r


def _vss():
    """models/robots/vss/vss.xml by hand: masses, the parallel-axis yaw inertia about the axle's midpoint."""
    chassis, lid, wheel, skid = 0.15, 0.012, 0.018, 0.001
    iz = (_box_iz(chassis, 0.075, 0.048) + _box_iz(lid, 0.075, 0.075)
          + 2 * (_wheel_iz(wheel, 0.025, 0.008) + wheel * 0.0325**2)
          + 2 * (_ball_iz(skid, 0.004) + skid * 0.033**2))
    return {"wheel_radius": 0.025, "track_width": 0.065, "mass": chassis + lid + 2 * wheel + 2 * skid,
            "yaw_inertia": iz,
            "body_radius": math.hypot(0.0375, 0.0375),  # the lid's corner
            "wheel_damping": 0.0001, "torque_limit": 0.005}


def _burger():
    """models/robots/burger/burger.xml by hand: the ROBOTIS URDF's masses, the parallel-axis yaw inertia."""
    body, scanner, wheel, caster = 0.82573504, 0.114, 0.02849894, 0.005
    iz = (_box_iz(body, 0.14, 0.14) + body * 0.032**2  # 0.032 m behind the axle
          + scanner * 0.055**2 / 2 + scanner * 0.017**2  # a cylinder about its own (vertical) axis
          + 2 * (_wheel_iz(wheel, 0.033, 0.018) + wheel * 0.08**2)
          + _ball_iz(caster, 0.006) + caster * 0.081**2)
    return {"wheel_radius": 0.033, "track_width": 0.16, "mass": body + scanner + 2 * wheel + caster,
            "yaw_inertia": iz,
            "body_radius": math.hypot(0.032 + 0.07, 0.07),  # the body's rear corners
            "wheel_damping": 0.0004, "torque_limit": 0.025}


BY_HAND = {"vss": _vss(), "burger": _burger()}


# ------------------------------------------------------------------------------------------------
# The registry and the name rule


def test_the_registry_names_bundled_files_with_one_line_summaries():
    assert list(ROBOTS)[0] == "default" and ROBOTS["default"].file == "robots/default/robot.xml"
    assert set(BUNDLED) <= set(ROBOTS)
    for name, robot in ROBOTS.items():
        assert robot.name == name and is_robot_name(name)
        assert robot.path.parent == MODELS / "robots" / name and robot.path.is_file()
        assert robot.summary and "\n" not in robot.summary and len(robot.summary) < 90


def test_a_bare_word_is_a_name_anything_else_a_file(tmp_path):
    assert resolve_robot("vss") == (ROBOTS["vss"].path, "vss")
    assert resolve_robot(None) == (ROBOTS["default"].path, "default")
    for path in ("vss.xml", "./vss", "bots/vss", str(tmp_path / "vss")):
        assert resolve_robot(path) == (Path(path), None)
    assert resolve_robot(Path("vss")) == (Path("vss"), None)  # a Path is a file, whatever its spelling
    assert robot_ref("burger") == "burger"
    assert robot_ref("a/b.xml") == str(Path("a/b.xml").resolve())
    with pytest.raises(UserError) as err:
        resolve_robot("vsss", "--robot")
    message = str(err.value)
    assert message.startswith("--robot 'vsss': no bundled robot") and "\n" not in message
    assert all(name in message for name in ROBOTS) and "./vsss" in message


# ------------------------------------------------------------------------------------------------
# Derived figures


@pytest.mark.parametrize("name", BUNDLED)
def test_check_robot_figures_are_the_hand_worked_ones(name, capsys):
    assert main(["check-robot", name, "--json", "--no-step-check"]) == 0
    out = json.loads(capsys.readouterr().out)
    want = BY_HAND[name]
    for key in ("wheel_radius", "track_width", "body_radius"):
        assert out[key] == pytest.approx(want[key], abs=1e-9), key
    for key in ("mass", "yaw_inertia", "wheel_damping", "torque_limit"):
        assert out[key] == pytest.approx(want[key], rel=1e-9), key
    assert (out["left_wheel"], out["right_wheel"]) == ("left_wheel", "right_wheel")
    # it drives: a target 1 m ahead and a 90-degree turn, within the protocol's top speed
    drive = out["drive_check"]
    assert drive["ok"] and drive["top_speed"] < V_CAP and 0.9 / drive["top_speed"] <= drive["time_to_reach"]


@pytest.mark.parametrize("name", BUNDLED)
def test_the_yaw_inertia_is_the_mass_matrix_one(name):
    """Oracle: 2 KE at a unit yaw rate about the body origin, wheels locked, from MuJoCo's M."""
    spec, info = load_robot(name)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    qvel = np.zeros(model.nv)
    qvel[model.joint(info.free_joint).dofadr[0] + 5] = 1.0
    Mq = np.zeros(model.nv)
    mujoco.mj_mulM(model, data, Mq, qvel)
    assert info.yaw_inertia == pytest.approx(float(qvel @ Mq), rel=1e-9)


@pytest.mark.parametrize("name", BUNDLED)
def test_the_files_drive_is_replaced_by_ours(name):
    spec, info = load_robot(name)
    model = spec.compile()
    assert [model.actuator(i).name for i in range(model.nu)] == ["left", "right"]
    for side in ("left", "right"):
        act = model.actuator(side)
        assert model.joint(act.trnid[0]).name == f"{side}_wheel"
        assert list(act.ctrlrange) == pytest.approx([-info.torque_limit, info.torque_limit])
    sensors = {model.sensor(i).name for i in range(model.nsensor)}
    assert sensors == {"position", "orientation", "velocity", "gyro", "left_speed", "right_speed"}
    assert info.path == name  # what records, logs and run.json will say


@pytest.mark.slow  # 20 protocol trials at 2 ms and at 1 ms per robot: 8 s of CPU each
@pytest.mark.parametrize("name", BUNDLED)
def test_the_bundled_robots_pass_the_step_check(name, capsys):
    assert main(["check-robot", name, "--json"]) == 0
    check = json.loads(capsys.readouterr().out)["step_check"]
    assert check["ok"] and check["diverged"] == 0 and check["seeds"] == 20


def test_check_robot_prints_the_name_and_the_file(capsys):
    # the first line comes before the step check, which is the test above's
    assert main(["check-robot", "burger", "--no-step-check"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith(f"burger ({ROBOTS['burger'].path}): body 'burger'")


# ------------------------------------------------------------------------------------------------
# Physics against closed forms


def _drive(world, torque, seconds, brake_at=None):
    """Equal wheel torques from rest; with brake_at, full reverse torque once that speed is reached.

    Returns (speed, yaw, y) at the end, the top speed and the largest pitch seen (rad).
    """
    model, data = world.model, mujoco.MjData(world.model)
    view = world.view(data)
    view.set_initial_state(None, [[-2.0, 0.3]], [0.0], np.zeros((1, 0, 2)))
    body = model.body("robot/" + world.robot.body).id
    top, pitch, braking = 0.0, 0.0, False
    for _ in range(round(seconds / 0.01)):
        v = view.robot_forward_speed()[0]
        braking = braking or (brake_at is not None and v >= brake_at)
        tau = torque if not braking else (-world.robot.torque_limit if v > 0.01 else 0.0)
        view.set_wheel_torques(tau, tau)
        mujoco.mj_step(model, data, 5)
        top = max(top, view.robot_forward_speed()[0])
        pitch = max(pitch, abs(math.asin(data.xmat[body].reshape(3, 3)[2, 0])))
    assert not data.warning.number.any()
    return view.robot_forward_speed()[0], view.robot_yaw()[0], view.robot_position()[0, 1], top, pitch


@pytest.mark.parametrize("name", BUNDLED)
def test_equal_torques_follow_the_first_order_rolling_law(name):
    # Rolling without slip: m_eff v' = 2 tau / rho - 2 c_w v / rho^2, m_eff the mass plus the wheels'
    # spin inertia and armature over rho^2: v(t) = v_top (1 - exp(-t / T)), T = m_eff rho^2 / (2 c_w).
    world = build_world(name, n_opponents=0)
    info, model = world.robot, world.model
    spin = sum(model.body(f"robot/{s}_wheel").inertia[2] + model.dof_armature[model.joint(f"robot/{s}_wheel")
               .dofadr[0]] for s in ("left", "right"))
    rho, c = info.wheel_radius, info.wheel_damping
    m_eff = info.mass + spin / rho**2
    tau = 0.3 * info.torque_limit
    v, yaw, y, _, _ = _drive(world, tau, 1.5)
    v_top, T = tau * rho / c, m_eff * rho**2 / (2 * c)
    assert v == pytest.approx(v_top * (1 - math.exp(-1.5 / T)), rel=0.03)
    assert abs(yaw) < 0.005 and abs(y - 0.3) < 0.005  # straight


@pytest.mark.parametrize("name", BUNDLED)
def test_full_torque_reaches_the_protocols_speed_and_a_full_brake_keeps_it_on_its_casters(name):
    world = build_world(name, n_opponents=0)
    tau = world.robot.torque_limit
    assert tau * world.robot.wheel_radius / world.robot.wheel_damping > 0.7  # the flat-out bound
    # flat out it reaches 0.7 m/s; braked from there at full torque it stops level, its skids or
    # caster still down (a tipping robot pitches by tens of degrees)
    v, _, _, top, pitch = _drive(world, tau, 2.0, brake_at=0.7)
    assert top >= 0.7 and abs(v) < 0.02 and pitch < math.radians(1.0)


# ------------------------------------------------------------------------------------------------
# Protocol trials


@pytest.mark.parametrize("name", BUNDLED)
def test_protocol_trials_do_not_diverge_or_pass_the_top_speed(name, tmp_path):
    # APF's hard turns and ORCA's ramped speed are where the speed loop overshoots most
    specs = [TrialSpec(parse_method(m), seed) for seed in range(4) for m in ("apf", "orca")]
    records = run_trials(specs, robot=name, log_dir=tmp_path)
    assert all(r["outcome"] != "diverged" for r in records), [r["warning"] for r in records]
    assert all(r["robot"] == name for r in records)
    for r in records:
        pose = np.load(r["log"])["robot_pose"]
        speed = np.linalg.norm(np.diff(pose[:, :2], axis=0), axis=1) / 0.01
        assert speed.max() < V_CAP, (r["method"], r["seed"], speed.max())
    assert sum(r["outcome"] == "success" for r in records) >= len(records) // 2


# ------------------------------------------------------------------------------------------------
# --robot NAME in the commands


def _error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    return err


def test_trials_take_a_name_and_resume_it(tmp_path, capsys):
    out = tmp_path / "t"
    argv = ["trials", "--methods", "ruf", "--trials", "1", "--robot", "vss", "--no-logs", "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    assert json.loads((out / "run.json").read_text())["robot"] == {"robot": "vss"}
    (record,) = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert record["robot"] == "vss"
    assert main([*argv[:4], "2", *argv[5:], "--resume"]) == 0, capsys.readouterr().err
    assert len((out / "trials.jsonl").read_text().splitlines()) == 2
    # another robot in the same directory is refused
    assert main([*argv[:6], "burger", *argv[7:], "--resume"]) == 2
    assert "--resume: the robot differs" in _error(capsys)


def test_a_config_files_robot_name_is_not_a_path(tmp_path, capsys):
    cfg = tmp_path / "exp.toml"
    cfg.write_text('trials = 1\nrobot = "burger"\n[methods]\nbase = "ruf"\n', encoding="utf-8")
    out = tmp_path / "c"
    code = main(["trials", "--config", str(cfg), "--no-logs", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    assert json.loads((out / "run.json").read_text())["robot"] == {"robot": "burger"}


def test_sweep_takes_a_name(tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text('method = "ovruf"\nseeds = {start = 2, count = 1}\n[grid]\nR = [0.8]\n', encoding="utf-8")
    out = tmp_path / "s"
    assert main(["sweep", "--config", str(cfg), "--out", str(out), "--robot", "vss"]) == 0, \
        capsys.readouterr().err
    assert json.loads((out / "run.json").read_text())["robot"] == "vss"
    (record,) = [json.loads(line) for line in (out / "sweep.jsonl").read_text().splitlines()]
    assert record["robot"] == "vss"


def test_render_takes_a_name_and_replays_it_from_the_logs(tmp_path, capsys):
    from ovruf.video.render import TrialLog, world_for_logs

    out = tmp_path / "v.mp4"
    argv = ["render", "--robot", "burger", "--methods", "ruf", "--panel", "64x64", "--fps", "5",
            "--duration", "0.4", "--out", str(out), "--no-progress"]
    assert main(argv) == 0, capsys.readouterr().err
    assert out.stat().st_size > 0
    # a stored trial names its robot; the replay finds it by that name
    (record,) = run_trials([TrialSpec(parse_method("ruf"), 0)], robot="burger", log_dir=tmp_path)
    world = world_for_logs([TrialLog.load(record["log"])])
    assert world.robot.path == "burger" and world.robot.mass == pytest.approx(BY_HAND["burger"]["mass"])


@pytest.mark.parametrize("command", ["trials", "render", "sweep", "check-robot"])
def test_an_unknown_name_is_one_line_and_exit_2(command, tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text('method = "ovruf"\nseeds = {count = 1}\n[grid]\nR = [0.8]\n', encoding="utf-8")
    out = tmp_path / "o"
    argv = {
        "trials": ["trials", "--methods", "ruf", "--trials", "1", "--robot", "vsss", "--out", str(out)],
        "render": ["render", "--methods", "ruf", "--robot", "vsss", "--out", f"{out}.mp4", "--no-progress"],
        "sweep": ["sweep", "--config", str(cfg), "--robot", "vsss", "--out", str(out)],
        "check-robot": ["check-robot", "vsss"],
    }[command]
    assert main(argv) == 2
    err = _error(capsys)
    assert "'vsss': no bundled robot" in err and "default, vss, burger" in err
    assert not out.exists() and not Path(f"{out}.mp4").exists()  # nothing written


# ------------------------------------------------------------------------------------------------
# ovruf robots


def test_robots_lists_every_bundled_robot(capsys):
    assert main(["robots"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(ROBOTS)
    vss = lines[list(ROBOTS).index("vss")]
    assert "0.2 kg" in vss and "wheels 0.025 m" in vss and "track 0.065 m" in vss
    assert ROBOTS["vss"].summary in vss


def test_robots_json_gives_the_check_robot_figures(capsys):
    assert main(["robots", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == list(ROBOTS)
    for row in rows:
        _, info = load_robot(row["name"])
        assert row["summary"] == ROBOTS[row["name"]].summary and Path(row["file"]) == ROBOTS[row["name"]].path
        assert {k: row[k] for k in info.summary()} == info.summary()
    by_name = {r["name"]: r for r in rows}
    for name in BUNDLED:
        assert by_name[name]["mass"] == pytest.approx(BY_HAND[name]["mass"])
