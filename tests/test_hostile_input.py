"""Hostile input gets one line naming the file and what is wrong, and exit 2: never a traceback."""

import json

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
    """A 128 kB tmpfs, 116 kB of it taken: a disk that fills up after a few records. Mounting needs root
    (CI and this project's machines have it)."""
    import subprocess

    mount = tmp_path / "disk"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=128k", "tmpfs", str(mount)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    (mount / "filler").write_bytes(bytes(116 * 1024))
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
