"""`ovruf view` and render_mode="human": MuJoCo's viewer on a trial (docs/viewer.md).

Without a display: the keys, the pacing, the bad input, the live trial against the engine's record
and the replay's poses. Under Xvfb (skipped where it is not installed): the window itself, as a
screenshot of the X screen, with the robot's colour where the log puts the robot; real key presses
(xdotool) moving to the next seed and method; the env's "human" mode stepping in its window.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import json  # noqa: E402
import math  # noqa: E402
import select  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import textwrap  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from ovruf.cli import main  # noqa: E402
from ovruf.engine.batch import TrialSpec, run_trials  # noqa: E402
from ovruf.engine.plan import as_methods, plan  # noqa: E402
from ovruf.engine.rundir import record_line  # noqa: E402
from ovruf.errors import UserError  # noqa: E402
from ovruf.navigation import Method  # noqa: E402
from ovruf.trial.logfiles import relative_log  # noqa: E402
from ovruf.video.triallog import TrialLog  # noqa: E402
from ovruf.viewer.keys import KEYS  # noqa: E402
from ovruf.viewer.live import LiveTrials  # noqa: E402
from ovruf.viewer.session import ReplayTrials  # noqa: E402
from ovruf.viewer.window import Pacer  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


# -- without a display ---------------------------------------------------------------------------


def test_the_keys_are_glfws_and_help_lists_every_one(capsys):
    glfw = pytest.importorskip("glfw")
    # key_callback receives GLFW key codes: the table's must be GLFW's own constants
    expected = {"Space": glfw.KEY_SPACE, "Right": glfw.KEY_RIGHT, "Backspace": glfw.KEY_BACKSPACE,
                "Page Down": glfw.KEY_PAGE_DOWN, "Page Up": glfw.KEY_PAGE_UP, "Down": glfw.KEY_DOWN,
                "Up": glfw.KEY_UP}
    assert {k.name: k.code for k in KEYS} == expected
    actions = {k.action for k in KEYS}
    assert {"pause", "step", "restart", "next_seed", "previous_seed", "next_method"} <= actions
    with pytest.raises(SystemExit) as exc:
        main(["view", "--help"])
    assert exc.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    for k in KEYS:
        assert f"{k.name} {k.help}" in out
    for flag in ("--frames", "--speed", "--results", "--protocol", "--seed", "--method"):
        assert flag in out


def test_the_pacer_runs_speed_simulated_seconds_a_wall_second_and_holds_while_paused():
    wall = [100.0]
    p = Pacer(2.0, now=lambda: wall[0])
    wall[0] += 0.5
    assert p.due() == pytest.approx(1.0)  # 0.5 s of wall at x2
    p.pause(True)
    wall[0] += 3.0
    assert p.due() == pytest.approx(1.0)  # held
    p.pause(False)
    wall[0] += 0.25
    assert p.due() == pytest.approx(1.5)
    p.reset(7.0)
    wall[0] += 1.0
    assert p.due() == pytest.approx(9.0)
    with pytest.raises(ValueError, match="speed"):
        Pacer(0.0)


@pytest.mark.parametrize(("argv", "match"), [
    (["--speed", "0"], "--speed: must be within 0.01..100"),
    (["--speed", "nan"], "--speed"),
    (["--frames", "0"], "--frames: must be at least 1"),
    (["--seed", "-3", "--protocol"], "--seed"),
    (["--results", "nowhere"], "--results nowhere: no trials.jsonl there"),
    (["--results", "nowhere", "--scenario", "crossing"], "--results replays stored trials: --scenario"),
    (["--method", "nosuch"], "--method: nosuch"),
    (["--protocol", "--scenario", "crossing"], "--protocol and --scenario"),
])
def test_bad_input_is_one_line_and_exit_2(argv, match, capsys):
    assert main(["view", *argv]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1 and "Traceback" not in err, err


def test_without_a_display_the_viewer_says_so(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", "--method", "ruf", "--frames", "1"]) == 2
    err = capsys.readouterr().err
    assert "ovruf view: error: view: no display" in err and err.count("\n") == 1, err
    from ovruf.envs import NavigateEnv

    with pytest.raises(ValueError, match="render_mode: 'human' .* needs a display .*DISPLAY"):
        NavigateEnv(render_mode="human")


def test_a_live_trial_is_the_engines_trial():
    # the oracle: the engine's own record of the same method and seed (ovruf trials' path)
    the_plan = plan(as_methods(["ruf", "ovruf"]), [3])
    trials = LiveTrials(the_plan)
    for index, name in enumerate(["ruf", "ovruf"]):
        trial = trials.open(index, 3)
        while not trial.ended:
            trial.step()
        (expected,) = run_trials([TrialSpec(Method(name), 3)])
        for key in ("outcome", "steps", "time_to_goal", "path_length", "min_clearance", "energy"):
            assert trial.record[key] == expected[key], (name, key)
        lg, i = trial.frame()
        assert i == len(lg.t) - 1 == expected["steps"] - 1 and lg.outcome == expected["outcome"]
    # restart goes back to the first state, the same scene
    trial.restart()
    assert trial.t == 0.0 and not trial.ended
    trials.close()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A run directory as `ovruf trials` leaves it (trials.jsonl and logs): ruf and ovruf on seeds 3 and 5."""
    out = tmp_path_factory.mktemp("run")
    specs = [TrialSpec(Method(m), s) for s in (3, 5) for m in ("ruf", "ovruf")]
    records = run_trials(specs, log_dir=out / "logs")
    with open(out / "trials.jsonl", "w") as f:
        for r in records:
            f.write(record_line(relative_log(r, out)))
    return out, records


