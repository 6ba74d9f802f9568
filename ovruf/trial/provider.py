"""Where a task's trials come from: each trial's spec and its scene (a ProtocolTask's scene provider).

A provider answers two questions about trial i, the index the engine's hooks carry:

    spec(i) -> TrialSpec    # its method, seed, scenario (None: the protocol's draw of the seed)
    scene(i) -> Scene       # its scene, asked once, when the trial starts

`SpecScenes`, the engine's, serves a fixed list of specs and draws each scene once for the trials
that share it (the methods compared on one seed). The Gymnasium env gives a ProtocolTask its own
(ovruf.envs.task.EpisodeScenes): a slot's spec changes with every episode.
"""

from __future__ import annotations

import math

import numpy as np


class Scene:
    """A trial's scene, shared by the trials that run it (the methods compared on one seed): the
    Scenario, start S, target T, start yaw, and what the parts prepared from it (parts[name])."""

    __slots__ = ("key", "scenario", "S", "T", "yaw", "parts")

    def __init__(self, key, scenario, S, T, yaw):
        self.key, self.scenario, self.S, self.T, self.yaw = key, scenario, S, T, yaw
        self.parts: dict = {}


def draw_scene(key, spec, k: int) -> Scene:
    """The Scene of spec (its Scenario, or the protocol's draw of its seed) in a world of k opponents;
    a ValueError if the scenario has another opponent count."""
    sc = spec.resolved_scenario()
    if sc.n_opponents != k:
        raise ValueError(f"scenario {sc.name!r}: {sc.n_opponents} opponents, the world has {k}")
    S = np.asarray(sc.start, dtype=float)
    T = np.asarray(sc.target, dtype=float)
    return Scene(key, sc, S, T, math.atan2(T[1] - S[1], T[0] - S[0]))


class SpecScenes:
    """The trials of a fixed list of specs. A scene is a function of the seed (protocol) or the spec's
    own Scenario object: it is drawn once, and kept until the last trial using it starts."""

    def __init__(self, specs, k: int):
        self.specs = specs
        self.k = k
        self.key = [("seed", int(sp.seed)) if sp.scenario is None else ("scene", id(sp.scenario))
                    for sp in specs]
        self.uses: dict = {}
        for key in self.key:
            self.uses[key] = self.uses.get(key, 0) + 1
        self._scenes: dict = {}  # key -> [Scene, trials that took it]

    def spec(self, i: int):
        return self.specs[i]

    def scene(self, i: int) -> Scene:
        key = self.key[i]
        entry = self._scenes.get(key)
        if entry is None:
            entry = self._scenes[key] = [draw_scene(key, self.specs[i], self.k), 0]
        entry[1] += 1
        if entry[1] == self.uses[key]:
            del self._scenes[key]
        return entry[0]
