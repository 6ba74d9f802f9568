"""The custom-robot contract: any two-wheeled MJCF robot becomes the trial robot.

`load_robot(robot)` reads an MJCF file, or a bundled robot by name, and returns a child `MjSpec`
holding the robot alone, ready to be attached to the field (`ovruf.sim.world.build_world`), with the
values the controller needs derived from the compiled robot (`RobotInfo`).

What is kept and what is dropped:
- The robot is the first body under worldbody with a free joint, or the body named by `body`. Every
  other worldbody element (floors, lights, cameras, other bodies, sites, in frames or not) is dropped;
  what the robot body holds (its own lights and cameras too) is kept. Dropped as well: the file's
  actuators, sensors, keyframes, contact pairs and excludes, and equalities that reach outside the
  robot. Tendons the dropped actuators drove are dropped too, unless they act on
  their own (stiffness, damping, friction loss or limits).
- Two `motor` actuators, `left` and `right`, drive the wheel joints. Their gear is +1 or -1, so that
  a positive control drives the robot forward (+x of its body) whichever way a wheel axis points;
  their control range is the torque limit. Sensors on a site `imu` at the body origin report the
  pose, velocities and wheel speeds (names as in models/robots/default/robot.xml).

The robot's frame is its body frame at the file's configuration: +x forward, +z up; the left wheel
is the one at +y. Its centre, for position, yaw inertia and body radius, is the body origin.

Derived values (all from the robot compiled alone, at qpos0):
- wheel_radius: the largest distance of a wheel's collision geoms from its hinge axis (a cylinder
  or sphere on the axis gives its radius; a box its corners; a mesh its vertices; an ellipsoid a
  dense sample of its surface), averaged over the two wheels;
- track_width: the lateral distance (along the robot's y axis) between the two wheels' centres, each
  the mean of its collision geoms' centres projected onto its hinge axis (a hinge's anchor may sit
  anywhere on that axis without changing the physics, so the anchors alone do not fix it);
- mass: the robot body's subtree mass;
- yaw_inertia: about the robot's vertical axis through its centre, every body of the subtree
  included by the parallel-axis theorem, as one rigid body (wheels locked: their spin inertia and
  armature are not in it);
- body_radius: the largest horizontal distance from the centre's vertical axis of any collision geom
  (measured the same way as the wheel radius); it must be below MAX_BODY_RADIUS, the protocol's
  start's distance from the nearest wall, or the robot touches a wall before it moves;
- wheel_damping: the mean of the wheel joints' damping c_w;
- torque_limit: the smaller wheel `actuatorfrcrange` bound, or, where neither wheel sets one,
  m 3 rho / 2 + c_w 0.7 / rho (docs/protocol.md: 3 m/s^2 at top speed).

Names and files (`resolve_robot`): a robot argument that is a bare word (letters, digits, `_`, `-`:
no `/`, no `.`) names a bundled robot (`ovruf.sim.robots.ROBOTS`: default, vss, burger; `ovruf robots`
lists them); anything else is a file path, so `./vss` or `vss.xml` is a file even where a bundled
name is spelt the same. An unknown name is a UserError that lists the bundled names. A bundled
robot's RobotInfo.path is its name, so records, logs and run.json say "vss" and a replay or a Ray
worker resolves it from its own installed package; a file's is the path as given.

How the body and the wheels are found in a file, and the checks that refuse a robot with a message
naming the file and the element, are ovruf.sim.robot_checks; this module holds the contract and the
derivation.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ovruf.errors import UserError, quote
from ovruf.protocol import FIELD
from ovruf.scenes.draw import START_X, START_Y_RANGE
from ovruf.sim.assets import DEFAULT_ROBOT_NAME, is_robot_name
from ovruf.sim.control import default_torque_limit
from ovruf.sim.robot_checks import (
    check_finite,
    check_on_floor,
    collision_geoms,
    compile_spec,
    find_body,
    find_wheels,
    free_joint_name,
    has_free_joint,
    one_line,
    subtree_bodies,
    wheel_geoms,
)
from ovruf.sim.robots import ROBOTS

DEFAULT_ROBOT = ROBOTS[DEFAULT_ROBOT_NAME].path


SITE = "imu"

# The protocol's start is 0.5 m from the nearest wall (x = -2.0 beside -2.5, |y| <= 1.5 beside 2.0):
# a robot that reaches that far from its centre touches a wall at t = 0.
MAX_BODY_RADIUS = min(START_X - FIELD[0][0], FIELD[1][1] - START_Y_RANGE[1])  # m


@dataclass(frozen=True)
class RobotInfo:
    """What the controller and the reports need to know of a robot, derived from its compiled model.

    `path` is what load_robot resolves again: a bundled robot's name, or the file's path as given.
    Names are those of the robot file (without the "robot/" prefix the world adds). `free_joint` is
    the robot's free joint (named "root" here if the file leaves it unnamed). `wheel_signs` is +1 for
    a wheel whose axis points along +y, -1 along -y: the actuators' gear, so that positive torque
    and positive wheel speed mean forward.
    """

    path: str
    body: str
    left_wheel: str
    right_wheel: str
    wheel_radius: float  # m
    track_width: float  # m
    mass: float  # kg
    yaw_inertia: float  # kg m^2
    body_radius: float  # m
    wheel_damping: float  # N m s/rad
    torque_limit: float  # N m
    free_joint: str = "root"
    wheel_signs: tuple[float, float] = (1.0, 1.0)

    def summary(self) -> dict:
        """The values `ovruf check-robot --json` prints."""
        return {
            "wheel_radius": self.wheel_radius,
            "track_width": self.track_width,
            "mass": self.mass,
            "yaw_inertia": self.yaw_inertia,
            "body_radius": self.body_radius,
            "wheel_damping": self.wheel_damping,
            "torque_limit": self.torque_limit,
            "left_wheel": self.left_wheel,
            "right_wheel": self.right_wheel,
        }


def resolve_robot(robot: str | Path | None, where: str = "robot") -> tuple[Path, str | None]:
    """(the MJCF file, the bundled name or None) of a robot argument; None is the default robot.

    A str that is a bare word is a bundled name (see the module docstring); a Path is always a file.
    An unknown name raises UserError, `where` (the flag or file key it came from) first.
    """
    if robot is None:
        robot = DEFAULT_ROBOT_NAME
    if isinstance(robot, str) and is_robot_name(robot):
        if ROBOTS.find(robot) is None:  # an installed plugin's robot is found too
            raise UserError(f"{where} {quote(robot)}: no bundled robot of that name (bundled: "
                            f"{', '.join(ROBOTS)}; see `ovruf robots`); a robot file needs a path "
                            f"with '/' or a suffix, e.g. ./{robot} or {robot}.xml")
        return ROBOTS[robot].path, robot
    return Path(robot), None


def robot_ref(robot: str | Path, where: str = "--robot") -> str:
    """A robot argument as run.json and the workers keep it: a bundled name as is, a file as its
    absolute path (so that a resumed run or a Ray worker finds the same file from anywhere)."""
    _, name = resolve_robot(robot, where)
    return name if name is not None else str(Path(robot).resolve())


def load_robot(
    path: str | Path | None = None,
    left_wheel: str | None = None,
    right_wheel: str | None = None,
    body: str | None = None,
) -> tuple[mujoco.MjSpec, RobotInfo]:
    """Read a robot MJCF or a bundled robot by name (None: the default robot); return (a fresh
    child spec of the robot alone, its RobotInfo).

    Raises UserError, naming the file and the element, on every bad input.
    """
    file, name = resolve_robot(path)
    where = str(file)
    if not file.is_file():
        raise UserError(f"{where}: no such robot file")
    try:
        spec = mujoco.MjSpec.from_file(str(file))
    except ValueError as exc:
        raise UserError(f"{where}: {one_line(exc)}") from None

    robot = find_body(spec, body, where)
    others = [b.name for b in spec.worldbody.bodies if has_free_joint(b) and b.name != robot.name]
    # where the file holds other free bodies, a wheel error may just mean the wrong one was taken
    hint = f" (other free-jointed bodies: {', '.join(map(repr, others))}; pick with --body)" if others else ""
    free_joint = free_joint_name(spec, robot)
    _drop_all_but(spec, robot)
    _name_unnamed_hinges(spec, robot)
    model = compile_spec(spec, where)

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)  # frames and positions: all that the measures below read
    check_finite(model, data, where)
    bid = model.body(robot.name).id
    origin = data.xpos[bid].copy()
    frame = data.xmat[bid].reshape(3, 3).copy()  # robot frame -> world

    subtree = subtree_bodies(model, bid)
    hinges = [
        j for j in range(model.njnt)
        if model.jnt_bodyid[j] in subtree and model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
    ]
    try:
        left, right = find_wheels(model, data, frame, origin, hinges, left_wheel, right_wheel, where,
                                  robot.name)
    except UserError as exc:
        raise UserError(f"{exc}{hint}") from None
    check_on_floor(model, data, collision_geoms(model, subtree, where, "the robot has no collision geom"),
                    where)

    tyres = [wheel_geoms(model, j, where) for j in (left, right)]
    radii = [_wheel_radius(model, data, j, geoms) for j, geoms in zip((left, right), tyres, strict=True)]
    wheel_radius = float(np.mean(radii))
    centres = [_wheel_centre(model, data, j, geoms) for j, geoms in zip((left, right), tyres, strict=True)]
    track_width = float(abs((frame.T @ (centres[0] - centres[1]))[1]))
    mass = float(model.body_subtreemass[bid])
    yaw_inertia = _yaw_inertia(model, data, subtree, frame, origin)
    body_geoms = collision_geoms(model, subtree, where, "the robot has no collision geom")
    body_radius = _body_radius(model, data, body_geoms, frame, origin)
    if not body_radius < MAX_BODY_RADIUS:
        widest = max(body_geoms, key=lambda g: _body_radius(model, data, [g], frame, origin))
        name = model.geom(widest).name or f"#{widest} of body {model.body(model.geom_bodyid[widest]).name!r}"
        raise UserError(f"{where}: geom {name!r} reaches {body_radius:.3g} m from the robot's centre "
                        f"(its body_radius): a robot must fit within {MAX_BODY_RADIUS:g} m, the protocol's "
                        "start's distance from the nearest wall")
    damping = float(np.mean([model.dof_damping[model.jnt_dofadr[j]] for j in (left, right)]))
    signs = tuple(float(np.sign(frame.T @ data.xaxis[j])[1]) for j in (left, right))

    limits = [model.jnt_actfrcrange[j] for j in (left, right) if model.jnt_actfrclimited[j]]
    if limits:
        torque_limit = float(min(min(-lo, hi) for lo, hi in limits))
        if torque_limit <= 0:
            raise UserError(f"{where}: wheel joint actuatorfrcrange must contain 0 on both sides")
    else:
        torque_limit = default_torque_limit(mass, wheel_radius, damping)

    names = (model.joint(left).name, model.joint(right).name)
    _add_drive(spec, robot, names, signs, torque_limit)
    compile_spec(spec, where)  # the additions must compile too

    info = RobotInfo(
        path=name if name is not None else str(path),
        body=robot.name,
        left_wheel=names[0],
        right_wheel=names[1],
        wheel_radius=wheel_radius,
        track_width=track_width,
        mass=mass,
        yaw_inertia=yaw_inertia,
        body_radius=body_radius,
        wheel_damping=damping,
        torque_limit=torque_limit,
        free_joint=free_joint,
        wheel_signs=signs,
    )
    return spec, info


# ----------------------------------------------------------------------------------------------
# The robot alone: what of the file is kept


def _delete_all(spec: mujoco.MjSpec, elements) -> None:
    for element in list(elements):
        spec.delete(element)


def _drop_all_but(spec: mujoco.MjSpec, robot: mujoco.MjsBody) -> None:
    """Keep the robot body and what lives inside it; drop the rest of the scene and the drive."""
    driven = {a.target for a in spec.actuators if a.trntype == mujoco.mjtTrn.mjTRN_TENDON}
    _delete_all(spec, spec.actuators)
    _delete_all(spec, spec.sensors)
    _delete_all(spec, spec.keys)
    for tendon in list(spec.tendons):
        if tendon.name in driven and not _acts_alone(tendon):
            spec.delete(tendon)

    world = spec.worldbody
    for body in list(world.bodies):
        if body.name != robot.name:
            spec.delete(body)
    for kind in ("geoms", "sites", "lights", "cameras"):
        _delete_all(spec, getattr(world, kind))

    # Contact pairs, excludes and equalities survive if everything they name is the robot's.
    obj = mujoco.mjtObj
    bodies = {robot.name} | {b.name for b in robot.find_all(obj.mjOBJ_BODY)}
    geoms = {g.name for g in robot.find_all(obj.mjOBJ_GEOM) if g.name}
    sites = {x.name for x in robot.find_all(obj.mjOBJ_SITE) if x.name}
    joints = {j.name for j in robot.find_all(obj.mjOBJ_JOINT) if j.name}
    tendons = {t.name for t in spec.tendons if t.name}
    for pair in list(spec.pairs):
        if not {pair.geomname1, pair.geomname2} <= geoms:
            spec.delete(pair)
    for exclude in list(spec.excludes):
        if not {exclude.bodyname1, exclude.bodyname2} <= bodies:
            spec.delete(exclude)
    for eq in list(spec.equalities):
        if eq.type in (mujoco.mjtEq.mjEQ_CONNECT, mujoco.mjtEq.mjEQ_WELD):
            # an empty second name is the world: a robot held to it is not kept so
            named = sites if eq.objtype == obj.mjOBJ_SITE else bodies
            keep = eq.name1 in named and eq.name2 in named
        elif eq.type in (mujoco.mjtEq.mjEQ_JOINT, mujoco.mjtEq.mjEQ_TENDON):
            named = joints if eq.type == mujoco.mjtEq.mjEQ_JOINT else tendons
            keep = eq.name1 in named and (not eq.name2 or eq.name2 in named)
        else:
            keep = False
        if not keep:
            spec.delete(eq)


def _acts_alone(tendon: mujoco.MjsTendon) -> bool:
    """Whether a tendon shapes the dynamics by itself (a spring, damper, friction or limit)."""
    limited = tendon.limited == mujoco.mjtLimited.mjLIMITED_TRUE or (
        tendon.limited == mujoco.mjtLimited.mjLIMITED_AUTO and tendon.range[0] < tendon.range[1])
    return bool(np.any(tendon.stiffness) or np.any(tendon.damping) or np.any(tendon.frictionloss) or limited)


def _name_unnamed_hinges(spec: mujoco.MjSpec, robot: mujoco.MjsBody) -> None:
    # Named access needs names; an unnamed wheel joint takes its body's name.
    for joint in robot.find_all(mujoco.mjtObj.mjOBJ_JOINT):
        if joint.name or joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        base = f"{joint.parent.name or 'hinge'}_joint"
        name, n = base, 1
        while spec.joint(name) is not None:
            name, n = f"{base}{n}", n + 1
        joint.name = name


# ----------------------------------------------------------------------------------------------
# Geometry: the derived values


def _surface_points(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> np.ndarray:
    """Points on geom g's surface, in world coordinates: exact extremes for the measures used here."""
    size = model.geom_size[g]
    kind = model.geom_type[g]
    angles = np.linspace(0.0, 2 * np.pi, 72, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        local = _sphere_points(size[0])
    elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        ball = _sphere_points(size[0])
        local = np.concatenate([ball + [0, 0, size[1]], ball - [0, 0, size[1]]])
    elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        rim = ring * size[0]
        local = np.concatenate([rim + [0, 0, size[1]], rim - [0, 0, size[1]]])
    elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        local = _sphere_points(1.0) * size[:3]
    elif kind == mujoco.mjtGeom.mjGEOM_BOX:
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        local = corners * size[:3]
    elif kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[g]
        start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        local = model.mesh_vert[start:start + count].astype(float)
    else:
        # Planes, height fields, SDFs: their bounding sphere, the best a generic robot gets.
        local = _sphere_points(model.geom_rbound[g])
    return data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T


def _sphere_points(radius: float) -> np.ndarray:
    # Axis points included, so the extremes along and across any axis are exact.
    u = np.linspace(0.0, np.pi, 25)
    v = np.linspace(0.0, 2 * np.pi, 48, endpoint=False)
    uu, vv = np.meshgrid(u, v)
    pts = np.stack([np.sin(uu) * np.cos(vv), np.sin(uu) * np.sin(vv), np.cos(uu)], axis=-1).reshape(-1, 3)
    return radius * np.concatenate([pts, np.eye(3), -np.eye(3)])


def _wheel_radius(model: mujoco.MjModel, data: mujoco.MjData, j: int, geoms: list[int]) -> float:
    anchor, axis = data.xanchor[j], data.xaxis[j]
    best = 0.0
    for g in geoms:
        rel = _surface_points(model, data, g) - anchor
        radial = rel - np.outer(rel @ axis, axis)
        best = max(best, float(np.max(np.linalg.norm(radial, axis=1))))
    return best


def _wheel_centre(model: mujoco.MjModel, data: mujoco.MjData, j: int, geoms: list[int]) -> np.ndarray:
    """The wheel's centre on its hinge axis: where its collision geoms' centres project, on average.

    The rolling plane is fixed by the geoms, not by the joint's anchor, which may be anywhere on the
    axis line.
    """
    anchor, axis = data.xanchor[j], data.xaxis[j]
    along = np.mean([(data.geom_xpos[g] - anchor) @ axis for g in geoms])
    return anchor + along * axis


def _body_radius(model, data, geoms, frame, origin) -> float:
    best = 0.0
    for g in geoms:
        local = (_surface_points(model, data, g) - origin) @ frame
        best = max(best, float(np.max(np.hypot(local[:, 0], local[:, 1]))))
    return best


def _yaw_inertia(model, data, subtree, frame, origin) -> float:
    """Moment of inertia of the subtree about the robot's z axis through its origin (kg m^2)."""
    total = 0.0
    for b in subtree:
        m = model.body_mass[b]
        rot = frame.T @ data.ximat[b].reshape(3, 3)  # body inertial frame -> robot frame
        inertia = rot @ np.diag(model.body_inertia[b]) @ rot.T
        d = frame.T @ (data.xipos[b] - origin)
        total += inertia[2, 2] + m * (d[0] ** 2 + d[1] ** 2)
    return float(total)


# ----------------------------------------------------------------------------------------------
# The drive and the sensors the controller reads


def _add_drive(spec, robot, names, signs, torque_limit) -> None:
    for side, joint, sign in zip(("left", "right"), names, signs, strict=True):
        act = spec.add_actuator(name=side, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()
        act.gear[0] = sign
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-torque_limit, torque_limit]

    # Reuse the file's own "imu" site when it sits at the body origin (the default robot's does).
    site_name = SITE
    existing = spec.site(site_name)
    while existing is not None and not (existing.parent.name == robot.name and not np.any(existing.pos)):
        site_name += "_"
        existing = spec.site(site_name)
    if existing is None:
        robot.add_site(name=site_name, pos=[0, 0, 0], size=[0.01, 0.01, 0.01], group=4)
    site = mujoco.mjtObj.mjOBJ_SITE
    spec.add_sensor(name="position", type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=site, objname=site_name)
    spec.add_sensor(name="orientation", type=mujoco.mjtSensor.mjSENS_FRAMEQUAT, objtype=site,
                    objname=site_name)
    spec.add_sensor(name="velocity", type=mujoco.mjtSensor.mjSENS_VELOCIMETER, objtype=site,
                    objname=site_name)
    spec.add_sensor(name="gyro", type=mujoco.mjtSensor.mjSENS_GYRO, objtype=site, objname=site_name)
    for side, joint in zip(("left", "right"), names, strict=True):
        spec.add_sensor(name=f"{side}_speed", type=mujoco.mjtSensor.mjSENS_JOINTVEL,
                        objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=joint)
