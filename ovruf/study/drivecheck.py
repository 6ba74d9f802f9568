"""Does a robot drive? The protocol's controller takes it to a target and turns it, in MuJoCo.

The step check (ovruf.study.stepcheck) compares outcomes at two steps, so a robot that never moves passes
it: twenty timeouts agree with twenty timeouts. This check drives the robot on the trials' own world
(the field, no opponents) with the trials' own parts: the navigation method METHOD gives the heading
and the speed, the Controller (docs/protocol.md's PD loop on heading and PI loop on speed, its gains
derived from the robot) the wheel torques, at 100 Hz. Two legs, each from rest:

- reach: a target REACH_DISTANCE straight ahead must come within the protocol's GOAL_TOLERANCE in
  REACH_LIMIT seconds. That is the pace a protocol trial needs (up to 5 m in 20 s); the bundled
  robots take 1.9-2.1 s, so a robot past 5 s would time out on most trials.
- turn: a 90-degree turn in place (heading +90 degrees, speed 0) must settle, the yaw staying within
  TURN_BAND of it, in TURN_LIMIT seconds. docs/protocol.md designs the heading loop for 0.35 s and the
  bundled robots settle in 0.28-0.39 s; 2 s is five times the slowest of them.

It reports the time to reach, the top speed (the methods ask at most the protocol's 0.7 m/s, so a
robot that cannot reach it is slower than the paper's), the time to turn and the peak yaw rate. A
robot that fails gets the likely reason and fix: what touches the floor with friction besides the
wheels (MuJoCo mixes the contact's parameters: without `priority` the larger condim of the two geoms
wins, so a caster's condim="1" loses to the floor's 3 and it drags), wheels that spin without moving
the robot, wheels that barely turn, or a simulation that diverged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ovruf.navigation import Navigator
from ovruf.protocol import CONTROL_PERIOD, DEFAULT_TIMESTEP, GOAL_TOLERANCE, V_MAX
from ovruf.sim.control import Controller
from ovruf.sim.mjlog import quiet
from ovruf.sim.world import ROBOT_PREFIX, build_world
from ovruf.study.stepcheck import METHOD, finer_step

REACH_DISTANCE = 1.0  # m
REACH_LIMIT = 5.0  # s
TURN_ANGLE = math.pi / 2  # rad
TURN_BAND = 0.05  # share of TURN_ANGLE: settled within 4.5 degrees
TURN_LIMIT = 2.0  # s
SLOW = 0.95  # a top speed below this share of V_MAX is noted
SLIP = 0.5  # the robot moved less than this share of what its wheels rolled: they slip or it drags
START = (-0.5, 0.0)  # m: the reach leg's start, its target REACH_DISTANCE along +x; clear of the walls
FLOOR = "floor"  # the field's floor geom


@dataclass(frozen=True)
class DriveCheck:
    """The two legs' figures; a leg that did not finish has its time None."""

    time_to_reach: float | None  # s
    moved: float  # m, from the start to where the reach leg ended
    wheel_travel: float  # m: the wheels' mean turn times the wheel radius, over the reach leg
    top_speed: float  # m/s, the body origin's, over the reach leg
    time_to_turn: float | None  # s
    turned: float  # rad, the yaw at the end of the turn leg
    yaw_rate: float  # rad/s, the peak |yaw rate| of the turn leg
    draggers: tuple[str, ...]  # robot geoms besides the wheels that touched the floor with friction
    friction_dim: int  # the largest condim of those contacts
    warning: str | None  # MuJoCo's warning, or "non-finite state", where a leg diverged
    timestep: float  # s, the physics step it ran at
    torque_limit: float  # N m, the robot's

    @property
    def ok(self) -> bool:
        return self.warning is None and self.time_to_reach is not None and self.time_to_turn is not None

    def reason(self) -> tuple[str, str] | None:
        """(what went wrong, the likely fix), or None for a robot that drives."""
        if self.ok:
            return None
        if self.warning is not None:
            finer = finer_step(self.timestep)
            fix = (f"a finer physics step: try --timestep {finer:g}" if finer is not None else
                   "stiffer or lighter parts than any usual step integrates: soften the springs, add mass")
            return (f"the simulation diverged ({self.warning})", fix)
        if self.draggers:
            names = ", ".join(repr(n) for n in self.draggers)
            what = "touches" if len(self.draggers) == 1 else "touch"
            return (f"{names} {what} the floor with friction (contact condim {self.friction_dim}), so the "
                    f"robot drags: its wheels rolled {self.wheel_travel:.2f} m, it moved {self.moved:.2f} m",
                    'make casters and skids frictionless: condim="1" and priority="1" on each (without '
                    "priority MuJoCo takes the larger condim of the two geoms, the floor's 3)")
        if self.time_to_reach is None:
            if self.wheel_travel > 0 and self.moved < SLIP * self.wheel_travel:
                return (f"the wheels spin: they rolled {self.wheel_travel:.2f} m, the robot moved "
                        f"{self.moved:.2f} m", "give the tyres friction (friction=\"1 0.005 0.0001\") and "
                        "make every other geom on the floor frictionless (condim=\"1\" priority=\"1\")")
            if self.wheel_travel < SLIP * REACH_DISTANCE:
                return (f"the wheels barely turn: they rolled {self.wheel_travel:.2f} m",
                        f"more wheel torque (the wheel joints' actuatorfrcrange: {self.torque_limit:.3g} N m "
                        "now) or less wheel damping; check that nothing blocks a wheel")
            return (f"it moved {self.moved:.2f} m but did not get within {GOAL_TOLERANCE:g} m of the target",
                    "check that it drives straight: both wheels of one radius, on one axle line")
        return (f"the turn reached {math.degrees(self.turned):.0f} degrees, not within "
                f"{TURN_BAND * 90:g} degrees of 90",
                "check the track width and yaw inertia above (the heading loop's gains come from them) "
                "and that nothing but the wheels touches the floor with friction")

    def summary(self) -> dict:
        """The `drive_check` object of `ovruf check-robot --json`."""
        why = self.reason()
        return {"ok": self.ok, "distance": REACH_DISTANCE, "reach_limit": REACH_LIMIT,
                "time_to_reach": self.time_to_reach, "moved": self.moved, "top_speed": self.top_speed,
                "turn_limit": TURN_LIMIT, "time_to_turn": self.time_to_turn, "turned": self.turned,
                "yaw_rate": self.yaw_rate, "reason": None if why is None else why[0],
                "fix": None if why is None else why[1]}

    def line(self) -> str:
        reach = (f"reached in {self.time_to_reach:.2f} s" if self.time_to_reach is not None
                 else f"not reached in {REACH_LIMIT:g} s (it moved {self.moved:.2f} m)")
        turn = (f"settled in {self.time_to_turn:.2f} s" if self.time_to_turn is not None
                else f"not settled in {TURN_LIMIT:g} s")
        # a robot slower than the protocol's top speed still drives, but slower than the paper's
        asked = (f"below the {V_MAX:g} m/s the methods ask" if self.top_speed < SLOW * V_MAX
                 else f"the methods ask at most {V_MAX:g}")
        text = (f"drive check: a target {REACH_DISTANCE:g} m ahead {reach}, top speed "
                f"{self.top_speed:.2f} m/s ({asked}); a 90-degree turn in place {turn}, peak yaw rate "
                f"{self.yaw_rate:.2f} rad/s")
        why = self.reason()
        if why is None:
            return text + ": fine"
        return f"{text}: FAILED\n  why: {why[0]}\n  fix: {why[1]}"


