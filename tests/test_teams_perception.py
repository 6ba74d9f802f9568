"""A team's trials through a perception stage (docs/protocol.md, "Teams", "What each robot sees"):
one camera per trial shows every robot of it, worked out again from the logged truth (the frame taken
at or before t - delay); what each robot's method sees of a teammate is what the camera shows of
that teammate's own pose; a lost packet is the whole team's; and the records repeat on any threads.
Real MuJoCo trials, few and short.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_perception import _arrived_frame, _exact, _truth_at

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.errors import UserError
from ovruf.navigation import Method, register_method, unregister_method
from ovruf.navigation.obs import State
from ovruf.perception.registry import register_perception, unregister_perception
from ovruf.perception.stage import SceneState

K = 3  # the protocol's opponents


def _team(tmp_path, perception, seeds=(0,), method="ovruf", team=3, **kw):
    specs = [TrialSpec(Method(method), s, perception=perception, team=team) for s in seeds]
    records = run_trials(specs, threads=kw.pop("threads", 1), log_dir=tmp_path, **kw)
    return records, [dict(np.load(r["log"])) for r in records]


def test_every_robot_is_seen_as_the_latest_frame_shows_it(tmp_path):
    rate, delay = 60.0, 0.05
    records, logs = _team(tmp_path, _exact(delay=delay), seeds=(2,))
    assert [r["robot_index"] for r in records] == [0, 1, 2]
    for j, log in enumerate(logs):
        last = _arrived_frame(len(log["t"]), rate, delay)
        early = last < 0
        truth = _truth_at(log, last[~early] / rate, "robot_pose")  # this robot's own pose
        seen = log["seen_robot_pose"]
        assert seen.shape == (len(log["t"]), 3)
        assert np.abs(seen[~early, :2] - truth[:, :2]).max() < 1e-12, j
        assert np.abs(np.angle(np.exp(1j * (seen[~early, 2] - truth[:, 2])))).max() < 1e-12, j
        opp = _truth_at(log, last[~early] / rate, "opp_pos")
        assert np.abs(log["seen_opp_pos"][~early] - opp).max() < 1e-12
        # before any frame: the start, at rest (its heading as drawn, the log's through MuJoCo's quaternion)
        assert np.abs(seen[early] - log["robot_pose"][0]).max() < 1e-12
        # the robot moves, and what is seen of it lags by about the delay
        assert np.linalg.norm(seen[:, :2] - log["robot_pose"][:, :2], axis=-1).max() > 0.2 * delay
        # one camera: the opponents are seen alike by every robot, over the rows they share
        n = min(len(log["t"]), len(logs[0]["t"]))
        assert np.array_equal(log["seen_opp_pos"][:n], logs[0]["seen_opp_pos"][:n])
        assert records[j]["perception"].startswith("realistic") and records[j]["frames"] > 10
    # the trial's own figures are its camera's: the same on every robot's record
    assert len({(r["frames"], r["missed_detections"], r["lost_commands"]) for r in records}) == 1


@pytest.fixture
def looker():
    seen = []

    def look(obs, params=None):
        fields = ("H", "theta", "Vr", "O", "Vo", "ids", "teammate")
        seen.append({f: np.array(getattr(obs, f)) for f in fields})
        d = np.asarray(obs.T) - np.asarray(obs.H)
        return d / np.hypot(d[:, 0], d[:, 1])[:, None]

    register_method("look", look, kind="function")
    yield seen
    unregister_method("look")


def test_a_robot_sees_its_teammates_as_the_camera_shows_them(tmp_path, looker):
    perception = "realistic:position_noise=0.01,heading_noise=0.05,missing=0.2"
    (r0, *_), logs = _team(tmp_path, perception, seeds=(4,), method="look")
    steps = [o for o in looker if len(o["ids"]) == 3]  # while every robot runs: rows 0, 1, 2
    assert len(steps) > 50
    noise = []
    for row, o in enumerate(steps):
        assert (o["ids"] == [0, 1, 2]).all() and (o["teammate"] == [False] * K + [True, True]).all()
        for j in range(3):
            others = [m for m in range(3) if m != j]
            # teammate columns: the other robots' own seen poses and velocities, the same frame
            assert np.array_equal(o["O"][j, K:], o["H"][others])
            assert np.array_equal(o["Vo"][j, K:], o["Vr"][others])
            assert np.array_equal(o["O"][j, :K], o["O"][0, :K])  # one camera for all of them
            # and the log holds what robot j saw of itself, its heading too
            assert np.array_equal(logs[j]["seen_robot_pose"][row, :2], o["H"][j])
            assert logs[j]["seen_robot_pose"][row, 2] == o["theta"][j]
            noise.append(o["H"][j] - logs[j]["robot_pose"][row, :2])
    err = np.linalg.norm(noise, axis=-1)
    # seen is not true (noise, the 45 ms delay at up to 0.7 m/s), and never far from it
    assert err.max() > 1e-3 and err.max() < 0.7 * 0.045 + 5 * 0.01 * np.sqrt(2)
    assert r0["missed_detections"] > 0


def test_a_lost_packet_is_the_whole_teams(tmp_path):
    # every command lost: no robot ever gets a torque, so none moves
    records, logs = _team(tmp_path, _exact(command_loss=1.0), seeds=(1,), method="ruf")
    assert [r["outcome"] for r in records] == ["timeout"] * 3
    for r, log in zip(records, logs, strict=True):
        assert r["lost_commands"] == r["steps"]
        assert np.abs(log["robot_pose"][:, :2] - log["robot_pose"][0, :2]).max() < 1e-3
        assert not log["power"].any()
    moving, _ = _team(tmp_path / "b", _exact(), seeds=(1,), method="ruf")
    assert all(r["lost_commands"] == 0 and r["path_length"] > 0.5 for r in moving)


def test_team_records_under_a_camera_repeat_on_any_threads_and_batches(tmp_path):
    specs = [TrialSpec(Method(m), s, perception="realistic", team=3) for m in ("ruf", "orca") for s in (0, 3)]
    one = run_trials(specs, threads=1, batch_size=1, log_dir=tmp_path / "a")
    two = run_trials(specs, threads=2, log_dir=tmp_path / "b")
    strip = [{k: v for k, v in r.items() if k != "log"} for r in one]
    assert [json.dumps(r, sort_keys=True) for r in strip] == \
        [json.dumps({k: v for k, v in r.items() if k != "log"}, sort_keys=True) for r in two]
    # paired: both methods of a seed meet the same camera, whose noise shows on the opponents (their
    # scripted paths are the same while no robot touches them: the first second)
    for s in (0, 3):
        firsts = [r for r in one if r["seed"] == s and r["robot_index"] == 0]
        seen = [np.load(r["log"])["seen_opp_pos"][:100] for r in firsts]
        assert len(seen) == 2 and np.array_equal(seen[0], seen[1])
        true = np.load(next(r["log"] for r in one if r["seed"] == s))["opp_pos"][:100]
        assert not np.array_equal(seen[0], true)


class _Plain:
    """A user's stage that shows the truth as a plain State (no headings of its obstacles)."""

    def __init__(self, params, setup):
        self.k = setup.k

    def initialize_episode(self, slots, start, seeds):
        assert start.shape[1] == 1 + self.k  # robot 0, the opponents and its teammates

    def see(self, s):
        assert isinstance(s, SceneState) and s.O_theta.shape == (len(s.ids), self.k)
        return State(s.H, s.theta, s.omega, s.Vr, s.T, s.O, s.Vo, s.ids, s.dt, s.k)


