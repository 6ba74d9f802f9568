"""MuJoCo's interactive viewer (mujoco.viewer.launch_passive) on one trial, drawn as the videos draw it.

The window shows an MjData that its owner poses or steps: a stored trial's log row written into qpos
(`ReplayTrial`), or a live trial's own physics (ovruf.viewer.live, and NavigateEnv's
render_mode="human"). Over the bodies, `TrialWindow.draw` puts the videos' overlays into the viewer's
user_scn with the videos' own code (ovruf.video.render.draw_geoms: trail in the case's colours,
target, heading arrow, R and r rings, ghosts); the text goes through the viewer's own overlay
(Handle.set_texts), the case box and the outcome, in their colours, as images of the videos' glyphs.

The window is GLFW's (mujoco.viewer opens it itself, whatever MUJOCO_GL says: MUJOCO_GL picks
mujoco.Renderer's offscreen context, which this module uses once, to measure the lights' gain on
overlay lines).
"""

from __future__ import annotations

import os
import queue
import sys
import threading
import time

import mujoco
import numpy as np

from ovruf.errors import UserError
from ovruf.navigation.palette import case_rgb
from ovruf.trial.outcomes import colour as outcome_colour
from ovruf.video.ghosts import Ghosts, has_ghosts
from ovruf.video.glyphs import GlyphAtlas, blit
from ovruf.video.overlay import Overlay, line_gain, top_camera
from ovruf.video.render import OPP_TRAIL_STEP, TRAIL_STEP, _trail_vertices, draw_geoms, trail_rgba
from ovruf.video.triallog import TrialLog
from ovruf.viewer.keys import ACTIONS

FPS = 60.0  # window refreshes per wall second: the viewer's own loop draws at the screen's rate anyway
LINE_PX = 3.0  # overlay line width in pixels, as a 480 x 384 video panel's
OTHER_RINGS_RGBA = (0.75, 0.75, 0.75, 1.0)  # --all-rings: the opponents not answered to, in grey
# the window's line of keys; `ovruf view --help` has the table
HINT = "Space pause   Right step   Backspace restart   Page Down/Up seed   Down/Up method"


def display_problem() -> str | None:
    """Why no window can open here, or None (Linux: an X11 or Wayland display)."""
    shown = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if sys.platform.startswith("linux") and not shown:
        return "neither DISPLAY nor WAYLAND_DISPLAY is set"
    return None


def check_display() -> None:
    """A UserError where no window can open."""
    problem = display_problem()
    if problem is not None:
        raise UserError(f"view: no display ({problem}); run it on a desktop, or in xvfb-run")


class Pacer:
    """Simulated time due at the wall clock: `speed` simulated seconds per wall second, held while
    paused. `now` is injectable for tests."""

    def __init__(self, speed: float = 1.0, now=time.monotonic):
        if not (np.isfinite(speed) and speed > 0):
            raise ValueError(f"speed: must be a positive number, got {speed}")
        self.speed = float(speed)
        self._now = now
        self.paused = False
        self.reset(0.0)

    def reset(self, t: float) -> None:
        """Simulated time `t` is due now."""
        self._t0, self._wall0 = float(t), self._now()

    def due(self) -> float:
        if self.paused:
            return self._t0
        return self._t0 + (self._now() - self._wall0) * self.speed

    def pause(self, paused: bool) -> None:
        if paused != self.paused:
            t = self.due()
            self.paused = paused
            self.reset(t)


