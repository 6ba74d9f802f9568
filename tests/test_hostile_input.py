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
