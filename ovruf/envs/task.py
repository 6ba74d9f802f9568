"""The protocol's task with its commands from outside: the env's two parts and its ProtocolTask.

The env steps ovruf's own ProtocolTask (ovruf.trial.task): the same scenes, opponents, controller, outcome
rules, logs and records as `ovruf trials`. Only where the command comes from differs, through two
parts: CommandNavigation hands the task the heading (or nothing) the env was given for each slot, and
CommandDrive turns it into wheel torques, through the Controller as TorqueDrive does, or passes
torques through. Each episode of a slot is a trial of that slot (trial index = slot).

The opponents part is the engine's own, of the env's opponent behaviour (ovruf.opponents.behaviors: scripted,
pursue, orca or a user's), built by behaviors.make_opponents as ProtocolTask builds it; RunningOpponents
only keeps from it the slots whose episode has ended, which the engine would no longer command.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ovruf.envs.seen import OncePerState
from ovruf.opponents.behaviors import OpponentSetup, make_opponents
from ovruf.trial.drive import TorqueDrive
from ovruf.trial.provider import draw_scene
from ovruf.trial.task import ProtocolTask, protocol_clock


class CommandNavigation:
    """The navigation part: what the env set for each slot this step (F for the log, v_des, case,
    obstacle), over every slot."""

    name = "commands"

    def __init__(self, nsim: int):
        self.F = np.zeros((nsim, 2))
        self.v_des = np.zeros(nsim)
        self.case = np.zeros(nsim, dtype=np.int8)
        self.obstacle = np.full(nsim, -1, dtype=np.int8)

    def initialize_episode(self, slots, methods) -> None:
        pass

    def end_episode(self, slot: int) -> None:
        pass

    def command(self, state):
        sel = getattr(state, "sel", None)
        if sel is None:  # what the methods see (a State): a single env's holds every slot, in order;
            # a team's the running robots' rows, its ids
            sel = slice(None) if len(state.ids) == len(self.F) else state.ids
        return self.F[sel], self.v_des[sel], self.case[sel], self.obstacle[sel]


class CommandDrive(TorqueDrive):
    """The drive part: per slot, a reference method's heading and speed through the Controller (as
    TorqueDrive, bit for bit), or the action's, a heading error and a speed, or its wheel torques."""

    name = "commands"

    def __init__(self, world, view, nsim: int, dt: float, controller_params=None, action_type="heading"):
        super().__init__(world, view, nsim, dt, controller_params)
        self.action_type = action_type
        self.exact = np.zeros(nsim, dtype=bool)  # the slot follows a reference method's F and v_des
        self.error = np.zeros(nsim)  # heading actions: the heading error (rad)
        self.torque = np.zeros((nsim, 2))  # torque actions: [left, right] (N m)

    @property
    def torque_limit(self) -> float:
        return float(self.controller.gains.torque_limit)

    def command(self, state, F, v_des, keep=None) -> None:
        # the env commands every slot (state.sel is all of them); only the slots it steps matter.
        # keep: the slots whose command is lost (a perception's), which keep their last torques
        # whatever the action, as TorqueDrive keeps a method's
        if keep is not None:
            last = self.tau_left[keep], self.tau_right[keep]
        exact = self.exact
        c = self.controller
        if exact.all():
            self.tau_left[:], self.tau_right[:] = c.torques(F, v_des, state.theta, state.omega, state.v,
                                                            self.dt)
        else:
            ref = np.flatnonzero(exact)
            own = np.flatnonzero(~exact)
            if len(ref):
                self.tau_left[ref], self.tau_right[ref] = c.torques(
                    F[ref], v_des[ref], state.theta[ref], state.omega[ref], state.v[ref], self.dt, ids=ref)
            if self.action_type == "heading":
                self.tau_left[own], self.tau_right[own] = c.torques_from_error(
                    self.error[own], v_des[own], state.omega[own], state.v[own], self.dt, ids=own)
            else:
                self.tau_left[own] = self.torque[own, 0]
                self.tau_right[own] = self.torque[own, 1]
        if keep is not None:
            self.tau_left[keep], self.tau_right[keep] = last
        self.view.set_wheel_torques(self.tau_left, self.tau_right)

    def preview(self, state, F, v_des, ids=None) -> tuple[np.ndarray, np.ndarray]:
        """The torques the Controller would give the slots ids (None: all) for F and v_des now, its
        integral left as it was (a reference method's torque action)."""
        c = self.controller
        saved = c.integral.copy()
        try:
            return c.torques(F, v_des, state.theta, state.omega, state.v, self.dt, ids=ids)
        finally:
            c.integral[:] = saved


