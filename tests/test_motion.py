"""Opponent motion: `aimed` (the protocol's draw) and `random` (headings drawn uniformly).

The random scenes are checked against a re-implementation of docs/protocol.md's random draw written
here from the text (numpy 2-vectors, not the module's scalar floats); the aimed scenes stay the
golden ones (tests/test_golden.py). Then the flag and the file keys through trials and sweep.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ovruf.cli import main
from ovruf.engine.rundir import read_records
from ovruf.errors import UserError
from ovruf.scenes.draw import check_motion, protocol_scenario

LO, HI = np.array([-2.35, -1.85]), np.array([2.35, 1.85])


def random_scene_by_hand(seed: int, k: int = 3):
    """Start, target, opponent starts and each opponent's pieces [(duration, velocity)], from the text."""
    rng = np.random.Generator(np.random.PCG64(seed))
    S = np.array([-2.0, rng.uniform(-1.5, 1.5)])
    T = np.array([2.0, rng.uniform(-1.5, 1.5)])
    starts = []
    while len(starts) < k:
        p = np.array([rng.uniform(-1.5, 1.5), rng.uniform(-1.8, 1.8)])
        if (np.linalg.norm(p - S) >= 0.8 and np.linalg.norm(p - T) >= 0.3
                and all(np.linalg.norm(p - q) >= 0.5 for q in starts)):
            starts.append(p)
    paths = []
    for start in starts:
        p, t, pieces = start.copy(), 0.0, []
        while t < 20.0:
            duration = rng.uniform(1.0, 3.0)
            speed = rng.uniform(0.2, 0.5)
            heading = rng.uniform(-math.pi, math.pi)
            duration = min(duration, 20.0 - t)
            t += duration
            v = speed * np.array([math.cos(heading), math.sin(heading)])
            left = duration
            while left > 0:  # mirror at the margin box, both components at a corner
                hits = [((HI[i] if v[i] > 0 else LO[i]) - p[i]) / v[i] if v[i] != 0 else math.inf
                        for i in range(2)]
                hits = [max(h, 0.0) for h in hits]
                th = min(hits)
                if th >= left:
                    pieces.append((left, v.copy()))
                    p = p + v * left
                    break
                if th > 0:
                    pieces.append((th, v.copy()))
                    p = p + v * th
                    left -= th
                v = np.where(np.array(hits) <= th, -v, v)
        paths.append(pieces)
    return S, T, starts, paths


@pytest.mark.parametrize("seed", [0, 1, 2, 7, 41, 123, 999])
def test_random_motion_is_drawn_as_the_protocol_says(seed):
    scene = protocol_scenario(seed, 3, "random")
    S, T, starts, paths = random_scene_by_hand(seed)
    assert scene.name == f"protocol:{seed}:random"
    assert np.allclose(scene.start, S, atol=1e-12) and np.allclose(scene.target, T, atol=1e-12)
    for opp, start, pieces in zip(scene.opponents, starts, paths, strict=True):
        assert np.allclose(opp.start, start, atol=1e-12)
        assert len(opp.segments) == len(pieces)
        for seg, (duration, v) in zip(opp.segments, pieces, strict=True):
            assert seg.duration == pytest.approx(duration, abs=1e-9)
            assert np.allclose(seg.velocity, v, atol=1e-12)


def test_a_seed_keeps_its_start_target_and_opponent_starts_but_not_its_paths():
    for seed in range(50):
        aimed, rand = protocol_scenario(seed, 4), protocol_scenario(seed, 4, "random")
        assert (aimed.start, aimed.target) == (rand.start, rand.target)
        assert [o.start for o in aimed.opponents] == [o.start for o in rand.opponents]
        assert [o.segments for o in aimed.opponents] != [o.segments for o in rand.opponents]


def _approaching(scene) -> list[bool]:
    """For each opponent, does its first segment head towards the start-target line?"""
    (sx, sy), (tx, ty) = scene.start, scene.target
    out = []
    for o in scene.opponents:
        (px, py), (vx, vy) = o.start, o.segments[0].velocity
        side = (tx - sx) * (py - sy) - (ty - sy) * (px - sx)  # which side of the line, times |T - S|
        rate = (tx - sx) * vy - (ty - sy) * vx  # how fast that changes
        out.append(side * rate < 0)
    return out


def test_random_opponents_keep_the_protocol_speeds_stay_inside_and_cover_20_s():
    approaching = []
    for seed in range(100):
        scene = protocol_scenario(seed, 3, "random")
        for o in scene.opponents:
            speeds = [math.hypot(*s.velocity) for s in o.segments]
            assert 0.2 <= min(speeds) and max(speeds) <= 0.5
            times, pos, _ = o.breakpoints()
            assert times[-1] == pytest.approx(20.0)
            assert np.all(pos >= LO - 1e-9) and np.all(pos <= HI + 1e-9)
        approaching += _approaching(scene)
    # aimed at nothing: about half the first segments head towards the robot's line, by chance; the
    # aimed ones nearly all do (a 30-degree noise seldom turns them away)
    assert 0.4 < np.mean(approaching) < 0.6
    aimed = [a for seed in range(100) for a in _approaching(protocol_scenario(seed, 3))]
    assert np.mean(aimed) > 0.85