def test_a_replay_poses_the_logged_rows_and_walks_the_stored_seeds(run_dir):
    out, records = run_dir
    trials = ReplayTrials(out)
    assert trials.labels == ["ruf", "ovruf"] and trials.all_seeds == [3, 5]
    assert trials.seeds(3, 1) == 5 and trials.seeds(5, 1) == 3 and trials.seeds(3, -1) == 5
    trial = trials.open(1, 5)
    stored = next(r["log"] for r in records if r["method"] == "ovruf" and r["seed"] == 5)
    log = TrialLog.load(str(out / stored))
    trial.seek(1.0)
    i = trial.row
    assert log.t[i] <= 1.0 < log.t[i + 1]
    # the robot's body stands where the log says (read through MuJoCo's named access)
    robot = trial.data.body(f"robot/{trial.world.robot.body}")
    assert np.allclose(robot.xpos[:2], log.robot_pose[i, :2], atol=1e-9)
    trial.step()
    assert trial.row == i + 1
    trial.seek(math.inf)
    assert trial.ended and trial.frame()[1] == len(log.t) - 1
    with pytest.raises(UserError, match="no trials of apf"):
        ReplayTrials(out, ["apf"])
    with pytest.raises(UserError, match="--seed 4: the stored trials"):
        trials.first_seed(4)


def test_a_team_replay_follows_the_longest_robot_and_poses_every_robot(tmp_path):
    from ovruf.sim.world import team_prefix

    out = tmp_path / "team"
    records = run_trials([TrialSpec(Method("ruf"), 1, team=3)], log_dir=out / "logs")
    with open(out / "trials.jsonl", "w") as f:
        for r in records:
            f.write(record_line(relative_log(r, out)))
    trial = ReplayTrials(out).open(0, 1)
    longest = max(records, key=lambda r: r["steps"])
    assert trial.log_.robot_index == longest["robot_index"] and len(trial.log_.t) == longest["steps"]
    trial.seek(2.5)
    i = trial.row
    for j in range(3):  # each robot's body where the log has it, read through named access
        body = trial.data.body(f"{team_prefix(j)}{trial.world.robot.body}")
        assert np.allclose(body.xpos[:2], trial.log_.team_pose[i, j, :2], atol=1e-9), j
    # the teammates have moved apart from their starts: not the first row's pose
    assert np.abs(trial.log_.team_pose[i, :, :2] - trial.log_.team_pose[0, :, :2]).max() > 0.5


