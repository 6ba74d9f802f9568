"""The drive part of a task: the robot's wheels under torque, from a heading and a speed.

`TorqueDrive` is the protocol's differential drive: the Controller (a PD loop on heading, a PI loop
on speed, docs/protocol.md) over all active slots at once, its torques held for a control step, and the
wheels' power logged for the energy metric.

    initialize_episode(slots)            # after the reset: the controller's integral, the wheels
    log_power(ctx)                       # the power of the hold that has just ended, on its row
    command(state, F, v_des, keep=None)  # the wheel torques of every active slot, into the batch;
                                         # keep (m,) bool: rows whose command is lost keep the last
    end_episode(slot)                    # the slot's trial ended (nothing is held per trial)
"""

from __future__ import annotations

import numpy as np

from ovruf.sim.control import Controller
from ovruf.trial import kernels


class TorqueDrive:
    """Differential drive under torque: the Controller's wheel torques; the wheels' mean power."""

    name = "torque"

    def __init__(self, world, view, nsim: int, dt: float, controller_params=None):
        self.view = view
        self.nsim = nsim
        self.dt = dt
        self.controller = Controller(world.robot, controller_params, nsim)
        self.tau_left = np.zeros(nsim)
        self.tau_right = np.zeros(nsim)
        # the wheels' work over each hold: a torque held for a control step does |tau| |d angle| of
        # work on a wheel that does not reverse within it, the exact integral of |tau omega| dt
        self.wheel_angle = np.zeros((nsim, 2))  # at the last control step

    def initialize_episode(self, slots) -> None:
        self.tau_left[slots] = 0.0
        self.tau_right[slots] = 0.0
        self.wheel_angle[slots] = self.view.wheel_angles()[slots]
        self.controller.reset(slots)

    def log_power(self, ctx) -> None:
        # Written for every slot: the rows of a slot that did not step in the hold belong to no
        # running trial (one that ended was copied out, one that started begins at the next row),
        # and a fresh slot's angle has not moved
        angle = self.view.wheel_angles()
        if self.controller.compiled and angle.dtype == np.float64:
            power = ctx.log["power"]
            kernels.wheel_power(angle, self.wheel_angle, self.tau_left, self.tau_right, self.dt, power,
                                 ctx.prev_row % len(power))
            return
        turned = np.abs(angle - self.wheel_angle)
        ctx.log["power"][ctx.prev_row] = (
            np.abs(self.tau_left) * turned[:, 0] + np.abs(self.tau_right) * turned[:, 1]) / self.dt
        self.wheel_angle = angle

    def command(self, state, F, v_des, keep=None) -> None:
        # every active slot's torques, those that end now included: they never step with them (a
        # slot is reset before its next trial), so only the stepping ones' torques matter
        full = state.m == self.nsim
        tl, tr = self.controller.torques(F, v_des, state.theta, state.omega, state.v, self.dt,
                                         ids=None if full else state.ids)
        if keep is not None:  # a lost command: the wheels keep the last torques the robot received
            tl = np.where(keep, self.tau_left[state.sel], tl)
            tr = np.where(keep, self.tau_right[state.sel], tr)
        self.tau_left[state.sel] = tl
        self.tau_right[state.sel] = tr
        self.view.set_wheel_torques(self.tau_left, self.tau_right)

    def end_episode(self, slot: int) -> None:
        pass

    @staticmethod
    def finish_log(log: dict) -> None:
        """The last row's command is never applied: its power is 0 (the row holds a slot's old power)."""
        log["power"][-1] = 0.0
