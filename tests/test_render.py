"""`ovruf render`: videos replayed from real trial logs with mujoco.Renderer (small panels, short clips)."""

import json
import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import mujoco
import numpy as np
import pytest

from ovruf.cli import main
from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.errors import UserError
from ovruf.navigation import parse_method
from ovruf.scenes.files import load_scenario
from ovruf.video.render import ComparisonRenderer, TrialLog, parse_panel, render_comparison, world_for_logs

PANEL = (160, 128)


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    """Live trials of RUF and OV-RUF on the crossing scene, logs kept (real MuJoCo, the engine)."""
    logs = tmp_path_factory.mktemp("logs")
    specs = [TrialSpec(parse_method(m), 0, load_scenario("crossing")) for m in ("ruf", "ovruf")]
    records = run_trials(specs, log_dir=logs, threads=1)
    return records


@pytest.fixture(scope="module")
def logs(trials):
    return [TrialLog.load(r["log"]) for r in trials]


@pytest.fixture(scope="module")
def world(logs):
    return world_for_logs(logs)


def _frames(path):
    """Every decoded frame, and the container agrees on the count."""
    with imageio.get_reader(str(path), format="FFMPEG") as reader:
        frames = np.stack(list(reader.iter_data()))
        assert reader.count_frames() == len(frames)
        assert reader.get_meta_data()["codec"] == "h264"
    return frames


def test_mp4_decodes_with_the_expected_frames_and_size(tmp_path, logs, world):
    out, png = tmp_path / "v.mp4", tmp_path / "poster.png"
    info = render_comparison(logs, out, fps=10, panel=PANEL, duration=1.2, progress=False, world=world,
                             poster=png)
    frames = _frames(out)
    assert info["frames"] == 12 and frames.shape == (12, 128, 320, 3)
    assert frames.std() > 5  # not a blank picture
    # The clip ends before the trials do: the poster is its last frame (the video is lossy).
    poster = imageio.imread(png)
    assert poster.shape == frames[-1].shape
    assert np.abs(poster.astype(int) - frames[-1]).mean() < 6


def test_default_length_runs_until_the_last_trial_ends(tmp_path, logs, world):
    out, png = tmp_path / "full.mp4", tmp_path / "poster.png"
    info = render_comparison(logs, out, fps=4, panel=(64, 64), progress=False, world=world, poster=png)
    t_end = max(lg.t_end for lg in logs)
    assert info["frames"] == round((t_end + 1.0) * 4)
    assert _frames(out).shape == (info["frames"], 64, 128, 3)
    assert imageio.imread(png).shape == (64, 128, 3)


def _text_free(panel, cr):
    """The panel without the text at the top (label and scene, clock, case)."""
    rows = 3 * cr.font.cell_h + cr.font.px
    return panel[rows:]


def test_panels_differ_where_the_trajectories_differ(logs, world):
    ruf, ovruf = logs
    n = min(len(ruf.t), len(ovruf.t))
    gap = np.hypot(*(ruf.robot_pose[:n, :2] - ovruf.robot_pose[:n, :2]).T)
    assert gap[0] < 1e-9 and gap.max() > 0.3  # same start, different paths
    fps = 10.0
    k_apart = int(np.ceil(ruf.t[np.argmax(gap > 0.3)] * fps))
    with ComparisonRenderer(world, [ruf, ruf, ovruf], panel=PANEL, fps=fps) as cr:
        w = PANEL[0]
        first = cr.render_frame(0).copy()
        for k in range(1, k_apart + 1):
            frame = cr.render_frame(k)
        a, b, c = (frame[:, i * w:(i + 1) * w] for i in range(3))
        a0, c0 = first[:, :w], first[:, 2 * w:]
        # Same log, same pixels; same state at the start, same pixels outside the text.
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(_text_free(a0, cr), _text_free(c0, cr))
        apart = np.abs(_text_free(a, cr).astype(int) - _text_free(c, cr)).sum(-1) > 30
        assert apart.sum() > 40
        # Where each robot stands (projected through the top camera), the two pictures differ.
        i_r = cr.panels[0].log.t.searchsorted(k_apart / fps, side="right") - 1
        i_o = cr.panels[2].log.t.searchsorted(k_apart / fps, side="right") - 1
        for xy in (ruf.robot_pose[i_r, :2], ovruf.robot_pose[i_o, :2]):
            u, v = _pixel(world.model, cr.panels[0].data, xy, PANEL)
            patch = (slice(v - 1, v + 2), slice(u - 1, u + 2))  # the robot is ~6 px across here
            assert np.median(np.abs(a[patch].astype(int) - c[patch]).sum(-1)) > 60