class ReplayTrial:
    """A stored trial shown from its log: row i's poses written into an MjData of the replay world
    (WorldView.set_pose, then mj_forward), nothing simulated."""

    def __init__(self, world, log: TrialLog):
        self.world, self.log_ = world, log
        self.data = mujoco.MjData(world.model)
        self.view = world.view(self.data)
        self.row = 0
        self.pose(0)

    @property
    def t(self) -> float:
        return float(self.log_.t[self.row])

    @property
    def ended(self) -> bool:
        return self.row == len(self.log_.t) - 1

    def pose(self, i: int) -> None:
        lg = self.log_
        self.row = int(min(max(i, 0), len(lg.t) - 1))
        row = self.row
        if lg.team_pose is None:
            self.view.set_pose(None, lg.robot_pose[row, :2], lg.robot_pose[row, 2], lg.opp_pos[row])
        else:  # every robot where the trial had it: robot 0, then the teammates (as the videos pose them)
            pose = lg.team_pose[row]
            self.view.set_pose(None, pose[0, :2], pose[0, 2], lg.opp_pos[row])
            self.view.set_mates_pose(None, pose[None, 1:, :2], pose[None, 1:, 2])
        mujoco.mj_forward(self.world.model, self.data)

    def seek(self, t: float, most: int | None = None) -> None:
        """The last row at or before time t (`most`: a live trial's bound, needless here)."""
        self.pose(int(np.searchsorted(self.log_.t, t, side="right")) - 1)

    def step(self) -> None:
        self.pose(self.row + 1)

    def restart(self) -> None:
        self.pose(0)

    def log(self) -> TrialLog:
        return self.log_

    def frame(self) -> tuple[TrialLog, int]:
        """The log and the row shown."""
        return self.log_, self.row


