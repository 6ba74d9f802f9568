"""Hostile input gets one line naming the file and what is wrong, and exit 2: never a traceback."""

import json
import re
from pathlib import Path

import pytest

from ovruf.cli import main


def _scene_files(tmp_path):
    big = tmp_path / "big.json"
    big.write_text('{"start": [-2, 0], "target": [2, 0], "opponents": [{"start": [0, 1], "segments": '
                   '[{"duration": 1' + "0" * 400 + ', "velocity": [0, 0]}]}]}')
    deep = tmp_path / "deep.json"
    deep.write_text('{"start": ' + "[" * 100_000 + "]" * 100_000 + ', "target": [2, 0]}')
    deepish = tmp_path / "deepish.json"  # parses, and is too deep to print in full
    deepish.write_text('{"start": [-2, 0], "target": [2, 0], "opponents": [{"start": [0, 1], "segments": '
                       '[{"duration": 1, "velocity": ' + "[" * 900 + "]" * 900 + "}]}]}")
    huge_start = tmp_path / "huge_start.json"
    huge_start.write_text('{"start": [-2, 1' + "0" * 400 + '], "target": [2, 0]}')
    return {"big": (big, "duration: too large"), "deep": (deep, "nested too deeply"),
            "deepish": (deepish, "velocity: expected [x, y]"), "huge_start": (huge_start, "start")}


@pytest.mark.parametrize("command", [
    ["trials", "--methods", "ruf", "--no-logs"],
    ["render", "--methods", "ruf"],
    ["field", "--method", "ruf", "--time", "1"],
])
def test_scene_files_too_large_or_too_deep(tmp_path, capsys, command):
    for name, (path, words) in _scene_files(tmp_path).items():
        out = tmp_path / f"out_{name}"
        out_arg = ["--out", str(out) + (".mp4" if command[0] == "render" else
                                        ".png" if command[0] == "field" else "")]
        assert main([*command, "--scenario", str(path), *out_arg]) == 2, name
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and len(err) < 400, (name, err[:300])
        assert str(path) in err and words in err, (name, err[:300])


@pytest.mark.parametrize("content", ["[1, 2]", '"run"', "3"])
def test_run_json_of_the_wrong_shape(tmp_path, capsys, content):
    out = tmp_path / "run"
    assert main(["trials", "--methods", "ruf", "--trials", "1", "--out", str(out), "--no-logs"]) == 0
    (out / "run.json").write_text(content)
    capsys.readouterr()
    assert main(["trials", "--methods", "ruf", "--trials", "2", "--out", str(out), "--no-logs",
                 "--resume"]) == 2
    err = capsys.readouterr().err
    assert "run.json: not a run manifest" in err and len(err.strip().splitlines()) == 1


def test_a_deeply_nested_record_line_is_not_a_record(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["trials", "--methods", "ruf", "--trials", "1", "--out", str(out), "--no-logs"]) == 0
    with open(out / "trials.jsonl", "a") as fh:
        fh.write("[" * 100_000 + "]" * 100_000 + "\n")
        fh.write(json.dumps({"method": "ruf", "seed": 7, "outcome": "timeout"}) + "\n")
    capsys.readouterr()
    assert main(["trials", "--methods", "ruf", "--trials", "2", "--out", str(out), "--no-logs",
                 "--resume"]) == 2
    assert "line 2 is not a trial record" in capsys.readouterr().err