def _pixel(model, data, xy, panel):
    """Pixel (column, row) of field point xy through the fixed camera `top` (pinhole, fovy)."""
    cam = model.camera("top").id
    w, h = panel
    f = 0.5 * h / np.tan(np.radians(model.cam_fovy[cam]) / 2)
    p = data.cam_xmat[cam].reshape(3, 3).T @ (np.array([xy[0], xy[1], 0.05]) - data.cam_xpos[cam])
    return int(round(w / 2 + f * p[0] / -p[2])), int(round(h / 2 - f * p[1] / -p[2]))


def test_replayed_poses_equal_the_live_trials_logged_poses(logs, world):
    model = world.model
    robot = model.body("robot/" + world.robot.body).id
    opps = [model.body(f"opp{k}/opponent").id for k in range(world.n_opponents)]
    with ComparisonRenderer(world, logs, panel=PANEL) as cr:
        for p in cr.panels:
            lg = p.log
            for i in np.linspace(0, len(lg.t) - 1, 7).astype(int):
                cr.pose_panel(p, i)
                d = p.data
                np.testing.assert_allclose(d.xpos[robot, :2], lg.robot_pose[i, :2], atol=1e-9)
                xmat = d.xmat[robot].reshape(3, 3)
                yaw = np.arctan2(xmat[1, 0], xmat[0, 0])
                assert abs(np.angle(np.exp(1j * (yaw - lg.robot_pose[i, 2])))) < 1e-9
                np.testing.assert_allclose(d.xpos[opps, :2], lg.opp_pos[i], atol=1e-9)
                # The replay world's own getters read the same state back.
                np.testing.assert_allclose(world.view(d).robot_position()[0], lg.robot_pose[i, :2], atol=1e-9)


def test_the_log_is_the_live_state(trials, world):
    """The log's first row is the live start: the scenario's start, and opponents at opponent_states(0)."""
    sc = load_scenario("crossing")
    lg = TrialLog.load(trials[0]["log"])
    np.testing.assert_allclose(lg.robot_pose[0, :2], sc.start, atol=1e-6)
    np.testing.assert_allclose(lg.opp_pos[0], sc.opponent_states(0.0)[0], atol=1e-3)
    assert lg.outcome == trials[0]["outcome"]


