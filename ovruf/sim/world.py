"""The trial world: the field, the robot and K opponents, assembled with MjSpec.attach.

`build_world(robot, n_opponents)` attaches a fresh robot spec (`ovruf.sim.robot.load_robot`) under the
prefix "robot/" and K fresh copies of models/opponent.xml under "opp0/", "opp1/", ... to
models/field.xml. One compiled model serves every trial with K opponents: start poses are state
(`WorldView.set_initial_state`), not model.

Conventions:
- The robot's free joint keeps the file's height and tilt; its x, y and yaw are set per trial.
- Each opponent is attached at a home position (a grid clear of the centre, so that a freshly reset
  model has no overlaps) and its slide joints' `ref` is set to that home, so the slides' qpos are
  the opponent's field coordinates wherever it is.
- Contacts are observed through MuJoCo contact sensors (`data="found"`), which the batch API binds
  like any other sensor: "robot/contact_opp{i}" matches contacts between the robot's subtree and
  opponent i, "robot/contact_walls" between the robot's subtree and the field's "walls" body.

`World.view(data_or_batch)` gives a WorldView with the same getters and setters on one MjData and on
a `mujoco.batch.Batch`. Every array has a leading axis of size nsim (1 for MjData). Columns of
qpos, qvel, ctrl and sensordata are resolved once from the model's named views (joint, actuator,
sensor names); the hot path is then fancy indexing on the live arrays, vectorised over simulations.
Pose and velocity getters read the state (qpos, qvel), so they are current after any step; contact
getters read sensordata, which after a step describes the state before its last substep unless the
batch is stepped with stage=mjSTAGE_VEL (MjData: after mj_step1 or mj_forward).
`step_watching_contacts` steps a batch and reports a touch at any substep (the engine's step).

Teams (`build_world(team=N)`, docs/protocol.md "Teams"): teammates 1..N-1 are further fresh robot
specs attached under "mate1/", "mate2/", ..., after the opponents, so that robot 0 keeps its names
and N = 1 is the one-robot world exactly. Each teammate has its own contact sensors
("mate{j}/contact_opp{i}", "mate{j}/contact_walls"), and every pair j < l one more,
"<prefix of j>contact_mate{l}". The `team_*` getters and setters give (n, N, ...) arrays, robot 0
first.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from ovruf.errors import UserError, quote
from ovruf.protocol import HOMES, MAX_TEAM, TEAM_HOMES, control_substeps
from ovruf.sim import kernels
from ovruf.sim.assets import model_path
from ovruf.sim.robot import RobotInfo, load_robot
from ovruf.util import jit

FIELD_XML = model_path("field.xml")
OPPONENT_XML = model_path("opponent.xml")

ROBOT_PREFIX = "robot/"
WALLS_BODY = "walls"



def opponent_prefix(i: int) -> str:
    return f"opp{i}/"


def team_prefix(j: int) -> str:
    """Robot j's prefix: robot 0 keeps "robot/", teammates are "mate1/", "mate2/", ..."""
    return ROBOT_PREFIX if j == 0 else f"mate{j}/"


