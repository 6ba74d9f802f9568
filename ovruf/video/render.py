"""Side-by-side comparison videos replayed from trial logs (the paper's Fig. 7, moving).

The renderer never steps physics. For each video frame it looks up every trial's logged state at that
instant, writes it into the world's qpos (`WorldView.set_pose`, as the engine placed it), calls mj_forward
and draws the scene from the field's `top` camera with one offscreen `mujoco.Renderer` shared by all
panels. Overlays are MuJoCo geoms appended to the renderer's scene (trail, target, R and r rings, and
the ghosts of what the method saw, where the trial ran under a perception) and text from a cached
glyph atlas, so no per-frame matplotlib. Frames stream into imageio's ffmpeg writer
(H.264) as they are made.

This module replays and writes; a log is read by ovruf.video.triallog, and the overlays are drawn by
ovruf.video.overlay and ovruf.video.ghosts.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import re  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from ovruf.errors import UserError  # noqa: E402
from ovruf.navigation.palette import case_rgb  # noqa: E402
from ovruf.protocol import TIME_LIMIT  # noqa: E402
from ovruf.sim.world import WorldView, build_world  # noqa: E402
from ovruf.trial.outcomes import colour as outcome_colour  # noqa: E402
from ovruf.util.atomic import atomic_path  # noqa: E402
from ovruf.util.terminal import progress_bar  # noqa: E402
from ovruf.video.ghosts import GHOST_RGB, Ghosts, ghost_geoms, has_ghosts  # noqa: E402
from ovruf.video.glyphs import GlyphAtlas, blit  # noqa: E402
from ovruf.video.overlay import RING_SEGMENTS, Overlay, line_gain, top_camera  # noqa: E402
from ovruf.video.triallog import TrialLog  # noqa: E402

MACRO_BLOCK = 16  # H.264 macroblock: imageio-ffmpeg would silently rescale other sizes
# 10 minutes at 60 fps: far past any trial (a panel holds its last frame once its trial ends), and a
# bound on what a mistyped --duration can make the renderer do
MAX_FRAMES = 36_000
TRAIL_STEP = 0.04  # m of path between trail vertices: bounds the geom count whatever the duration
OPP_TRAIL_STEP = 0.1  # m; opponents move straight between turns, a coarser trail is as faithful
OPP_TRAIL_RGBA = (0.85, 0.2, 0.15, 1.0)
MATE_TRAIL_RGBA = (0.35, 0.75, 1.0, 1.0)  # a team's other robots: one colour, thinner than the panel's own
HEADING_LENGTH = 0.4  # m, the arrow of F from the robot's centre (its first 0.1 m under the robot)
HEADING_RGBA = (1.0, 1.0, 1.0, 1.0)


def parse_panel(text) -> tuple[int, int]:
    """'480x384' -> (480, 384); both multiples of 16 and at least 64 px, else UserError."""
    if isinstance(text, tuple | list) and len(text) == 2:
        text = f"{text[0]}x{text[1]}"
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
    if not m:
        raise UserError(f"--panel {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 480x384")
    w, h = int(m.group(1)), int(m.group(2))
    for name, v in (("width", w), ("height", h)):
        if v < 64 or v > 4096 or v % MACRO_BLOCK:
            raise UserError(
                f"--panel {text}: {name} {v} must be a multiple of {MACRO_BLOCK} within 64..4096 "
                "(H.264 macroblocks; ffmpeg would otherwise rescale the frame)"
            )
    return w, h


@dataclass
class _Panel:
    log: TrialLog
    data: mujoco.MjData
    view: WorldView  # the world's named access to `data`: set_pose writes a log row into its qpos
    x0: int
    trail_rows: np.ndarray  # log rows where the robot's trail has a vertex
    trail_rgba: np.ndarray  # (len(trail_rows), 4) the case colour at each of them
    opp_samples: list  # per opponent: log rows where its trail has a vertex
    mate_samples: list = field(default_factory=list)  # per other robot of a team: likewise
    done: bool = False  # its final frame is in the composite and stays there

    def case_rgb(self, case: int) -> np.ndarray:
        """The colour of `case` in this panel's method (its log's own table)."""
        return case_rgb(case, self.log.case_colours)


def trail_rgba(lg: TrialLog, rows: np.ndarray) -> np.ndarray:
    """(len(rows), 4): the colour of the method's case at each trail vertex, in its own colours."""
    rgb = case_rgb(lg.case[rows], lg.case_colours).reshape(-1, 3)
    return np.concatenate([rgb, np.ones((len(rgb), 1))], axis=1)