class _BadHeadings(_Plain):
    def see(self, s):
        return SceneState(s.H, s.theta, s.omega, s.Vr, s.T, s.O, s.Vo, s.ids, s.dt, s.k,
                          O_theta=s.O_theta[:, :1])


def test_a_users_stage_serves_a_team_and_its_bad_headings_are_named():
    register_perception("plain_truth", _Plain)
    register_perception("bad_heads", _BadHeadings)
    try:
        specs = [TrialSpec(Method("ruf"), 2, team=3)]
        exact = run_trials(specs, threads=1)
        truth = run_trials([TrialSpec(Method("ruf"), 2, perception="plain_truth", team=3)], threads=1)
        # a stage that shows the truth drives the team as the exact state does
        keep = ("outcome", "steps", "path_length", "min_clearance", "robot_index")
        assert [{k: r[k] for k in keep} for r in truth] == [{k: r[k] for k in keep} for r in exact]
        with pytest.raises(UserError, match=r"perception bad_heads: see gave O_theta of shape \(1, 1\)"):
            run_trials([TrialSpec(Method("ruf"), 2, perception="bad_heads", team=3)], threads=1)
    finally:
        unregister_perception("plain_truth")
        unregister_perception("bad_heads")


def test_a_team_under_a_camera_from_the_command_line(tmp_path, capsys):
    from ovruf.cli import main

    out = tmp_path / "run"
    argv = ["trials", "--methods", "ruf", "--trials", "2", "--team", "2", "--perception", "realistic",
            "--out", str(out), "--no-progress", "--threads", "1", "--no-logs"]
    assert main(argv) == 0, capsys.readouterr().err
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert [(r["seed"], r["robot_index"]) for r in records] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert all(r["perception"] == "realistic" and r["opp_pos_error_mean"] > 0 for r in records)
    run = json.loads((out / "run.json").read_text())
    assert run["team"] == 2 and run["perception"]["name"] == "realistic"
    md = (out / "summary.md").read_text()
    assert "## Teams" in md and "realistic" in md


def test_a_team_sweep_sees_through_a_camera(tmp_path, capsys):
    from ovruf.cli import main

    study = tmp_path / "s.toml"
    study.write_text('method = "ruf"\nseeds = {count = 2}\nteam = 2\nperception = "friendly"\n'
                     '[grid]\nR = [0.6, 0.8]\n')
    out = tmp_path / "sw"
    argv = ["sweep", "--config", str(study), "--out", str(out), "--threads", "1", "--no-progress"]
    assert main(argv) == 0, capsys.readouterr().err
    records = [json.loads(line) for line in (out / "sweep.jsonl").read_text().splitlines()]
    assert len(records) == 2 * 2 * 2 and {(r["team"], r["perception"]) for r in records} == {(2, "friendly")}
    assert "Best first: team success rate" in (out / "summary.md").read_text()