def build_world(
    robot: str | Path | None = None,
    n_opponents: int = 3,
    left_wheel: str | None = None,
    right_wheel: str | None = None,
    body: str | None = None,
    timestep: float | None = None,
    team: int = 1,
) -> World:
    """Assemble and compile field + robot + n_opponents opponents. UserError on a bad robot file.

    team: robots of ours, 1 to MAX_TEAM (ValueError otherwise); teammates are copies of the robot.

    timestep: the physics timestep in seconds (None: the field's 2 ms); it must divide the 10 ms
    control period (ValueError otherwise), so that control stays at 100 Hz."""
    if not isinstance(n_opponents, (int, np.integer)) or n_opponents < 0:
        raise ValueError(f"n_opponents: must be a non-negative integer, got {quote(n_opponents)}")
    if n_opponents > len(HOMES):
        raise ValueError(f"n_opponents: at most {len(HOMES)} opponents fit the home grid, got {n_opponents}")
    if isinstance(team, bool) or not isinstance(team, (int, np.integer)) or not 1 <= team <= MAX_TEAM:
        raise ValueError(f"team: must be 1 to {MAX_TEAM} robots, got {quote(team)}")
    spec = mujoco.MjSpec.from_file(str(FIELD_XML))
    if timestep is not None:
        control_substeps(timestep, "timestep")
        # the field's <option> is the parent's, which wins over any robot file's at attach
        spec.option.timestep = float(timestep)
    child, info = load_robot(robot, left_wheel=left_wheel, right_wheel=right_wheel, body=body)
    # The parent's <option> wins at attach anyway; a child that agrees with it compiles without an
    # attach-conflict warning on every world of another timestep
    child.option.timestep = spec.option.timestep
    spec.attach(child, frame=spec.worldbody.add_frame(name="robot_mount"), prefix=ROBOT_PREFIX)

    for i in range(int(n_opponents)):
        home = HOMES[i]
        opp = mujoco.MjSpec.from_file(str(OPPONENT_XML))
        opp.option.timestep = spec.option.timestep
        opp.joint("x").ref = home[0]
        opp.joint("y").ref = home[1]
        mount = spec.worldbody.add_frame(name=f"opp{i}_mount", pos=[home[0], home[1], 0.0])
        spec.attach(opp, frame=mount, prefix=opponent_prefix(i))

    robot_body = ROBOT_PREFIX + info.body
    # intprm: data="found", default reduction, num=1: the number of contacts matched. Set on these
    # sensors only, so that contact sensors of the field or the robot files keep their own.
    contact = dict(type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=mujoco.mjtObj.mjOBJ_XBODY,
                   objname=robot_body, reftype=mujoco.mjtObj.mjOBJ_BODY, intprm=[1, 0, 1])
    for i in range(int(n_opponents)):
        spec.add_sensor(name=f"{ROBOT_PREFIX}contact_opp{i}", refname=f"{opponent_prefix(i)}opponent",
                        **contact)
    spec.add_sensor(name=f"{ROBOT_PREFIX}contact_walls", refname=WALLS_BODY, **contact)

    # teammates after everything of robot 0 and the opponents: their ids and addresses come last, and
    # N = 1 adds nothing. Each a fresh child spec (a spec attaches once) on its own frame.
    for j in range(1, int(team)):
        mate, _ = load_robot(robot, left_wheel=left_wheel, right_wheel=right_wheel, body=body)
        mate.option.timestep = spec.option.timestep
        home = TEAM_HOMES[j - 1]
        mount = spec.worldbody.add_frame(name=f"mate{j}_mount", pos=[home[0], home[1], 0.0])
        spec.attach(mate, frame=mount, prefix=team_prefix(j))
    for j in range(1, int(team)):
        mine = dict(contact, objname=team_prefix(j) + info.body)
        for i in range(int(n_opponents)):
            spec.add_sensor(name=f"{team_prefix(j)}contact_opp{i}", refname=f"{opponent_prefix(i)}opponent",
                            **mine)
        spec.add_sensor(name=f"{team_prefix(j)}contact_walls", refname=WALLS_BODY, **mine)
    # one sensor per pair: the subtree of j against the subtree of l (wheels included)
    for j in range(int(team)):
        for k in range(j + 1, int(team)):
            pair = dict(contact, objname=team_prefix(j) + info.body, reftype=mujoco.mjtObj.mjOBJ_XBODY)
            spec.add_sensor(name=f"{team_prefix(j)}contact_mate{k}", refname=team_prefix(k) + info.body,
                            **pair)

    try:
        model = spec.compile()
    except ValueError as exc:
        raise UserError(f"{info.path}: the robot does not assemble with the field: "
                        f"{' '.join(str(exc).split())}") from None
    return World(model=model, robot=info, n_opponents=int(n_opponents), team=int(team))


@dataclass(frozen=True)
class World:
    """A compiled trial world. `model` is shared by every view; do not edit it per trial."""

    model: mujoco.MjModel
    robot: RobotInfo
    n_opponents: int
    team: int = 1
    _names: _Columns = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "_names", _Columns(self.model, self.robot, self.n_opponents, self.team))

    def view(self, data_or_batch) -> WorldView:
        return WorldView(self, data_or_batch)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def substeps(self) -> int:
        """Physics steps per 10 ms control step."""
        return control_substeps(self.model.opt.timestep)


