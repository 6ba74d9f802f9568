"""The assembled world: open-loop driving, opponent servos, contact sensors, and the same getters on
one MjData and on a mujoco.batch.Batch."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from mujoco import batch as mjbatch

from ovruf.scenes.draw import protocol_scenario
from ovruf.sim.world import HOMES, build_world

DT_CONTROL = 0.01  # s, 5 physics steps
SUBSTEPS = 5


@pytest.fixture(scope="module")
def world3():
    return build_world(n_opponents=3)


def _start(world, data, start=(-1.5, 0.0), yaw=0.0, opp=None):
    view = world.view(data)
    k = world.n_opponents
    opp = np.asarray(HOMES[:k] if opp is None else opp, dtype=float).reshape(1, k, 2)
    view.set_initial_state(None, np.array([start]), np.array([yaw]), opp)
    return view


def _wheel_speeds(world, data) -> np.ndarray:
    """[left, right] wheel speeds, rad/s, positive driving forward: read through the named joints."""
    robot = world.robot
    return np.array([data.joint(f"robot/{name}").qvel[0] for name in (robot.left_wheel, robot.right_wheel)]
                    ) * robot.wheel_signs


def _drive(world, data, view, left, right, seconds):
    out = []
    for _ in range(int(round(seconds / DT_CONTROL))):
        view.set_wheel_torques(left, right)
        mujoco.mj_step(world.model, data, SUBSTEPS)
        out.append((view.robot_position()[0].copy(), view.robot_yaw()[0], view.robot_forward_speed()[0],
                    view.robot_yaw_rate()[0]))
    return out


# ------------------------------------------------------------------------------------------------
# Names and initial state


def test_names_are_prefixed(world3):
    m = world3.model
    for name in ("robot/left", "robot/right", "opp0/x_pos", "opp2/y_vel"):
        assert m.actuator(name).name == name
    for name in ("robot/root", "robot/left_wheel", "opp1/x", "opp1/y", "opp1/yaw"):
        assert m.joint(name).name == name
    for name in ("robot/contact_opp0", "robot/contact_opp2", "robot/contact_walls", "robot/gyro"):
        assert m.sensor(name).name == name


def test_state_columns_are_the_named_joints_columns(world3):
    # MuJoCo's named access is the oracle: each column pair reads the joint it says, on an MjData and
    # on a Batch alike
    model = world3.model
    data = mujoco.MjData(model)
    batch = mjbatch.Batch(model, nsim=2, nthread=1)
    for target in (data, batch):
        view = _start(world3, data, start=(-1.2, 0.4), yaw=0.7) if target is data else world3.view(batch)
        if target is batch:
            view.set_initial_state(None, np.array([[-1.2, 0.4], [0.5, -1.0]]), np.array([0.7, -2.0]),
                                   np.array([HOMES[:3]] * 2, dtype=float))
        # moving, so that the velocity columns are read too
        view.set_wheel_torques(0.5 * world3.robot.torque_limit, 0.8 * world3.robot.torque_limit)
        view.set_opponent_targets(np.array([HOMES[:3]] * view.n, dtype=float), np.full((view.n, 3, 2), 0.3))
        batch.step(nstep=50) if target is batch else mujoco.mj_step(model, data, 50)
        qpos, qvel, fq, fv, oq, ov = view.state_columns()
        assert qpos.shape == (view.n, model.nq) and qvel.shape == (view.n, model.nv)
        assert {a.dtype for a in (fq, fv, oq, ov)} == {np.dtype(np.int64)}
        assert oq.shape == ov.shape == (3, 2)
        for s in range(view.n):
            d = data if target is data else batch.get_data(s)
            np.testing.assert_array_equal(qpos[s, fq], d.joint("robot/root").qpos)
            np.testing.assert_array_equal(qvel[s, fv], d.joint("robot/root").qvel)
            for i in range(3):
                for axis, col in (("x", 0), ("y", 1)):
                    assert qpos[s, oq[i, col]] == d.joint(f"opp{i}/{axis}").qpos[0]
                    assert qvel[s, ov[i, col]] == d.joint(f"opp{i}/{axis}").qvel[0]
        # away from the origin and moving: not vacuous
        assert not np.allclose(qpos[:, fq[:2]], 0.0) and (qvel[:, fv[0]] != 0).all()
        assert (qvel[:, ov] != 0).all()


def test_initial_state_sets_pose_at_rest_and_holds_opponents(world3):
    data = mujoco.MjData(world3.model)
    opp = [(0.5, 1.0), (-0.3, -1.2), (1.4, 0.2)]
    view = _start(world3, data, start=(-2.0, 0.7), yaw=2.5, opp=opp)
    assert view.robot_position() == pytest.approx(np.array([[-2.0, 0.7]]))
    assert view.robot_yaw() == pytest.approx([2.5])
    assert view.opponent_positions()[0] == pytest.approx(np.array(opp))
    assert not data.qvel.any() and data.time == 0
    # with zero target velocity the opponents hold their place
    for _ in range(50):
        mujoco.mj_step(world3.model, data, SUBSTEPS)
    assert view.opponent_positions()[0] == pytest.approx(np.array(opp), abs=1e-6)
    assert view.robot_position()[0] == pytest.approx([-2.0, 0.7], abs=1e-3)


def test_initial_state_turns_a_robot_built_facing_elsewhere(tmp_path):
    xml = (tmp_path / "turned.xml")
    xml.write_text("""<mujoco><worldbody>
      <body name="b" pos="0.4 0.4 0.03" euler="0 0 1.2"><freejoint/>
        <geom type="cylinder" size="0.1 0.02" pos="0 0 0.04" mass="1.5"/>
        <geom type="sphere" size="0.01" pos="0.08 0 -0.02" condim="1" priority="1"/>
        <geom type="sphere" size="0.01" pos="-0.08 0 -0.02" condim="1" priority="1"/>
        <body name="wl" pos="0 0.07 0"><joint name="l" type="hinge" axis="0 1 0"/>
          <geom type="sphere" size="0.03"/></body>
        <body name="wr" pos="0 -0.07 0"><joint name="r" type="hinge" axis="0 1 0"/>
          <geom type="sphere" size="0.03"/></body>
      </body></worldbody></mujoco>""")
    world = build_world(xml, n_opponents=0)
    data = mujoco.MjData(world.model)
    view = _start(world, data, yaw=-0.4)
    assert view.robot_yaw() == pytest.approx([-0.4])
    heading = data.body("robot/b").xmat.reshape(3, 3)[:, 0]
    assert math.atan2(heading[1], heading[0]) == pytest.approx(-0.4)


def test_bad_opponent_count():
    with pytest.raises(ValueError, match="n_opponents"):
        build_world(n_opponents=-1)
    with pytest.raises(ValueError, match="n_opponents"):
        build_world(n_opponents=len(HOMES) + 1)


# ------------------------------------------------------------------------------------------------
# Open loop


def test_equal_torques_drive_straight():
    world = build_world(n_opponents=0)
    data = mujoco.MjData(world.model)
    view = _start(world, data, start=(-2.0, 0.3), yaw=0.0)
    tau = 0.3 * world.robot.torque_limit
    trace = _drive(world, data, view, tau, tau, 1.5)
    (x, y), yaw, v, _ = trace[-1]
    assert x > -1.5  # over half a metre forward
    assert abs(y - 0.3) < 0.005 and abs(yaw) < 0.005
    # heading for its top speed at this torque, where it meets the wheels' damping: tau rho / c_w
    v_top = tau * world.robot.wheel_radius / world.robot.wheel_damping
    assert 0.8 * v_top < v < v_top


def test_opposite_torques_turn_in_place():
    world = build_world(n_opponents=0)
    data = mujoco.MjData(world.model)
    view = _start(world, data, start=(0.0, 0.0), yaw=0.0)
    tau = 0.2 * world.robot.torque_limit
    trace = _drive(world, data, view, -tau, tau, 1.0)
    positions = np.array([p for p, *_ in trace])
    assert np.abs(positions).max() < 0.005  # the centre stays put
    rates = np.array([r for *_, r in trace])
    assert rates[-1] > 1.0  # right wheel forward, left back: counter-clockwise, positive yaw rate
    assert np.abs([v for _, _, v, _ in trace]).max() < 0.01
    wheels = _wheel_speeds(world, data)
    assert wheels[0] < 0 < wheels[1]


def test_default_robot_top_speed_and_acceleration():
    world = build_world(n_opponents=0)
    data = mujoco.MjData(world.model)
    view = _start(world, data, start=(-2.3, 0.0), yaw=0.0)
    tau = world.robot.torque_limit
    trace = _drive(world, data, view, tau, tau, 0.5)
    speeds = np.array([v for _, _, v, _ in trace])
    assert speeds.max() >= 0.7
    assert speeds[9] / 0.1 >= 2.0  # m/s^2 over the first 0.1 s
    # the wheel speeds agree with rolling: v = rho * omega
    rho = world.robot.wheel_radius
    assert _wheel_speeds(world, data).mean() * rho == pytest.approx(speeds[-1], rel=0.05)


def test_car_drives_straight_and_turns(car_xml):
    world = build_world(car_xml, n_opponents=0)
    data = mujoco.MjData(world.model)
    view = _start(world, data, start=(-1.5, 0.0), yaw=0.0)
    trace = _drive(world, data, view, 0.2, 0.2, 1.0)
    (x, y), yaw, v, _ = trace[-1]
    assert x > -1.4 and abs(y) < 0.005 and abs(yaw) < 0.01
    assert 0.15 < v < 0.2  # the car's damping c_w = 0.03 caps it at 0.2 * 0.03 / 0.03 = 0.2 m/s
    view = _start(world, data, start=(0.0, 0.0), yaw=0.0)
    trace = _drive(world, data, view, -0.1, 0.1, 0.5)
    assert trace[-1][3] > 1.0


# ------------------------------------------------------------------------------------------------
# Opponents


def _track(world, batch, truth):
    """Drive opponents along paths given at every physics step, (n, 5 N + 1, K, 2), commanding them
    at the control rate; return the error of every physics step against the path, (n, 5 N, K)."""
    view = world.view(batch)
    n = truth.shape[0]
    pos = truth[:, ::SUBSTEPS]
    # the mean velocity over each hold: the setpoint is then on the path at every control step
    vel = np.diff(pos, axis=1) / DT_CONTROL
    view.set_initial_state(None, np.tile([-2.3, 1.85], (n, 1)), np.zeros(n), pos[:, 0])
    errors = []
    for k in range(vel.shape[1]):
        view.set_opponent_targets(pos[:, k], vel[:, k])
        for s in range(1, SUBSTEPS + 1):
            batch.step(nstep=1)
            errors.append(np.linalg.norm(view.opponent_positions() - truth[:, k * SUBSTEPS + s], axis=-1))
    return np.stack(errors, axis=1)


def test_opponents_track_protocol_paths_within_a_centimetre(world3):
    seeds = range(6)
    t = np.arange(0, 20.0 * SUBSTEPS / DT_CONTROL + 1) * (DT_CONTROL / SUBSTEPS)
    truth = np.stack([protocol_scenario(s).opponent_states(t)[0] for s in seeds])
    batch = mjbatch.Batch(world3.model, nsim=len(truth), nthread=2)
    err = _track(world3, batch, truth)
    assert err.max() < 0.01
    assert not batch.warning[..., 1].any()


def test_opponent_tracks_a_sharp_path_within_a_centimetre():
    world = build_world(n_opponents=1)
    # 0.5 m/s east, an about-turn to 0.5 m/s west, a right angle north at 0.4 m/s, then a stop
    segments = [((0.5, 0.0), 1.003), ((-0.5, 0.0), 0.997), ((0.0, 0.4), 1.5), ((0.0, 0.0), 0.5)]
    t = np.arange(0, 4.0 * SUBSTEPS / DT_CONTROL + 1) * (DT_CONTROL / SUBSTEPS)
    p, clock = np.zeros((len(t), 2)), 0.0
    p[:] = (0.0, -0.5)
    for v, duration in segments:
        # exact integration of piecewise-constant velocity
        p += np.clip(t - clock, 0, duration)[:, None] * np.array(v)
        clock += duration
    batch = mjbatch.Batch(world.model, nsim=1, nthread=1)
    err = _track(world, batch, p[None, :, None, :])
    assert err.max() < 0.01
    assert err[0, -20:].max() < 1e-4  # settled at the end of the stop


def test_opponent_pushes_back_but_can_be_pushed():
    world = build_world(n_opponents=1)
    data = mujoco.MjData(world.model)
    view = _start(world, data, start=(-2.0, -1.5), opp=[(0.0, 0.0)])
    body = data.body("opp0/opponent")
    body.xfrc_applied[0] = 50.0  # N, half the servo's cap: held, springing back kp-stiff
    mujoco.mj_step(world.model, data, 500)
    kp = world.model.actuator("opp0/x_pos").gainprm[0]
    assert view.opponent_positions()[0, 0, 0] == pytest.approx(50.0 / kp, rel=0.02)
    body.xfrc_applied[0] = 0.0
    mujoco.mj_step(world.model, data, 500)
    assert abs(view.opponent_positions()[0, 0, 0]) < 1e-4
    body.xfrc_applied[0] = 150.0  # N, above the 100 N cap: it gives way
    mujoco.mj_step(world.model, data, 250)
    assert view.opponent_positions()[0, 0, 0] > 0.1


# ------------------------------------------------------------------------------------------------
# Contacts


def _robot_file(robot, request):
    """build_world's robot for a test parameter: a bundled name, or MuJoCo's car where it is present."""
    if robot == "car":
        return request.getfixturevalue("car_xml")
    return None if robot == "default" else robot


# Where each robot's farthest collision point lies, seen from its centre (rad): anywhere on the default
# robot's rim, the VSS lid's corner, the Burger body's rear corner, the car's rear wheel rim.
FARTHEST = {"default": math.pi / 2, "vss": math.pi / 4, "burger": math.atan2(0.07, -0.102),
            "car": math.atan2(0.07, -0.1)}


@pytest.mark.parametrize("robot", ["default", "vss", "burger", "car"])
def test_contact_sensors_tell_opponent_wall_and_nothing_apart(robot, request):
    world = build_world(_robot_file(robot, request), n_opponents=3)
    data = mujoco.MjData(world.model)
    reach = world.robot.body_radius + 0.1 - 0.005  # 5 mm overlap with an opponent
    corner = FARTHEST[robot]

    def at(start, yaw, opp):
        view = _start(world, data, start=start, yaw=yaw, opp=opp)
        return (view.robot_opponent_contact()[0], view.robot_wall_contact()[0],
                view.robot_opponent_contacts()[0].tolist())

    far = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.2)]
    # on its wheels in the open: touching only the floor
    assert at((0.0, 0.0), 0.0, far) == (False, False, [False, False, False])
    # an opponent 5 mm into the robot's farthest point
    near = (reach * math.cos(corner), reach * math.sin(corner))
    assert at((0.0, 0.0), 0.0, [far[0], near, far[2]]) == (True, False, [False, True, False])
    # 5 mm further off, no contact
    near = ((reach + 0.01) * math.cos(corner), (reach + 0.01) * math.sin(corner))
    assert at((0.0, 0.0), 0.0, [far[0], near, far[2]]) == (False, False, [False] * 3)
    # against the east wall, its farthest point 5 mm into it, then 5 mm short of it
    yaw = -corner
    assert at((2.5 - world.robot.body_radius - 0.005, 0.0), yaw, far) == (False, False, [False] * 3)
    assert at((2.5 - world.robot.body_radius + 0.005, 0.0), yaw, far) == (False, True, [False] * 3)
    # opponents overlapping each other and touching a wall involve no robot contact
    assert at((0.0, 0.0), 0.0, [(1.0, 1.0), (1.1, 1.0), (2.45, -1.0)]) == (False, False, [False] * 3)


def test_opponents_pass_through_each_other():
    world = build_world(n_opponents=2)
    data = mujoco.MjData(world.model)
    _start(world, data, start=(-2.0, -1.5), opp=[(0.0, 0.0), (0.05, 0.0)])
    mujoco.mj_step(world.model, data, 10)
    pair = {(world.model.geom(c.geom1).name, world.model.geom(c.geom2).name) for c in data.contact}
    assert ("opp0/body", "opp1/body") not in pair and ("opp1/body", "opp0/body") not in pair


# ------------------------------------------------------------------------------------------------
# The same getters on MjData and on Batch


GETTERS = ("robot_position", "robot_yaw", "robot_yaw_rate", "robot_forward_speed", "robot_velocity",
           "wheel_angles", "opponent_positions", "opponent_velocities", "robot_opponent_contact",
           "robot_opponent_contacts", "robot_wall_contact")


def test_getters_agree_on_mjdata_and_batch(world3):
    model = world3.model
    n = 3
    rng = np.random.default_rng(5)
    starts = np.array([[-2.0, 0.0], [0.0, 0.0], [2.3, 1.0]])
    yaws = np.array([0.3, 0.0, 0.0])
    # sim 1 starts 1 cm from opponent 0 and drives into it; sim 2 drives into the east wall
    opps = np.array([[(0.2 + world3.robot.body_radius, 0.0), (1, 1), (-1, -1)]] * n, dtype=float)
    opps[0, 0] = (1.0, 1.5)
    opps[2, 0] = (1.0, -1.5)
    batch = mjbatch.Batch(model, nsim=n, nthread=2)
    bview = world3.view(batch)
    bview.set_initial_state(None, starts, yaws, opps)
    datas = [mujoco.MjData(model) for _ in range(n)]
    views = [world3.view(d) for d in datas]
    for i, v in enumerate(views):
        v.set_initial_state([0], starts[i:i + 1], yaws[i:i + 1], opps[i:i + 1])
    seen = {g: [] for g in GETTERS}
    tau = world3.robot.torque_limit
    pos = opps.copy()
    for _ in range(60):
        left = rng.uniform(0.2, 1.0, n) * tau
        right = rng.uniform(0.2, 1.0, n) * tau
        vel = rng.uniform(-0.3, 0.3, (n, 3, 2))
        bview.set_wheel_torques(left, right)
        bview.set_opponent_targets(pos, vel)
        batch.step(nstep=SUBSTEPS)
        for i, (d, v) in enumerate(zip(datas, views, strict=True)):
            v.set_wheel_torques(left[i:i + 1], right[i:i + 1])
            v.set_opponent_targets(pos[i:i + 1], vel[i:i + 1])
            mujoco.mj_step(model, d, SUBSTEPS)
        pos = pos + vel * DT_CONTROL
        for g in GETTERS:
            b = getattr(bview, g)()
            one = np.concatenate([getattr(v, g)() for v in views])
            assert b.shape == one.shape and b.shape[0] == n, g
            np.testing.assert_array_equal(b, one, err_msg=g)
            seen[g].append(b.copy())
    # the comparison covered both kinds of contact, and free running
    contact = np.array(seen["robot_opponent_contact"])
    wall = np.array(seen["robot_wall_contact"])
    assert contact[:, 1].any() and wall[:, 2].any() and not (contact[:, 0].any() or wall[:, 0].any())


def test_step_watching_contacts_sees_every_substep(world3):
    # The oracle: the same simulations stepped one substep a call, the contact sensors read after
    # each (they describe the state that substep started from), or-ed over the control step. The
    # physics must be the same to the bit as Batch.step, and a touch that ends within a control
    # step, which Batch.step's last-substep sensors miss, must be seen.
    model = world3.model
    n = 4
    rng = np.random.default_rng(11)
    starts = np.array([[0.0, 0.0], [0.0, 0.0], [2.3, 1.0], [-2.0, 0.0]])
    opps = np.array([[(0.2 + world3.robot.body_radius, 0.0), (1, 1), (-1, -1)]] * n, dtype=float)
    opps[1, 0] = (0.0, 0.02 + 0.1 + world3.robot.body_radius)  # sweeps across the robot's side
    opps[2:, 0] = (1.0, -1.5)
    watched, stepped, single = (mjbatch.Batch(model, nsim=n, nthread=2) for _ in range(3))
    views = [world3.view(b) for b in (watched, stepped, single)]
    for v in views:
        v.set_initial_state(None, starts, np.zeros(n), opps)
    tau = world3.robot.torque_limit
    pos = opps.copy()
    saw_more = 0
    seen = np.zeros((2, n), dtype=bool)
    for _ in range(80):
        left, right = rng.uniform(-0.3, 1.0, (2, n)) * tau
        vel = rng.uniform(-0.5, 0.5, (n, 3, 2))
        vel[1, 0] = (0.0, -2.0) if pos[1, 0, 1] > -0.3 else (0.0, 2.0)
        for v in views:
            v.set_wheel_torques(left, right)
            v.set_opponent_targets(pos, vel)
        opponent, wall, failed = views[0].step_watching_contacts(SUBSTEPS)
        stepped.step(nstep=SUBSTEPS)
        oracle = np.zeros((2, n), dtype=bool)
        for _ in range(SUBSTEPS):
            single.step(nstep=1)
            oracle |= [views[2].robot_opponent_contact(), views[2].robot_wall_contact()]
        assert failed == {}
        np.testing.assert_array_equal(opponent, oracle[0])
        np.testing.assert_array_equal(wall, oracle[1])
        for a in (stepped, single):
            np.testing.assert_array_equal(watched.bind("qpos"), a.bind("qpos"))
            np.testing.assert_array_equal(watched.bind("qvel"), a.bind("qvel"))
        last = np.array([views[1].robot_opponent_contact(), views[1].robot_wall_contact()])
        saw_more += int((oracle & ~last).sum())
        seen |= oracle
        pos = pos + vel * DT_CONTROL
    assert seen[0, :2].all() and seen[1, 2] and not seen[:, 3].any()  # both kinds, and free running
    assert saw_more > 0  # touches that Batch.step's sensors alone would have missed
    # a subset by ids: the flags come in the order of ids
    opponent, wall, _ = views[0].step_watching_contacts(SUBSTEPS, ids=np.array([2, 3]))
    assert opponent.shape == wall.shape == (2,)


@pytest.mark.parametrize("robot", ["default", "vss", "burger", "car"])
def test_wheel_work_over_a_hold_is_torque_times_angle(robot, request):
    # The engine's energy: a torque held for a control step does |tau| |d angle| of work on each
    # wheel. The oracle integrates |tau omega| over the substeps from the wheel speeds MuJoCo
    # records after each (implicitfast advances a hinge by h times its new speed).
    world = build_world(_robot_file(robot, request), n_opponents=3)
    n = 3
    b = mjbatch.Batch(world.model, nsim=n, nthread=1)
    view = world.view(b)
    opps = np.array([HOMES[:3]] * n, dtype=float)
    view.set_initial_state(None, np.array([[-2.0, 0.0], [0.0, -1.0], [1.0, 1.0]]), np.zeros(n), opps)
    tau = world.robot.torque_limit
    h = world.model.opt.timestep
    wheels = (world.robot.left_wheel, world.robot.right_wheel)
    dof = [world.model.joint(f"robot/{w}").dofadr[0] for w in wheels]
    kinds = set()
    for left, right in ((0.5, 0.5), (0.8, -0.3), (-0.4, 0.6), (0.1, 0.1)):
        torques = np.array([[left, right]] * n) * tau * np.array([[1.0], [0.7], [0.4]])
        view.set_wheel_torques(torques[:, 0], torques[:, 1])
        before = view.wheel_angles().copy()
        qvel = b.rollout(SUBSTEPS, record=("qvel",))["qvel"][:, :, dof] * np.array(world.robot.wheel_signs)
        turned = np.abs(view.wheel_angles() - before)
        oracle = (np.abs(torques[:, None, :] * qvel) * h).sum(axis=1)  # (n, 2) per wheel
        work = np.abs(torques) * turned
        steady = (np.sign(qvel) == np.sign(qvel[:, -1:, :])).all(axis=1)  # no reversal in the hold
        np.testing.assert_allclose(work[steady], oracle[steady], rtol=1e-9)
        # a wheel that reverses within the hold: the angle nets out, the work is a lower bound
        assert (work[~steady] <= oracle[~steady] * (1 + 1e-12)).all()
        kinds.update(steady.reshape(-1).tolist())
        assert (oracle > 0).all()
    assert True in kinds


def test_initial_state_of_some_simulations_leaves_the_others(world3):
    batch = mjbatch.Batch(world3.model, nsim=3, nthread=1)
    view = world3.view(batch)
    opps = np.array([HOMES[:3]] * 3, dtype=float)
    view.set_initial_state(None, np.tile([-2.0, 0.0], (3, 1)), np.zeros(3), opps)
    view.set_wheel_torques(np.full(3, 0.1), np.full(3, 0.1))
    batch.step(nstep=50)
    moved = view.robot_position().copy()
    assert (moved[:, 0] > -2.0).all()
    # by a mask and by ids: only simulation 1 starts again, where it is told
    for ids in (np.array([False, True, False]), [1]):
        view.set_initial_state(ids, [[1.0, -1.0]], [np.pi / 2], opps[:1])
        pos = view.robot_position()
        assert pos[1] == pytest.approx([1.0, -1.0])
        assert view.robot_yaw()[1] == pytest.approx(np.pi / 2)
        np.testing.assert_array_equal(pos[[0, 2]], moved[[0, 2]])
        assert batch.time[1] == 0.0 and batch.time[0] > 0


@pytest.mark.parametrize("ids", [None, [0], np.array([True])])
def test_initial_state_of_one_mjdata_takes_none_its_id_or_a_mask(world3, ids):
    """The ids forms the docstring names work on one MjData too, and mean the same."""
    opp = np.array([HOMES[:3]], dtype=float)
    ref = mujoco.MjData(world3.model)
    world3.view(ref).set_initial_state(None, [[0.5, -0.5]], [1.0], opp)
    data = mujoco.MjData(world3.model)
    world3.view(data).set_initial_state(ids, [[0.5, -0.5]], [1.0], opp)
    np.testing.assert_array_equal(data.qpos, ref.qpos)
    np.testing.assert_array_equal(data.act, ref.act)
    with pytest.raises(ValueError, match="simulation 0 only"):
        world3.view(data).set_initial_state([1], [[0.5, -0.5]], [1.0], opp)


def test_set_pose_writes_the_pose_of_set_initial_state_and_nothing_else(world3):
    """qpos only: after running, the robot and opponents move to the pose given, exactly as
    set_initial_state would place them; velocities, servos, controls and time stay."""
    model = world3.model
    batch = mjbatch.Batch(model, nsim=3, nthread=1)
    view = world3.view(batch)
    opps = np.array([HOMES[:3]] * 3, dtype=float)
    view.set_initial_state(None, np.tile([-2.0, 0.0], (3, 1)), np.zeros(3), opps)
    view.set_wheel_torques(np.full(3, 0.1), np.full(3, 0.1))
    view.set_opponent_targets(opps, np.full((3, 3, 2), 0.2))
    batch.step(nstep=50)
    before = {k: batch.bind(k).copy() for k in ("qpos", "qvel", "act", "ctrl")}
    time = batch.time.copy()
    start, yaw, opp = [[1.0, -1.0]], [2.0], [[(0.3, 0.4), (-0.5, 1.0), (1.2, -0.7)]]
    view.set_pose([1], start, yaw, opp)
    after = {k: batch.bind(k) for k in ("qpos", "qvel", "act", "ctrl")}
    for k in ("qvel", "act", "ctrl"):
        np.testing.assert_array_equal(after[k], before[k], err_msg=k)
    np.testing.assert_array_equal(batch.time, time)
    np.testing.assert_array_equal(after["qpos"][[0, 2]], before["qpos"][[0, 2]])
    fresh = mujoco.MjData(model)
    world3.view(fresh).set_initial_state(None, start, yaw, opp)
    c = world3._names
    placed = np.concatenate([c.free_qpos, c.opp_qpos.reshape(-1)])
    np.testing.assert_array_equal(after["qpos"][1, placed], fresh.qpos[placed])
    # on one MjData, with the getters reading it back
    data = mujoco.MjData(model)
    one = world3.view(data)
    one.set_pose(None, start, yaw, opp)
    assert data.time == 0 and not data.act.any()
    mujoco.mj_forward(model, data)
    np.testing.assert_array_equal(one.robot_position(), [[1.0, -1.0]])
    assert one.robot_yaw() == pytest.approx([2.0], abs=1e-12)
    np.testing.assert_array_equal(one.opponent_positions()[0], opp[0])


def test_a_contact_sensor_of_the_field_file_keeps_its_own_settings(tmp_path, monkeypatch):
    """build_world configures the contact sensors it adds, and only those."""
    import ovruf.sim.world

    text = ovruf.sim.world.FIELD_XML.read_text().replace(
        "</mujoco>", '<sensor><contact name="mine" body1="walls" data="force" reduce="maxforce" num="2"/>'
        "</sensor></mujoco>")
    xml = tmp_path / "field_with_contact.xml"
    xml.write_text(text)
    own = mujoco.MjModel.from_xml_path(str(xml))
    mine = own.sensor_intprm[own.sensor("mine").id]
    assert list(mine) != [1, 0, 1]
    monkeypatch.setattr(ovruf.sim.world, "FIELD_XML", xml)
    m = build_world(n_opponents=2).model
    np.testing.assert_array_equal(m.sensor_intprm[m.sensor("mine").id], mine)
    for name in ("robot/contact_opp0", "robot/contact_opp1", "robot/contact_walls"):
        assert list(m.sensor_intprm[m.sensor(name).id]) == [1, 0, 1], name
