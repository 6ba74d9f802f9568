"""navground's HL, HRVO and ORCA behaviours as ovruf methods: `ng-hl`, `ng-hrvo`, `ng-orca`.

An optional extra, `pip install "ovruf[navground]"` (navground 0.7). ovruf's own entry point
(`navground = "ovruf.navigation.navground:register"` in the `ovruf.methods` group) calls `register()`,
which adds the three methods when navground is importable and nothing otherwise.

Every control step, for every trial (each trial has a navground Behavior of its own, made anew when
the trial starts), the behaviour is given:

- the robot's state from MuJoCo: position H, orientation theta, velocity Vr (world frame) and angular
  speed omega, with `assume_cmd_is_actuated` off, so that it starts from the physics, not from its
  last command;
- the opponents as neighbours: each a disc of radius 0.1 m at O_i moving at Vo_i;
- the target T as a point with a 0.05 m tolerance (ovruf's success is 0.1 m);
- a two-wheeled differential drive (navground's 2WDiff kinematics): wheel speeds up to 0.7 m/s, the
  wheel axis of the bundled robot (0.15 m), radius 0.1 m, safety margin 0.1 m, optimal speed 0.7 m/s;
  ORCA with a 1.5 s time horizon.

`compute_cmd(dt)` gives navground's twist for a 2WDiff robot (a forward speed and an angular speed)
after its desired velocity, a holonomic velocity the robot turns toward at (error / rotation_tau).
ovruf's controller takes a heading and a speed instead: F is the desired velocity (its direction),
and v_des the twist's forward speed, so navground's own slowing while it turns is kept, and the
turning itself is left to ovruf's heading loop on the wheel torques.
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass, field

import numpy as np

from ovruf.navigation.registry import METHODS, register_method
from ovruf.protocol import OPPONENT_RADIUS, ROBOT_RADIUS, V_MAX

BEHAVIORS = {"ng-hl": "HL", "ng-hrvo": "HRVO", "ng-orca": "ORCA"}


@dataclass(frozen=True)
class NavgroundParams:
    """What every navground behaviour is given: a 2WDiff robot, a 0.1 m safety margin (README)."""

    radius: float = field(default=ROBOT_RADIUS, metadata={"unit": "m"})
    safety_margin: float = field(default=0.1, metadata={"unit": "m"})
    max_speed: float = field(default=V_MAX, metadata={"unit": "m/s"})
    wheel_axis: float = field(default=0.15, metadata={"unit": "m"})
    horizon: float = field(default=5.0, metadata={"unit": "m"})
    target_tolerance: float = field(default=0.05, metadata={"unit": "m"})
    neighbor_radius: float = field(default=OPPONENT_RADIUS, metadata={"unit": "m"})

    def __post_init__(self):
        for name in ("radius", "max_speed", "wheel_axis", "horizon", "neighbor_radius"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0, got {value}")
        for name in ("safety_margin", "target_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be >= 0, got {value}")


@dataclass(frozen=True)
class NavgroundOrcaParams(NavgroundParams):
    time_horizon: float = field(default=1.5, metadata={"unit": "s"})

    def __post_init__(self):
        super().__post_init__()
        if not (math.isfinite(self.time_horizon) and self.time_horizon > 0):
            raise ValueError(f"time_horizon: must be > 0, got {self.time_horizon}")


def make_behavior(kind: str, params: NavgroundParams):
    """A navground Behavior of `kind` ("HL", "HRVO", "ORCA") set up as the module's docstring says."""
    from navground import core

    b = core.Behavior.make_type(kind)
    b.kinematics = core.kinematics.TwoWheelsDifferentialDriveKinematics(
        max_speed=params.max_speed, wheel_axis=params.wheel_axis)
    b.radius = params.radius
    b.safety_margin = params.safety_margin
    b.optimal_speed = params.max_speed
    b.max_speed = params.max_speed
    b.horizon = params.horizon
    if isinstance(params, NavgroundOrcaParams):
        b.set("time_horizon", params.time_horizon)
    return b


class NavgroundMethod:
    """One navground behaviour per trial, stepped row by row (as ovruf's ORCA steps pyrvo)."""

    def __init__(self, kind: str, params: NavgroundParams, n: int):
        from navground import core

        self.core, self.kind, self.params = core, kind, params
        self.behaviors: list = [None] * n

    def reset(self, ids) -> None:
        for i in np.asarray(ids).reshape(-1).tolist():
            self.behaviors[i] = None

    def step(self, obs):
        core, p = self.core, self.params
        m = len(obs.H)
        F = np.zeros((m, 2))
        v_des = np.zeros(m)
        H, T, Vr = obs.H.tolist(), obs.T.tolist(), obs.Vr.tolist()
        O, Vo = obs.O.tolist(), obs.Vo.tolist()
        theta = obs.theta.tolist()
        omega = [0.0] * m if obs.omega is None else np.asarray(obs.omega, dtype=float).tolist()
        ids = range(m) if obs.ids is None else np.asarray(obs.ids).tolist()  # None: all n trials, in order
        for row, i in enumerate(ids):
            b = self.behaviors[i]
            if b is None:
                b = self.behaviors[i] = make_behavior(self.kind, p)
                b.target = core.Target.Point(T[row], p.target_tolerance)
            b.position = H[row]
            b.orientation = theta[row]
            b.velocity = Vr[row]
            b.angular_speed = omega[row]
            b.environment_state.neighbors = [core.Neighbor(o, p.neighbor_radius, v, j)
                                             for j, (o, v) in enumerate(zip(O[row], Vo[row], strict=True))]
            twist = b.compute_cmd(obs.dt)
            F[row] = b.desired_velocity
            v_des[row] = min(max(float(twist.velocity[0]), 0.0), p.max_speed)
        return F, v_des


def _factory(kind: str):
    def factory(params, n):
        return NavgroundMethod(kind, params, n)

    return factory


def register() -> None:
    """Add ng-hl, ng-hrvo and ng-orca if navground is installed (the entry point calls this)."""
    if importlib.util.find_spec("navground") is None:
        return
    for name, kind in BEHAVIORS.items():
        if name in METHODS:
            continue
        params = NavgroundOrcaParams if kind == "ORCA" else NavgroundParams
        register_method(name, _factory(kind), params=params,
                        summary=f"navground's {kind} behaviour (2WDiff, 0.1 m safety margin): its desired "
                        "velocity as the heading, its forward speed as v_des", kind="factory")
