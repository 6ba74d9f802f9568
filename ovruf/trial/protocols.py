"""The typed seams of a trial: the shapes of a task's parts, of its scene provider and of an outcome
rule (typing.Protocol: any class with these methods fits, no base class needed).

Every part has the same three hooks, over the engine's rows (numpy over slots, no loop over trials):

    initialize_episode(slots, ...)   # trials start in these (sorted) slots
    command(state, ...)              # this control step's command of the state's rows
    end_episode(slot)                # the slot's trial ended: free what it held

`state` is a TrialState (ovruf.trial.task) over the active rows.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class NavigationPart(Protocol):
    """What the robot is told: a heading F and a speed, per row. methods: the index of each
    started slot's method (ProtocolTask's list of the specs' methods)."""

    name: str

    def initialize_episode(self, slots: np.ndarray, methods: np.ndarray) -> None: ...

    def command(self, state) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """F (m, 2), v_des (m,), case (m,) int8, obstacle (m,): -1 or the opponent it answered."""
        ...

    def end_episode(self, slot: int) -> None: ...


@runtime_checkable
class OpponentsPart(Protocol):
    """What the opponents do (ovruf.opponents.behaviors). scenes: each started slot's Scene (the
    scenes of one seed are one object), seeds: their trials' seeds. initialize_episode returns the
    opponents' start positions (len(slots), K, 2)."""

    name: str

    def initialize_episode(self, slots: np.ndarray, scenes: list, seeds: np.ndarray) -> np.ndarray: ...

    def command(self, state) -> tuple[np.ndarray, np.ndarray]:
        """The opponents' target positions and velocities, (m, K, 2) each."""
        ...

    def end_episode(self, slot: int) -> None: ...


@runtime_checkable
class DrivePart(Protocol):
    """How a heading and a speed move the robot (ovruf.trial.drive). log_power(ctx) writes the
    power of the hold that has just ended on its row; finish_log(log) completes a trial's log."""

    name: str

    def initialize_episode(self, slots: np.ndarray) -> None: ...

    def command(self, state, F: np.ndarray, v_des: np.ndarray, keep: np.ndarray | None = None) -> None:
        """keep (m,) bool, given only under a perception that loses commands: rows that keep the
        torques of their last command."""
        ...

    def end_episode(self, slot: int) -> None: ...

    def log_power(self, ctx) -> None: ...

    def finish_log(self, log: dict) -> None: ...


@runtime_checkable
class SceneProvider(Protocol):
    """Where a task's trials come from (ovruf.trial.provider): trial i's spec, and its Scene (asked
    once, when the trial starts)."""

    def spec(self, i: int): ...

    def scene(self, i: int): ...


class OutcomeRule(Protocol):
    """An outcome's rule (ovruf.trial.outcomes): the rows of the state whose trial ends this way,
    (m,) bool (or anything numpy reads as one)."""

    def __call__(self, state) -> np.ndarray: ...