def drive_check(robot=None, timestep: float = DEFAULT_TIMESTEP, **robot_kw) -> DriveCheck:
    """Drive `robot` (a bundled name, an MJCF file, or None for the default robot) through both legs;
    robot_kw: left_wheel, right_wheel, body, as build_world takes them."""
    world = build_world(robot, n_opponents=0, timestep=timestep, **robot_kw)
    leg = _Leg(world)
    with quiet():
        reach = leg.reach()
        turn = leg.turn() if reach["warning"] is None else {"time": None, "turned": 0.0, "yaw_rate": 0.0,
                                                             "warning": None}
    return DriveCheck(reach["time"], reach["moved"], reach["wheel_travel"], reach["top_speed"], turn["time"],
                      turn["turned"], turn["yaw_rate"], tuple(sorted(leg.draggers)), leg.friction_dim,
                      reach["warning"] or turn["warning"], world.timestep, world.robot.torque_limit)


class _Leg:
    """One MjData of the world, stepped by the trials' navigation and controller."""

    def __init__(self, world):
        self.world = world
        self.model = world.model
        self.data = mujoco.MjData(world.model)
        self.view = world.view(self.data)
        self.controller = Controller(world.robot)
        self.none = np.zeros((1, 0, 2))
        model = self.model
        robot = model.body(ROBOT_PREFIX + world.robot.body).id
        mine = {b for b in range(model.nbody) if self._under(b, robot)}
        wheels = {model.jnt_bodyid[model.joint(ROBOT_PREFIX + n).id]
                  for n in (world.robot.left_wheel, world.robot.right_wheel)}
        # what may touch the floor with friction: the wheels' own geoms (their bodies, as
        # ovruf.sim.robot measures the tyres), nothing else of the robot
        self.others = np.array([model.geom_bodyid[g] in mine and model.geom_bodyid[g] not in wheels
                                for g in range(model.ngeom)])
        self.floor = model.geom(FLOOR).id
        self.draggers: set[str] = set()
        self.friction_dim = 0

    def _under(self, b: int, root: int) -> bool:
        while b > root:
            b = self.model.body_parentid[b]
        return b == root

    def _start(self, yaw: float, at) -> None:
        self.view.set_initial_state(None, np.array([at], dtype=float), np.array([yaw]), self.none)
        self.controller.reset()

    def _step(self, F, v_des) -> str | None:
        theta, omega = self.view.robot_yaw_and_rate()
        v = self.view.robot_forward_speed()
        tl, tr = self.controller.torques(F, v_des, theta, omega, v, CONTROL_PERIOD)
        self.view.set_wheel_torques(tl, tr)
        mujoco.mj_step(self.model, self.data, nstep=self.world.substeps)
        self._watch_contacts()
        counts = self.data.warning.number
        if counts.any():
            return ", ".join(mujoco.mjtWarning(i).name for i in np.flatnonzero(counts))
        if not (np.isfinite(self.data.qpos).all() and np.isfinite(self.data.qvel).all()):
            return "non-finite state"
        return None

    def _watch_contacts(self) -> None:
        contact = self.data.contact
        dim = contact.dim
        if not len(dim):
            return
        pairs = contact.geom
        other = np.where(pairs[:, 0] == self.floor, pairs[:, 1],
                         np.where(pairs[:, 1] == self.floor, pairs[:, 0], -1))
        hit = (other >= 0) & (dim > 1)
        if not hit.any():
            return
        hit[hit] = self.others[other[hit]] & (contact.friction[hit, 0] > 0)
        for g, d in zip(other[hit], dim[hit], strict=True):
            name = self.model.geom(g).name.removeprefix(ROBOT_PREFIX)
            body = self.model.body(self.model.geom_bodyid[g]).name.removeprefix(ROBOT_PREFIX)
            self.draggers.add(name or f"geom #{g} of body {body!r}")
            self.friction_dim = max(self.friction_dim, int(d))

    def reach(self) -> dict:
        self._start(0.0, START)
        navigator = Navigator(METHOD, 1)
        start = np.array([START])
        target = start + [REACH_DISTANCE, 0.0]
        rho = self.world.robot.wheel_radius
        wheels0 = self.view.wheel_angles()[0].copy()
        top, time, warning = 0.0, None, None
        for k in range(int(round(REACH_LIMIT / CONTROL_PERIOD)) + 1):
            H = self.view.robot_position().copy()
            Vr = self.view.robot_velocity().copy()
            top = max(top, float(np.hypot(*Vr[0])))
            if np.hypot(*(H - target)[0]) <= GOAL_TOLERANCE:
                time = k * CONTROL_PERIOD
                break
            if k * CONTROL_PERIOD >= REACH_LIMIT:
                break
            theta, omega = self.view.robot_yaw_and_rate()
            out = navigator.step(H, theta, Vr, target, self.none, self.none, CONTROL_PERIOD, omega=omega)
            warning = self._step(out.F, out.v_des)
            if warning:
                break
        H = self.view.robot_position()[0]
        travel = float(np.mean(self.view.wheel_angles()[0] - wheels0) * rho)
        return {"time": time, "moved": float(np.hypot(*(H - start[0]))), "wheel_travel": travel,
                "top_speed": top, "warning": warning}

    def turn(self) -> dict:
        self._start(0.0, (0.0, 0.0))
        F = np.array([[math.cos(TURN_ANGLE), math.sin(TURN_ANGLE)]])
        stop = np.zeros(1)
        settled, peak, warning = None, 0.0, None
        for k in range(int(round(TURN_LIMIT / CONTROL_PERIOD)) + 1):
            theta, omega = self.view.robot_yaw_and_rate()
            peak = max(peak, abs(float(omega[0])))
            if abs(theta[0] - TURN_ANGLE) > TURN_BAND * TURN_ANGLE:
                settled = None
            elif settled is None:
                settled = k * CONTROL_PERIOD
            if k * CONTROL_PERIOD >= TURN_LIMIT:
                break
            warning = self._step(F, stop)
            if warning:
                settled = None
                break
        return {"time": settled, "turned": float(self.view.robot_yaw()[0]), "yaw_rate": peak,
                "warning": warning}
