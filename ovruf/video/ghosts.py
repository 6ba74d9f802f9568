"""Ghosts: what the methods saw of a trial run under a perception, drawn beside the truth.

A log of a trial under a perception (ovruf.perception) carries, beside the true poses, what its
method saw at each control step: seen_opp_pos, seen_opp_vel and seen_robot_pose. The replay draws
each seen opponent as a translucent disc of the opponent's radius, outlined, with its seen velocity
as an arrow, and the seen robot as a fainter outlined disc of the robot's radius with a stroke along
its seen heading. The truth stays as it is, so a ghost's offset from its body is the perception's error:
the delay's lag behind a moving opponent, the noise, a missed frame's prediction.

Each ghost floats just above the top face of the bodies it stands for: the top camera looks at
those faces, and at their height a ghost is never hidden by a body and sits where the body's top
would be, with the same parallax.
"""

from __future__ import annotations

import numpy as np

from ovruf.protocol import OPPONENT_RADIUS
from ovruf.video.overlay import RING_SEGMENTS

# magenta: apart from the red opponents, the blue robot, the green turf, the gold target and the
# built-in cases' colours
GHOST_RGB = (1.0, 0.3, 1.0)
GHOST_ALPHA = 0.35  # the disc's: the body under it shows through
ROBOT_GHOST_ALPHA = 0.2  # fainter: the robot's own pose is seen far better
VELOCITY_TIME = 1.0  # s: the arrow of a seen velocity reaches where it would take the opponent
ABOVE = 0.005  # m over a body's top face
GEOMS_PER_OPPONENT = 1 + RING_SEGMENTS + 3  # the disc, its outline, the arrow's shaft and head strokes
ROBOT_GEOMS = 1 + RING_SEGMENTS + 1  # the disc, its outline and its heading stroke
VISIBLE_GROUPS = 3  # geom groups 0-2 are drawn by default (mjvOption.geomgroup)


def has_ghosts(log) -> bool:
    """Whether the log says what its method saw (a trial run under a perception)."""
    return log.seen_opp_pos is not None or log.seen_robot_pose is not None


def ghost_geoms(logs) -> int:
    """The most overlay geoms the ghosts of one panel of `logs` add to a frame (0 without any)."""
    most = 0
    for lg in logs:
        n = GEOMS_PER_OPPONENT * lg.opp_pos.shape[1] if lg.seen_opp_pos is not None else 0
        most = max(most, n + (ROBOT_GEOMS if lg.seen_robot_pose is not None else 0))
    return most


def top_height(model, data, root_body: int) -> float:
    """The height (m) of the highest point of the visible geoms of the tree under `root_body`, as
    posed in `data` (after mj_forward): the corners of each geom's bounding box, in the world."""
    geoms = np.flatnonzero((model.body_rootid[model.geom_bodyid] == root_body)
                           & (model.geom_group < VISIBLE_GROUPS))
    if not len(geoms):
        return 0.0
    centre, half = model.geom_aabb[geoms, :3], model.geom_aabb[geoms, 3:]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    local = centre[:, None, :] + signs[None] * half[:, None, :]  # (g, 8, 3) in each geom's frame
    xmat = data.geom_xmat[geoms].reshape(-1, 3, 3)
    z = data.geom_xpos[geoms, None, 2] + np.einsum("gj,gcj->gc", xmat[:, 2, :], local)
    return float(z.max())


class Ghosts:
    """Draws the ghosts of one log row through an ovruf.video.overlay.Overlay.

    robot_z, opponent_z: the heights (m) of the robot's and the opponents' top faces; robot_radius:
    the robot's (m), when the log's meta does not say.
    """

    def __init__(self, robot_z: float, opponent_z: float, robot_radius: float):
        self.robot_z = float(robot_z) + ABOVE
        self.opponent_z = float(opponent_z) + ABOVE
        self.robot_radius = float(robot_radius)

    @classmethod
    def for_world(cls, world, data) -> Ghosts:
        """The heights of the world's robot and first opponent, as posed in `data` (after mj_forward)."""
        model = world.model
        robot = model.body("robot/" + world.robot.body).id
        opponent_z = 0.0
        if world.n_opponents:
            opponent_z = top_height(model, data, model.body("opp0/opponent").id)
        return cls(top_height(model, data, robot), opponent_z, world.robot.body_radius)

    def draw(self, ov, lg, i: int) -> None:
        """The ghosts of row i of log `lg` (nothing where it has no seen_* channels)."""
        width = 0.6 * ov.line_px
        if lg.seen_opp_pos is not None:
            radius = float(lg.meta.get("opponent_radius", OPPONENT_RADIUS))
            for j in range(lg.seen_opp_pos.shape[1]):
                self._outlined(ov, lg.seen_opp_pos[i, j], radius, GHOST_ALPHA, self.opponent_z)
                v = lg.seen_opp_vel[i, j] if lg.seen_opp_vel is not None else (0.0, 0.0)
                speed = float(np.hypot(v[0], v[1]))
                if speed * VELOCITY_TIME > 1e-3:  # a millimetre's arrow would be a dot
                    ov.arrow(lg.seen_opp_pos[i, j], v / speed, speed * VELOCITY_TIME, self.line_rgba,
                             width=width, z=self.opponent_z)
        if lg.seen_robot_pose is not None:
            x, y, heading = lg.seen_robot_pose[i]
            radius = float(lg.meta.get("robot_radius", self.robot_radius))
            self._outlined(ov, (x, y), radius, ROBOT_GHOST_ALPHA, self.robot_z)
            tip = (x + radius * np.cos(heading), y + radius * np.sin(heading))
            ov.line((x, y), tip, self.line_rgba, width=width, z=self.robot_z)

    line_rgba = (*GHOST_RGB, 1.0)

    def _outlined(self, ov, centre, radius: float, alpha: float, z: float) -> None:
        ov.disc(centre, radius, (*GHOST_RGB, alpha), z=z)
        ov.ring(centre, radius, self.line_rgba, width=0.6 * ov.line_px, z=z)