def test_each_panel_names_its_scene_and_seed(logs, world):
    import dataclasses

    lg = logs[0]
    assert lg.meta["scenario"]["name"] == "crossing" and lg.scene == "crossing"  # scripted: no seed
    scene = lg.meta["scenario"]

    def named(name, seed=0, behavior="scripted"):
        meta = {**lg.meta, "scenario": {**scene, "name": name}, "seed": seed, "opponent_behavior": behavior}
        return dataclasses.replace(lg, meta=meta)

    other = [named("protocol:7", 7), named("crossing", 3, "orca"), named("protocol:7:random", 7)]
    assert [x.scene for x in other] == ["protocol seed 7", "crossing, seed 3",
                                        "protocol seed 7, random motion"]
    with ComparisonRenderer(world, [lg, *other], panel=PANEL) as cr:
        frame = cr.render_frame(0)
        w, f = PANEL[0], cr.font
        pad = max(2, f.px // 3)
        line = [slice(pad + i * f.cell_h, pad + (i + 1) * f.cell_h) for i in range(4)]
        panels = [frame[:, i * w:(i + 1) * w].astype(int) for i in range(4)]
        changed = [np.abs(p - panels[0]).sum(-1) > 0 for p in panels[1:]]
        # beside the label, ending at the right margin, where caption and label fit side by side
        for c, caption in zip(changed[:2], other[:2], strict=True):
            cols = np.flatnonzero(c[line[0]].any(0))
            assert w - pad - f.px <= cols.max() < w - pad
            assert cols.min() >= w - pad - f.mask(caption.scene).shape[1]
        assert not changed[0][line[0].stop:].any()
        assert changed[1][line[1]].any()  # orca's panel also names its opponents on the clock's line
        # too long for that at 160 px: on the line under the case's, from the left margin
        c = changed[2].copy()
        c[line[0], w - pad - f.mask(lg.scene).shape[1]:] = False  # where the first panel has "crossing"
        assert not c[:line[3].start].any() and c[line[3]].sum() > 30
        assert np.flatnonzero(c[line[3]].any(0)).min() == pad


def test_an_ended_panel_holds_its_last_frame(logs, world):
    first, last = sorted(logs, key=lambda lg: lg.t_end)
    fps = 10.0
    k_end = int(np.ceil(first.t_end * fps))
    with ComparisonRenderer(world, [first, last], panel=PANEL, fps=fps) as cr:
        for k in range(k_end + 1):
            cr.render_frame(k)
        held = cr.frame[:, :PANEL[0]].copy()
        moving = cr.frame[:, PANEL[0]:].copy()
        for k in range(k_end + 1, k_end + 6):
            cr.render_frame(k)
        np.testing.assert_array_equal(cr.frame[:, :PANEL[0]], held)
        assert (cr.frame[:, PANEL[0]:] != moving).any()


def test_render_cli_simulates_then_replays(tmp_path):
    out = tmp_path / "c.mp4"
    assert main(["render", "--scenario", "crossing", "--methods", "ruf,ovruf", "--out", str(out),
                 "--panel", "160x128", "--fps", "5", "--duration", "1", "--no-progress"]) == 0
    assert _frames(out).shape == (5, 128, 320, 3)


def test_render_cli_replays_stored_results_without_simulating(tmp_path, trials, monkeypatch):
    import ovruf.engine.batch

    def no_simulation(*a, **k):
        raise AssertionError("--results must not run trials")

    monkeypatch.setattr(ovruf.engine.batch, "run_trials", no_simulation)
    (tmp_path / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in trials))
    out = tmp_path / "r.mp4"
    assert main(["render", "--results", str(tmp_path), "--seed", "0", "--methods", "ovruf", "--out", str(out),
                 "--panel", "160x128", "--fps", "5", "--duration", "0.6", "--no-progress"]) == 0
    assert _frames(out).shape == (3, 128, 160, 3)


def stored(tmp_path, *recs, tail=""):
    (tmp_path / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs) + tail)
    return tmp_path / "trials.jsonl"


def rec(method, seed, log="logs/x.npz", **extra):
    return {"method": method, "seed": seed, "outcome": "success", "log": log, **extra}


def test_stored_logs_skip_a_cut_last_line_and_leave_the_file_as_it_is(tmp_path):
    from ovruf.cli.commands.render import stored_logs

    # a run still writing (or killed) has a last line without its newline: read past it, never cut it
    jsonl = stored(tmp_path, rec("ruf", 0, "/a.npz"), rec("ovruf", 0, "/b.npz"),
                   tail=json.dumps(rec("fruf", 0, "/c.npz")))
    before = jsonl.read_bytes()
    assert stored_logs(tmp_path, 0, None) == ["/a.npz", "/b.npz"]
    assert stored_logs(tmp_path, 0, ["ovruf", "ruf"]) == ["/b.npz", "/a.npz"]
    assert jsonl.read_bytes() == before
    with pytest.raises(UserError, match=r"seed 0 has no trial of fruf; it has ruf, ovruf"):
        stored_logs(tmp_path, 0, ["fruf"])


