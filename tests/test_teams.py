"""Teams (docs/protocol.md, "Teams"): N robots of ours in one trial.

The oracles: the protocol's rule for the teammates' draw, written again here with numpy alone;
kinematic bounds (two robots 3.8 m apart at <= 0.7 m/s each cannot meet before 3.8 / 1.4 s); the
one-robot engine's own records (N = 1 must be today's); the world's names.
"""

import json
import math

import numpy as np
import pytest

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.navigation import Method, register_method
from ovruf.scenes.draw import protocol_scenario
from ovruf.scenes.files import scene_from_json
from ovruf.scenes.team import crossings, draw_teammates, free_length, team_of
from ovruf.sim.world import build_world


def _straight(obs, params=None):
    """A method that ignores every obstacle: heads for its target (a unit F, as the speed law wants)."""
    d = np.asarray(obs.T) - np.asarray(obs.H)
    return d / np.hypot(d[:, 0], d[:, 1])[:, None]


def _head_on(offset=0.0):
    return scene_from_json({"name": "team_head_on", "robots": [
        {"start": [-1.9, 0.0], "target": [1.9, 0.0]},
        {"start": [1.9, offset], "target": [-1.9, offset]}]}, "head_on.json")


# -- the world -------------------------------------------------------------------------------------

def test_a_team_of_one_is_the_one_robot_world():
    one, plain = build_world(team=1), build_world()
    for attr in ("nq", "nv", "nu", "nbody", "ngeom", "nsensor", "nsensordata"):
        assert getattr(one.model, attr) == getattr(plain.model, attr)
    names = [one.model.sensor(i).name for i in range(one.model.nsensor)]
    assert names == [plain.model.sensor(i).name for i in range(plain.model.nsensor)]
    assert not any(n.startswith("mate") for n in names)


def test_teammates_get_their_own_prefixes_and_robot_0_keeps_its_names():
    world = build_world(team=3)
    model = world.model
    for prefix in ("robot/", "mate1/", "mate2/"):
        model.actuator(prefix + "left")
        model.actuator(prefix + "right")
        model.sensor(prefix + "contact_walls")
        model.sensor(prefix + "contact_opp2")
    for pair in ("robot/contact_mate1", "robot/contact_mate2", "mate1/contact_mate2"):
        model.sensor(pair)
    # robot 0's columns are where a one-robot world has them
    plain = build_world()
    assert model.joint("robot/" + world.robot.free_joint).qposadr[0] == \
        plain.model.joint("robot/" + plain.robot.free_joint).qposadr[0]
    assert model.sensor("robot/contact_walls").adr[0] == plain.model.sensor("robot/contact_walls").adr[0]
    assert model.nu == plain.model.nu + 2 * 2  # two wheels per teammate


@pytest.mark.parametrize("team", [0, 7, 2.5, True])
def test_bad_team_sizes_are_refused(team):
    with pytest.raises(ValueError, match="team"):
        build_world(team=team)
    with pytest.raises(ValueError, match="team"):
        TrialSpec(Method("ruf"), 0, team=team)


# -- the draw --------------------------------------------------------------------------------------

def _room(x, before):
    """Whether the line at x, y in [-1.5, 1.5], keeps an interval 0.5 m from every point: numpy's sort
    of the blocked intervals' ends, independent of the module's free_length."""
    pts = np.array(before)
    dx2 = (pts[:, 0] - x) ** 2
    near = dx2 < 0.25
    h = np.sqrt(0.25 - dx2[near])
    lo, hi = np.clip(pts[near, 1] - h, -1.5, 1.5), np.clip(pts[near, 1] + h, -1.5, 1.5)
    order = np.argsort(lo)
    reach = np.maximum.accumulate(np.concatenate(([-1.5], hi[order])))
    gaps = np.concatenate((lo[order], [1.5])) - reach
    return bool((gaps > 0).any())