class TrialWindow:
    """A passive MuJoCo viewer window on `data` (of `world`), with a trial's overlays and text.

    Keys pressed in the window queue up as actions (`actions()`, KEYS); closing the window ends
    `is_running()`. `close()` waits for the viewer's thread, so that the process exits cleanly.
    """

    def __init__(self, world, data: mujoco.MjData, all_rings: bool = False):
        check_display()
        try:  # here, not at the top: mujoco.viewer loads the GLFW library, which a headless env may lack
            import mujoco.viewer as mjviewer
        except (ImportError, RuntimeError) as exc:  # no glfw package, or no GLFW library
            raise UserError(f"view: mujoco.viewer cannot load ({exc})") from None
        self.world, self.model, self.data = world, world.model, data
        self.camera = top_camera(self.model)
        gain = _line_gain(self.model, self.camera)
        self._keys: queue.SimpleQueue = queue.SimpleQueue()
        before = set(threading.enumerate())
        try:
            self.handle = mjviewer.launch_passive(self.model, data, key_callback=self._key,
                                                  show_left_ui=False, show_right_ui=False)
        except mujoco.FatalError as exc:
            raise UserError(f"view: the viewer's window did not open ({exc})") from None
        # launch_passive's window runs on a thread of its own (Linux, Windows); joined on close,
        # else the interpreter's exit can tear GLFW down under it (a segfault now and then)
        self._threads = [t for t in threading.enumerate() if t not in before]
        with self.handle.lock():
            self.handle.cam.type = self.camera.type
            self.handle.cam.fixedcamid = self.camera.fixedcamid
            self.handle.cam.lookat[:] = self.camera.lookat
            self.handle.cam.distance = self.camera.distance
            self.handle.cam.azimuth = self.camera.azimuth
            self.handle.cam.elevation = self.camera.elevation
        self.overlay = Overlay(self.handle.user_scn, line_px=LINE_PX, line_gain=gain)
        self.font = GlyphAtlas(18)
        self.big = GlyphAtlas(26, bold=True)
        self._ghosts: Ghosts | None = None
        self._images_key = None
        self._courier = _Courier(self.handle)
        self.frames = 0
        self.all_rings = all_rings  # grey R and r rings round every opponent, besides the videos' own

    def _key(self, code: int) -> None:  # on the viewer's thread: queued for the owner's loop
        action = ACTIONS.get(int(code))
        if action is not None:
            self._keys.put(action)

    def press(self, action: str) -> None:
        """Queue an action as its key would (a script's or a test's)."""
        self._keys.put(action)

    def actions(self) -> list[str]:
        """The actions of the keys pressed since the last call, in order."""
        out = []
        while True:
            try:
                out.append(self._keys.get_nowait())
            except queue.Empty:
                return out

    def is_running(self) -> bool:
        return self.handle.is_running()

    def viewport_size(self) -> tuple[int, int]:
        """The window's framebuffer (width, height) in pixels."""
        vp = self.handle.viewport
        return (int(vp.width), int(vp.height)) if vp is not None else (0, 0)

    def draw(self, log: TrialLog, i: int, ended: bool, lines: tuple[tuple[str, str], ...] = ()) -> None:
        """Row i of the trial's log, over the bodies: the videos' geoms, the text (`lines` after
        the method, scene and time: (name, value) pairs), the case box and, once ended, the outcome."""
        scn = self.handle.user_scn
        case = int(log.case[i])
        rgb = case_rgb(case, log.case_colours)
        trail = _trail_vertices(log.robot_pose[: i + 1, :2], TRAIL_STEP)
        opp = [_trail_vertices(log.opp_pos[: i + 1, j], OPP_TRAIL_STEP) for j in range(log.opp_pos.shape[1])]
        ghosts = None
        if has_ghosts(log):
            if self._ghosts is None:  # the bodies' heights, as this data poses them
                self._ghosts = Ghosts.for_world(self.world, self.data)
            ghosts = self._ghosts
        # user_scn is the owner's: the viewer reads it only in sync(), so no lock is needed here
        mates = ()
        if log.team_pose is not None:  # a team's other robots, each with its trail, as the videos draw them
            team = log.team_pose[: i + 1]
            mates = [_trail_vertices(team[:, j, :2], TRAIL_STEP) if j != log.robot_index else None
                     for j in range(team.shape[1])]
        scn.ngeom = 0
        draw_geoms(self.overlay, log, i, trail, trail_rgba(log, trail), opp, rgb, ghosts, mates)
        if self.all_rings:
            small, big = log.rings
            for j in range(log.opp_pos.shape[1]):
                if j != int(log.obstacle[i]):  # the answered one has its rings in the case's colour
                    thin = 0.5 * self.overlay.line_px
                    self.overlay.ring(log.opp_pos[i, j], big, OTHER_RINGS_RGBA, width=thin)
                    self.overlay.ring(log.opp_pos[i, j], small, OTHER_RINGS_RGBA, width=thin)
        rows = [("method", log.label), ("scene", log.scene or "-"), ("time", f"{float(log.t[i]):.2f} s")]
        if log.behavior != "scripted":
            rows.append(("opponents", log.behavior))
        if log.perception:
            rows.append(("seen by", log.perception))
        rows += list(lines)
        names, values = "\n".join(r[0] for r in rows), "\n".join(r[1] for r in rows)
        self._courier.texts([
            (mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT, names, values),
            (mujoco.mjtFontScale.mjFONTSCALE_100, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, HINT, ""),
        ])
        self._draw_boxes(log, case, rgb, ended)

    def _draw_boxes(self, log: TrialLog, case: int, rgb, ended: bool) -> None:
        """The case box (white on the case's colour) and, once ended, the outcome in its colour:
        images of the videos' glyphs at the window's top right."""
        size = self.viewport_size()
        outcome = log.outcome if ended else ""
        key = (size, case, outcome, log.label)
        if key == self._images_key:
            return
        self._images_key = key
        images = []
        top = size[1]
        pad = 6
        if case:
            mask = self.font.mask(f" case {log.case_names.get(case, case)} ", cache=True)
            img = np.empty((*mask.shape, 3), np.uint8)
            img[...] = (np.asarray(rgb) * 255).astype(np.uint8)
            blit(img, mask, 0, 0, (1.0, 1.0, 1.0), backdrop=0.0)
            top -= img.shape[0] + pad
            images.append((img, top))
        if outcome:
            text = outcome.upper() + (f" {log.t_end:.2f} s" if outcome == "success" else "")
            mask = self.big.mask(text, cache=True)
            img = np.zeros((*mask.shape, 3), np.uint8)
            blit(img, mask, 0, 0, outcome_colour(outcome), backdrop=0.0)
            top -= img.shape[0] + pad
            images.append((img, top))
        shown = [(mujoco.MjrRect(size[0] - img.shape[1] - pad, bottom, img.shape[1], img.shape[0]), img)
                 for img, bottom in images if img.shape[1] + pad <= size[0] and bottom >= 0]
        self._courier.images(shown)

    def sync(self) -> None:
        """Hand the data and the overlays to the viewer (they show from its next refresh on)."""
        self.handle.sync()
        self.frames += 1

    def close(self) -> None:
        self._courier.stop()
        self.handle.close()
        for t in self._threads:
            t.join(timeout=10.0)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class _Courier:
    """Hands the newest text and images to the viewer from a thread of its own.

    Handle.set_texts (and set_images) waits until the viewer has drawn the previous request, one of
    its frames: called in the owner's loop it would hold the physics to the window's refresh rate
    (200 ms a frame under Xvfb's software GL on a loaded machine). Here a request still waiting is
    replaced by a newer one, and the loop never waits.
    """

    def __init__(self, handle):
        self.handle = handle
        self._cv = threading.Condition()
        self._texts = self._images = None
        self._stopped = False
        self._thread = threading.Thread(target=self._run, name="ovruf-viewer-texts", daemon=True)
        self._thread.start()

    def texts(self, texts) -> None:
        with self._cv:
            self._texts = texts
            self._cv.notify()

    def images(self, images) -> None:
        with self._cv:
            self._images = images
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while self._texts is None and self._images is None and not self._stopped:
                    self._cv.wait()
                if self._stopped:
                    return
                texts, images, self._texts, self._images = self._texts, self._images, None, None
            if not self.handle.is_running():
                continue
            if texts is not None:
                self.handle.set_texts(texts)
            if images is not None:
                if images:
                    self.handle.set_images(images)
                else:
                    self.handle.clear_images()

    def stop(self) -> None:
        with self._cv:
            self._stopped = True
            self._cv.notify()
        # a request the closing window will never take leaves it waiting: the thread is a daemon
        self._thread.join(timeout=2.0)


