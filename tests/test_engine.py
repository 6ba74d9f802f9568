"""The lock-stepped engine on real MuJoCo: repeatable records and logs, outcomes, and the trial log."""

import json
import math

import numpy as np
import pytest

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.navigation import parse_method
from ovruf.scenes.files import scene_from_json
from ovruf.scenes.model import OpponentPath, Scenario, Segment
from ovruf.trial.outcomes import OUTCOMES

RECORD_KEYS = {"method", "name", "params", "seed", "scenario", "robot", "outcome", "warning", "time_to_goal",
               "path_length", "path_ratio", "min_clearance", "danger_share", "case_shares", "turning_effort",
               "energy", "steps", "sim_time", "log"}
LOG_KEYS = {"t", "robot_pose", "opp_pos", "opp_vel", "case", "F", "obstacle", "target", "start", "omega",
            "power", "meta"}


def _without_log_path(record):
    return {k: v for k, v in record.items() if k != "log"}


def test_same_seed_same_record_at_any_batch_size_thread_count_and_slot(tmp_path):
    # ORCA keeps per-trial state; a batch of 2 reuses every slot several times.
    methods = [parse_method("ovruf"), parse_method("orca"), parse_method("fruf")]
    specs = [TrialSpec(m, seed) for m in methods for seed in (3, 4)]
    seen = []
    a = run_trials(specs, threads=1, batch_size=2, log_dir=tmp_path / "a", on_record=seen.append)
    b = run_trials(specs[::-1], threads=2, batch_size=len(specs), log_dir=tmp_path / "b")[::-1]
    assert len(seen) == len(specs) and all(s in a for s in seen)  # on_record saw each record once
    for x, y in zip(a, b, strict=True):
        assert json.dumps(_without_log_path(x)) == json.dumps(_without_log_path(y))
        lx, ly = np.load(x["log"]), np.load(y["log"])
        assert set(lx.files) == set(ly.files) == LOG_KEYS
        for key in LOG_KEYS:
            assert np.array_equal(lx[key], ly[key]), (x["method"], x["seed"], key)
    # the trials are not all the same (the comparison above is not vacuous)
    assert len({r["path_length"] for r in a}) == len(a)


def test_records_and_logs_have_the_documented_fields(tmp_path):
    specs = [TrialSpec(parse_method("ovruf"), 7), TrialSpec(parse_method("ruf"), 7)]
    calls = []
    records = run_trials(specs, log_dir=tmp_path, progress=calls.append)
    assert calls == [1, 1]
    for r, spec in zip(records, specs, strict=True):
        assert RECORD_KEYS <= set(r)
        assert r["method"] == spec.method.label and r["seed"] == 7
        assert r["outcome"] in OUTCOMES
        assert math.isclose(sum(r["case_shares"]), 1.0, abs_tol=1e-12) and len(r["case_shares"]) == 5
        assert (r["time_to_goal"] is None) == (r["outcome"] != "success")
        log = np.load(r["log"])
        n = len(log["t"])
        assert log["robot_pose"].shape == (n, 3) and log["opp_pos"].shape == (n, 3, 2)
        assert log["opp_vel"].shape == (n, 3, 2) and log["F"].shape == (n, 2)
        assert log["case"].dtype == np.int8 and log["obstacle"].dtype == np.int8
        assert np.allclose(np.diff(log["t"]), 0.01)
        assert r["sim_time"] == pytest.approx(log["t"][-1]) and r["steps"] == n
        meta = json.loads(str(log["meta"]))
        assert meta["seed"] == 7 and meta["outcome"] == r["outcome"] and meta["label"] == r["method"]
        assert meta["r"] == 0.25 and meta["R"] == 0.8
        # the log starts where the scene does, facing the target, and the record is its metrics
        sc = scene_from_json(meta["scenario"])
        assert np.allclose(log["robot_pose"][0, :2], sc.start, atol=1e-9)
        heading = math.atan2(sc.target[1] - sc.start[1], sc.target[0] - sc.start[0])
        assert log["robot_pose"][0, 2] == pytest.approx(heading)
        path = np.hypot(*np.diff(log["robot_pose"][:, :2], axis=0).T).sum()
        assert r["path_length"] == pytest.approx(path, rel=1e-12)


def test_time_in_danger_uses_the_protocol_radius_not_the_methods_r(tmp_path):
    # docs/protocol.md fixes the danger zone at 0.25 m between centres for the metric, so that a sweep
    # over the method's r stays comparable. Seed 3: ruf with r = 0.4 comes within 0.4 m, not 0.25 m.
    (rec,) = run_trials([TrialSpec(parse_method("ruf:r=0.4"), 3)], log_dir=tmp_path)
    log = np.load(rec["log"])
    d = np.hypot(*(log["opp_pos"] - log["robot_pose"][:, None, :2]).transpose(2, 0, 1)).min(axis=1)
    assert json.loads(str(log["meta"]))["r"] == 0.4  # the method's own r is kept in the log
    assert (d <= 0.4).mean() > 0.05  # the method's radius would count steps (not vacuous)
    assert rec["danger_share"] == pytest.approx((d <= 0.25).mean(), abs=1e-15)


def _free_run(start, target, name="free"):
    return Scenario(start, target, (), name)