def _hand_draw(seed, n, scene, restarts=200):
    """The protocol's Teams rule, as docs/protocol.md says it, with numpy only: a point redrawn until it
    is 0.5 m from the points before it; a line with no room left, or 10,000 draws without one, starts
    the teammates over from the same stream; None after `restarts` starts."""
    gen = np.random.Generator(np.random.PCG64([seed, 3]))
    fixed = [np.array(scene.start), np.array(scene.target)] + [np.array(o.start) for o in scene.opponents]
    for _ in range(restarts):
        before, out = list(fixed), []
        try:
            for j in range(1, n):
                pts = []
                for x in ((-2.0, 2.0) if j % 2 == 0 else (2.0, -2.0)):
                    if not _room(x, before):
                        raise LookupError
                    for _ in range(10_000):
                        p = np.array([x, gen.uniform(-1.5, 1.5)])
                        if min(np.linalg.norm(p - q) for q in before) >= 0.5:
                            break
                    else:
                        raise LookupError
                    before.append(p)
                    pts.append(tuple(p))
                out.append(tuple(pts))
        except LookupError:
            continue
        return tuple(out)
    return None


def test_free_length_by_hand():
    assert free_length(-2.0, []) == 3.0
    assert free_length(-2.0, [(-2.0, 0.0)]) == pytest.approx(2.0)  # (-0.5, 0.5) blocked
    assert free_length(-2.0, [(-2.0, -1.5), (-2.0, 1.5)]) == pytest.approx(2.0)  # half a metre at each end
    assert free_length(-2.0, [(-1.5, 0.0)]) == 3.0  # 0.5 m off the line: touches, blocks nothing
    assert free_length(-2.0, [(-1.7, 0.0)]) == pytest.approx(3.0 - 2 * 0.4)  # sqrt(0.25 - 0.09) = 0.4
    assert free_length(2.0, [(2.0, y) for y in (-1.25, -0.5, 0.25, 1.0)]) == pytest.approx(0.0)


@pytest.mark.parametrize("seed", range(0, 64, 8))
def test_the_teammates_draw_is_the_protocols_rule(seed):
    scene = protocol_scenario(seed)
    mates = draw_teammates(seed, 4, scene)
    assert mates == _hand_draw(seed, 4, scene)
    # five or six robots can leave a start line with no room (four points 0.5 m apart can block all
    # of its 3 m): the draw starts over, and refuses only a seed on which no start fits six
    for n in (5, 6):
        hand = _hand_draw(seed, n, scene)
        if hand is None:
            assert n == 6
            with pytest.raises(ValueError, match="no room"):
                draw_teammates(seed, n, scene)
        else:
            assert draw_teammates(seed, n, scene) == hand
    # the rule's consequences, checked directly
    for n in (4, 5):
        team = draw_teammates(seed, n, scene)
        for j, (s, t) in enumerate(team, start=1):
            assert s[0] == (-2.0 if j % 2 == 0 else 2.0) and t[0] == -s[0]
            assert -1.5 <= s[1] <= 1.5 and -1.5 <= t[1] <= 1.5
        points = [scene.start, scene.target, *(o.start for o in scene.opponents),
                  *(p for st in team for p in st)]
        for a in range(3 + scene.n_opponents, len(points)):  # each drawn point against all before it
            assert min(math.dist(points[a], points[b]) for b in range(a)) >= 0.5
    # a smaller team is the same stream cut short (up to four robots never start over); a team of one
    # draws nothing
    assert draw_teammates(seed, 3, scene) == mates[:2]
    assert draw_teammates(seed, 2, scene) == mates[:1]
    assert draw_teammates(seed, 1, scene) == ()


def test_five_robots_find_room_where_the_first_draw_had_none():
    # seeds on which the first pass of five robots runs out of room (found with the hand rule, one start)
    found = []
    for seed in range(40):
        scene = protocol_scenario(seed)
        if _hand_draw(seed, 5, scene, restarts=1) is None:
            found.append(seed)
            assert draw_teammates(seed, 5, scene) == _hand_draw(seed, 5, scene)
    assert found  # about three in ten seeds (293 of 1,000): the case is met


def test_crossings_count_proper_intersections():
    # by hand: 1 runs from (2, 1) to (-2, -1), y = x / 2, through 0's y = 0 at the origin; 2 stays above it
    S = np.array([[-2.0, 0.0], [2.0, 1.0], [-2.0, 1.5]])
    T = np.array([[2.0, 0.0], [-2.0, -1.0], [2.0, 1.2]])
    assert crossings(S, T) == 1
    # against the parametric solution on random teams
    gen = np.random.default_rng(7)
    for _ in range(50):
        S, T = gen.uniform(-2, 2, (5, 2)), gen.uniform(-2, 2, (5, 2))
        expected = sum(_segments_cross(S[j], T[j], S[k], T[k]) for j in range(5) for k in range(j + 1, 5))
        assert crossings(S, T) == expected