@pytest.mark.parametrize("line, words", [
    ('{"method": "ruf", "seed": "x", "outcome": "success"}', "line 1: seed: expected an integer"),
    ('{"method": "ruf", "seed": 0}', "line 1: outcome: missing"),
    ("not json", "line 1 is not a trial record"),
])
def test_stored_logs_name_the_line_and_field_of_a_bad_record(tmp_path, line, words):
    from ovruf.cli.commands.render import stored_logs

    # "seed": "x" was a ValueError traceback from int() here
    jsonl = stored(tmp_path, rec("ovruf", 0))
    jsonl.write_text(line + "\n" + jsonl.read_text())
    with pytest.raises(UserError) as info:
        stored_logs(tmp_path, 0, None)
    assert str(info.value).startswith(f"{jsonl}: {words}")


def test_stored_logs_want_a_log_and_the_seed(tmp_path):
    from ovruf.cli.commands.render import stored_logs

    stored(tmp_path, rec("ruf", 1), rec("ovruf", 0, log=None))
    with pytest.raises(UserError, match="no trials with seed 2"):
        stored_logs(tmp_path, 2, None)
    with pytest.raises(UserError, match="the record of ovruf for seed 0 has no log"):
        stored_logs(tmp_path, 0, None)
    assert stored_logs(tmp_path, 1, None) == [str(tmp_path / "logs/x.npz")]  # relative to DIR