class _Columns:
    """Columns of qpos, qvel, ctrl and sensordata, resolved once by name."""

    def __init__(self, model: mujoco.MjModel, info: RobotInfo, k: int, team: int = 1):
        p = ROBOT_PREFIX
        free = model.joint(p + info.free_joint)
        self.free_qpos = free.qposadr[0] + np.arange(7)
        self.free_qvel = free.dofadr[0] + np.arange(6)
        self.free_qpos0 = model.qpos0[self.free_qpos].copy()
        wheels = [model.joint(p + n) for n in (info.left_wheel, info.right_wheel)]
        self.wheel_qpos = np.array([j.qposadr[0] for j in wheels])
        self.wheel_sign = np.array(info.wheel_signs)
        self.wheel_ctrl = np.array(
            [model.actuator_ctrladr[model.actuator(p + side).id] for side in ("left", "right")])

        def joints(axis):
            return [model.joint(f"{opponent_prefix(i)}{axis}") for i in range(k)]

        # (K, 2) columns for x and y, so one fancy index gives (n, K, 2).
        self.opp_qpos = np.array([[j.qposadr[0] for j in joints(a)] for a in ("x", "y")], dtype=int).T
        self.opp_qvel = np.array([[j.dofadr[0] for j in joints(a)] for a in ("x", "y")], dtype=int).T

        def columns(kind, address):
            ids = [[model.actuator(f"{opponent_prefix(i)}{a}_{kind}").id for a in ("x", "y")]
                   for i in range(k)]
            return address[np.array(ids, dtype=int).reshape(k, 2)]

        # The "_pos" servos integrate their control (a velocity) into their activation, the
        # position setpoint; the "_vel" servos take the target velocity.
        self.opp_pos_ctrl = columns("pos", model.actuator_ctrladr)
        self.opp_vel_ctrl = columns("vel", model.actuator_ctrladr)
        self.opp_setpoint = columns("pos", model.actuator_actadr)

        def sensor(name):
            return int(model.sensor(name).adr[0])

        self.contact_opp = np.array([sensor(f"{p}contact_opp{i}") for i in range(k)], dtype=int)
        self.contact_walls = sensor(f"{p}contact_walls")

        # the team's columns, robot 0 first: (N, ...) tables, so one fancy index gives (n, N, ...)
        self.team = team
        frees = [model.joint(team_prefix(j) + info.free_joint) for j in range(team)]
        self.team_qpos = np.array([f.qposadr[0] + np.arange(7) for f in frees], dtype=int)
        self.team_qvel = np.array([f.dofadr[0] + np.arange(6) for f in frees], dtype=int)
        self.team_qpos0 = model.qpos0[self.team_qpos].copy()
        self.team_wheel_qpos = np.array([[model.joint(team_prefix(j) + n).qposadr[0]
                                          for n in (info.left_wheel, info.right_wheel)] for j in range(team)])
        self.team_wheel_ctrl = np.array([[model.actuator_ctrladr[model.actuator(team_prefix(j) + side).id]
                                          for side in ("left", "right")] for j in range(team)])
        self.team_contact_opp = np.array([[sensor(f"{team_prefix(j)}contact_opp{i}") for i in range(k)]
                                          for j in range(team)], dtype=int).reshape(team, k)
        self.team_contact_walls = np.array([sensor(f"{team_prefix(j)}contact_walls") for j in range(team)])
        # (P, 3): each pair's robots and its sensor
        pairs = [(j, l, sensor(f"{team_prefix(j)}contact_mate{l}"))
                 for j in range(team) for l in range(j + 1, team)]
        self.team_pairs = np.array(pairs, dtype=int).reshape(-1, 3)
        self.team_columns = np.concatenate([self.team_contact_opp.reshape(-1), self.team_contact_walls,
                                            self.team_pairs[:, 2]]).astype(int)
        # the same tables for the compiled reduction (ovruf.sim.kernels.team_touches)
        self.team_contact_opp_i64 = self.team_contact_opp.astype(np.int64)
        self.team_contact_walls_i64 = self.team_contact_walls.astype(np.int64)
        self.team_pairs_i64 = self.team_pairs.astype(np.int64)
        self.team_incidence = np.zeros((len(pairs), team), dtype=np.int64)
        for p, (j, l, _) in enumerate(pairs):
            self.team_incidence[p, [j, l]] = 1