def _line_gain(model, camera) -> float:
    """video.overlay.line_gain, from one small offscreen render (1 where no offscreen context opens:
    the lines then show a little brighter than in the videos)."""
    try:
        renderer = mujoco.Renderer(model, height=128, width=160)
    except Exception:  # no offscreen GL here; the window itself may still open
        return 1.0
    try:
        return line_gain(renderer, model, camera, 4.0)
    finally:
        renderer.close()


def wait_frame(last: float, fps: float = FPS) -> float:
    """Sleep until 1 / fps after `last` (a time.monotonic()); returns the new frame's time."""
    now = time.monotonic()
    delay = last + 1.0 / fps - now
    if delay > 0:
        time.sleep(delay)
        return last + 1.0 / fps
    return now


class FollowWindow:
    """A window that follows a trial someone else steps (NavigateEnv's render_mode="human"): each
    `show` draws the episode so far (at most FPS times a wall second, and always its last state)
    and then waits until the wall clock has caught up with the simulated time, `speed` simulated
    seconds per second. The window opens at the first `show`; once the user closes it, `show`
    returns at once."""

    def __init__(self, world, data, speed: float = 1.0):
        self.world, self.data = world, data
        self.pacer = Pacer(speed)
        self.window: TrialWindow | None = None
        self._t = None
        self._drawn = -np.inf

    def show(self, log, t: float, ended: bool) -> None:
        """`log`: a callable returning the episode's TrialLog so far (called only for a frame drawn)."""
        if self.window is None:
            self.window = TrialWindow(self.world, self.data)
        if not self.window.is_running():
            return
        if self._t is None or t < self._t:  # the first state, or a new episode
            self.pacer.reset(t)
        self._t = t
        now = time.monotonic()
        if ended or now - self._drawn >= 1.0 / FPS:
            lg = log()
            self.window.draw(lg, len(lg.t) - 1, ended)
            self.window.sync()
            self._drawn = now
        ahead = (t - self.pacer.due()) / self.pacer.speed
        if ahead > 0:
            time.sleep(ahead)
        elif -ahead * self.pacer.speed > 0.1:  # the caller is slower than real time: do not rush after
            self.pacer.reset(t)

    def close(self) -> None:
        if self.window is not None:
            self.window.close()
            self.window = None