def test_a_deeply_nested_toml_config(tmp_path, capsys):
    config = tmp_path / "deep.toml"
    config.write_text("trials = " + "[" * 50_000 + "]" * 50_000 + "\n")
    assert main(["trials", "--config", str(config), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(config) in err and len(err.strip().splitlines()) == 1


# ---------------------------------------------------------------------------------------------------
# Outputs that cannot be written: one line, exit 2, and nothing half-written left behind

def _partials(directory):
    return [p.name for p in directory.rglob("*") if ".partial" in p.name]


def test_render_into_a_directory_ffmpeg_cannot_open(tmp_path, capsys):
    out = tmp_path / "clip.mp4"
    out.mkdir()
    assert main(["render", "--methods", "ruf", "--fps", "2", "--duration", "1", "--panel", "64x64",
                 "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"{out}: cannot write the video" in err.splitlines()[-1] and "frames" not in err
    assert _partials(tmp_path) == []


@pytest.mark.parametrize("argv, words", [
    (["render", "--methods", "ruf", "--out", "x.mp4", "--poster", "p.txt"], "--poster p.txt"),
    (["render", "--methods", "ruf", "--out", "x.mp4", "--fps", "1", "--duration", "1e9"], "1e+09 frames"),
    (["field", "--method", "ruf", "--scenario", "crossing", "--time", "1", "--out", "f.txt"], "--out f.txt"),
])
def test_outputs_of_the_wrong_kind_or_size_are_refused_at_once(tmp_path, monkeypatch, capsys, argv, words):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.fixture
def small_disk(tmp_path):
    """A 384 kB tmpfs, 372 kB of it taken: a disk that fills up after a few records, and, once the
    filler goes, holds the whole run (20 records, their summaries, plots and report.html: some 170 kB).
    Mounting needs root (CI and this project's machines have it)."""
    import subprocess

    mount = tmp_path / "disk"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=384k", "tmpfs", str(mount)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    (mount / "filler").write_bytes(bytes(372 * 1024))
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=False)


def test_a_full_disk_keeps_every_finished_record_and_leaves_no_partial_file(small_disk, capsys):
    out = small_disk / "run"
    code = main(["trials", "--methods", "ruf,ovruf", "--trials", "10", "--out", str(out), "--no-logs"])
    err = capsys.readouterr().err
    assert code == 2 and "No space left on device" in err and len(err.strip().splitlines()) == 1
    assert _partials(small_disk) == []
    lines = (out / "trials.jsonl").read_text().splitlines(keepends=True)
    records = [json.loads(line) for line in lines if line.endswith("\n")]
    assert len({(r["method"], r["seed"]) for r in records}) == len(records) > 0
    for name in ("success.png", "trajectories.png"):  # whole, or absent
        png = out / name
        assert not png.exists() or png.read_bytes()[-8:] == b"IEND\xaeB`\x82"
    # room again: --resume completes the run, every pair once
    (small_disk / "filler").unlink()
    assert main(["trials", "--methods", "ruf,ovruf", "--trials", "10", "--out", str(out), "--no-logs",
                 "--resume"]) == 0
    done = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert sorted((r["method"], r["seed"]) for r in done) == sorted(
        (m, s) for m in ("ruf", "ovruf") for s in range(10))
    assert [r for r in done[: len(records)]] == records


def test_a_read_only_directory(tmp_path, capsys):
    import subprocess

    ro = tmp_path / "ro"
    ro.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m,ro", "tmpfs", str(ro)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a read-only tmpfs here (needs root)")
    try:
        for argv in (["trials", "--methods", "ruf", "--trials", "1", "--out", str(ro / "run")],
                     ["field", "--method", "ruf", "--scenario", "crossing", "--time", "1",
                      "--out", str(ro / "f.png")],
                     ["render", "--methods", "ruf", "--fps", "2", "--duration", "1", "--panel", "64x64",
                      "--out", str(ro / "v.mp4"), "--no-progress"]):
            assert main(argv) == 2, argv
            err = capsys.readouterr().err
            assert "Read-only file system" in err.splitlines()[-1], err
    finally:
        subprocess.run(["umount", "-l", str(ro)], check=False)


# ---------------------------------------------------------------------------------------------------
# Requests that would run nothing, run the wrong thing, or never finish

@pytest.mark.parametrize("argv, words", [
    (["trials", "--methods", ""], "--methods: no method"),
    (["trials", "--methods", ",,,"], "--methods: no method"),
    (["trials", "--methods", "ruf", "--out", ""], "--out: an empty path"),
    (["trials", "--methods", "ruf", "--trials", "99999999999999999999"], "more than 1,000,000 trials"),
    (["trials", "--methods", "ruf", "--seed", str(2**63)], "seeds must lie in 0 .. 2^63 - 1"),
])
def test_flags_that_would_run_nothing_or_never_end(tmp_path, monkeypatch, capsys, argv, words):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []  # nothing written, not even results/trials


def test_a_config_asking_for_too_many_trials(tmp_path, capsys):
    config = tmp_path / "big.toml"
    config.write_text('trials = 99999999999\n[methods]\na = "ruf"\n')
    assert main(["trials", "--config", str(config), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{config}: trials" in err and "more than 1,000,000" in err


@pytest.mark.parametrize("body, words", [
    ('method = "ovruf"\nseeds = {start = 0, count = 2}\n[random]\nn_samples = 99999999999\n'
     'r = {low = 0.1, high = 0.3}\n', "random.n_samples: at most 10,000"),
    ('method = "ovruf"\nseeds = {start = 0, count = 2}\n[grid]\n'
     + "".join(f'"weights.{i}" = [' + ", ".join(str(v) for v in range(1, 40)) + "]\n" for i in (1, 2, 3, 4)),
     "configurations, more than 10,000"),
    ('method = "ovruf"\nseeds = {start = 0, count = 9999999}\n[grid]\nr = [0.1, 0.2]\n',
     "seeds: 2 configurations"),
])
def test_sweeps_too_big_to_finish(tmp_path, capsys, body, words):
    config = tmp_path / "sweep.toml"
    config.write_text(body)
    assert main(["sweep", "--config", str(config), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1, err


def test_labels_that_would_break_a_table_or_a_line(tmp_path, capsys):
    config = tmp_path / "labels.toml"
    config.write_text('trials = 2\n[methods]\n"a|b" = "ruf"\n"c" = "ovruf"\n')
    out = tmp_path / "pipes"
    assert main(["trials", "--config", str(config), "--out", str(out), "--no-logs"]) == 0
    md = (out / "summary.md").read_text().splitlines()
    rows = [line for line in md if line.startswith("| a")]
    header = next(line for line in md if line.startswith("| method"))
    # the escaped pipe keeps the row's cell count that of its header (the first table: the rates)
    assert rows[0].startswith("| a\\|b |") and rows[0].replace("\\|", "").count("|") == header.count("|")
    config.write_text('trials = 2\n[methods]\n"a\\nb" = "ruf"\n')
    assert main(["trials", "--config", str(config), "--out", str(tmp_path / "newline"), "--no-logs"]) == 2
    assert "control character" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------------
# Robots that cannot drive: a NaN in the geometry, a body under or above the floor

def _robot_variant(tmp_path, name, old, new):
    from ovruf.sim.assets import model_path

    text = model_path("robots/default/robot.xml").read_text()
    assert text.count(old) == 1
    path = tmp_path / f"{name}.xml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize("name, old, new, words", [
    ("nan", '<body name="left_wheel" pos="0 0.075 0">', '<body name="left_wheel" pos="0 nan 0">',
     "body 'left_wheel': its position or size is not a number"),
    ("sunk", '<body name="robot" pos="0 0 0.03"', '<body name="robot" pos="0 0 -1"',
     "1.03 m below the floor"),
    ("lifted", '<body name="robot" pos="0 0 0.03"', '<body name="robot" pos="0 0 0.5"',
     "0.47 m above the floor"),
])
def test_a_robot_that_cannot_drive_is_refused_everywhere(tmp_path, capsys, name, old, new, words):
    robot = _robot_variant(tmp_path, name, old, new)
    for argv in (["check-robot", str(robot)], ["check-robot", str(robot), "--json"],
                 ["trials", "--methods", "ruf", "--trials", "1", "--robot", str(robot),
                  "--out", str(tmp_path / f"o_{name}"), "--no-logs"]):
        assert main(argv) == 2, argv
        captured = capsys.readouterr()
        assert words in captured.err and str(robot) in captured.err and captured.out == ""


def test_a_robot_resting_on_the_floor_within_a_few_millimetres_is_taken(tmp_path):
    from ovruf.sim.robot import load_robot

    robot = _robot_variant(tmp_path, "settled", '<body name="robot" pos="0 0 0.03"',
                           '<body name="robot" pos="0 0 0.027"')
    _, info = load_robot(robot)  # 3 mm into the floor: contact pushes it out at once
    assert info.wheel_radius == pytest.approx(0.03)


# ---------------------------------------------------------------------------------------------------
# Logs: stored relative to the run, and a bad one is named, never a traceback

@pytest.fixture(scope="module")
def logged_run(tmp_path_factory):
    import os

    base = tmp_path_factory.mktemp("logged")
    old = os.getcwd()
    os.chdir(base)
    try:
        assert main(["trials", "--methods", "ruf,ovruf", "--trials", "2", "--out", "run"]) == 0
    finally:
        os.chdir(old)
    return base / "run"


def test_log_paths_are_relative_to_the_run_and_a_moved_copy_reads_its_own(logged_run, tmp_path,
                                                                          monkeypatch):
    import shutil

    records = [json.loads(line) for line in (logged_run / "trials.jsonl").read_text().splitlines()]
    assert {r["log"] for r in records} == {f"logs/{m}_{s}.npz" for m in ("ruf", "ovruf") for s in (0, 1)}
    copy = tmp_path / "elsewhere" / "copy"
    shutil.copytree(logged_run, copy)
    monkeypatch.chdir(tmp_path)  # neither the run's directory nor its parent
    from ovruf.cli.commands.render import stored_logs

    assert [Path(p) for p in stored_logs(copy, 1, ["ovruf", "ruf"])] == [
        copy / "logs" / "ovruf_1.npz", copy / "logs" / "ruf_1.npz"]


@pytest.mark.parametrize("damage, words", [
    ("truncate", "not a readable .npz trial log"),
    ("short", "field robot_pose has shape (5, 3)"),
    ("nan_time", "field t holds NaN"),
])
def test_render_from_a_damaged_log(logged_run, tmp_path, capsys, damage, words):
    import shutil

    import numpy as np

    run = tmp_path / "run"
    shutil.copytree(logged_run, run)
    log = run / "logs" / "ruf_0.npz"
    if damage == "truncate":
        log.write_bytes(log.read_bytes()[: log.stat().st_size // 2])
    else:
        arrays = dict(np.load(log))
        if damage == "short":
            arrays["robot_pose"] = arrays["robot_pose"][:5]
        else:
            arrays["t"] = arrays["t"].copy()
            arrays["t"][3] = np.nan
        with open(log, "wb") as fh:
            np.savez(fh, **arrays)
    assert main(["render", "--results", str(run), "--seed", "0", "--methods", "ruf", "--fps", "2",
                 "--panel", "64x64", "--out", str(tmp_path / "v.mp4"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert words in err and str(log) in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "v.mp4").exists()


def test_labels_that_map_to_one_file_name_get_a_log_each(tmp_path):
    config = tmp_path / "labels.toml"
    config.write_text('trials = 1\n[methods]\n"a/b" = "ruf"\n"a b" = "ovruf"\n"a_b" = "fruf"\n')
    out = tmp_path / "run"
    assert main(["trials", "--config", str(config), "--out", str(out)]) == 0
    records = {json.loads(line)["method"]: json.loads(line)
               for line in (out / "trials.jsonl").read_text().splitlines()}
    assert len({r["log"] for r in records.values()}) == 3 and len(list((out / "logs").iterdir())) == 3
    assert records["a_b"]["log"] == "logs/a_b_0.npz"  # a label that is a file name already keeps it
    import numpy as np

    for label, record in records.items():  # each record points at its own method's log
        meta = json.loads(str(np.load(out / record["log"])["meta"]))
        assert meta.get("label", meta.get("method")) == label


# ---------------------------------------------------------------------------------------------------
# --resume of another experiment

def test_resume_refuses_an_edited_robot_file_with_or_without_run_json(tmp_path, capsys):
    from ovruf.sim.assets import model_path

    robot = tmp_path / "mine.xml"
    robot.write_text(model_path("robots/default/robot.xml").read_text())
    out = tmp_path / "run"
    argv = ["trials", "--methods", "ruf", "--robot", str(robot), "--out", str(out), "--no-logs"]
    assert main([*argv, "--trials", "2"]) == 0
    before = (out / "trials.jsonl").read_bytes()
    manifest = json.loads((out / "run.json").read_text())
    assert len(manifest["robot_sha256"]) == 64 and manifest["n_opponents"] == 3
    assert manifest["controller"]["omega_n"] == 20.0 and manifest["ovruf_version"]
    robot.write_text(robot.read_text().replace('mass="0.05"', 'mass="8"', 1))  # same path, other robot
    assert main([*argv, "--trials", "3", "--resume"]) == 2
    assert "the robot file's content differs" in capsys.readouterr().err
    assert json.loads((out / "run.json").read_text()) == manifest  # refused before anything is written
    (out / "run.json").unlink()  # as an error message might tempt a user to
    assert main([*argv, "--trials", "3", "--resume"]) == 2
    assert "line 1 is a record of another experiment (robot file's content" in capsys.readouterr().err
    assert (out / "trials.jsonl").read_bytes() == before and not (out / "run.json").exists()


_TETRA = "v 0 0 0\nv 0.02 0 0\nv 0 0.02 0\nv 0 0 0.02\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


def _robot_with_parts(home: Path) -> Path:
    """The default robot, reading two more files: an included MJCF file that declares a mesh, and
    the mesh (an OBJ tetrahedron on the lid, seen but never touched)."""
    from ovruf.sim.assets import model_path

    (home / "parts").mkdir(parents=True)
    lid = '<mujoco><asset><mesh name="lid" file="lid.obj"/></asset></mujoco>'
    (home / "parts" / "lid.xml").write_text(lid)
    (home / "lid.obj").write_text(_TETRA)
    text = model_path("robots/default/robot.xml").read_text()
    text = text.replace('<compiler angle="radian" autolimits="true"/>',
                        '<compiler angle="radian" autolimits="true"/>\n  <include file="parts/lid.xml"/>', 1)
    text = text.replace('<site name="imu"', '<geom type="mesh" mesh="lid" pos="0 0 0.136" contype="0" '
                        'conaffinity="0" mass="0"/>\n      <site name="imu"', 1)
    robot = home / "mine.xml"
    robot.write_text(text)
    return robot


def test_the_robot_digest_covers_the_files_it_includes_and_loads(tmp_path):
    import hashlib
    import shutil

    from ovruf.errors import UserError
    from ovruf.sim.robot_files import robot_digest, robot_files
    from ovruf.sim.robots import ROBOTS

    # a file that reads no other: its own SHA-256, as ovruf recorded it before (hashlib as the oracle)
    for info in ROBOTS.values():
        assert robot_digest(info.path) == hashlib.sha256(info.path.read_bytes()).hexdigest()
    robot = _robot_with_parts(tmp_path / "a")
    assert robot_files(robot) == [robot, tmp_path / "a" / "parts" / "lid.xml", tmp_path / "a" / "lid.obj"]
    first = robot_digest(robot)
    whole = hashlib.sha256(robot.read_bytes())
    for part in ("parts/lid.xml", "lid.obj"):
        whole.update(hashlib.sha256((tmp_path / "a" / part).read_bytes()).digest())
    assert first == whole.hexdigest() != hashlib.sha256(robot.read_bytes()).hexdigest()
    shutil.copytree(tmp_path / "a", tmp_path / "b")  # elsewhere, the same robot
    assert robot_digest(tmp_path / "b" / "mine.xml") == first
    (tmp_path / "b" / "lid.obj").write_text(_TETRA.replace("0.02 0 0", "0.03 0 0"))  # the mesh alone
    assert robot_digest(tmp_path / "b" / "mine.xml") != first
    (tmp_path / "a" / "parts" / "lid.xml").write_text(  # the included file alone
        '<mujoco><asset><mesh name="lid" file="lid.obj" scale="2 2 2"/></asset></mujoco>')
    assert robot_digest(robot) not in (first, robot_digest(tmp_path / "b" / "mine.xml"))
    # a file that includes itself is MuJoCo's error, named, not an endless walk
    loop = tmp_path / "loop.xml"
    selfish = robot.read_text().replace('<include file="parts/lid.xml"/>', '<include file="loop.xml"/>')
    loop.write_text(selfish)
    with pytest.raises(UserError, match=r"loop\.xml: .*already included"):
        robot_digest(loop)


def test_resume_refuses_a_robot_whose_mesh_changed(tmp_path, capsys):
    robot = _robot_with_parts(tmp_path / "robot")
    out = tmp_path / "run"
    argv = ["trials", "--methods", "ruf", "--robot", str(robot), "--out", str(out), "--no-logs"]
    assert main([*argv, "--trials", "1"]) == 0, capsys.readouterr().err
    before = (out / "trials.jsonl").read_bytes()
    (tmp_path / "robot" / "lid.obj").write_text(_TETRA.replace("0.02 0 0", "0.03 0 0"))
    assert main([*argv, "--trials", "2", "--resume"]) == 2
    assert "the robot file's content differs" in capsys.readouterr().err
    (out / "run.json").unlink()
    assert main([*argv, "--trials", "2", "--resume"]) == 2
    assert "line 1 is a record of another experiment (robot file's content" in capsys.readouterr().err
    assert (out / "trials.jsonl").read_bytes() == before


def test_resume_refuses_another_opponent_count_even_without_run_json(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["trials", "--methods", "ruf", "--trials", "2", "--out", str(out), "--no-logs"]
    assert main(argv) == 0
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert {r["n_opponents"] for r in records} == {3}
    (out / "run.json").unlink()
    assert main([*argv, "--opponents", "5", "--resume"]) == 2
    assert "(opponent count: 3 there, 5 now)" in capsys.readouterr().err
    assert main([*argv, "--trials", "3", "--resume"]) == 0  # the same experiment resumes
    assert len((out / "trials.jsonl").read_text().splitlines()) == 3


def test_resume_refuses_a_run_json_without_the_robots_digest(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["trials", "--methods", "ruf", "--trials", "1", "--out", str(out), "--no-logs"]
    assert main(argv) == 0
    manifest = json.loads((out / "run.json").read_text())
    del manifest["robot_sha256"]
    (out / "run.json").write_text(json.dumps(manifest))
    assert main([*argv, "--resume"]) == 2
    assert "the robot file's content differs from the run in" in capsys.readouterr().err


def test_a_sweep_resume_refuses_another_robot_with_or_without_run_json(tmp_path, capsys):
    config = tmp_path / "s.toml"
    config.write_text('method = "ovruf"\nseeds = {start = 0, count = 2}\n[grid]\nR = [0.7, 0.9]\n')
    out = tmp_path / "sweep"
    assert main(["sweep", "--config", str(config), "--out", str(out)]) == 0
    records = [json.loads(line) for line in (out / "sweep.jsonl").read_text().splitlines()]
    assert {(r["n_opponents"], len(r["robot_sha256"])) for r in records} == {(3, 64)}
    assert main(["sweep", "--config", str(config), "--out", str(out), "--robot", "vss", "--resume"]) == 2
    assert "differs" in capsys.readouterr().err
    (out / "run.json").unlink()
    assert main(["sweep", "--config", str(config), "--out", str(out), "--robot", "vss", "--resume"]) == 2
    assert "another experiment (robot file's content" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------------
# Values that reached C, numpy or a report as a traceback: one line naming the flag or field, exit 2,
# before anything is written

HUGE = "1" + "0" * 22  # 1e22: past a C int and an int64


@pytest.mark.parametrize("argv, words", [
    (["trials", "--methods", f"orca:max_neighbors={HUGE}"], f"max_neighbors: must be 1..1000, got {HUGE}"),
    (["trials", "--methods", "orca:max_neighbors=1e22"], "max_neighbors: must be 1..1000, got 1e22"),
    (["trials", "--methods", "orca:max_neighbors=0"], "max_neighbors: must be 1..1000, got 0"),
    (["trials", "--methods", "ruf", "--threads", HUGE], f"--threads: must be at most 1024, got {HUGE}"),
    (["trials", "--methods", "ruf", "--timestep", "1e-300"], "--timestep: must be at least 0.0001 s"),
    (["trials", "--methods", "ruf", "--seed", str(10**400)], "got an integer of about 401 digits"),
    (["render", "--protocol", "--seed", str(10**400)], "--seed: must be within 0 .. 2^63 - 1"),
])
def test_numbers_past_what_c_takes_are_refused_naming_the_flag(tmp_path, monkeypatch, capsys, argv, words):
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--trials", "1"] if argv[0] == "trials" else argv) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1 and len(err) < 400, err[:400]
    assert list(tmp_path.iterdir()) == []  # refused before any output


def test_the_timestep_bound_is_where_its_reason_says():
    from ovruf.protocol import control_substeps

    assert control_substeps(1e-4) == 100  # 0.1 ms: 100 physics steps per 10 ms control step, allowed
    for step in (5e-5, 1e-300, 5e-324):
        with pytest.raises(ValueError, match=r"^timestep: must be at least 0.0001 s.*200,000 physics steps"):
            control_substeps(step, "timestep")


def test_integer_parameters_are_range_checked_in_the_api_too():
    from ovruf.envs import EnvConfig
    from ovruf.navigation import Method

    for value, shown in ((10**22, str(10**22)), (1e22, "1e+22"),
                         (10**5000, "an integer of about 5,001 digits")):
        with pytest.raises(ValueError, match=rf"^max_neighbors: must be 1\.\.1000, got {re.escape(shown)}$"):
            Method.from_mapping("orca", {"max_neighbors": value})
    assert Method.from_mapping("orca", {"max_neighbors": 1000}).params.max_neighbors == 1000
    with pytest.raises(ValueError, match=r"^observed_opponents: must be 0\.\.28, got 10{22}$"):
        EnvConfig(observed_opponents=10**22)


@pytest.mark.parametrize("name, words", [
    ('""', "name: must not be empty"),
    ('"   "', "name: must not be empty"),
    ('"two\\nlines"', "name: must be one line of printable text"),
    (json.dumps("x" * 300), "name: at most 200 characters"),
    (json.dumps(list(range(100_000))), "name: expected a string, got [0, 1, 2"),
])
def test_scene_names_that_would_break_a_report_are_refused_at_load(tmp_path, capsys, name, words):
    scene = tmp_path / "scene.json"
    scene.write_text(f'{{"name": {name}, "start": [-2, 0], "target": [2, 0]}}')
    out = tmp_path / "out"
    assert main(["trials", "--methods", "ruf", "--scenario", str(scene), "--out", str(out), "--no-logs"]) == 2
    err = capsys.readouterr().err
    assert f"{scene}: {words}" in err and len(err.strip().splitlines()) == 1 and len(err) < 400, err[:400]
    assert not out.exists()


@pytest.mark.parametrize("kwargs, words", [
    ({"robot": 5}, "robot: expected a bundled robot's name or an MJCF file, got 5"),
    ({"left_wheel": 3}, "left_wheel: expected the left wheel joint's name, got 3"),
    ({"out": 5}, "out: expected a directory"),
    ({"resume": "yes"}, "resume: expected True or False, got 'yes'"),
    ({"plugins": [5]}, "plugins: expected a plugin file or module"),
    ({"threads": 10**22}, "threads: must be at most 1024"),
    ({"timestep": 1e-300}, "timestep: must be at least 0.0001 s"),
])
def test_run_names_an_argument_of_the_wrong_type(tmp_path, monkeypatch, kwargs, words):
    import ovruf

    monkeypatch.chdir(tmp_path)
    with pytest.raises(ovruf.UserError) as exc:
        ovruf.run("ruf", seeds=range(1), **kwargs)
    assert str(exc.value).startswith(words.partition(":")[0] + ":") and words in str(exc.value)
    assert list(tmp_path.iterdir()) == []


def test_human_rendering_is_refused_at_make_where_no_window_can_open(monkeypatch):
    import gymnasium as gym

    import ovruf.envs  # noqa: F401  registers the env

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match=r"^render_mode: 'human' shows the frames in a window, and that "
                       r"needs (pygame|a display).*render_mode='rgb_array' works anywhere"):
        gym.make("ovruf/Navigate-v0", render_mode="human")
    env = gym.make("ovruf/Navigate-v0", render_mode="rgb_array_list")  # Gymnasium's collection still
    assert env.unwrapped.render_mode == "rgb_array"
    env.close()


def test_a_quoted_value_is_cut_to_about_200_characters():
    from ovruf.errors import quote

    assert quote([1, 2]) == "[1, 2]" and quote("ab") == "'ab'" and quote(10**22) == str(10**22)
    big = quote(list(range(100_000)))
    assert big.startswith("[0, 1, 2, 3") and big.endswith("... (100,000 elements)") and len(big) < 230
    assert quote("x" * 100_000).endswith("... (100,000 characters)") and len(quote("x" * 100_000)) < 230
    assert quote(10**5000) == "an integer of about 5,001 digits"  # str() of it would raise


def test_a_100000_element_value_gives_a_short_message_everywhere(tmp_path, capsys):
    from ovruf.navigation import Method

    long = list(range(100_000))
    with pytest.raises(ValueError) as exc:
        Method.from_mapping("ovruf", {"weights": long})
    assert "(100,000 elements)" in str(exc.value) and len(str(exc.value)) < 300
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('method = "ruf"\nseeds = {start = 0, count = 1}\n[grid]\nR = [0.8]\n'
                     f"[holdout]\nseeds = {{start = 9, count = 1}}\ncompare = {long}\n")
    assert main(["sweep", "--config", str(sweep), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    # the file's path is the test's own temporary directory, as long as pytest makes it
    short = err.replace(str(sweep), "FILE")
    assert "holdout.compare" in short and "(100,000 elements)" in short and len(short) < 400, short[:400]


def test_a_plugin_methods_numbers_past_a_float_or_an_int64_are_refused():
    from dataclasses import dataclass

    from ovruf.navigation import Method
    from ovruf.navigation.registry import register_method, unregister_method

    @dataclass(frozen=True)
    class Params:
        gain: float = 1.0
        horizon: int = 10

    register_method("hostile-numbers", lambda obs, params: obs.T, params=Params)
    try:
        with pytest.raises(ValueError, match=r"^gain: too large for a number, got an integer of about 401"):
            Method.from_mapping("hostile-numbers", {"gain": 10**400})
        with pytest.raises(ValueError, match=rf"^horizon: must be {-2**63}\.\.{2**63 - 1}, got {2**63}$"):
            Method.from_mapping("hostile-numbers", {"horizon": 2**63})  # numba's int64 ends there
        assert Method.from_mapping("hostile-numbers", {"horizon": 2**63 - 1}).params.horizon == 2**63 - 1
    finally:
        unregister_method("hostile-numbers")


@pytest.mark.parametrize("table, words", [
    (f"[random]\nn_samples = 2\nR = {{low = 0.5, high = 1{'0' * 400}}}\n",
     "random.R: high: expected a finite number, got an integer of about 401 digits"),
    (f"[grid]\nR = [1{'0' * 400}]\n", "grid: ruf:R=1000"),
])
def test_a_sweep_of_401_digit_numbers_is_one_short_line(tmp_path, capsys, table, words):
    config = tmp_path / "sweep.toml"
    config.write_text('method = "ruf"\nseeds = {start = 0, count = 1}\n' + table)
    assert main(["sweep", "--config", str(config), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{config}: {words}" in err and len(err.strip().splitlines()) == 1 and len(err) < 500, err[:500]
    assert not (tmp_path / "o").exists()


def test_seeds_past_a_c_ssize_t_or_never_ending_are_refused_at_once():
    import itertools

    import ovruf

    for seeds in (range(10**30), range(0, 10**30, 7), itertools.count()):  # OverflowError, a hang
        with pytest.raises(ovruf.UserError, match=r"^seeds: more than 1,000,000 seeds for one run"):
            ovruf.run("ruf", seeds=seeds)