def _segments_cross(a, b, c, d):
    # by the parametric solution of a + s (b - a) = c + u (d - c), 0 < s, u < 1
    m = np.array([b - a, c - d]).T
    if abs(np.linalg.det(m)) < 1e-12:
        return False
    s, u = np.linalg.solve(m, c - a)
    return 0 < s < 1 and 0 < u < 1


def test_a_scene_file_lists_robots_and_bad_entries_are_named():
    scene = _head_on(0.05)
    assert scene.n_robots == 2
    S, T = team_of(0, 2, scene)
    assert S.tolist() == [[-1.9, 0.0], [1.9, 0.05]] and T.tolist() == [[1.9, 0.0], [-1.9, 0.05]]
    assert scene_from_json(json.loads(json.dumps(scene.to_json())), "again.json") == scene
    from ovruf.errors import UserError
    bad = {"robots": [{"start": [-2, 0], "target": [2, 0]}, {"start": [9, 0], "target": [2, 1]}]}
    with pytest.raises(UserError, match=r"^b.json: robots\[1\]\.start: the robot must be inside"):
        scene_from_json(bad, "b.json")
    with pytest.raises(UserError, match=r"^b.json: robots\[1\]: missing key 'target'"):
        scene_from_json({"robots": [{"start": [-2, 0], "target": [2, 0]}, {"start": [1, 0]}]}, "b.json")
    with pytest.raises(UserError, match=r"^b.json: start: differs from robots\[0\]\.start"):
        scene_from_json({"start": [0, 0], "target": [2, 0],
                         "robots": [{"start": [-2, 0], "target": [2, 0]}]}, "b.json")
    with pytest.raises(ValueError, match="lists 2 robots"):
        TrialSpec(Method("ruf"), 0, scenario=scene, team=3)
    assert TrialSpec(Method("ruf"), 0, scenario=scene).team == 2


# -- trials ----------------------------------------------------------------------------------------

def test_a_team_of_one_gives_todays_records():
    specs = [TrialSpec(Method(m), s) for m in ("ovruf", "orca") for s in (1, 2)]
    today = run_trials(specs, threads=1)
    ones = run_trials([TrialSpec(sp.method, sp.seed, team=1) for sp in specs], threads=1)
    assert json.dumps(ones) == json.dumps(today)
    assert not {"team", "team_success", "team_crossings"} & set(today[0])


def test_two_robots_head_on_collide_when_they_ignore_each_other():
    register_method("straight", _straight, kind="function")
    records = run_trials([TrialSpec(Method("straight"), 0, scenario=_head_on())], threads=1)
    assert [r["robot_index"] for r in records] == [0, 1]
    assert [r["outcome"] for r in records] == ["collision_team", "collision_team"]
    assert records[0]["steps"] == records[1]["steps"]  # both end on the same step
    # centres 3.8 m apart meet at 0.2 m: 3.6 m closed at no more than 2 x 0.7 m/s
    assert records[0]["sim_time"] >= 3.6 / 1.4
    assert records[0]["sim_time"] <= 20.0
    assert all(r["team"] == 2 and r["team_success"] is False for r in records)


def test_two_orca_robots_head_on_share_the_avoidance_and_both_arrive():
    records = run_trials([TrialSpec(Method("orca"), 0, scenario=_head_on())], threads=1)
    assert [r["outcome"] for r in records] == ["success", "success"]
    assert all(r["team_success"] is True for r in records)
    # neither could arrive faster than its straight 3.7 m to the goal circle at 0.7 m/s
    assert all(r["time_to_goal"] >= 3.7 / 0.7 for r in records)


def test_a_robot_that_succeeded_stays_where_it_stopped(tmp_path):
    # robot 1's short trip ends long before robot 0's long one, which passes near it
    scene = scene_from_json({"name": "short_and_long", "robots": [
        {"start": [-2.0, 1.0], "target": [2.0, 1.0]},
        {"start": [-0.3, -0.5], "target": [0.3, -0.5]}]}, "s.json")
    records = run_trials([TrialSpec(Method("ovruf"), 0, scenario=scene)], threads=1, log_dir=tmp_path)
    assert [r["outcome"] for r in records] == ["success", "success"]
    assert records[1]["steps"] < records[0]["steps"] - 100
    log = np.load(records[0]["log"])
    pose = log["team_pose"]  # (n, 2, 3): every robot over robot 0's rows
    end = records[1]["steps"] - 1
    held = pose[end:, 1, :2]
    assert np.hypot(*(held - pose[end, 1, :2]).T).max() <= 0.02
    assert np.hypot(*(pose[end, 1, :2] - np.array([0.3, -0.5]))) <= 0.1
    # robot 1's own log stops where it ended
    assert len(np.load(records[1]["log"])["t"]) == records[1]["steps"]
    assert records[1]["log"].endswith(".robot1.npz")