@pytest.mark.parametrize("which", ["default", "vss", "burger", "car"])
def test_without_opponents_the_robot_reaches_the_target_within_its_speed(which, request):
    # a bundled name, or MuJoCo's car where it is beside the checkout (its absence skips the car only)
    robot = {"default": None, "car": None}.get(which, which)
    if which == "car":
        robot = request.getfixturevalue("car_xml")
    scenes = [_free_run((-2.0, 0.0), (2.0, 0.0)), _free_run((-2.0, 1.2), (2.0, -1.4))]
    specs = [TrialSpec(parse_method(m), i, sc) for i, sc in enumerate(scenes) for m in ("ovruf", "apf")]
    for r, spec in zip(run_trials(specs, robot=robot), specs, strict=True):
        sc = spec.scenario
        straight = math.dist(sc.start, sc.target) - 0.1
        assert r["outcome"] == "success", r
        assert r["path_length"] / r["time_to_goal"] <= 0.7  # never faster than 0.7 m/s on average
        assert r["time_to_goal"] >= straight / 0.7  # a kinematic bound on the whole trip
        assert 1.0 <= r["path_ratio"] < 1.25
        assert r["min_clearance"] is None and r["danger_share"] == 0.0
        assert r["case_shares"][4] == 1.0  # no obstacle: always case 5


def test_ovruf_passes_a_standing_opponent_on_its_straight_path(tmp_path):
    # Centred 0.1 m off the line S-T: a robot driving straight would hit it (centres 0.1 m apart,
    # 0.2 m of radii). Dead centre, the spec's OV-RUF field turns only ~15 degrees away (3A + RV) and
    # grazes the opponent; that belongs to the method, not the engine.
    offset = 0.1
    blocker = OpponentPath((0.0, offset), (Segment(20.0, (0.0, 0.0)),))
    scene = Scenario((-2.0, 0.0), (2.0, 0.0), (blocker,), "blocked")
    (r,) = run_trials([TrialSpec(parse_method("ovruf"), 0, scene)], log_dir=tmp_path)
    assert r["outcome"] == "success", r
    assert r["min_clearance"] > 0
    log = np.load(r["log"])
    pose = log["robot_pose"]
    beside = np.abs(pose[:, 0]) < 0.05
    assert beside.any() and np.all(pose[beside, 1] < offset - 0.2)  # it went round, below it
    assert set(np.unique(log["case"])) > {5}  # the field reacted to the opponent
    assert np.abs(log["opp_pos"][:, 0, 0]).max() < 0.02  # and the opponent really stood there


class _ExplodingScenario(Scenario):
    """A scene whose opponent path turns NaN at 0.3 s: the servos get non-finite targets."""

    def opponent_states(self, t):
        pos, vel = super().opponent_states(t)
        bad = np.asarray(t) >= 0.3
        pos = np.where(bad[..., None, None], np.nan, pos)
        return pos, vel


def test_a_diverging_trial_is_recorded_with_its_warning_and_the_others_finish(tmp_path):
    mover = OpponentPath((0.0, 1.5), (Segment(20.0, (0.0, 0.0)),))
    bad = _ExplodingScenario((-2.0, 0.0), (2.0, 0.0), (mover,), "exploding")
    good = Scenario((-2.0, 0.0), (2.0, 0.0), (mover,), "fine")
    method = parse_method("ovruf")
    specs = [TrialSpec(method, 0, good), TrialSpec(method, 1, bad), TrialSpec(method, 2, good)]
    records = run_trials(specs, batch_size=3, log_dir=tmp_path)
    assert [r["outcome"] for r in records] == ["success", "diverged", "success"]
    diverged = records[1]
    assert diverged["warning"] and "mjWARN" in diverged["warning"]
    assert diverged["sim_time"] <= 0.35  # noticed at the next control step
    assert diverged["time_to_goal"] is None
    assert json.loads(str(np.load(diverged["log"])["meta"]))["outcome"] == "diverged"


def test_bad_arguments_are_refused():
    spec = TrialSpec(parse_method("ovruf"), 0)
    with pytest.raises(ValueError, match="^threads:"):
        run_trials([spec], threads=0)
    with pytest.raises(ValueError, match="^batch_size:"):
        run_trials([spec], batch_size=0)
    with pytest.raises(TypeError, match=r"specs\[0\]"):
        run_trials([("ovruf", 0)])
    assert run_trials([]) == []


def test_scenes_with_different_opponent_counts_run_in_one_call_in_order():
    one = Scenario((-2.0, 0.0), (2.0, 0.0), (OpponentPath((0.0, 1.8), (Segment(20.0, (0.0, 0.0)),)),), "one")
    none = _free_run((-2.0, 0.5), (2.0, 0.5), "none")
    method = parse_method("ruf")
    specs = [TrialSpec(method, 1, one), TrialSpec(method, 2, none), TrialSpec(method, 3)]
    records = run_trials(specs, batch_size=1)
    assert [r["seed"] for r in records] == [1, 2, 3]
    assert [r["scenario"] for r in records] == ["one", "none", "protocol:3"]
    assert records[1]["min_clearance"] is None and records[0]["min_clearance"] > 1.0


def test_a_trial_log_is_written_whole_or_not_at_all(tmp_path):
    from ovruf.engine.logwrite import write_log
    from ovruf.errors import UserError

    log = {"t": np.arange(3) * 0.01, "case": np.array([0, 1, 5], dtype=np.int8)}
    path = tmp_path / "ruf_0.npz"
    write_log(path, log)
    with np.load(path) as back:
        assert back["t"].tolist() == log["t"].tolist() and back["case"].dtype == np.int8
    taken = tmp_path / "taken.npz"
    taken.mkdir()  # a directory in the log's place: the rename fails
    with pytest.raises(UserError, match=f"{taken}: cannot write the trial log"):
        write_log(taken, log)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ruf_0.npz", "taken.npz"]