# -- under Xvfb ------------------------------------------------------------------------------------


@pytest.fixture
def xdisplay():
    """A fresh X server (Xvfb) on a free display, its number chosen by the server (-displayfd)."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("Xvfb is not installed (apt-get install -y xvfb)")
    pytest.importorskip("glfw")
    read, write = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(write), "-screen", "0", "1024x768x24", "-nolisten",
                             "tcp"], pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    try:
        ready, _, _ = select.select([read], [], [], 30)
        number = os.read(read, 64).decode().strip() if ready else ""
        if not number:
            pytest.fail("Xvfb did not report its display within 30 s")
        yield f":{number}"
    finally:
        os.close(read)
        proc.terminate()
        proc.wait(timeout=10)


def _env(display: str, **extra) -> dict:
    drop = ("MUJOCO_GL", "PYOPENGL_PLATFORM", "WAYLAND_DISPLAY")  # each test says what it runs under
    env = {k: v for k, v in os.environ.items() if k not in drop}
    return {**env, "DISPLAY": display, **extra}


def _python(code: str, env: dict, *args, timeout: float = 300) -> subprocess.CompletedProcess:
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code), *map(str, args)], capture_output=True,
                       text=True, env=env, timeout=timeout, cwd=REPO)
    assert r.returncode == 0, r.stderr[-3000:]
    return r


# The viewer's process: ovruf view's Python path, a live trial; at refresh K the loop waits while
# the window draws what it was handed, and the whole X screen is captured (ffmpeg's x11grab)
SCREENSHOT = """
    import json, os, subprocess, sys, time
    import imageio_ffmpeg
    from ovruf.viewer.session import view

    K, png = int(sys.argv[1]), sys.argv[2]
    shown = {}

    def on_frame(window, trial, n):
        if n != K:
            return
        time.sleep(2.0)  # the viewer's thread draws the data handed over (software GL: slow)
        subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-loglevel", "error", "-y", "-f", "x11grab",
                        "-draw_mouse", "0", "-video_size", "1024x768", "-i", os.environ["DISPLAY"],
                        "-frames:v", "1", png], check=True)
        lg, i = trial.frame()
        shown.update(pose=lg.robot_pose[i].tolist(), start=lg.robot_pose[0].tolist(), t=float(lg.t[i]),
                     size=window.viewport_size())

    out = view("ruf", seed=3, frames=K + 2, on_frame=on_frame)
    print(json.dumps({**shown, "out": out}))
