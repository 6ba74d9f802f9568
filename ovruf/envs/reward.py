"""The reward of an env step (RewardParams, docs/envs.md "Reward"), over every slot at once."""

from __future__ import annotations

import numpy as np


def _distance(state) -> np.ndarray:
    return np.hypot(state.T[:, 0] - state.H[:, 0], state.T[:, 1] - state.H[:, 1])


class Reward:
    """progress * (distance before - distance after) - time * dt, plus the outcome's terminal reward
    on the step that ends an episode; distance: each slot's robot centre to its target (m)."""

    def __init__(self, params, nsim: int, dt: float):
        self.params = params
        self.dt = dt
        self.terminal = params.terminal()
        self.distance = np.zeros(nsim)

    def start(self, slots: np.ndarray, state) -> None:
        """The distances of the slots whose episodes have just been observed at their start."""
        self.distance[slots] = _distance(state)[slots]

    def step(self, state, stepping: np.ndarray, outcomes: dict[int, str]) -> np.ndarray:
        """The rewards of a step that led to state; stepping: the slots that stepped (the others get
        0); outcomes: {slot: outcome} of the episodes that ended on it."""
        now = _distance(state)
        p = self.params
        reward = p.progress * (self.distance - now) - p.time * self.dt
        reward[~stepping] = 0.0
        for s, outcome in outcomes.items():
            reward[s] += self.terminal.get(outcome, 0.0)
        self.distance = now
        return reward
