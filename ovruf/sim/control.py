"""Field heading and desired speed to the two wheel torques (docs/protocol.md, "The controller").

A PD loop on heading and a PI loop on forward speed, each with a feed-forward that cancels the wheel
joints' own damping. The gains follow from the compiled robot (wheel radius rho, track width b, mass m,
yaw inertia I_z), so that a custom robot works untuned:

    yaw:      I_z omega_dot = (tau_R - tau_L) b / (2 rho) = tau_d b / rho
    forward:  m v_dot       = (tau_R + tau_L) / rho       = 2 tau_s / rho

Placing the heading loop's poles at omega_n with damping zeta, and the speed loop's at 1 / tau_v, gives
K_theta = I_z rho omega_n^2 / b, K_omega = 2 zeta omega_n I_z rho / b, K_v = m rho / (2 tau_v),
K_i = K_v / T_i. Everything is vectorised over the n lock-stepped trials; only the speed integral is
state, one entry per trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ovruf.errors import quote
from ovruf.protocol import V_MAX
from ovruf.sim import kernels
from ovruf.util import jit

# docs/methods.md's wrap, into (-pi, pi]: a target straight behind (e = pi) turns the robot the same
# way in the speed law and here
from ovruf.util.angles import wrap

# Acceleration and top speed the default torque limit must afford (docs/protocol.md):
# m 3 rho / 2 + c_w 0.7 / rho.
DEFAULT_ACCELERATION = 3.0  # m/s^2
TOP_SPEED = V_MAX  # m/s

# Share of the torque limit the speed integral may command on its own (anti-windup clamp).
INTEGRAL_TORQUE_SHARE = 0.5


def _check_positive(name: str, value: float | None, allow_none: bool = False,
                    allow_zero: bool = False) -> None:
    if value is None:
        if allow_none:
            return
        raise ValueError(f"{name}: must be given")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name}: must be a number, got {quote(value)}")
    if not math.isfinite(value):
        raise ValueError(f"{name}: must be finite, got {quote(value)}")
    if value < 0 or (value == 0 and not allow_zero):
        raise ValueError(f"{name}: must be {'>= 0' if allow_zero else '> 0'}, got {quote(value)}")


@dataclass(frozen=True)
class ControllerParams:
    """Design targets of the controller; any gain given here overrides the derived one.

    omega_n (rad/s) and zeta place the heading loop's poles, tau_v (s) is the speed loop's time
    constant, T_i (s) its integral time. integral_limit (m, a bound on the integral of the speed error)
    and torque_limit (N m per wheel) default to values derived from the robot: the integral may
    command at most half the torque limit, and the limit is the robot's own (its actuatorfrcrange).
    damping_feedforward=False drops the c_w terms, to show what they are for.
    """

    omega_n: float = 20.0
    zeta: float = 0.9
    tau_v: float = 0.1
    T_i: float = 0.5
    K_theta: float | None = None
    K_omega: float | None = None
    K_v: float | None = None
    K_i: float | None = None
    integral_limit: float | None = None
    torque_limit: float | None = None
    damping_feedforward: bool = True

    def __post_init__(self) -> None:
        for name in ("omega_n", "zeta", "tau_v", "T_i"):
            _check_positive(name, getattr(self, name))
        for name in ("K_theta", "K_omega", "K_v", "K_i"):
            _check_positive(name, getattr(self, name), allow_none=True, allow_zero=True)
        for name in ("integral_limit", "torque_limit"):
            _check_positive(name, getattr(self, name), allow_none=True)
        if not isinstance(self.damping_feedforward, bool):
            raise ValueError(f"damping_feedforward: must be true or false, got "
                             f"{quote(self.damping_feedforward)}")


@dataclass(frozen=True)
class Gains:
    """The gains and limits a Controller runs with, resolved from params and the robot."""

    K_theta: float  # N m / rad
    K_omega: float  # N m s / rad
    K_v: float  # N m s / m
    K_i: float  # N m / m
    wheel_radius: float  # m
    track_width: float  # m
    wheel_damping: float  # N m s / rad
    torque_limit: float  # N m
    integral_limit: float  # m


def default_torque_limit(mass: float, wheel_radius: float, wheel_damping: float) -> float:
    """Torque per wheel enough for 3 m/s^2 at top speed: m 3 rho / 2 + c_w 0.7 / rho (N m)."""
    return mass * DEFAULT_ACCELERATION * wheel_radius / 2.0 + wheel_damping * TOP_SPEED / wheel_radius


def resolve_gains(robot_info, params: ControllerParams | None = None) -> Gains:
    """Gains from the robot's compiled quantities (a RobotInfo or anything with its fields)."""
    params = params or ControllerParams()
    rho = float(robot_info.wheel_radius)
    b = float(robot_info.track_width)
    m = float(robot_info.mass)
    I_z = float(robot_info.yaw_inertia)
    c_w = float(robot_info.wheel_damping or 0.0)
    for name, value in (("wheel_radius", rho), ("track_width", b), ("mass", m), ("yaw_inertia", I_z)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: the robot's {name} must be > 0 to derive gains, got {quote(value)}")
    if not (math.isfinite(c_w) and c_w >= 0):
        raise ValueError(f"wheel_damping: must be >= 0, got {quote(c_w)}")
    if params.torque_limit is not None:
        tau_max = float(params.torque_limit)
    elif getattr(robot_info, "torque_limit", None) is not None:
        tau_max = float(robot_info.torque_limit)
    else:
        tau_max = default_torque_limit(m, rho, c_w)
    if not (math.isfinite(tau_max) and tau_max > 0):
        raise ValueError(f"torque_limit: must be > 0, got {quote(tau_max)}")

    def pick(override: float | None, derived: float) -> float:
        return float(derived if override is None else override)

    K_theta = pick(params.K_theta, I_z * rho * params.omega_n**2 / b)
    K_omega = pick(params.K_omega, 2.0 * params.zeta * params.omega_n * I_z * rho / b)
    K_v = pick(params.K_v, m * rho / (2.0 * params.tau_v))
    K_i = pick(params.K_i, K_v / params.T_i)
    if params.integral_limit is not None:
        integral_limit = float(params.integral_limit)
    elif K_i > 0:
        integral_limit = INTEGRAL_TORQUE_SHARE * tau_max / K_i
    else:
        integral_limit = 0.0
    return Gains(
        K_theta=K_theta,
        K_omega=K_omega,
        K_v=K_v,
        K_i=K_i,
        wheel_radius=rho,
        track_width=b,
        wheel_damping=c_w if params.damping_feedforward else 0.0,
        torque_limit=tau_max,
        integral_limit=integral_limit,
    )


def _clip(x, lo, hi):
    # np.clip's values (NaN stays NaN) for lo <= hi, without its Python-level wrapper: the engine
    # calls four of these every control step
    return np.minimum(np.maximum(x, lo), hi)


class Controller:
    """The heading PD and speed PI loops for n trials at once; the speed integral is per trial."""

    def __init__(self, robot_info, params: ControllerParams | None = None, n: int = 1):
        if int(n) < 1:
            raise ValueError(f"n: must be >= 1, got {quote(n)}")
        self.params = params or ControllerParams()
        self.gains = resolve_gains(robot_info, self.params)
        self.n = int(n)
        self.integral = np.zeros(self.n)
        # the compiled law (ovruf.sim.kernels.control_law, the same bits), unless OVRUF_NUMBA=0
        self.compiled = jit.ENABLED
        g = self.gains
        self._gains = np.array([g.K_theta, g.K_omega, g.K_v, g.K_i, g.wheel_radius, g.track_width,
                                g.wheel_damping, g.torque_limit, g.integral_limit])
        self._all = np.zeros(0, dtype=np.int64)

    def reset(self, ids=None) -> None:
        """Trials ids start again: their speed integral is cleared (None: all of them)."""
        if ids is None:
            self.integral[:] = 0.0
        else:
            self.integral[np.asarray(ids)] = 0.0

    def torques(self, F, v_des, theta, omega, v, dt, ids=None) -> tuple[np.ndarray, np.ndarray]:
        """Wheel torques (left, right), N m, for the trials ids (None: all n, in order).

        F (m, 2) is the field direction (any length; zero means "no heading": hold the current one and
        stop), v_des (m,) m/s, theta (m,) yaw, omega (m,) yaw rate, v (m,) forward speed, dt the
        control period (s). Only the trials ids advance their integral.
        """
        F = np.asarray(F, dtype=float)
        theta = np.asarray(theta, dtype=float)
        if self.compiled and F.ndim == 2 and F.shape[1] == 2 and theta.shape == (len(F),):
            args = self._kernel_args(len(F), v_des, omega, v, dt, ids)
            if args is not None:
                # numpy's arctan2 (the kernel cannot give its bits), the rest in the kernel
                angle = np.arctan2(F[:, 1], F[:, 0])
                return kernels.control_law(angle, theta, F, True, *args)
        has_heading = (F[..., 0] != 0.0) | (F[..., 1] != 0.0)
        e = np.where(has_heading, wrap(np.arctan2(F[..., 1], F[..., 0]) - theta), 0.0)
        v_des = np.where(has_heading, np.asarray(v_des, dtype=float), 0.0)
        return self.torques_from_error(e, v_des, omega, v, dt, ids)

    def torques_from_error(self, e, v_des, omega, v, dt, ids=None) -> tuple[np.ndarray, np.ndarray]:
        """torques() given the heading error e (m,) in (-pi, pi] rather than a heading: for a caller
        that commands a heading relative to the robot (ovruf.envs), whose error is then exact."""
        if self.compiled and np.ndim(e) == 1:
            e = np.asarray(e, dtype=float)
            args = self._kernel_args(len(e), v_des, omega, v, dt, ids)
            if args is not None:
                return kernels.control_law(e, e, _NO_F, False, *args)
        g = self.gains
        omega = np.asarray(omega, dtype=float)
        v = np.asarray(v, dtype=float)
        tau_max = g.torque_limit
        rho, b, c_w = g.wheel_radius, g.track_width, g.wheel_damping
        tau_d = g.K_theta * e - g.K_omega * omega + c_w * omega * b / (2.0 * rho)
        # turning first: it gets up to the whole limit, the speed loop what is left
        tau_d = _clip(tau_d, -tau_max, tau_max)
        room = tau_max - np.abs(tau_d)

        integral = self.integral if ids is None else self.integral[ids]
        error = v_des - v
        proposed = _clip(integral + error * dt, -g.integral_limit, g.integral_limit)
        tau_s_raw = g.K_v * error + g.K_i * proposed + c_w * v_des / rho
        tau_s = _clip(tau_s_raw, -room, room)
        # anti-windup (conditional integration): while the speed torque saturates the way the error
        # pushes, the integral holds its value
        winding = (tau_s_raw != tau_s) & (np.sign(error) == np.sign(tau_s_raw))
        integral = np.where(winding, _clip(integral, -g.integral_limit, g.integral_limit), proposed)
        if ids is None:
            self.integral[:] = integral
        else:
            self.integral[ids] = integral
        return tau_s - tau_d, tau_s + tau_d

    def _kernel_args(self, m, v_des, omega, v, dt, ids):
        """control_law's arguments after the heading (float64 rows, the integral, the ids), or None
        where the kernel does not apply: scalars to broadcast, ids that are not m indices (the numpy
        law then answers, or raises as it always has)."""
        rows = []
        for a in (v_des, omega, v):
            a = np.asarray(a, dtype=float)
            if a.shape != (m,):
                return None
            rows.append(a)
        if ids is None:
            if m != self.n:
                return None
            ids = self._all
        else:
            ids = np.asarray(ids)
            if ids.shape != (m,) or ids.dtype.kind not in "iu":
                return None
            ids = ids.astype(np.int64, copy=False)
        return (*rows, float(dt), self.integral, ids, self._gains)


_NO_F = np.zeros((0, 2))