"""


def _hue(rgb: np.ndarray) -> np.ndarray:
    """Hue in degrees of (..., 3) RGB."""
    r, g, b = np.moveaxis(rgb.astype(float), -1, 0)
    return np.degrees(np.arctan2(np.sqrt(3.0) * (g - b), 2.0 * r - g - b)) % 360.0


@pytest.mark.slow
def test_the_window_shows_the_robot_where_the_log_puts_it(xdisplay, tmp_path):
    import imageio.v3 as iio

    from ovruf.sim.world import build_world

    png = tmp_path / "screen.png"
    # MUJOCO_GL=glfw, as a desktop user's viewer process would have it
    r = _python(SCREENSHOT, _env(xdisplay, MUJOCO_GL="glfw"), 90, png, timeout=600)
    shown = json.loads(r.stdout.strip().splitlines()[-1])
    img = iio.imread(png)[..., :3]
    w, h = shown["size"]
    assert img.shape == (768, 1024, 3) and 200 < w <= 1024 and 200 < h <= 768
    window = img[:h, :w]
    # not blank: the field's picture, and outside the window (which opens at the screen's corner,
    # no window manager) the root window's black
    assert window.std() > 20 and np.mean(window.reshape(-1, 3)[:, 1] > 80) > 0.3
    assert img[h + 5:, :].max() < 10 and img[:, w + 5:].max() < 10

    # the oracle: the field's top camera as the model defines it, a pinhole of vertical fovy over
    # the window's viewport (MuJoCo's convention), looking down from its height
    world = build_world()
    model = world.model
    cam = model.camera("top")
    assert np.allclose(model.cam_mat0[cam.id].reshape(3, 3), np.eye(3))  # x right, y up, looking down -z
    height = float(model.cam_pos0[cam.id][2])
    f = (h / 2) / math.tan(math.radians(float(model.cam_fovy[cam.id])) / 2)

    cx, cy = model.cam_pos0[cam.id][:2]

    def pixel(xy, z=0.05):  # a point on the robot's body, a little over the floor
        s = f / (height - z)
        return w / 2 + s * (xy[0] - cx), h / 2 - s * (xy[1] - cy)

    body_rgba = model.geom_rgba[[g for g in range(model.ngeom)
                                 if model.geom_bodyid[g] == model.body(f"robot/{world.robot.body}").id
                                 and model.geom_group[g] < 3]]
    robot_hue = _hue(body_rgba[np.argmax(body_rgba[:, 2] - body_rgba[:, 0]), :3])  # the blue shell
    radius_px = f / height * world.robot.body_radius

    def share(xy):
        """Pixels within half the robot's radius of xy that have the robot's hue (saturated, lit)."""
        u, v = pixel(xy)
        yy, xx = np.mgrid[:h, :w]
        disc = (xx - u) ** 2 + (yy - v) ** 2 <= (0.5 * radius_px) ** 2
        px = window[disc].astype(float)
        sat = (px.max(-1) - px.min(-1)) / np.maximum(px.max(-1), 1)
        near = np.abs((_hue(px) - robot_hue + 180) % 360 - 180) < 15
        return float(np.mean(near & (sat > 0.4) & (px.max(-1) > 90))), disc.sum()

    here, n = share(shown["pose"][:2])
    # most of the disc: the shell's top, but for its heading stripe (yellow)
    assert n > 10 and here > 0.6, (here, shown)
    moved = np.hypot(*np.subtract(shown["pose"][:2], shown["start"][:2]))
    assert moved > 0.5  # the robot has left its start: its picture is not the first state's
    there, _ = share(shown["start"][:2])
    assert there < 0.2, there


KEYPRESS = """
    import json, os, subprocess, sys
    from ovruf.viewer.session import ReplayTrials, watch

    trials = ReplayTrials(sys.argv[1])
    geoms = {}

    def on_frame(window, trial, n):
        if n == 2:  # what the window was handed: the overlays, with every opponent's rings
            lg, i = trial.frame()
            geoms.update(ngeom=window.handle.user_scn.ngeom, k=lg.opp_pos.shape[1])
        if n == 3:  # real key presses into the window: X events, through GLFW to key_callback
            for key in ("Next", "Down"):
                subprocess.run(["xdotool", "search", "--sync", "--name", "MuJoCo", "windowfocus", "key", key],
                               check=True, timeout=60)

    print(json.dumps({**watch(trials, 0, 3, frames=40, on_frame=on_frame, all_rings=True), **geoms}))