class RunningOpponents:
    """The behaviour's opponents part, shown only the slots whose episode runs.

    The env's task acts on every slot at every step (a Gymnasium step commands all sub-envs), an ended
    one's too: it stands still (autoreset disabled) or starts again after this step's physics. The
    engine commands only its running trials, and a reactive part may hold nothing for an ended one
    (orca frees its simulator at end_episode), so the part sees the running rows alone, as the
    engine's rows, and an ended slot's servos keep their last setpoints (no physics steps it).
    """

    def __init__(self, part, nsim: int, k: int):
        self.part = part
        self.name = getattr(part, "name", "custom")
        self.running = np.zeros(nsim, dtype=bool)
        self.pos = np.zeros((nsim, k, 2))
        self.vel = np.zeros((nsim, k, 2))

    def initialize_episode(self, slots, scenes, seeds) -> np.ndarray:
        start = self.part.initialize_episode(slots, scenes, seeds)
        self.running[slots] = True
        return start

    def command(self, state):
        ids = state.ids
        running = self.running[ids]
        if running.all():
            pos, vel = self.part.command(state)
        else:
            pos, vel = self.pos[ids].copy(), self.vel[ids].copy()
            if running.any():
                pos[running], vel[running] = self.part.command(state.take(ids[running]))
        self.pos[ids], self.vel[ids] = pos, vel
        return pos, vel

    def end_episode(self, slot: int) -> None:
        self.running[slot] = False
        self.part.end_episode(slot)


class EpisodeScenes:
    """The env's scene provider: slot s runs trial s, whose spec is its current episode's (begin), and
    every episode draws its own scene (a setpoint table is shared only by the slots of one episode)."""

    def __init__(self, placeholder, nsim: int, k: int):
        self.specs = [placeholder] * nsim
        self.k = k
        self._episodes = 0

    def begin(self, slot: int, spec) -> None:
        self.specs[slot] = spec  # ProtocolTask tells the behaviour this spec's seed

    def spec(self, slot: int):
        return self.specs[slot]

    def name_method(self, slot: int, method) -> None:
        """The episode's record names this method (the reference drove every step of it)."""
        self.specs[slot] = dataclasses.replace(self.specs[slot], method=method)

    def scene(self, slot: int):
        self._episodes += 1
        return draw_scene(("episode", self._episodes), self.specs[slot], self.k)


class EnvTask(ProtocolTask):
    """ProtocolTask over the env's slots, each running one episode (a trial) at a time.

    start(slots, specs) begins the slots' episodes: spec i is the TrialSpec of slots[i] (its driver
    as the method, its seed, its scene, the env's opponent behaviour). Every episode draws its own
    scene, and its behaviour part is told its seed (orca's draws, PCG64([seed, 1])), as its perception
    stage is (PCG64([seed, 2])), asked once per state of a slot (ovruf.envs.seen).
    placeholder: a TrialSpec with the env's behaviour and perception, which build the parts.
    """

    def __init__(self, world, view, nsim: int, placeholder, controller_params=None, action_type="heading"):
        _, dt, _, t_grid = protocol_clock(world)
        k = int(world.n_opponents)
        behavior = placeholder.opponent_behavior
        opponents = make_opponents(behavior, OpponentSetup(nsim, k, dt, t_grid))
        super().__init__(world, view, [placeholder] * nsim, nsim, controller_params=controller_params,
                         navigation=CommandNavigation(nsim), opponents=RunningOpponents(opponents, nsim, k),
                         drive=CommandDrive(world, view, nsim, dt, controller_params, action_type),
                         scenes=EpisodeScenes(placeholder, nsim, k), behavior=behavior,
                         perception=placeholder.perception)
        if self.stage is not None:
            self.stage = self.parts["perception"] = OncePerState(self.stage, nsim)

    def start(self, slots: np.ndarray, specs) -> None:
        for s, spec in zip(slots.tolist(), specs, strict=True):
            self.scenes.begin(s, spec)
        self.initialize_episode(slots, slots)

    def last_command(self, state, slot: int) -> None:
        """The engine commands the state a trial ends on too (never applied): a perception's draw of
        whether that command is lost counts in the record, as it does in ovruf trials'."""
        if self.stage is not None:
            self.stage.command_lost(state.take(np.array([slot])))

    def abandon(self, slot: int) -> None:
        """The slot's episode stops unfinished (a reset): free what it held, keep no record."""
        self.end_episode(slot)
        self.trial_scene.pop(slot, None)