class ComparisonRenderer:
    """Makes composite frames of several trial logs, one panel each, from one shared Renderer.

    `world` is a `build_world` World (`world_for_logs`) with as many opponents as every log has.
    `ghosts`: draw what the methods saw where a log says (ovruf.video.ghosts); False: the truth alone.
    """

    def __init__(self, world, logs, panel=(480, 384), fps: float = 30.0, ghosts: bool = True):
        self.logs = [TrialLog.load(x) for x in logs]
        if not self.logs:
            raise UserError("render: no trial logs to replay")
        self.width, self.height = parse_panel(panel)
        self.fps = float(fps)
        model = world.model
        k = _opponent_count(self.logs)
        if k != world.n_opponents:
            # The world's other opponents would stand at their homes in every frame, as if in the scene.
            raise UserError(f"render: the world has {world.n_opponents} opponent(s), the logs {k} "
                            f"({self.logs[0].source}); build it with world_for_logs")
        # The offscreen framebuffer must hold one panel; enlarging it on our own model is harmless.
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), self.width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), self.height)
        self.model = model
        self.camera = top_camera(model)
        # Trails are fixed by the log, not by the frames drawn: the same at any fps and frame order.
        trails = [_trail_vertices(lg.robot_pose[:, :2], TRAIL_STEP) for lg in self.logs]
        cap = max(len(rows) for rows in trails) + 1  # the vertices, and the line on to the robot
        samples = [[_trail_vertices(lg.opp_pos[:, j], OPP_TRAIL_STEP) for j in range(lg.opp_pos.shape[1])]
                   for lg in self.logs]
        opp_geoms = max(sum(len(v) + 1 for v in s) for s in samples)
        team = _team_size(self.logs)
        if team != world.team:
            raise UserError(f"render: the world has {world.team} robot(s) of ours, the logs {team} "
                            f"({self.logs[0].source}); build it with world_for_logs")
        # a team's other robots, each with a trail of its own (the panel's robot is the log's)
        mates = [[_trail_vertices(lg.team_pose[:, j, :2], TRAIL_STEP) if j != lg.robot_index else None
                  for j in range(team)] if lg.team_pose is not None else [] for lg in self.logs]
        opp_geoms += max(sum(len(v) + 1 for v in s if v is not None) for s in mates)
        draw_ghosts = bool(ghosts) and any(has_ghosts(lg) for lg in self.logs)
        max_geom = model.ngeom + 64 + 2 * RING_SEGMENTS + cap + opp_geoms + 16  # 16: target, arrow
        max_geom += ghost_geoms(self.logs) if draw_ghosts else 0
        try:
            self.renderer = mujoco.Renderer(model, height=self.height, width=self.width, max_geom=max_geom)
        except mujoco.FatalError as exc:
            # The GL backend is fixed when mujoco is first imported: too late to set MUJOCO_GL here.
            raise RuntimeError(
                f"no offscreen OpenGL context ({exc}); set MUJOCO_GL=egl (or osmesa) in the environment, "
                "or import ovruf.video.render before mujoco"
            ) from None
        line_px = max(2.0, self.height / 128.0)
        self.overlay = Overlay(self.renderer.scene, line_px=line_px,
                               line_gain=line_gain(self.renderer, model, self.camera, line_px))
        self.frame = np.zeros((self.height, self.width * len(self.logs), 3), np.uint8)
        self._panel_buf = np.empty((self.height, self.width, 3), np.uint8)
        self.panels = []
        for i, lg in enumerate(self.logs):
            d = mujoco.MjData(model)
            self.panels.append(_Panel(lg, d, world.view(d), i * self.width, trails[i],
                                      trail_rgba(lg, trails[i]), samples[i], mates[i]))
        self.ghosts = None
        if draw_ghosts:
            self.pose_panel(self.panels[0], 0)  # the heights of the bodies' tops, as the replay poses them
            self.ghosts = Ghosts.for_world(world, self.panels[0].data)
        px = max(9, int(round(self.height / 26)))
        self.font = GlyphAtlas(px)
        self.big = GlyphAtlas(max(12, int(round(self.height / 14))), bold=True)

    @property
    def t_end(self) -> float:
        return max(lg.t_end for lg in self.logs)

    def n_frames(self, duration: float | None = None, hold: float = 1.0) -> int:
        """Frames for `duration` seconds, or until the last trial ends plus `hold` seconds."""
        if duration is None:
            duration = self.t_end + hold
        return max(1, int(round(float(duration) * self.fps)))

    def first_frame_at(self, time: float) -> int:
        """The first frame whose time k / fps is at or after `time`. At t_end: the first frame in
        which every panel shows its outcome (render_frame's own test, k / fps >= t_end)."""
        k = max(int(np.ceil(float(time) * self.fps)), 0)
        # The product time * fps can round across an integer that the quotient k / fps does not.
        while k > 0 and (k - 1) / self.fps >= time:
            k -= 1
        while k / self.fps < time:
            k += 1
        return k

    def pose_panel(self, p: _Panel, i: int) -> None:
        """Log row i into the panel's MjData, as the trial placed it: qpos, then body poses."""
        lg = p.log
        if lg.team_pose is None:
            p.view.set_pose(None, lg.robot_pose[i, :2], lg.robot_pose[i, 2], lg.opp_pos[i])
        else:  # every robot where the trial had it: robot 0, then the teammates
            pose = lg.team_pose[i]
            p.view.set_pose(None, pose[0, :2], pose[0, 2], lg.opp_pos[i])
            p.view.set_mates_pose(None, pose[None, 1:, :2], pose[None, 1:, 2])
        mujoco.mj_forward(self.model, p.data)

    def render_frame(self, k: int) -> np.ndarray:
        """The composite at frame k (time k / fps). Returns the reused frame buffer: copy to keep it."""
        tau = k / self.fps
        for p in self.panels:
            if p.done:
                continue
            lg = p.log
            i = int(np.searchsorted(lg.t, tau, side="right")) - 1
            i = min(max(i, 0), len(lg.t) - 1)
            ended = tau >= lg.t_end
            self._draw_panel(p, i, tau if not ended else lg.t_end, ended)
            p.done = ended
        return self.frame

    def _draw_panel(self, p: _Panel, i: int, tau: float, ended: bool) -> None:
        lg = p.log
        self.pose_panel(p, i)
        case = int(lg.case[i])
        rgb = p.case_rgb(case)

        r = self.renderer
        r.update_scene(p.data, camera=self.camera)
        draw_geoms(self.overlay, lg, i, p.trail_rows, p.trail_rgba, p.opp_samples, rgb, self.ghosts,
                   p.mate_samples)
        r.render(out=self._panel_buf)
        view = self.frame[:, p.x0:p.x0 + self.width]
        view[...] = self._panel_buf
        self._draw_text(view, lg, tau, case, rgb, ended)

    def _draw_text(self, view: np.ndarray, lg: TrialLog, tau: float, case: int, rgb, ended: bool) -> None:
        f = self.font
        pad = max(2, f.px // 3)
        y = pad
        label = f.mask(lg.label, cache=True)
        blit(view, label, pad, y, (1.0, 1.0, 1.0))
        # Which scene and seed (panels of different runs look alike): top right on the label's line,
        # or, where the two do not fit side by side, on a line under the case's, so that the case
        # box never moves further over the field.
        scene = f.mask(lg.scene, cache=True) if lg.scene else None
        if scene is not None and label.shape[1] + scene.shape[1] + 3 * pad <= self.width:
            blit(view, scene, self.width - scene.shape[1] - pad, y, (1.0, 1.0, 1.0))
        elif scene is not None:
            blit(view, scene, pad, y + 3 * f.cell_h, (1.0, 1.0, 1.0))
        y += f.cell_h
        # opponents that react are named on the clock's line (scripted ones, the default, are not)
        clock = f"t = {tau:.2f} s" + ("" if lg.behavior == "scripted" else f", {lg.behavior} opponents")
        drawn, _ = blit(view, f.mask(clock), pad, y, (1.0, 1.0, 1.0))
        # what the method saw, in the ghosts' colour: on the clock's line where it fits, else under
        # the case's line and the scene's
        if lg.perception:
            seen = f.mask(f", seen by {lg.perception}", cache=True)
            if pad + drawn + seen.shape[1] <= self.width:
                blit(view, seen, pad + drawn, y, GHOST_RGB)
            else:
                scene_below = scene is not None and label.shape[1] + scene.shape[1] + 3 * pad > self.width
                lines = 3 if scene_below else 2
                blit(view, seen[:, 2 * f.cell_w:], pad, y + lines * f.cell_h, GHOST_RGB)
        y += f.cell_h
        # White on a box of the case's colour: the colour itself may be too dark to read as text.
        # A method without cases logs 0 and gets no box.
        if case:
            blit(view, f.mask(f" case {lg.case_names.get(case, case)} ", cache=True), pad, y,
                 (1.0, 1.0, 1.0), backdrop=0.9, backdrop_rgb=rgb)
        if ended and lg.outcome:
            text = lg.outcome.upper()
            if lg.outcome == "success":
                text += f" {lg.t_end:.2f} s"
            m = self.big.mask(text, cache=True)
            x = max((self.width - m.shape[1]) // 2, 0)
            blit(view, m, x, self.height - m.shape[0] - 2 * pad, outcome_colour(lg.outcome))

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def draw_geoms(ov: Overlay, lg: TrialLog, i: int, trail_rows: np.ndarray, trail_rgba: np.ndarray,
               opp_samples: list, rgb, ghosts: Ghosts | None = None, mate_samples=()) -> None:
    """A panel's overlay geoms at log row i, appended to `ov`'s scene: the target, the opponents'
    and the robot's trails (the robot's in its case colours), a team's other robots' trails
    (mate_samples: their log rows, None for one not drawn), the arrow of F, the R and r rings around
    the obstacle answered to, in the case's colour `rgb`, and the ghosts, if any. The videos' frames
    and `ovruf view`'s window (ovruf.viewer) draw through it alike."""
    xy = lg.robot_pose[i, :2]
    ov.disc(lg.target, 0.05, (1.0, 0.84, 0.0, 1.0))
    ov.ring(lg.target, 0.12, (1.0, 0.84, 0.0, 1.0))
    for j, rows in enumerate(opp_samples):
        m = int(np.searchsorted(rows, i, side="right"))
        if m:
            pts = lg.opp_pos[rows[:m], j]
            ov.polyline(pts, OPP_TRAIL_RGBA, width=0.6 * ov.line_px)
            ov.line(pts[-1], lg.opp_pos[i, j], OPP_TRAIL_RGBA, width=0.6 * ov.line_px)
    for j, rows in enumerate(mate_samples):
        if rows is None:
            continue
        m = int(np.searchsorted(rows, i, side="right"))
        pts = lg.team_pose[rows[:m], j, :2]
        ov.polyline(pts, MATE_TRAIL_RGBA, width=0.8 * ov.line_px)
        ov.line(pts[-1], lg.team_pose[i, j, :2], MATE_TRAIL_RGBA, width=0.8 * ov.line_px)
    n = int(np.searchsorted(trail_rows, i, side="right"))  # row 0 is a vertex: n >= 1
    pts = lg.robot_pose[trail_rows[:n], :2]
    ov.polyline(pts, trail_rgba[1:n])  # each segment in the case at its end
    ov.line(pts[-1], xy, trail_rgba[n - 1])
    if lg.F is not None:
        F = lg.F[i]
        if F[0] * F[0] + F[1] * F[1] > 1e-12:
            ov.arrow(xy, F / np.hypot(F[0], F[1]), HEADING_LENGTH, HEADING_RGBA, width=1.2 * ov.line_px)
    j = int(lg.obstacle[i])
    if 0 <= j < lg.opp_pos.shape[1]:
        small, big = lg.rings
        ring_rgba = (*rgb, 1.0)
        ov.ring(lg.opp_pos[i, j], big, ring_rgba)
        ov.ring(lg.opp_pos[i, j], small, ring_rgba, width=1.5 * ov.line_px)
    if ghosts is not None:
        ghosts.draw(ov, lg, i)


def _trail_vertices(xy: np.ndarray, step: float) -> np.ndarray:
    """Rows of a path (N, 2) where its arc length first passes each multiple of `step` (row 0 first)."""
    d = np.hypot(*np.diff(xy, axis=0).T) if len(xy) > 1 else np.zeros(0)
    s = np.concatenate([[0.0], np.cumsum(d)])
    marks = np.floor(s / step)
    return np.flatnonzero(np.concatenate([[True], marks[1:] > marks[:-1]]))


def open_writer(out, fps: float, crf: int = 23):
    """imageio's ffmpeg writer: H.264, yuv420p (plays everywhere), frames never rescaled."""
    import imageio.v2 as imageio

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    return imageio.get_writer(
        str(out), format="FFMPEG", mode="I", fps=fps, codec="libx264", quality=None,
        pixelformat="yuv420p", macro_block_size=MACRO_BLOCK,
        # veryfast: a tenth of a frame's render time on two cores, and the clips stay small.
        ffmpeg_params=["-crf", str(int(crf)), "-preset", "veryfast", "-movflags", "+faststart"],
        ffmpeg_log_level="error",
    )


def _opponent_count(logs) -> int:
    """The logs' common number of opponents; UserError naming the logs if they differ (one world,
    one opponent count, serves every panel)."""
    counts = [lg.opp_pos.shape[1] for lg in logs]
    if len(set(counts)) > 1:
        each = ", ".join(f"{lg.source if lg.source != '<dict>' else lg.label}: {k}"
                         for lg, k in zip(logs, counts, strict=True))
        raise UserError(f"render: the trials have different numbers of opponents ({each}); "
                        "replay them separately")
    return counts[0]


def _team_size(logs) -> int:
    """The logs' common team size; UserError if they differ (one world serves every panel)."""
    sizes = {lg.team for lg in logs}
    if len(sizes) > 1:
        raise UserError(f"render: the trials have teams of different sizes ({sorted(sizes)}); "
                        "replay them separately")
    return sizes.pop()


def world_for_logs(logs, robot=None, left_wheel=None, right_wheel=None, body=None):
    """The replay world: the robot of the logs (or `robot`) with as many opponents (and robots of
    ours) as the logs have."""
    k = _opponent_count(logs)
    team = _team_size(logs)
    if robot is None:
        paths = {lg.meta.get("robot") for lg in logs} - {None, ""}
        if len(paths) > 1:
            names = ", ".join(sorted(paths))
            raise UserError(f"{logs[0].source}: the trials ran different robots ({names}); "
                            "replay them separately, or pass --robot")
        robot = paths.pop() if paths else None
    return build_world(robot=robot, n_opponents=k, left_wheel=left_wheel, right_wheel=right_wheel, body=body,
                       team=team)


def render_comparison(logs, out, fps=30, panel=(480, 384), robot=None, duration=None, crf=23,
                      progress=True, left_wheel=None, right_wheel=None, world=None, poster=None,
                      ghosts=True) -> dict:
    """Write an MP4 with one panel per trial log, side by side.

    `poster`: also save, as a PNG, the frame at which the last trial has ended (or the last frame).
    `ghosts`: draw what the methods saw, where the logs say (a trial under a perception).
    Returns {'frames', 'size', 'out', 'poster_frame'}.
    """
    # The cheap checks first: building the world compiles a model.
    if not fps > 0:
        raise UserError(f"--fps: must be > 0, got {fps}")
    if duration is not None and not duration > 0:
        raise UserError(f"--duration: must be > 0 s, got {duration}")
    if duration is not None and duration * fps > MAX_FRAMES:
        raise UserError(f"--duration {duration:g} at --fps {fps:g}: {duration * fps:.3g} frames, more than "
                        f"{MAX_FRAMES:,} (a trial lasts at most {TIME_LIMIT:g} s; after it ends a panel "
                        "only holds its last frame)")
    if Path(out).suffix.lower() != ".mp4":
        raise UserError(f"--out {out}: the video is an MP4; give a name ending in .mp4")
    if poster is not None and Path(poster).suffix.lower() != ".png":
        raise UserError(f"--poster {poster}: the poster is a PNG; give a name ending in .png")
    parse_panel(panel)
    logs = [TrialLog.load(x) for x in logs]
    if world is None:
        world = world_for_logs(logs, robot, left_wheel, right_wheel)
    with ComparisonRenderer(world, logs, panel=panel, fps=fps, ghosts=ghosts) as cr:
        n = cr.n_frames(duration)
        k_poster = min(cr.first_frame_at(cr.t_end), n - 1)
        with atomic_path(out, "video") as tmp:
            writer = open_writer(tmp, fps, crf=crf)
            try:
                with progress_bar(progress, total=n, desc="render", unit="frame", leave=False) as bar:
                    for k in range(n):
                        frame = cr.render_frame(k)
                        writer.append_data(frame)
                        if poster is not None and k == k_poster:
                            _write_png(poster, frame)
                        bar.update(1)
            finally:
                # ffmpeg that could not open its output says so on stderr and raises nothing here:
                # atomic_path then finds no file and says so
                writer.close()
        size = cr.frame.shape[1], cr.frame.shape[0]
    return {"frames": n, "size": size, "out": str(out), "poster_frame": k_poster}


def _write_png(path, frame: np.ndarray) -> None:
    import imageio.v3 as iio

    with atomic_path(path, "picture") as tmp:
        iio.imwrite(tmp, frame)


def poster(logs, out, time=None, panel=(480, 384), robot=None, world=None, fps=30, ghosts=True) -> np.ndarray:
    """A PNG of the composite at `time` (default: when the last trial ends), trails (and ghosts) included."""
    logs = [TrialLog.load(x) for x in logs]
    if world is None:
        world = world_for_logs(logs, robot)
    with ComparisonRenderer(world, logs, panel=panel, fps=fps, ghosts=ghosts) as cr:
        # A frame depends on its time only (trails come from the log): no need to draw those before.
        frame = cr.render_frame(cr.first_frame_at(cr.t_end if time is None else float(time))).copy()
    _write_png(out, frame)
    return frame