"""


@pytest.mark.slow
def test_keys_pressed_in_the_window_move_to_the_next_seed_and_method(xdisplay, run_dir):
    if shutil.which("xdotool") is None:
        pytest.skip("xdotool is not installed (apt-get install -y xdotool)")
    out, _ = run_dir
    r = _python(KEYPRESS, _env(xdisplay), out, timeout=600)
    shown = json.loads(r.stdout.strip().splitlines()[-1])
    # started on ruf, seed 3; Page Down goes to the next stored seed, Down to the next method
    assert (shown["seed"], shown["method"]) == (5, "ovruf"), shown
    assert shown["frames"] == 40
    # all_rings: an R and an r ring of RING_SEGMENTS lines round each opponent, the answered one's
    # in its case colour and the others' in grey, beside the target's disc and ring
    from ovruf.video.overlay import RING_SEGMENTS

    assert shown["ngeom"] >= 2 * RING_SEGMENTS * shown["k"] + 1 + RING_SEGMENTS, shown


@pytest.mark.slow
def test_the_cli_replays_a_run_and_closes_after_frames(xdisplay, run_dir):
    out, _ = run_dir
    r = subprocess.run([sys.executable, "-m", "ovruf.cli", "view", "--results", str(out), "--seed", "5",
                        "--frames", "20", "--speed", "4", "--all-rings"], capture_output=True, text=True,
                       env=_env(xdisplay), timeout=600, cwd=REPO)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "view: 20 frames; last shown ruf on seed 5" in r.stderr, r.stderr


TEAM_REPLAY = """
    import dataclasses, json, sys
    import numpy as np
    from ovruf.video.render import TRAIL_STEP, _trail_vertices
    from ovruf.viewer.session import ReplayTrials, watch

    got = {}

    def on_frame(window, trial, n):
        if n != 25:
            return
        lg, i = trial.frame()
        got["with"] = window.handle.user_scn.ngeom
        window.draw(dataclasses.replace(lg, team_pose=None), i, trial.ended)  # the same row, one robot
        got["without"] = window.handle.user_scn.ngeom
        # the oracle: a teammate's trail is its vertices' segments, plus the line to where it is now
        got["segments"] = sum(len(_trail_vertices(lg.team_pose[: i + 1, j, :2], TRAIL_STEP))
                              for j in range(lg.team_pose.shape[1]) if j != lg.robot_index)
        got["robot_index"] = lg.robot_index

    shown = watch(ReplayTrials(sys.argv[1]), 0, 1, frames=30, speed=8, on_frame=on_frame)
    print(json.dumps({**shown, **got}))
"""


@pytest.mark.slow
def test_the_window_draws_a_teams_other_robots_with_their_trails(xdisplay, tmp_path):
    out = tmp_path / "team"
    records = run_trials([TrialSpec(Method("ruf"), 1, team=3)], log_dir=out / "logs")
    with open(out / "trials.jsonl", "w") as f:
        for r in records:
            f.write(record_line(relative_log(r, out)))
    r = _python(TEAM_REPLAY, _env(xdisplay), out, timeout=600)
    shown = json.loads(r.stdout.strip().splitlines()[-1])
    assert shown["frames"] == 30
    assert shown["segments"] > 2 and shown["with"] - shown["without"] == shown["segments"], shown


HUMAN = """
    import json, time
    import gymnasium as gym
    from ovruf.envs import MethodPolicy

    env = gym.make("ovruf.envs:ovruf/Navigate-v0", render_mode="human", scenario="crossing")
    policy = MethodPolicy("ovruf", env)
    obs, _ = env.reset(seed=0)
    start = time.monotonic()
    steps, done = 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        steps, done = steps + 1, terminated or truncated
        if steps == 100:
            wall = time.monotonic() - start
    window = env.unwrapped._renderer.window
    print(json.dumps({"wall": wall, "frames": window.frames, "running": window.is_running(),
                      "record": info["record"]}))
    env.close()
"""


@pytest.mark.slow
def test_render_mode_human_opens_the_viewer_and_steps_at_real_time(xdisplay):
    from ovruf.scenes.files import load_scenario

    r = _python(HUMAN, _env(xdisplay))
    shown = json.loads(r.stdout.strip().splitlines()[-1])
    assert shown["running"] and shown["frames"] >= 5
    # paced to the wall clock: 100 control steps (1 s) never faster than real time (a loaded machine
    # may be slower)
    assert shown["wall"] >= 0.95
    # the window reads the env's own MjData at every sync and changes nothing in it: the episode is
    # the engine's trial of OV-RUF on the crossing scene, to the last digit
    (expected,) = run_trials([TrialSpec(Method("ovruf"), 0, load_scenario("crossing"))])
    for key in ("outcome", "steps", "time_to_goal", "path_length", "min_clearance", "energy"):
        assert shown["record"][key] == expected[key], key
