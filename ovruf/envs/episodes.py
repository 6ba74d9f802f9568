"""Episode statistics of an env (EnvConfig's episode_statistics): the return, the length and the wall
time of each episode, given on the step that ends it as Gymnasium's RecordEpisodeStatistics and
Stable-Baselines3's Monitor give them.

    single env:  info["episode"] = {"r": float, "l": int, "t": float}
    vector env:  info["episode"] = {"r": (n,) float64, "l": (n,) int64, "t": (n,) float64} (0 where
                 no episode ended) and info["_episode"] = the (n,) mask of the sub-envs that ended

r is the sum of the episode's rewards in step order (the wrappers' own sum, to the bit), l its env
steps, t the wall-clock seconds since its reset, rounded to the microsecond (time.perf_counter, as
RecordEpisodeStatistics measures it). r and l are the same on any machine; t is not, and is in no record.
"""

from __future__ import annotations

import time

import numpy as np


class EpisodeStatistics:
    """The running episodes' return, length and start time, per slot."""

    def __init__(self, n: int):
        self.returns = np.zeros(n)
        self.lengths = np.zeros(n, dtype=np.int64)
        self.started = np.zeros(n)

    def start(self, slots) -> None:
        self.returns[slots] = 0.0
        self.lengths[slots] = 0
        self.started[slots] = time.perf_counter()

    def add(self, rewards, rows=None) -> None:
        """One env step's rewards, of every slot or of rows (a mask)."""
        if rows is None:
            self.returns += rewards
            self.lengths += 1
        else:
            self.returns[rows] += np.asarray(rewards)[rows]
            self.lengths[rows] += 1

    def episode(self, s: int) -> dict:
        """Slot s's ended episode, as a single env's info gives it."""
        t = round(float(time.perf_counter() - self.started[s]), 6)
        return {"r": float(self.returns[s]), "l": int(self.lengths[s]), "t": t}

    def episodes(self, ended: np.ndarray) -> dict:
        """The ended slots' episodes, batched as a vector env's info gives them."""
        t = np.round(time.perf_counter() - self.started, 6)
        return {"r": np.where(ended, self.returns, 0.0), "l": np.where(ended, self.lengths, 0),
                "t": np.where(ended, t, 0.0)}
