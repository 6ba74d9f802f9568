"""render_mode="rgb_array": the episode so far drawn as one panel of `ovruf render`; "human": MuJoCo's
viewer on the env's own MjData, as `ovruf view` shows a live trial.

The same top camera, trail coloured by case, heading arrow, target, rings and text as
ovruf.video.render.ComparisonRenderer, which draws it: one renderer for the env's life, shown the
episode's log as it grows (the renderer replays logs and never steps physics). The window draws the
same overlays (ovruf.viewer.window).
"""

from __future__ import annotations

import json

import numpy as np

from ovruf.protocol import TIME_LIMIT
from ovruf.video.render import (
    OPP_TRAIL_STEP,
    TRAIL_STEP,
    ComparisonRenderer,
    TrialLog,
    _trail_vertices,
    trail_rgba,
)
from ovruf.viewer.window import FollowWindow

# The trails' vertices are counted when the renderer is made, and a scene holds a fixed number of
# geoms: room for a robot driving 1.5 m/s and opponents 1 m/s for the whole time limit
ROBOT_TRAIL_CAPACITY = int(1.5 * TIME_LIMIT / TRAIL_STEP)
OPPONENT_TRAIL_CAPACITY = int(1.0 * TIME_LIMIT / OPP_TRAIL_STEP)


def _capacity_log(k: int) -> dict:
    """A log whose trails have as many vertices as an episode's can: what sizes the scene."""
    n = max(ROBOT_TRAIL_CAPACITY, OPPONENT_TRAIL_CAPACITY) + 1
    t = np.arange(n) * 0.01
    x = np.arange(n, dtype=float)
    pose = np.zeros((n, 3))
    pose[:ROBOT_TRAIL_CAPACITY + 1, 0] = x[:ROBOT_TRAIL_CAPACITY + 1] * TRAIL_STEP * 1.01
    opp = np.zeros((n, k, 2))
    m = OPPONENT_TRAIL_CAPACITY + 1
    opp[:m, :, 0] = (x[:m] * OPP_TRAIL_STEP * 1.01)[:, None]
    return {"t": t, "robot_pose": pose, "opp_pos": opp, "case": np.zeros(n, dtype=np.int8),
            "target": np.zeros(2), "meta": {}}


def render_slots(env, slots) -> list[np.ndarray] | None:
    """env.render() of an ovruf env (single or vector): the frames of its slots' episodes so far, or
    None unless render_mode is "rgb_array". The env's renderer is made on first use."""
    if env.render_mode != "rgb_array":
        return None
    core = env.core
    if core.state is None:
        raise RuntimeError("render: call reset() first")
    if env._renderer is None:
        env._renderer = EpisodeRenderer(core.world, env.render_size)
    frames = []
    for s in slots:
        ended = core.ended.get(s)
        frames.append(env._renderer.frame(core.episode_log(s), None if ended is None else ended.outcome))
    return frames


def render_human(env) -> None:
    """The env's episode so far in MuJoCo's viewer, paced to the wall clock (FollowWindow)."""
    core = env.core
    if core.state is None:
        raise RuntimeError("render: call reset() first")
    if env._renderer is None:
        env._renderer = FollowWindow(core.world, core.batch)
    ended = core.ended.get(0) is not None

    def log():
        log = core.episode_log(0)
        method = core.reference.method_of(0)
        if not ended and method is not None:  # the radii the engine writes into an ended log's meta
            r, R = method.rings
            log = {**log, "meta": {**_meta(log), "r": r, "R": R}}
        return TrialLog.load(log)

    env._renderer.show(log, float(core.ctx.step[0]) * core.dt, ended)


class EpisodeRenderer:
    def __init__(self, world, size=(480, 384)):
        self.renderer = ComparisonRenderer(world, [_capacity_log(world.n_opponents)], panel=size)
        self.panel = self.renderer.panels[0]

    def frame(self, log: dict, outcome: str | None) -> np.ndarray:
        """The panel at the log's last row; with its outcome once the episode has ended."""
        if outcome is not None:
            log = {**log, "meta": {**_meta(log), "outcome": outcome}}
        lg = TrialLog.load(log)
        p = self.panel
        p.log = lg
        p.trail_rows = _trail_vertices(lg.robot_pose[:, :2], TRAIL_STEP)
        p.trail_rgba = trail_rgba(lg, p.trail_rows)
        p.opp_samples = [_trail_vertices(lg.opp_pos[:, j], OPP_TRAIL_STEP)
                         for j in range(lg.opp_pos.shape[1])]
        i = len(lg.t) - 1
        self.renderer._draw_panel(p, i, float(lg.t[i]), outcome is not None)
        return self.renderer.frame.copy()

    def close(self) -> None:
        self.renderer.close()


def _meta(log: dict) -> dict:
    meta = log.get("meta", {})
    if isinstance(meta, np.ndarray):
        meta = json.loads(str(meta))
    return dict(meta)
