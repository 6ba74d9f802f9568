"""Opponents that keep goal: a user's opponent behaviour, as a plugin file.

    ovruf trials --plugin examples/plugins/keeper.py --opponent-behavior keeper --methods ruf,ovruf

Each opponent slides along its own start's x toward the robot's current y, at most at the speed of
its scene's first segment, like a keeper shadowing a striker. It is an opponents part
(docs/internals.md, "Opponent behaviours"): hooks over every running trial at once, the servo setpoint
integrated here (it moves on at the commanded velocity between control steps).
"""

import numpy as np

import ovruf


class Keepers:
    name = "keeper"

    def __init__(self, setup):
        self.dt = setup.dt
        self.setpoint = np.zeros((setup.nsim, setup.k, 2))
        self.speed = np.zeros((setup.nsim, setup.k))

    def initialize_episode(self, slots, scenes, seeds):
        m, k = len(slots), self.setpoint.shape[1]
        start = np.array([[path.start for path in s.scenario.opponents] for s in scenes]).reshape(m, k, 2)
        speed = [[np.hypot(*path.segments[0].velocity) if path.segments else 0.0
                  for path in s.scenario.opponents] for s in scenes]
        self.setpoint[slots] = start
        self.speed[slots] = np.reshape(speed, (m, k))
        return start

    def command(self, state):
        pos = self.setpoint[state.sel].copy()  # sel may be a slice: copy before moving the setpoint on
        cap = self.speed[state.sel]
        vy = np.clip((state.H[:, None, 1] - pos[..., 1]) / self.dt, -cap, cap)
        vel = np.stack((np.zeros_like(vy), vy), axis=-1)
        self.setpoint[state.sel] = pos + vel * self.dt
        return pos, vel


ovruf.register_behavior("keeper", Keepers, summary="each opponent slides along its x toward the robot's y")