def test_the_methods_see_their_teammates_flagged_after_the_opponents():
    seen = []

    def look(obs, params=None):
        if not seen:
            seen.append((np.array(obs.O), np.array(obs.teammate), np.array(obs.H), np.array(obs.ids)))
        return _straight(obs)

    register_method("look", look, kind="function")
    run_trials([TrialSpec(Method("look"), 5, team=3)], threads=1)
    O, teammate, H, ids = seen[0]
    assert O.shape == (3, 3 + 2, 2) and teammate.shape == (3, 5)
    assert (teammate == [False, False, False, True, True]).all()
    S, _ = team_of(5, 3, protocol_scenario(5))
    assert np.allclose(H, S, atol=1e-9)  # rows are robots 0, 1, 2 at their starts
    for j in range(3):
        others = [m for m in range(3) if m != j]
        assert np.allclose(O[j, 3:], S[others], atol=1e-9)
        assert np.allclose(O[j, :3], [o.start for o in protocol_scenario(5).opponents], atol=1e-3)


def test_per_robot_records_count_the_team_per_seed():
    specs = [TrialSpec(Method(m), s, team=3) for m in ("ruf", "apf") for s in (0, 1)]
    records = run_trials(specs, threads=1)
    assert len(records) == 12
    for m in ("ruf", "apf"):
        for s in (0, 1):
            mine = [r for r in records if r["method"] == m and r["seed"] == s]
            assert [r["robot_index"] for r in mine] == [0, 1, 2]
            assert len({r["team_success"] for r in mine}) == 1
            assert mine[0]["team_success"] == all(r["outcome"] == "success" for r in mine)
            assert len({r["team_crossings"] for r in mine}) == 1
    # robot 0 starts where the seed's one-robot scene starts it
    one = run_trials([TrialSpec(Method("ruf"), 0)], threads=1)[0]
    assert records[0]["path_ratio"] is not None and one["seed"] == records[0]["seed"]


def test_pursuers_chase_the_nearest_robot():
    from ovruf.opponents.behaviors import OpponentSetup
    from ovruf.opponents.pursue import PursueOpponents
    from ovruf.trial.team import TeamState

    part = PursueOpponents(OpponentSetup(1, 1, 0.01, np.arange(3) * 0.01))
    part.setpoint[0, 0] = (0.0, 0.0)
    part.heading[0, 0] = math.pi / 2  # facing +y: the robot below is behind it
    part.speed[0, 0] = 0.3
    H0 = np.array([[2.0, 0.0]])
    state = TeamState(H0, np.zeros(1), np.zeros(1), np.zeros(1), np.zeros((1, 2)), H0, np.zeros((1, 1, 2)),
                      np.zeros((1, 1, 2)), np.zeros(1, dtype=int), 0.01, 2000, np.array([0]), slice(None),
                      np.zeros(1, bool), np.zeros(1, bool), np.zeros((1, 8)))
    state.team_H = np.array([[[2.0, 0.0], [0.0, 1.0]]])  # robot 1 is nearer, straight ahead
    _, vel = part.command(state)
    assert np.allclose(vel[0, 0], [0.0, 0.3])  # no turn: it heads on for robot 1


def test_team_records_are_the_same_whatever_the_batch_and_threads():
    specs = [TrialSpec(Method(m), s, team=3) for m in ("ovruf", "orca") for s in range(2)]
    a = run_trials(specs, threads=1, batch_size=2)
    b = run_trials(specs, threads=2, batch_size=6)
    assert json.dumps(a) == json.dumps(b)


# -- the command line ------------------------------------------------------------------------------

@pytest.mark.parametrize("value, words", [("0", "must be 1 to 6 robots, got 0"), ("7", "must be 1 to 6"),
                                          ("-1", "must be 1 to 6")])
