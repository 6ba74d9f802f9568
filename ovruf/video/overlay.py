"""Drawing over MuJoCo's picture of the field: the camera that looks down on it, and overlay geoms
(lines, arrows, rings, discs) appended to a renderer's scene after update_scene, their colours
corrected for the scene's lights."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco's first import fixes the GL backend

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

RING_SEGMENTS = 32
OVERLAY_Z = 0.004  # m above the floor, under the bodies


def top_camera(model) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "top")
    if cid < 0:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) or "" for i in range(model.ncam)]
        tops = [i for i, n in enumerate(names) if n.endswith("top")]
        cid = tops[0] if tops else -1
    if cid >= 0:
        cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        cam.fixedcamid = cid
    else:
        # No top camera in a user's world: look straight down on the 5 x 4 m field.
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = (0.0, 0.0, 0.0)
        cam.distance = 6.5
        cam.azimuth = 90.0
        cam.elevation = -90.0
    return cam


class Overlay:
    """Appends overlay geoms to an MjvScene after update_scene (which resets scene.ngeom)."""

    _EYE = np.eye(3).ravel()

    def __init__(self, scene: mujoco.MjvScene, line_px: float, line_gain: float = 1.0):
        self.scene = scene
        self.line_px = float(line_px)
        # Lines are lit like surfaces facing the lights, so MuJoCo brightens them by a fixed factor
        # (2x under the default lights); dividing it out makes a line show its case's true colour.
        self.line_gain = max(float(line_gain), 1e-3)
        self._rgba = np.ones(4)
        ang = np.linspace(0.0, 2.0 * np.pi, RING_SEGMENTS + 1)
        self.circle = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        self._a = np.zeros(3)
        self._b = np.zeros(3)
        self._size = np.zeros(3)
        self._pos = np.zeros(3)

    @staticmethod
    def _flat(g) -> None:
        # Overlays are annotations, not objects: unlit colour, no highlight, no reflection.
        g.emission = 0.25
        g.specular = 0.0
        g.shininess = 0.0
        g.reflectance = 0.0
        g.castshadow = 0

    def _next(self):
        s = self.scene
        if s.ngeom >= s.maxgeom:
            return None
        g = s.geoms[s.ngeom]
        s.ngeom += 1
        return g

    def line(self, p, q, rgba, width=None, z=OVERLAY_Z):
        g = self._next()
        if g is None:
            return
        c = self._rgba
        c[:3] = rgba[:3]
        c[:3] /= self.line_gain
        np.minimum(c, 1.0, out=c)
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, self._size, self._pos, self._EYE, c)
        self._flat(g)
        self._a[0], self._a[1], self._a[2] = p[0], p[1], z
        self._b[0], self._b[1], self._b[2] = q[0], q[1], z
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, self.line_px if width is None else width,
                             self._a, self._b)

    def polyline(self, pts, rgba, width=None, z=OVERLAY_Z):
        """Segments between consecutive points; `rgba` one colour, or one row per segment."""
        rows = np.ndim(rgba) == 2
        for i in range(len(pts) - 1):
            self.line(pts[i], pts[i + 1], rgba[i] if rows else rgba, width, z)

    def arrow(self, start, direction, length, rgba, width=None, z=OVERLAY_Z):
        """A flat arrow: shaft and two head strokes, all lines."""
        tip = start + length * direction
        self.line(start, tip, rgba, width, z)
        c, s = np.cos(2.6), np.sin(2.6)  # head strokes 149 degrees off the shaft
        for sign in (1.0, -1.0):
            back = (c * direction[0] - sign * s * direction[1], sign * s * direction[0] + c * direction[1])
            self.line(tip, (tip[0] + 0.25 * length * back[0], tip[1] + 0.25 * length * back[1]), rgba,
                      width, z)

    def ring(self, center, radius, rgba, width=None, z=OVERLAY_Z):
        pts = center + radius * self.circle
        for i in range(RING_SEGMENTS):
            self.line(pts[i], pts[i + 1], rgba, width, z)

    def disc(self, center, radius, rgba, z=OVERLAY_Z):
        g = self._next()
        if g is None:
            return
        self._size[:] = (radius, radius, 0.001)
        self._pos[:] = (center[0], center[1], z)
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CYLINDER, self._size, self._pos, self._EYE, rgba)
        self._flat(g)
        self._size[:] = 0.0
        self._pos[:] = 0.0


def line_gain(renderer: mujoco.Renderer, model, camera, line_px: float) -> float:
    """How much the scene's lights brighten an overlay line: one calibration render at start-up.

    A mid-grey line is drawn across the field centre; the ratio of its rendered colour to its rgba is
    the gain (1 if the line cannot be found, e.g. a camera that does not see the centre).
    """
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer.update_scene(data, camera=camera)
    base = renderer.render().astype(np.float32)
    ov = Overlay(renderer.scene, line_px=max(line_px, 4.0))
    grey = 0.2
    for dy in (-0.3, 0.0, 0.3):
        ov.line((-1.5, dy), (1.5, dy), (grey, grey, grey, 1.0))
    img = renderer.render().astype(np.float32)
    changed = np.abs(img - base).sum(-1) > 6.0
    if changed.sum() < 10:
        return 1.0
    values = img[changed]
    # Pixels fully covered by the line (not anti-aliased edges): the brightest half.
    v = np.median(np.sort(values.mean(-1))[len(values) // 2:])
    return float(np.clip(v / (255.0 * grey), 0.25, 4.0))