@pytest.mark.parametrize("argv, words", [
    (["--panel", "481x300"], "multiple of 16"),
    (["--panel", "abc"], "WIDTHxHEIGHT"),
    (["--scenario", "nowhere"], "unknown scenario"),
    (["--results", "no/such/dir"], "trials.jsonl"),
    (["--methods", "ruf,zigzag"], "zigzag"),
])
def test_bad_input_exits_2_with_a_short_message(tmp_path, capsys, argv, words):
    out = tmp_path / "x.mp4"
    assert main(["render", "--out", str(out), "--no-progress", *argv]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_bad_panel_from_the_shell_has_no_traceback(tmp_path):
    p = subprocess.run([sys.executable, "-m", "ovruf.cli", "render", "--panel", "481x300",
                        "--out", str(tmp_path / "x.mp4")], capture_output=True, text=True)
    assert p.returncode == 2 and "481" in p.stderr and "Traceback" not in p.stderr


def test_parse_panel():
    assert parse_panel("480x384") == (480, 384)
    assert parse_panel((160, 128)) == (160, 128)


def test_renderer_is_shared_and_sized_to_one_panel(logs, world):
    with ComparisonRenderer(world, logs, panel=PANEL) as cr:
        assert (cr.renderer.width, cr.renderer.height) == PANEL
        assert cr.frame.shape == (PANEL[1], 2 * PANEL[0], 3)
        assert isinstance(cr.renderer, mujoco.Renderer)


@pytest.mark.parametrize("which", ["burger", "car"])
def test_a_robot_of_its_own_replays_at_its_logged_poses(tmp_path, which, request):
    """A robot other than the default, named (the bundled Burger) or a file (MuJoCo's own car, where
    it is beside the checkout): the replay finds it from the log, its free joint, and keeps its
    height and build tilt."""
    robot = str(request.getfixturevalue("car_xml")) if which == "car" else which
    specs = [TrialSpec(parse_method("ovruf"), 0, load_scenario("crossing"))]
    record = run_trials(specs, robot=robot, log_dir=tmp_path, threads=1)[0]
    lg = TrialLog.load(record["log"])
    world = world_for_logs([lg])  # the robot comes from the log's meta
    if which == "car":
        assert Path(world.robot.path).resolve() == Path(robot).resolve()
    else:
        assert world.robot.path == which and lg.meta["robot"] == which
    body = world.model.body("robot/" + world.robot.body).id
    with ComparisonRenderer(world, [lg], panel=(64, 64)) as cr:
        p = cr.panels[0]
        z0 = None
        for i in (0, len(lg.t) // 2, len(lg.t) - 1):
            cr.pose_panel(p, i)
            np.testing.assert_allclose(p.data.xpos[body, :2], lg.robot_pose[i, :2], atol=1e-9)
            yaw = world.view(p.data).robot_yaw()[0]
            assert abs(np.angle(np.exp(1j * (yaw - lg.robot_pose[i, 2])))) < 1e-9
            z0 = p.data.xpos[body, 2] if z0 is None else z0
            assert p.data.xpos[body, 2] == pytest.approx(z0)
        assert cr.render_frame(0).std() > 5


def test_a_hand_written_log_without_opponents_renders(tmp_path):
    """A log given as a dict, on a world with no opponents: the robot's panel changes as it drives."""
    n = 60
    t = np.arange(n) * 0.05
    log = {"t": t, "robot_pose": np.stack([t - 1.0, 0 * t, 0 * t], -1), "opp_pos": np.zeros((n, 0, 2)),
           "case": np.full(n, 5), "obstacle": np.full(n, -1), "target": np.array([2.0, 0.0]),
           "meta": json.dumps({"label": "by hand", "outcome": "timeout"})}
    world = world_for_logs([TrialLog.load(log)])
    assert world.n_opponents == 0
    info = render_comparison([log], tmp_path / "k0.mp4", fps=10, panel=(64, 64), progress=False, world=world)
    frames = _frames(tmp_path / "k0.mp4")
    assert info["frames"] == round((t[-1] + 1.0) * 10) == len(frames)
    assert np.abs(frames[0].astype(int) - frames[20]).sum() > 0


def _hand_log(n_opponents: int, label: str) -> dict:
    """A short straight drive with opponents standing still, as a trial log would hold it."""
    n = 20
    t = np.arange(n) * 0.05
    opp = np.tile([[0.5 * j, 1.0] for j in range(n_opponents)], (n, 1, 1)).reshape(n, n_opponents, 2)
    return {"t": t, "robot_pose": np.stack([t - 1.0, 0 * t, 0 * t], -1), "opp_pos": opp,
            "case": np.full(n, 5), "obstacle": np.full(n, -1), "target": np.array([2.0, 0.0]),
            "meta": json.dumps({"label": label, "outcome": "timeout"})}


def test_logs_with_different_opponent_counts_are_refused_by_name(tmp_path, world):
    """One world serves every panel: a 0-opponent log beside a 2-opponent log is a UserError naming
    both, from world_for_logs and from the renderer given a world."""
    paths = []
    for k in (0, 2):
        paths.append(tmp_path / f"k{k}.npz")
        np.savez(paths[-1], **_hand_log(k, f"k{k}"))
    logs = [TrialLog.load(p) for p in paths]
    with pytest.raises(UserError, match="different numbers of opponents") as exc:
        world_for_logs(logs)
    assert f"{paths[0]}: 0" in str(exc.value) and f"{paths[1]}: 2" in str(exc.value)
    with pytest.raises(UserError, match="different numbers of opponents"):
        ComparisonRenderer(world_for_logs(logs[1:]), logs, panel=(64, 64))


def test_a_world_with_other_opponents_than_the_logs_is_refused(logs, world):
    """The world's extra opponents would stand at their homes in the video, as if in the scene."""
    bare = TrialLog.load(_hand_log(0, "alone"))
    assert world.n_opponents > 0
    with pytest.raises(UserError, match=f"the world has {world.n_opponents} opponent"):
        ComparisonRenderer(world, [bare], panel=(64, 64))


def test_replay_writes_the_logged_coordinates_themselves(logs, world):
    """The log's positions were read from qpos: the replay puts the very same numbers back, so the
    world's getters return them to the bit (heading within round-off of the quaternion)."""
    with ComparisonRenderer(world, logs, panel=PANEL) as cr:
        for p in cr.panels:
            lg, view = p.log, world.view(p.data)
            for i in range(0, len(lg.t), 7):
                cr.pose_panel(p, i)
                np.testing.assert_array_equal(view.robot_position()[0], lg.robot_pose[i, :2])
                np.testing.assert_array_equal(view.opponent_positions()[0], lg.opp_pos[i])
                assert abs(np.angle(np.exp(1j * (view.robot_yaw()[0] - lg.robot_pose[i, 2])))) < 1e-12


def test_rings_are_the_logs_r_and_R_else_ov_rufs_defaults(trials):
    from ovruf.navigation import OVRUFParams

    lg = TrialLog.load(trials[0]["log"])
    assert lg.rings == parse_method(lg.meta["method"]).rings
    own = _hand_log(0, "own")
    own["meta"] = json.dumps({"label": "own", "r": 0.3, "R": 1.1})
    assert TrialLog.load(own).rings == (0.3, 1.1)
    default = OVRUFParams()
    assert TrialLog.load(_hand_log(0, "bare")).rings == (default.r, default.R) != (0.3, 1.1)


def test_the_poster_is_the_first_frame_in_which_every_trial_has_ended(tmp_path):
    """t_end = 0.07 s at 100 fps: 0.07 * 100 rounds to 7.000000000000001, yet frame 7 (0.07 s) is the
    first to show the outcome. render_comparison's --poster and poster() make that same picture."""
    from ovruf.video.render import poster

    log = _hand_log(0, "short")
    log.update(t=np.array([0.0, 0.035, 0.07]),
               robot_pose=np.array([[-1.0, 0, 0], [-0.9, 0, 0], [-0.8, 0, 0]]),
               opp_pos=np.zeros((3, 0, 2)), case=np.full(3, 5), obstacle=np.full(3, -1))
    world = world_for_logs([TrialLog.load(log)])
    with ComparisonRenderer(world, [log], panel=(64, 64), fps=100) as cr:
        done = []
        for k in range(9):
            cr.render_frame(k)
            done.append(cr.panels[0].done)
            if k == 7:
                seventh = cr.frame.copy()
        assert done.index(True) == 7 == cr.first_frame_at(cr.t_end)
    png = tmp_path / "p.png"
    info = render_comparison([log], tmp_path / "v.mp4", fps=100, panel=(64, 64), duration=0.2, progress=False,
                             world=world, poster=png)
    assert info["poster_frame"] == 7
    np.testing.assert_array_equal(imageio.imread(png), seventh)
    alone = poster([log], tmp_path / "q.png", world=world, panel=(64, 64), fps=100)
    np.testing.assert_array_equal(alone, seventh)


@pytest.mark.parametrize("kw, words", [({"fps": 0}, "--fps"), ({"duration": -1.0}, "--duration"),
                                       ({"panel": (100, 64)}, "multiple of 16")])
def test_render_comparison_checks_its_numbers_before_building_a_world(tmp_path, monkeypatch, kw, words):
    import ovruf.video.render

    def no_world(*a, **k):
        raise AssertionError("the world was built before the numbers were checked")

    monkeypatch.setattr(ovruf.video.render, "build_world", no_world)
    with pytest.raises(UserError, match=words):
        render_comparison([_hand_log(0, "x")], tmp_path / "x.mp4", progress=False, **kw)
    assert not (tmp_path / "x.mp4").exists()


def test_the_trail_is_the_logs_whatever_the_frames_drawn(logs, world):
    """A frame is the same picture at any fps and whether or not the frames before it were drawn:
    the trail's vertices are log rows, not the frames that happened to be rendered."""
    t = 2.0
    with ComparisonRenderer(world, logs, panel=PANEL, fps=10) as cr:
        for k in range(21):
            in_order = cr.render_frame(k)
        in_order = in_order.copy()
    with ComparisonRenderer(world, logs, panel=PANEL, fps=10) as cr:
        alone = cr.render_frame(int(t * 10)).copy()
    with ComparisonRenderer(world, logs, panel=PANEL, fps=2.5) as cr:
        slower = cr.render_frame(int(t * 2.5)).copy()
    np.testing.assert_array_equal(alone, in_order)
    np.testing.assert_array_equal(slower, in_order)