def test_a_bad_team_is_one_line_naming_the_flag_and_exit_2(tmp_path, capsys, value, words):
    from ovruf.cli import main

    assert main(["trials", "--methods", "ruf", "--trials", "1", "--team", value, "--out",
                 str(tmp_path / "x"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ovruf trials: error: --team: ") and words in err[0]
    assert not (tmp_path / "x").exists()


def test_a_team_run_from_the_command_line_and_its_resume(tmp_path, capsys):
    from ovruf.cli import main

    out = tmp_path / "run"
    argv = ["trials", "--methods", "ruf", "--trials", "2", "--team", "2", "--out", str(out), "--no-progress",
            "--threads", "1", "--no-logs"]
    assert main(argv) == 0, capsys.readouterr().err
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert [(r["seed"], r["robot_index"]) for r in records] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert json.loads((out / "run.json").read_text())["team"] == 2
    md = (out / "summary.md").read_text()
    assert "## Teams" in md
    header = (out / "summary.csv").read_text().splitlines()[0].split(",")
    assert header[-10:] == ["team", "team_trials", "team_successes", "team_success_rate",
                            "team_success_ci_low", "team_success_ci_high", "collision_team_rate",
                            "collision_team_ci_low", "collision_team_ci_high", "mean_team_crossings"]
    row = dict(zip(header, (out / "summary.csv").read_text().splitlines()[1].split(","), strict=True))
    won = sum(r["team_success"] for r in records if r["robot_index"] == 0)
    assert int(row["team_successes"]) == won and int(row["team_trials"]) == 2
    capsys.readouterr()
    # another team size is another experiment
    assert main([*argv[:6], "3", *argv[7:], "--resume"]) == 2
    assert "--resume: the team size differs" in capsys.readouterr().err
    assert main([*argv[:6], "1", *argv[7:], "--resume"]) == 2
    # the same one resumes, running only the new seed
    assert main([*argv[:4], "3", *argv[5:], "--resume"]) == 0
    assert len((out / "trials.jsonl").read_text().splitlines()) == 6


def test_a_one_robot_summary_has_no_team_columns(tmp_path, capsys):
    from ovruf.cli import main

    out = tmp_path / "one"
    assert main(["trials", "--methods", "ruf", "--trials", "1", "--out", str(out), "--no-progress",
                 "--no-logs", "--threads", "1"]) == 0
    assert "team" not in (out / "summary.csv").read_text()
    assert "## Teams" not in (out / "summary.md").read_text()
    assert "team" not in json.loads((out / "run.json").read_text())


def test_ovruf_run_takes_team(tmp_path):
    import ovruf

    results = ovruf.run("orca", seeds=[3], team=2, logs=False)
    assert [r["robot_index"] for r in results.records] == [0, 1]
    with pytest.raises(ovruf.UserError, match="^team: must be 1 to 6"):
        ovruf.run("orca", seeds=[3], team=9)


def test_the_bench_measures_a_team_per_robot_trial():
    import importlib.util
    import sys

    from conftest import REPO

    sys.path.insert(0, str(REPO / "runners"))  # bench.py imports its sibling bench modules
    spec = importlib.util.spec_from_file_location("bench_for_teams", REPO / "runners" / "bench.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.team_cost(1, methods=("ruf",), team=2, repeats=1, threads=1)
    assert out["trials"] == 1
    assert sum(out["outcomes_one"].values()) == 1 and sum(out["outcomes_team"].values()) == 2
    assert out["cpu_ms_per_robot_trial_one"] > 0 and out["cpu_ms_per_robot_trial_team"] > 0
    assert math.isclose(out["ratio"], out["cpu_ms_per_robot_trial_team"] / out["cpu_ms_per_robot_trial_one"])


def test_a_sweep_runs_teams_and_names_a_bad_team(tmp_path, capsys):
    from ovruf.cli import main

    study = tmp_path / "s.toml"
    study.write_text('method = "ruf"\nseeds = {count = 2}\nteam = 2\n[grid]\nR = [0.6, 0.8]\n')
    out = tmp_path / "sw"
    argv = ["sweep", "--config", str(study), "--out", str(out), "--threads", "1", "--no-progress"]
    assert main(argv) == 0, capsys.readouterr().err
    records = [json.loads(line) for line in (out / "sweep.jsonl").read_text().splitlines()]
    assert len(records) == 2 * 2 * 2 and {r["team"] for r in records} == {2}
    assert sorted({(r["method"], r["seed"], r["robot_index"]) for r in records}) == sorted(
        (m, s, j) for m in {r["method"] for r in records} for s in (0, 1) for j in (0, 1))
    assert json.loads((out / "run.json").read_text())["team"] == 2
    capsys.readouterr()
    assert main(["sweep", "--config", str(study), "--out", str(out), "--threads", "1", "--no-progress",
                 "--team", "1", "--resume"]) == 2
    assert "team size differs" in capsys.readouterr().err
    study.write_text('method = "ruf"\nseeds = {count = 2}\nteam = 8\n[grid]\nR = [0.6, 0.8]\n')
    assert main(["sweep", "--config", str(study), "--out", str(tmp_path / "bad"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "s.toml: team: must be 1 to 6 robots, got 8" in err[0]


def test_a_team_video_draws_every_robot_with_its_trail(tmp_path):
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from ovruf.video import render

    team = run_trials([TrialSpec(Method("orca"), 3, team=3)], threads=1, log_dir=tmp_path / "team")
    one = run_trials([TrialSpec(Method("orca"), 3)], threads=1, log_dir=tmp_path / "one")
    longest = max(team, key=lambda r: r["steps"])
    logs = [render.TrialLog.load(longest["log"])]
    assert logs[0].team == 3 and logs[0].robot_index == longest["robot_index"]
    world = render.world_for_logs(logs)
    assert world.team == 3
    mate = np.array(render.MATE_TRAIL_RGBA[:3]) * 255

    def mate_pixels(frame):
        return int((np.abs(frame.astype(float) - mate).max(axis=2) < 12).sum())

    frame = render.poster(logs, tmp_path / "team.png", time=3.0, panel=(320, 256), world=world)
    alone = render.poster([one[0]["log"]], tmp_path / "one.png", time=3.0, panel=(320, 256))
    assert mate_pixels(alone) == 0
    assert mate_pixels(frame) > 50  # two teammates' trails, 3 s of them
    # a one-robot world cannot replay a team's log
    from ovruf.errors import UserError
    with pytest.raises(UserError, match="robot"):
        render.poster(logs, tmp_path / "x.png", world=build_world())


def test_the_field_plot_of_a_teams_robot_sees_its_teammates(tmp_path, capsys):
    from ovruf.report.fieldplot import field_grid

    empty = scene_from_json({"name": "empty", "start": [-2.0, 0.0], "target": [2.0, 0.0]}, "e.json")
    alone = field_grid("ruf", empty, 0.0, spacing=0.25, window=(-1.0, 1.0, -0.5, 0.5))
    # without obstacles every arrow points at the target (2, 0)
    d = np.array([2.0, 0.0]) - np.stack([alone.X, alone.Y], axis=-1)
    straight = d / np.linalg.norm(d, axis=-1, keepdims=True)
    assert np.allclose(np.stack([alone.U, alone.V], axis=-1), straight, atol=1e-9)
    # robot 1 of a team going to (-2, 0), a teammate standing at the origin: near it the field turns
    mates = (np.array([-2.0, 0.0]), np.array([[0.0, 0.0]]), np.zeros((1, 2)))
    team = field_grid("ruf", empty, 0.0, spacing=0.25, window=(-1.0, 1.0, -0.5, 0.5), mates=mates)
    assert team.target.tolist() == [-2.0, 0.0] and team.mate_pos.tolist() == [[0.0, 0.0]]
    near = np.hypot(team.X, team.Y) < 0.8
    d = np.array([-2.0, 0.0]) - np.stack([team.X, team.Y], axis=-1)
    toward = d / np.linalg.norm(d, axis=-1, keepdims=True)
    F = np.stack([team.U, team.V], axis=-1)
    assert not np.allclose(F[near], toward[near], atol=1e-3)
    assert np.allclose(F[~near], toward[~near], atol=1e-9)  # beyond R the teammate is not answered

    from ovruf.cli import main

    out = tmp_path / "f.png"
    assert main(["field", "--protocol", "--seed", "3", "--team", "2", "--robot-index", "1", "--method", "ruf",
                 "--out", str(out)]) == 0
    assert out.stat().st_size > 0
    assert main(["field", "--protocol", "--seed", "3", "--team", "2", "--robot-index", "2",
                 "--out", str(out)]) == 2
    assert "--robot-index: must be 0 .. 1" in capsys.readouterr().err


def test_reproduce_runs_teams_and_their_perception_section(tmp_path, capsys):
    from ovruf.cli import main

    out = tmp_path / "rep"
    assert main(["reproduce", "--trials", "1", "--seed", "4", "--team", "2", "--opponent-motion", "aimed",
                 "--reactive-trials", "0", "--out", str(out), "--no-progress", "--threads", "1",
                 "--no-logs"]) == 0, capsys.readouterr().err
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    methods = {r["method"] for r in records}
    assert len(records) == 2 * len(methods) and {r["robot_index"] for r in records} == {0, 1}
    md = (out / "summary.md").read_text()
    assert "## Teams" in md and "## Under a camera's eyes (`realistic` perception)" in md
    seen = [json.loads(line) for line in (out / "realistic" / "trials.jsonl").read_text().splitlines()]
    assert len(seen) == len(records) and {(r["team"], r["perception"]) for r in seen} == {(2, "realistic")}
    assert json.loads((out / "run.json").read_text())["team"] == 2


def test_orca_opponents_avoid_every_robot_of_the_team():
    from ovruf.opponents import orca as orca_opponents

    seen = []
    real = orca_opponents.OrcaOpponents.command

    def command(self, state):
        out = real(self, state)
        if not seen:
            sim = self.sims[int(state.ids[0])]
            k = self.k
            at = [sim.get_agent_position(k + j) for j in range(3)]
            seen.append((sim.get_num_agents(), [(a.x, a.y) for a in at],
                         np.array(state.team_H[0])))
        return out

    orca_opponents.OrcaOpponents.command = command
    try:
        records = run_trials([TrialSpec(Method("ruf"), 2, opponent_behavior="orca", team=3)], threads=1)
    finally:
        orca_opponents.OrcaOpponents.command = real
    assert len(records) == 3 and {r["opponent_behavior"] for r in records} == {"orca"}
    agents, robots, team_H = seen[0]
    assert agents == 3 + 3  # three opponents, three robots
    S, _ = team_of(2, 3, protocol_scenario(2))
    assert np.allclose(team_H, S, atol=1e-9)  # the first step: every robot at its start
    # pyrvo moved its robot agents by one step; they were set where the robots are
    assert all(np.hypot(*(np.array(p) - s)) < 0.01 for p, s in zip(robots, S, strict=True))


def test_a_crash_between_a_teams_records_runs_that_trial_again_on_resume(tmp_path, capsys):
    from ovruf.cli import main
    from ovruf.engine.rundir import read_records

    out = tmp_path / "run"
    argv = ["trials", "--methods", "ruf", "--trials", "3", "--team", "3", "--out", str(out), "--no-progress",
            "--threads", "1", "--no-logs"]
    assert main(argv) == 0, capsys.readouterr().err
    jsonl = out / "trials.jsonl"
    lines = jsonl.read_text().splitlines(keepends=True)
    full = [json.loads(line) for line in lines]
    assert len(full) == 9
    # the crash: the last trial's robot 0 written, robot 1 cut mid-line, robot 2 never
    last = full[6]["seed"]
    assert [r["seed"] for r in full[6:]] == [last] * 3
    jsonl.write_text("".join(lines[:7]) + lines[7][:40])
    assert len(read_records(jsonl, repair=False)) == 6  # a reader sees the complete trials only
    assert len(jsonl.read_text().splitlines()) == 8  # and leaves the file alone
    assert main([*argv, "--resume"]) == 0, capsys.readouterr().err
    now = jsonl.read_text().splitlines(keepends=True)
    assert now[:6] == lines[:6]  # the complete trials kept, not run again
    again = [json.loads(line) for line in now]
    assert [(r["seed"], r["robot_index"]) for r in again[6:]] == [(last, j) for j in range(3)]
    drop = ("log", "created", "ovruf_version")
    assert [{k: v for k, v in r.items() if k not in drop} for r in again] == \
        [{k: v for k, v in r.items() if k not in drop} for r in full]
    # a team short of robots anywhere but the end is a hand edit: named, exit 2
    jsonl.write_text("".join(lines[:4] + lines[5:]))
    assert main([*argv, "--resume"]) == 2
    err = capsys.readouterr().err
    assert f"line 4: method 'ruf', seed {full[3]['seed']}: 2 of its team's 3 records" in err
    assert "Traceback" not in err
