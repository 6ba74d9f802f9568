"""The reference policy of an env: an attached MethodPolicy's offer for each slot's current state.

The env navigates every state it reads while a MethodPolicy (ovruf.envs.policy) is attached, as the
engine navigates every state it reads, the last included. For each slot it keeps the command
(F, v_des, case, obstacle) and the action that stands for it (float32, as the policy returns it).
An action given back unchanged applies the command itself, unrounded, so the episode is the
method's trial; `exact` says, per slot, whether every step so far was.
"""

from __future__ import annotations

import numpy as np

from ovruf.protocol import V_MAX
from ovruf.util.angles import wrap


class Reference:
    """The attached policy (None: none), the slots it drives, and its offer for each slot.

    driven (nsim,) bool: the slots the policy drives; exact (nsim,) bool: every step of the slot's
    episode so far applied the offer; offered (nsim, 2) float32: the action of the offer; F, v_des,
    case, obstacle: its command; tick: the observation the offer is for (-1: none).
    """

    def __init__(self, nsim: int, action_type: str, drive):
        self.nsim = nsim
        self.action_type = action_type
        self.drive = drive
        self.policy = None
        self.driven = np.zeros(nsim, dtype=bool)
        self.exact = np.zeros(nsim, dtype=bool)
        self.tick = -1
        self.offered = np.zeros((nsim, 2), dtype=np.float32)
        self.F = np.zeros((nsim, 2))
        self.v_des = np.zeros(nsim)
        self.case = np.zeros(nsim, dtype=np.int8)
        self.obstacle = np.full(nsim, -1, dtype=np.int8)

    def attach(self, policy) -> None:
        self.policy = policy
        self.driven = policy.slot_method >= 0
        self.tick = -1
        self.offered[:] = 0.0

    def start(self, slots: np.ndarray) -> None:
        """Episodes begin in slots: those the policy drives may be its trials (its methods restart)."""
        self.exact[slots] = self.driven[slots]
        if self.policy is not None:
            self.policy.initialize_episode(slots[self.driven[slots]])

    def matches(self, actions: np.ndarray, tick: int) -> np.ndarray:
        """(nsim,) bool: the slots whose action is the offer for the state of this tick."""
        if self.policy is None or self.tick != tick:
            return np.zeros(self.nsim, dtype=bool)
        return (actions == self.offered).all(axis=1) & self.driven

    def method_of(self, s: int):
        """The method that drove slot s's whole episode, or None."""
        return self.policy.method_of(s) if self.exact[s] and self.policy is not None else None

    def offer(self, state, tick: int, rows=None) -> None:
        """The policy navigates the state just read (of every slot, or of rows); its offer is the
        action that stands for that command."""
        sel = slice(None)
        if rows is not None:
            sel = rows
            state = state.take(rows)
        # under a perception the method navigates what it sees, and the drive reads the camera's
        # heading (TrialState.driven), as in ovruf trials
        F, v_des, case, obstacle = self.policy.navigate(state if state.seen is None else state.seen)
        if self.action_type == "heading":
            has = (F[:, 0] != 0.0) | (F[:, 1] != 0.0)
            theta = state.theta if state.seen is None else state.seen.theta
            e = np.where(has, wrap(np.arctan2(F[:, 1], F[:, 0]) - theta), 0.0)
            speed = np.where(has, v_des, 0.0) / V_MAX
            action = np.stack([e, np.minimum(np.maximum(speed, 0.0), 1.0)], axis=1)
        else:
            left, right = self.drive.preview(state.driven(), F, v_des, rows)
            share = np.stack([left, right], axis=1) / self.drive.torque_limit
            action = np.minimum(np.maximum(share, -1.0), 1.0)
        self.offered[sel] = action
        self.F[sel], self.v_des[sel] = F, v_des
        self.case[sel], self.obstacle[sel] = case, obstacle
        self.tick = tick

    def last_command(self, log: dict, r: int, s: int) -> None:
        """The command on slot s's last row r, never applied: the reference's, navigated from the
        state the episode ended on as ovruf trials navigates it, or none."""
        if self.exact[s] and self.policy is not None:
            log["F"][r, s], log["case"][r, s] = self.F[s], self.case[s]
            log["obstacle"][r, s] = self.obstacle[s]
        else:
            log["F"][r, s], log["case"][r, s], log["obstacle"][r, s] = 0.0, 0, -1
