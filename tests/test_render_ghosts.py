"""Ghosts in `ovruf render`: what a method saw under a perception, drawn beside the truth, from a
real trial's log (one seed, the crossing scene, small panels, frames a few at a time)."""

import json

import imageio.v2 as imageio
import numpy as np
import pytest

from ovruf.cli import main
from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.errors import UserError
from ovruf.navigation import parse_method
from ovruf.scenes.files import load_scenario
from ovruf.video.ghosts import VELOCITY_TIME, Ghosts, ghost_geoms, has_ghosts
from ovruf.video.render import ComparisonRenderer, TrialLog, world_for_logs

PANEL = (320, 256)
T_FRAME = 2.5  # s: the opponent crosses the robot's way near the centre, both moving


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A run directory of one live OV-RUF trial under `realistic` (its log and trials.jsonl)."""
    d = tmp_path_factory.mktemp("seen")
    spec = TrialSpec(parse_method("ovruf"), 0, load_scenario("crossing"), perception="realistic")
    record = run_trials([spec], log_dir=d / "logs", threads=1)[0]
    (d / "trials.jsonl").write_text(json.dumps(record) + "\n")
    return d, record


@pytest.fixture(scope="module")
def seen_log(run_dir):
    return TrialLog.load(run_dir[1]["log"])


@pytest.fixture(scope="module")
def world(seen_log):
    return world_for_logs([seen_log])


def _as_dict(lg: TrialLog, **changes) -> dict:
    """The log as the dict a hand-written log is, with some channels changed (None: left out)."""
    log = {"t": lg.t, "robot_pose": lg.robot_pose, "opp_pos": lg.opp_pos, "case": lg.case,
           "obstacle": lg.obstacle, "target": lg.target, "F": lg.F, "meta": json.dumps(lg.meta),
           "seen_robot_pose": lg.seen_robot_pose, "seen_opp_pos": lg.seen_opp_pos,
           "seen_opp_vel": lg.seen_opp_vel}
    log.update(changes)
    return {k: v for k, v in log.items() if v is not None}


def _frame(world, log, ghosts: bool, k: int | None = None) -> tuple[np.ndarray, np.ndarray, Ghosts | None]:
    """(the frame at T_FRAME, the camera's pose (xpos, xmat) in it, the renderer's Ghosts)."""
    with ComparisonRenderer(world, [log], panel=PANEL, fps=10, ghosts=ghosts) as cr:
        frame = cr.render_frame(int(T_FRAME * 10) if k is None else k).copy()
        cam = world.model.camera("top").id
        pose = cr.panels[0].data.cam_xpos[cam].copy(), cr.panels[0].data.cam_xmat[cam].reshape(3, 3).copy()
        return frame, pose, cr.ghosts


def _project(model, pose, xy, z, panel=PANEL) -> np.ndarray:
    """Pixel (column, row) of the point (x, y, z) through the fixed camera `top` (a pinhole of fovy)
    in a panel of `panel` pixels."""
    w, h = panel
    focal = 0.5 * h / np.tan(np.radians(model.cam_fovy[model.camera("top").id]) / 2)
    xpos, xmat = pose
    p = xmat.T @ (np.array([xy[0], xy[1], z]) - xpos)  # camera frame: looking down its -z
    return np.array([w / 2 + focal * p[0] / -p[2], h / 2 - focal * p[1] / -p[2]])


def _px_per_m(model, pose, xy, z, panel=PANEL) -> float:
    one_m = _project(model, pose, (xy[0] + 1.0, xy[1]), z, panel) - _project(model, pose, xy, z, panel)
    return float(np.linalg.norm(one_m))


def _near_segment(shape, a, b, d) -> np.ndarray:
    """Pixels within d of the segment a-b (pixel coordinates)."""
    v, u = np.mgrid[:shape[0], :shape[1]]
    p = np.stack([u, v], -1).astype(float)
    ab = np.asarray(b, float) - a
    s = np.clip(((p - a) @ ab) / max(ab @ ab, 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[..., None] * ab), axis=-1) <= d


def _ghost_pixels(model, pose, ghosts, lg, i, panel, margin):
    """(the pixels within `margin` of the ghosts of row i as drawn: discs, outlines, velocity arrows
    with their heads; [(centre, radius)] of each disc, in pixels)."""
    shape = panel[1], panel[0]
    near = np.zeros(shape, bool)
    centres = []
    for j in range(lg.opp_pos.shape[1]):
        xy, z = lg.seen_opp_pos[i, j], ghosts.opponent_z
        c = _project(model, pose, xy, z, panel)
        r = lg.meta["opponent_radius"] * _px_per_m(model, pose, xy, z, panel)
        tip = _project(model, pose, xy + VELOCITY_TIME * lg.seen_opp_vel[i, j], z, panel)
        head = 0.25 * np.linalg.norm(tip - c)
        near |= _near_segment(shape, c, c, r + margin) | _near_segment(shape, c, tip, margin + 0.5)
        near |= _near_segment(shape, tip, tip, head + margin)
        centres.append((c, r))
    xy, z = lg.seen_robot_pose[i, :2], ghosts.robot_z
    c = _project(model, pose, xy, z, panel)
    r = lg.meta["robot_radius"] * _px_per_m(model, pose, xy, z, panel)
    near |= _near_segment(shape, c, c, r + margin)
    centres.append((c, r))
    return near, centres


def test_a_log_says_what_its_method_saw_and_one_without_has_none(seen_log, run_dir):
    n, k = len(seen_log.t), seen_log.opp_pos.shape[1]
    assert seen_log.seen_opp_pos.shape == seen_log.seen_opp_vel.shape == (n, k, 2)
    assert seen_log.seen_robot_pose.shape == (n, 3) and has_ghosts(seen_log)
    # what it saw is near the truth but not the truth (1.3 mm of noise, 45 ms late)
    err = np.linalg.norm(seen_log.seen_opp_pos - seen_log.opp_pos, axis=-1)
    assert 0 < np.median(err) < 0.05
    bare = TrialLog.load(_as_dict(seen_log, seen_robot_pose=None, seen_opp_pos=None, seen_opp_vel=None))
    assert bare.seen_opp_pos is None and bare.seen_robot_pose is None and not has_ghosts(bare)
    assert ghost_geoms([bare]) == 0 < ghost_geoms([seen_log])
    # the seed draws a fixed scene's noise: its panel names it, as it does for opponents that react
    assert seen_log.scene == "crossing, seed 0" and bare.scene == "crossing"
    named = TrialLog.load(_as_dict(seen_log, meta=json.dumps({"perception": "realistic"})))
    assert named.perception == "realistic"
    assert seen_log.perception == ""  # the log's meta names none: render takes it from the record


@pytest.mark.parametrize("key, shape", [("seen_opp_pos", (3, 2)), ("seen_robot_pose", (5,))])
def test_a_seen_channel_of_the_wrong_shape_is_named(seen_log, key, shape):
    with pytest.raises(UserError, match=f"field {key} has shape"):
        TrialLog.load(_as_dict(seen_log, **{key: np.zeros(shape)}))
    bad = getattr(seen_log, key).copy()
    bad[3] = np.nan
    with pytest.raises(UserError, match=f"field {key} holds NaN"):
        TrialLog.load(_as_dict(seen_log, **{key: bad}))


def test_ghosts_are_drawn_where_the_method_saw_the_bodies_and_nowhere_else(seen_log, world):
    """Seen 0.6 m off the truth (as a bad camera might), so that no ghost overlaps its body: the
    frame with ghosts differs from the one without exactly around the projected seen positions."""
    shift = np.array([0.0, 0.6])
    log = _as_dict(seen_log, seen_opp_pos=seen_log.opp_pos + shift,
                   seen_robot_pose=seen_log.robot_pose + np.array([0.0, -0.6, 0.0]))
    lg = TrialLog.load(log)
    with_ghosts, pose, ghosts = _frame(world, log, True)
    without, pose0, none = _frame(world, log, False)
    assert none is None and ghosts is not None
    np.testing.assert_array_equal(pose[0], pose0[0])
    changed = np.abs(with_ghosts.astype(int) - without).sum(-1) > 0
    model = world.model
    i = int(np.searchsorted(lg.t, T_FRAME, side="right")) - 1
    assert np.hypot(*lg.seen_opp_vel[i, 0]) > 0.2  # a moving opponent: its arrow is drawn
    allowed, centres = _ghost_pixels(model, pose, ghosts, lg, i, PANEL, margin=2.5)
    assert changed.any() and not (changed & ~allowed).any()
    for c, r in centres:
        disc = _near_segment(changed.shape, c, c, 0.8 * r)
        assert disc.sum() > 10 and changed[disc].mean() > 0.95  # the whole disc is a ghost's
    # The true bodies are where they were: a ghost 0.6 m away leaves their pixels alone.
    for xy, z in [(lg.opp_pos[i, 0], ghosts.opponent_z), (lg.robot_pose[i, :2], ghosts.robot_z)]:
        body = _near_segment(changed.shape, *(2 * [_project(model, pose, xy, z)]), 3.0)
        assert not changed[body].any()


def test_a_ghost_is_translucent_and_magenta(seen_log, world):
    """Over the turf the ghost's disc is neither the turf nor an opaque colour: the turf shows
    through, tinted towards magenta (red and blue up against green)."""
    log = _as_dict(seen_log, seen_opp_pos=seen_log.opp_pos + np.array([0.0, 0.6]))
    with_ghosts, pose, ghosts = _frame(world, log, True)
    without, _, _ = _frame(world, log, False)
    lg = TrialLog.load(log)
    i = int(np.searchsorted(lg.t, T_FRAME, side="right")) - 1
    u, v = np.round(_project(world.model, pose, lg.seen_opp_pos[i, 0], ghosts.opponent_z)).astype(int)
    # beside the centre, off the arrow's shaft: the disc over the turf
    side = np.array([-lg.seen_opp_vel[i, 0, 1], lg.seen_opp_vel[i, 0, 0]])
    du, dv = np.round(3 * side / np.hypot(*side) * [1, -1]).astype(int)
    ghost = with_ghosts[v + dv, u + du].astype(int)
    turf = without[v + dv, u + du].astype(int)
    assert (ghost - turf)[0] > 20 and (ghost - turf)[2] > 20 and turf[1] > turf[0]
    assert ghost[1] > 30  # green still shows: not an opaque disc of the ghosts' colour


def test_a_log_without_seen_channels_renders_the_same_whether_ghosts_are_on_or_off(seen_log, world):
    bare = _as_dict(seen_log, seen_robot_pose=None, seen_opp_pos=None, seen_opp_vel=None)
    on, _, ghosts = _frame(world, bare, True)
    off, _, _ = _frame(world, bare, False)
    assert ghosts is None
    np.testing.assert_array_equal(on, off)


def _frames(path) -> np.ndarray:
    with imageio.get_reader(str(path), format="FFMPEG") as reader:
        return np.stack(list(reader.iter_data())).astype(int)


def test_render_cli_runs_the_trials_under_the_perception_and_draws_the_ghosts(tmp_path, run_dir, seen_log):
    """`--perception realistic` runs the very trial of the stored run (the same video); the same
    render with --no-ghosts differs from it only around the seen opponent and robot."""
    run, _ = run_dir
    flags = ["--methods", "ovruf", "--panel", "160x128", "--fps", "5", "--duration", "0.6", "--no-progress"]
    live, stored, plain = tmp_path / "live.mp4", tmp_path / "stored.mp4", tmp_path / "plain.mp4"
    assert main(["render", "--perception", "realistic", "--out", str(live), *flags]) == 0
    replay = ["render", "--results", str(run), "--seed", "0", *flags]
    assert main([*replay, "--out", str(stored)]) == 0
    assert main([*replay, "--no-ghosts", "--out", str(plain)]) == 0
    a, b, c = _frames(live), _frames(stored), _frames(plain)
    assert a.shape == c.shape == (3, 128, 160, 3)
    assert np.abs(a - b).max() <= 2  # the same trial, replayed the same way
    diff = np.abs(a - c).sum(-1)
    # where the ghosts are: the seen opponent and robot (the video is lossy: look for the bulk)
    world = world_for_logs([seen_log])
    with ComparisonRenderer(world, [seen_log], panel=(160, 128), fps=5) as cr:
        cam = world.model.camera("top").id
        data = cr.panels[0].data
        pose = data.cam_xpos[cam].copy(), data.cam_xmat[cam].reshape(3, 3).copy()
        ghosts = cr.ghosts
    for k in range(3):
        i = int(np.searchsorted(seen_log.t, k / 5, side="right")) - 1
        near, _ = _ghost_pixels(world.model, pose, ghosts, seen_log, i, (160, 128), margin=1.0)
        around, _ = _ghost_pixels(world.model, pose, ghosts, seen_log, i, (160, 128), margin=8.0)
        # away from them only the codec's noise (a few levels), many times less than on them
        assert diff[k][~around].mean() < 4 and diff[k][near].mean() > 15 * max(diff[k][~around].mean(), 0.1)


@pytest.mark.parametrize("argv, words", [
    (["--perception", "bogus"], "unknown perception 'bogus'"),
    (["--perception", "realistic:delay=-1"], "--perception: delay: must be >= 0"),
    (["--perception", "realistic:focus=2"], "--perception: focus: not a parameter of realistic"),
    (["--results", "anywhere", "--perception", "realistic"], "--results replays stored trials: --perception"),
])
def test_a_bad_perception_exits_2_naming_the_flag(tmp_path, capsys, argv, words):
    out = tmp_path / "x.mp4"
    assert main(["render", "--out", str(out), "--no-progress", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ovruf render: error: --") and "--perception" in err
    assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