def forward_speed(velocity: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(n,) the component of (n, 2) world-plane velocities along headings yaw (n,): for a caller
    that has read the yaw already (the engine)."""
    return velocity[:, 0] * np.cos(yaw) + velocity[:, 1] * np.sin(yaw)


def _quat_yaw(q: np.ndarray) -> np.ndarray:
    """Heading of the body x axis in the world plane, from (..., 4) quaternions (w, x, y, z)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _free_pose(qpos0: np.ndarray, start, yaw, m: int) -> np.ndarray:
    """(m, 7) free-joint qpos at start (m, 2) and heading yaw (m,): the file's pose qpos0 (7,) turned
    about z, so that the robot keeps its height and any tilt it was built with."""
    q0 = qpos0[3:]
    dyaw = yaw - _quat_yaw(q0)
    turn = np.stack([np.cos(dyaw / 2), np.zeros(m), np.zeros(m), np.sin(dyaw / 2)], axis=-1)
    qpos = np.empty((m, 7))
    qpos[:, :2] = start
    qpos[:, 2] = qpos0[2]
    qpos[:, 3:] = _quat_mul(turn, np.broadcast_to(q0, (m, 4)))
    return qpos


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def _rotated_z(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The z component of _rotate(q, v), (...,), with the same floating-point operations in the same
    order (np.cross computes a1 b2 - a2 b1, ...), so bit-identical, without the two full crosses."""
    w, ux, uy, uz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    tx = 2 * (uy * vz - uz * vy)
    ty = 2 * (uz * vx - ux * vz)
    tz = 2 * (ux * vy - uy * vx)
    return vz + w * tz + (ux * ty - uy * tx)


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate (..., 3) vectors v by (..., 4) unit quaternions q."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


class WorldView:
    """Semantic getters and setters on one MjData or on a mujoco.batch.Batch of the world's model."""

    def __init__(self, world: World, target):
        self.world = world
        self.target = target
        self.batched = isinstance(target, mjbatch.Batch)
        if self.batched:
            self.n = target.nsim
            self._qpos, self._qvel = target.bind("qpos"), target.bind("qvel")
            self._ctrl, self._act = target.bind("ctrl"), target.bind("act")
        else:
            if not isinstance(target, mujoco.MjData):
                raise TypeError(
                    f"WorldView needs an MjData or a mujoco.batch.Batch, got {type(target).__name__}")
            self.n = 1
            # (1, size) views of the live arrays: the same code then serves both.
            self._qpos, self._qvel, self._ctrl, self._act = (
                a[None] for a in (target.qpos, target.qvel, target.ctrl, target.act))
        self._c = world._names
        self._rollout_sd = None  # step_watching_contacts' record buffer

    def state_columns(self) -> tuple[np.ndarray, ...]:
        """For a compiled reader of the whole state at once: the live (n, nq) qpos and (n, nv) qvel
        (a Batch's bound arrays, or an MjData's as (1, size) views), the robot free joint's 7 qpos
        and 6 qvel columns, and the opponents' slide columns, (K, 2) for x and y in qpos and in
        qvel; the columns as int64."""
        c = self._c
        return (self._qpos, self._qvel, c.free_qpos.astype(np.int64), c.free_qvel.astype(np.int64),
                c.opp_qpos.astype(np.int64).reshape(-1, 2), c.opp_qvel.astype(np.int64).reshape(-1, 2))

    def team_state_columns(self) -> tuple[np.ndarray, ...]:
        """state_columns for a team: the live qpos and qvel, every robot's free joint columns, (N, 7)
        in qpos and (N, 6) in qvel, the opponents' slide columns (K, 2) in qpos and in qvel, and every
        robot's wheel columns (N, 2) in qpos with the wheels' signs; the columns as int64."""
        c = self._c
        return (self._qpos, self._qvel, c.team_qpos.astype(np.int64), c.team_qvel.astype(np.int64),
                c.opp_qpos.astype(np.int64).reshape(-1, 2), c.opp_qvel.astype(np.int64).reshape(-1, 2),
                c.team_wheel_qpos.astype(np.int64), c.wheel_sign.astype(np.float64))

    def _sensordata(self) -> np.ndarray:
        # Batch: bound once and refreshed in place after every call.
        return self.target.bind("sensordata") if self.batched else self.target.sensordata[None]

    # -- robot -----------------------------------------------------------------------------------

    def robot_position(self) -> np.ndarray:
        """(n, 2) body origin in the plane, m."""
        return self._qpos[:, self._c.free_qpos[:2]]

    def _robot_quat(self) -> np.ndarray:
        return self._qpos[:, self._c.free_qpos[3:]]

    def robot_yaw(self) -> np.ndarray:
        """(n,) heading of the body's +x axis, rad in (-pi, pi]."""
        return _quat_yaw(self._robot_quat())

    def robot_yaw_rate(self) -> np.ndarray:
        """(n,) world-z angular velocity, rad/s (free joint angular velocity is in the body frame)."""
        w_local = self._qvel[:, self._c.free_qvel[3:]]
        return _rotated_z(self._robot_quat(), w_local)

    def robot_yaw_and_rate(self) -> tuple[np.ndarray, np.ndarray]:
        """robot_yaw() and robot_yaw_rate() from one read of the orientation (the engine's hot path)."""
        q = self._robot_quat()
        return _quat_yaw(q), _rotated_z(q, self._qvel[:, self._c.free_qvel[3:]])

    def robot_velocity(self) -> np.ndarray:
        """(n, 2) world-frame velocity of the body origin, m/s."""
        return self._qvel[:, self._c.free_qvel[:2]]

    def robot_forward_speed(self) -> np.ndarray:
        """(n,) velocity of the body origin along its heading, m/s."""
        return forward_speed(self.robot_velocity(), self.robot_yaw())

    def wheel_angles(self) -> np.ndarray:
        """(n, 2) [left, right] wheel angles, rad, growing as the robot drives forward."""
        return self._qpos[:, self._c.wheel_qpos] * self._c.wheel_sign

    # -- opponents -------------------------------------------------------------------------------

    def opponent_positions(self) -> np.ndarray:
        """(n, K, 2) field coordinates, m."""
        return self._qpos[:, self._c.opp_qpos]

    def opponent_velocities(self) -> np.ndarray:
        """(n, K, 2) m/s."""
        return self._qvel[:, self._c.opp_qvel]

    # -- contacts --------------------------------------------------------------------------------

    def robot_opponent_contacts(self) -> np.ndarray:
        """(n, K) bool: the robot touches opponent i."""
        return self._sensordata()[:, self._c.contact_opp] > 0

    def robot_opponent_contact(self) -> np.ndarray:
        """(n,) bool: the robot touches any opponent."""
        return self.robot_opponent_contacts().any(axis=1)

    def robot_wall_contact(self) -> np.ndarray:
        """(n,) bool: the robot touches a wall."""
        return self._sensordata()[:, self._c.contact_walls] > 0

    def step_watching_contacts(self, nstep: int, ids=None) -> tuple[np.ndarray, np.ndarray, dict]:
        """Step the batch's simulations ids (sorted; None: all) nstep substeps. Returns whether the
        robot touched an opponent, and a wall, at any of them, (m,) bool each in the order of ids,
        and {simulation: message} for those in which MuJoCo raised an error (they keep their state).

        Batch.step leaves sensordata as of its last substep only, so a touch that begins and ends
        between two calls would go unseen. Batch.rollout runs the same mj_step, recording the
        contact sensors at every substep: each state the call starts from or passes through but the
        last, which the next call records. A simulation whose warning counters rise stops at that
        substep, as rollout does.
        """
        sd, failed = self._rollout_sensordata(nstep, ids, "step_watching_contacts")
        m = len(sd)
        if jit.ENABLED:
            opponent = np.empty(m, dtype=bool)
            wall = np.empty(m, dtype=bool)
            kernels.touches(sd, self._c.contact_opp, self._c.contact_walls, opponent, wall)
        else:
            opponent = (sd[:, :, self._c.contact_opp] > 0).any(axis=(1, 2))
            wall = (sd[:, :, self._c.contact_walls] > 0).any(axis=1)
        return opponent, wall, failed

    # -- the team (every robot, robot 0 first) ---------------------------------------------------

    def team_positions(self) -> np.ndarray:
        """(n, N, 2) every robot's body origin in the plane, m."""
        return self._qpos[:, self._c.team_qpos[:, :2]]

    def team_yaw_and_rate(self) -> tuple[np.ndarray, np.ndarray]:
        """(n, N) each: every robot's heading (rad) and world-z yaw rate (rad/s), as robot_yaw_and_rate."""
        q = self._qpos[:, self._c.team_qpos[:, 3:]]
        return _quat_yaw(q), _rotated_z(q, self._qvel[:, self._c.team_qvel[:, 3:]])

    def team_velocities(self) -> np.ndarray:
        """(n, N, 2) every robot's world-frame velocity, m/s."""
        return self._qvel[:, self._c.team_qvel[:, :2]]

    def team_wheel_angles(self) -> np.ndarray:
        """(n, N, 2) every robot's [left, right] wheel angles, rad, growing as it drives forward."""
        return self._qpos[:, self._c.team_wheel_qpos] * self._c.wheel_sign

    def _team_touches(self, sd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """From sensordata (m, nsensordata), or (m, records, nsensordata) reduced over the records:
        robot j touched an opponent, a wall, a teammate; (m, N) bool each."""
        c = self._c
        n, k = c.team_contact_opp.shape
        if jit.ENABLED and sd.ndim == 3 and sd.dtype == np.float64:
            opp, wall, team = (np.empty((len(sd), n), dtype=bool) for _ in range(3))
            kernels.team_touches(sd, c.team_contact_opp_i64, c.team_contact_walls_i64, c.team_pairs_i64,
                                 opp, wall, team)
            return opp, wall, team
        # every team sensor in one gather, reduced over the records once: (m, N K + N + P)
        hit = sd[..., c.team_columns] > 0
        if sd.ndim == 3:
            hit = hit.any(axis=1)
        opp = hit[:, :n * k].reshape(len(hit), n, k).any(axis=2)
        wall = hit[:, n * k:n * k + n]
        # a pair's touch is both robots': its row of the (P, N) incidence
        team = (hit[:, n * k + n:].astype(np.int64) @ c.team_incidence) > 0
        return opp, wall, team

    def team_contacts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n, N) bool each, from the contact sensors now: robot j touches an opponent, a wall, a teammate."""
        return self._team_touches(self._sensordata())

    def step_watching_team_contacts(self, nstep: int, ids=None):
        """step_watching_contacts for a team: (opponent, wall, teammate) touches at any substep,
        (m, N) bool each in the order of ids, and the simulations that raised."""
        sd, failed = self._rollout_sensordata(nstep, ids, "step_watching_team_contacts")
        return (*self._team_touches(sd), failed)

    def _rollout_sensordata(self, nstep: int, ids, caller: str):
        """nstep substeps of the simulations ids (None: all) by Batch.rollout, the sensors recorded at
        each: (sensordata (m, nstep, nsensordata), {simulation: MuJoCo's message} of those that raised)."""
        if not self.batched:
            raise TypeError(f"{caller} needs a mujoco.batch.Batch")
        m = self.n if ids is None else len(ids)
        nstep = int(nstep)
        # one buffer for every call, its first m rows used: rollout writes all of them (a simulation
        # that stops repeats its last record), and a simulation that raised ends its trial whatever
        # its rows hold
        buf = self._rollout_sd
        if buf is None or buf.shape[1] != nstep:
            buf = self._rollout_sd = np.empty((self.n, nstep, self.world.model.nsensordata))
        sd = buf[:m]
        failed = {}
        try:
            self.target.rollout(nstep, record=("sensordata",), ids=ids, out={"sensordata": sd})
        except mjbatch.SimulationError as e:  # the others stepped, and their records are in sd
            failed = {int(i): self.target.error(int(i)) for i in e.ids}
        return sd, failed

    def set_team_wheel_torques(self, left, right) -> None:
        """Every robot's wheel torques, N m, positive driving forward; (n, N) each."""
        self._ctrl[:, self._c.team_wheel_ctrl[:, 0]] = left
        self._ctrl[:, self._c.team_wheel_ctrl[:, 1]] = right

    def set_mates_pose(self, ids, start, yaw) -> None:
        """Teammates 1..N-1 of simulations ids (None: all; sorted ids or a mask) placed: start
        (m, N - 1, 2), yaw (m, N - 1); qpos only, as set_pose (the replay's pose)."""
        self._set_mates(self._rows(ids), np.asarray(start, dtype=float), np.asarray(yaw, dtype=float))

    def _set_mates(self, sel: np.ndarray, start, yaw) -> None:
        """Teammates 1..N-1 of simulations sel placed: start (m, N - 1, 2), yaw (m, N - 1); qpos only."""
        c = self._c
        m = len(sel)
        for j in range(1, c.team):
            pose = _free_pose(c.team_qpos0[j], start[:, j - 1], yaw[:, j - 1], m)
            self._qpos[sel[:, None], c.team_qpos[j]] = pose

    # -- setters ---------------------------------------------------------------------------------

    def set_wheel_torques(self, left, right) -> None:
        """Wheel torques, N m, positive driving forward; (n,) each (or scalars)."""
        self._ctrl[:, self._c.wheel_ctrl[0]] = left
        self._ctrl[:, self._c.wheel_ctrl[1]] = right

    def set_opponent_targets(self, pos, vel) -> None:
        """What the opponents' servos track: (n, K, 2) positions (m) and velocities (m/s).

        `pos` becomes the servos' position setpoint (their activation), which then moves on at
        `vel` until the next call. Pass the path's position now and its mean velocity over the
        coming hold, (p(t + dt) - p(t)) / dt: the setpoint is then on the path at every call, and
        the opponent within 1 cm of it throughout (tests/test_world.py). With the path's
        instantaneous velocity instead, a turn between calls costs up to its velocity change x dt.
        """
        self._act[:, self._c.opp_setpoint] = pos
        self._ctrl[:, self._c.opp_pos_ctrl] = vel
        self._ctrl[:, self._c.opp_vel_ctrl] = vel

    def _rows(self, ids) -> np.ndarray:
        """ids (None: all; sorted ids, or a mask as Batch calls take) as sorted simulation indices."""
        if ids is None:
            return np.arange(self.n)
        sel = np.asarray(ids).reshape(-1)
        if sel.dtype == bool:
            sel = np.flatnonzero(sel)
        sel = sel.astype(int)
        if not self.batched and list(sel) != [0]:
            raise ValueError(f"ids: one MjData holds simulation 0 only, got {quote(ids)}")
        return sel

    def set_pose(self, ids, start, yaw, opp_pos) -> None:
        """Place simulations `ids` (None: all; sorted ids or a mask): qpos only.

        start (m, 2) robot position, yaw (m,) heading, opp_pos (m, K, 2) opponent positions. Nothing
        else changes (no reset, servos, velocities or forward dynamics): run mj_forward (Batch.forward)
        before reading anything derived from qpos, such as body poses or sensors.
        """
        sel = self._rows(ids)
        c = self._c
        m = len(sel)
        start = np.broadcast_to(np.asarray(start, dtype=float), (m, 2))
        yaw = np.broadcast_to(np.asarray(yaw, dtype=float), (m,))
        opp_pos = np.broadcast_to(np.asarray(opp_pos, dtype=float), (m, self.world.n_opponents, 2))

        rows = sel[:, None]
        self._qpos[rows, c.free_qpos] = _free_pose(c.free_qpos0, start, yaw, m)
        # The slides' ref is the opponent's home: their qpos are its field coordinates.
        self._qpos[rows, c.opp_qpos.reshape(-1)] = opp_pos.reshape(m, -1)

    def set_initial_state(self, ids, start, yaw, opp_pos, mates=None) -> None:
        """Start simulations `ids` (None: all; sorted ids or a mask) afresh, at rest: time 0,
        warnings cleared.

        start (m, 2) robot position, yaw (m,) heading, opp_pos (m, K, 2) opponent positions, placed
        by `set_pose`. The opponents' servos are set to hold their positions, the wheels' torques to
        zero. Runs the forward dynamics, so sensors describe the new state. mates: a team's
        teammates 1..N-1, (start (m, N - 1, 2), yaw (m, N - 1)), placed as robot 0 is.
        """
        model = self.world.model
        sel = self._rows(ids)
        if self.batched:
            self.target.reset(sel, stage=mujoco.mjtStage.mjSTAGE_NONE)
        else:
            mujoco.mj_resetData(model, self.target)
        # mj_resetData and Batch.reset zero qvel, ctrl (so the servos hold still), the wheels' and
        # the opponents' yaw angles; the pose and the servos' setpoints are what is left to set.
        self.set_pose(sel, start, yaw, opp_pos)
        if mates is not None:
            self._set_mates(sel, np.asarray(mates[0], dtype=float), np.asarray(mates[1], dtype=float))
        m = len(sel)
        opp_pos = np.broadcast_to(np.asarray(opp_pos, dtype=float), (m, self.world.n_opponents, 2))
        self._act[sel[:, None], self._c.opp_setpoint.reshape(-1)] = opp_pos.reshape(m, -1)
        if self.batched:
            self.target.forward(sel)
        else:
            mujoco.mj_forward(model, self.target)