def test_an_unknown_motion_is_refused():
    with pytest.raises(ValueError, match="motion"):
        protocol_scenario(0, 3, "chaotic")
    with pytest.raises(UserError, match="exp.toml: opponent_motion: unknown opponent motion"):
        check_motion("chaotic", "exp.toml: opponent_motion")


# ------------------------------------------------------------------------------- commands and files


def test_trials_with_random_motion_record_it_and_resume_only_with_it(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["trials", "--methods", "ruf", "--trials", "2", "--no-logs", "--out", str(out), "--no-progress"]
    assert main(args + ["--opponent-motion", "random"]) == 0
    records = read_records(out / "trials.jsonl")
    assert {r["opponent_motion"] for r in records} == {"random"}
    assert {r["scenario"] for r in records} == {"protocol:0:random", "protocol:1:random"}
    assert json.loads((out / "run.json").read_text())["opponent_motion"] == "random"
    capsys.readouterr()
    assert main(args + ["--resume"]) == 2  # aimed by default: another experiment
    assert "opponent motion differs" in capsys.readouterr().err
    assert main(args + ["--resume", "--opponent-motion", "random"]) == 0


def test_aimed_records_say_so_and_match_the_python_api(tmp_path):
    from ovruf.engine.batch import TrialSpec, run_trials
    from ovruf.navigation import parse_method

    out = tmp_path / "run"
    assert main(["trials", "--methods", "fruf", "--trials", "2", "--no-logs", "--out", str(out),
                 "--no-progress"]) == 0
    records = read_records(out / "trials.jsonl")
    assert {r["opponent_motion"] for r in records} == {"aimed"}
    direct = run_trials([TrialSpec(parse_method("fruf"), s) for s in (0, 1)])
    for mine, theirs in zip(sorted(records, key=lambda r: r["seed"]), direct, strict=True):
        # every field the engine gives, the same (the command adds what identifies the run)
        theirs = json.loads(json.dumps(theirs))
        assert {k: mine[k] for k in theirs if k not in ("log", "robot")} == \
            {k: v for k, v in theirs.items() if k not in ("log", "robot")}


def test_the_experiment_file_takes_the_motion_and_a_fixed_scene_refuses_it(tmp_path, capsys):
    config = tmp_path / "exp.toml"
    config.write_text('trials = 1\nopponent_motion = "random"\n[methods]\nbase = "ruf"\n', encoding="utf-8")
    out = tmp_path / "run"
    assert main(["trials", "--config", str(config), "--no-logs", "--out", str(out), "--no-progress"]) == 0
    assert read_records(out / "trials.jsonl")[0]["scenario"] == "protocol:0:random"
    config.write_text('opponent_motion = "wild"\n[methods]\nbase = "ruf"\n', encoding="utf-8")
    capsys.readouterr()
    assert main(["trials", "--config", str(config), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{config}: opponent_motion" in err and "wild" in err
    assert main(["trials", "--methods", "ruf", "--scenario", "crossing", "--opponent-motion", "random",
                 "--out", str(tmp_path / "y")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--opponent-motion" in err and "fixed scenario" in err


def test_a_sweep_takes_the_motion_from_its_file_or_the_flag(tmp_path, capsys):
    config = tmp_path / "s.toml"
    config.write_text('method = "ovruf"\nseeds = {count = 2}\nopponent_motion = "random"\n'
                      '[grid]\nR = [0.8]\n', encoding="utf-8")
    out = tmp_path / "a"
    assert main(["sweep", "--config", str(config), "--out", str(out), "--no-progress"]) == 0
    records = read_records(out / "sweep.jsonl")
    assert {r["opponent_motion"] for r in records} == {"random"}
    assert {r["scenario"] for r in records} == {"protocol:0:random", "protocol:1:random"}
    assert json.loads((out / "run.json").read_text())["opponent_motion"] == "random"
    assert "random motion" in (out / "summary.md").read_text()
    flag = tmp_path / "b"
    assert main(["sweep", "--config", str(config), "--out", str(flag), "--opponent-motion", "aimed",
                 "--no-progress"]) == 0
    assert {r["scenario"] for r in read_records(flag / "sweep.jsonl")} == {"protocol:0", "protocol:1"}
    config.write_text('method = "ovruf"\nseeds = {count = 2}\nopponent_motion = "wild"\n[grid]\nR = [0.8]\n',
                      encoding="utf-8")
    capsys.readouterr()
    assert main(["sweep", "--config", str(config), "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{config}: opponent_motion" in err


def test_an_older_aimed_run_without_the_key_still_resumes(tmp_path):
    out = tmp_path / "run"
    args = ["trials", "--methods", "ruf", "--trials", "2", "--no-logs", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    manifest = json.loads((out / "run.json").read_text())
    del manifest["opponent_motion"]  # as an ovruf from before the motion wrote it
    (out / "run.json").write_text(json.dumps(manifest))
    assert main(args[:4] + ["3"] + args[5:] + ["--resume"]) == 0
    assert len(read_records(out / "trials.jsonl")) == 3
