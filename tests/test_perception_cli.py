"""--perception on the command line, `perception` in experiment, sweep and scene files and in
ovruf.run, resuming under another perception, and what summaries and field plots say of it, on real
MuJoCo, with short trials of one small scene."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import ovruf
from ovruf.cli import main
from ovruf.perception.registry import parse_perception
from ovruf.perception.snapshot import seen_opponents
from ovruf.scenes.files import load_scenario

# the robot 1.2 m from its target, one opponent crossing its line: a trial of about 2 s
SCENE = {"name": "short", "start": [-1.0, 0.0], "target": [0.2, 0.0],
         "opponents": [{"start": [-0.3, 0.7], "segments": [{"duration": 5.0, "velocity": [0.0, -0.3]}]}]}


@pytest.fixture
def scene(tmp_path) -> Path:
    path = tmp_path / "short.json"
    path.write_text(json.dumps(SCENE))
    return path


def _trials(out: Path, scene: Path, *flags: str) -> int:
    return main(["trials", "--methods", "ovruf", "--scenario", str(scene), "--no-progress", "--no-logs",
                 "--out", str(out), *flags])


def _records(out: Path, name: str = "trials.jsonl") -> list[dict]:
    return [json.loads(line) for line in (out / name).read_text().splitlines()]


def _error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_none_is_no_flag_at_all_and_the_flag_reaches_the_records(tmp_path, scene, capsys):
    assert _trials(tmp_path / "plain", scene) == 0
    assert _trials(tmp_path / "none", scene, "--perception", "none") == 0
    plain, none = (tmp_path / "plain", tmp_path / "none")
    assert (plain / "trials.jsonl").read_text() == (none / "trials.jsonl").read_text()
    assert (plain / "summary.md").read_text() == (none / "summary.md").read_text()
    manifests = [json.loads((d / "run.json").read_text()) for d in (plain, none)]
    for m in manifests:
        m.pop("provenance")
    assert manifests[0] == manifests[1] and "perception" not in manifests[0]
    (record,) = _records(plain)
    assert "perception" not in record and "opp_pos_error_mean" not in record
    assert "## Perception" not in (plain / "summary.md").read_text()

    seen = tmp_path / "seen"
    assert _trials(seen, scene, "--perception", "realistic:delay=0.02", "--trials", "2") == 0
    records = _records(seen)
    assert [r["seed"] for r in records] == [0, 1]  # a fixed scene's seeds draw the camera's noise
    for r in records:
        assert r["perception"] == "realistic:delay=0.02"
        assert r["perception_params"]["delay"] == 0.02 and r["perception_params"]["rate"] == 60.0
        # 20 ms late at 0.3 m/s, with 1.3 mm of noise: some millimetres off, never metres
        assert 0.001 < r["opp_pos_error_mean"] < 0.05 and r["frames"] > 60
    assert records[0]["opp_pos_error_mean"] != records[1]["opp_pos_error_mean"]
    manifest = json.loads((seen / "run.json").read_text())
    assert manifest["perception"]["name"] == "realistic" and manifest["perception"]["params"]["delay"] == 0.02
    summary = (seen / "summary.md").read_text()
    assert "## Perception" in summary and "`realistic:delay=0.02`" in summary
    # the table's position error is the records' mean, in mm; a fixed scene's seeds are no repeats
    section = summary[summary.index("## Perception"):]
    row = next(line for line in section.splitlines() if line.startswith("| ovruf | 2 |"))
    mean = sum(r["opp_pos_error_mean"] for r in records) / 2
    assert row.split("|")[3].strip() == f"{1000 * mean:.1f}"
    assert "identical" not in summary


def test_resume_under_another_perception_is_refused(tmp_path, scene, capsys):
    out = tmp_path / "run"
    assert _trials(out, scene, "--perception", "friendly") == 0
    capsys.readouterr()
    assert _trials(out, scene, "--perception", "realistic", "--resume") == 2
    err = _error(capsys)
    assert "--resume" in err and '"friendly"' in err and '"realistic"' in err
    assert _trials(out, scene, "--resume") == 2  # none is another perception too
    assert '"none"' in _error(capsys)
    # the same parameters, however written, are the same experiment
    same = "friendly:delay=0.045,position_noise=0.0003"
    assert _trials(out, scene, "--perception", same, "--resume", "--trials", "2") == 0
    assert len(_records(out)) == 2
    # a run without perception (a run.json without the key, records without the field) resumes as none
    old = tmp_path / "old"
    assert _trials(old, scene) == 0
    assert _trials(old, scene, "--perception", "none", "--resume", "--trials", "2") == 0
    capsys.readouterr()
    assert _trials(old, scene, "--perception", "realistic", "--resume") == 2
    assert "--resume" in _error(capsys)


def test_bad_values_name_the_flag_or_the_file_and_its_key(tmp_path, scene, capsys):
    out = str(tmp_path / "never")
    bad = {("--perception", "realistic:delay=-1"): "--perception: delay: must be >= 0",
           ("--perception", "bogus"): "--perception: perception: unknown perception 'bogus'",
           ("--perception", "realistic:color=red"): "--perception: ",
           ("--perception", "none:delay=1"): "--perception: none: takes no parameters"}
    for flags, message in bad.items():
        assert main(["trials", "--methods", "ovruf", "--trials", "1", "--out", out, *flags]) == 2
        assert message in _error(capsys), flags
    config = tmp_path / "exp.toml"
    for value, message in (('"realistic:window=1"', "perception: window: an integer >= 2"),
                           ("5", "perception: expected a string")):
        config.write_text(f'perception = {value}\n[methods]\na = "ruf"\n')
        assert main(["trials", "--config", str(config), "--out", out]) == 2
        assert f"{config}: {message}" in _error(capsys)
    scene_file = tmp_path / "bad_scene.json"
    for value, message in (("realistic:missing=2", "perception: missing: a probability in [0, 1]"),
                           (7, "perception: expected a perception")):
        scene_file.write_text(json.dumps({**SCENE, "perception": value}))
        assert main(["trials", "--methods", "ruf", "--scenario", str(scene_file), "--out", out]) == 2
        assert f"{scene_file}: {message}" in _error(capsys)
    sweep = tmp_path / "s.toml"
    sweep.write_text('method = "ovruf"\nseeds = {start = 0, count = 1}\nperception = "realistic:rate=0"\n'
                     '[grid]\nR = [0.8]\n')
    assert main(["sweep", "--config", str(sweep), "--out", out]) == 2
    assert f"{sweep}: perception: rate: must be > 0 Hz" in _error(capsys)
    with pytest.raises(ovruf.UserError, match="^perception: estimator: one of kalman"):
        ovruf.run("ruf", seeds=[0], perception="realistic:estimator=magic")
    assert not Path(out).exists()


def test_the_files_perception_keys_and_the_flag_over_them(tmp_path, scene):
    seen_scene = tmp_path / "seen_scene.json"
    seen_scene.write_text(json.dumps({**SCENE, "perception": "friendly"}))
    assert _trials(tmp_path / "scene", seen_scene) == 0
    assert _records(tmp_path / "scene")[0]["perception"] == "friendly"
    config = tmp_path / "exp.toml"
    config.write_text(f'perception = "realistic:delay=0.03"\nscenario = "{seen_scene.name}"\n'
                      '[methods]\nmine = "ovruf"\n')
    assert main(["trials", "--config", str(config), "--no-progress", "--no-logs",
                 "--out", str(tmp_path / "exp")]) == 0
    assert _records(tmp_path / "exp")[0]["perception"] == "realistic:delay=0.03"  # the file over its scene
    assert main(["trials", "--config", str(config), "--perception", "none", "--no-progress", "--no-logs",
                 "--out", str(tmp_path / "flag")]) == 0
    assert "perception" not in _records(tmp_path / "flag")[0]  # the flag over the file
    # a sweep file's key, and the flag over it; the summary names it
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'method = "ovruf"\nseeds = {{start = 0, count = 1}}\nscenario = "{scene}"\n'
                     'perception = "friendly"\n[grid]\nR = [0.8, 0.7]\n')
    assert main(["sweep", "--config", str(sweep), "--out", str(tmp_path / "sweep"), "--no-progress"]) == 0
    records = _records(tmp_path / "sweep", "sweep.jsonl")
    assert {r["perception"] for r in records} == {"friendly"} and len(records) == 2
    summary = (tmp_path / "sweep" / "summary.md").read_text()
    assert "seeing through `friendly`" in summary and "## Perception" in summary
    assert main(["sweep", "--config", str(sweep), "--out", str(tmp_path / "sweep2"), "--no-progress",
                 "--perception", "realistic"]) == 0
    assert {r["perception"] for r in _records(tmp_path / "sweep2", "sweep.jsonl")} == {"realistic"}


def test_ovruf_run_takes_a_perception_and_its_records_say_it(scene):
    results = ovruf.run("ovruf", seeds=[3], scenario=str(scene), perception="realistic:estimator=regression")
    (record,) = results.records
    assert record["perception"] == "realistic:estimator=regression"
    assert record["perception_params"]["estimator"] == "regression"
    exact = ovruf.run("ovruf", seeds=[3], scenario=str(scene), perception=ovruf.Perception())
    assert "perception" not in exact.records[0]


@pytest.mark.parametrize("delay", [0.0, 0.1])
def test_what_the_field_shows_is_the_frame_taken_delay_before(delay):
    """With noise and misses 0, the opponents the field plot shows at T are where they truly were at
    the last frame taken at or before T - delay (frames every 1/60 s from t = 0); the velocity, the
    path's own on a straight segment (the Kalman filter's steady state is a constant velocity)."""
    scene = load_scenario("crossing")
    seen = parse_perception(f"realistic:delay={delay},position_noise=0,heading_noise=0,missing=0")
    for T in (0.0, 1.0, 2.345):
        pos, vel = seen_opponents(seen, scene, 0, T)
        step_t = math.floor(T / 0.01 + 1e-9) * 0.01  # the control step at or before T
        frame_t = math.floor(max(step_t - delay, 0.0) * 60 + 1e-9) / 60 if step_t >= delay else 0.0
        true_pos, true_vel = scene.opponent_states(frame_t)
        np.testing.assert_allclose(pos, true_pos, atol=1e-12)
        if T > 1.0:
            np.testing.assert_allclose(vel, true_vel, atol=2e-3)
    # under none, the exact state at T
    pos, vel = seen_opponents(parse_perception("none"), scene, 0, 1.5)
    np.testing.assert_array_equal(pos, scene.opponent_states(1.5)[0])


def test_field_draws_what_the_method_sees(tmp_path, capsys):
    out = tmp_path / "field.png"
    assert main(["field", "--method", "ovruf", "--time", "3", "--grid", "0.5", "--perception",
                 "realistic:delay=0.3", "--out", str(out)]) == 0
    assert out.stat().st_size > 1000
    assert main(["field", "--time", "30", "--perception", "realistic", "--out", str(out)]) == 2
    assert "--time: a trial lasts 20 s" in _error(capsys)
    from ovruf.report.fieldplot import field_grid

    scene = load_scenario("crossing")
    seen = seen_opponents(parse_perception("realistic:delay=0.3"), scene, 0, 3.0)
    g = field_grid("ovruf", scene, 3.0, spacing=0.5, seen=seen)
    np.testing.assert_array_equal(g.opp_pos, seen[0])
    np.testing.assert_array_equal(g.true_pos, scene.opponent_states(3.0)[0])
    assert field_grid("ovruf", scene, 3.0, spacing=0.5).true_pos is None
