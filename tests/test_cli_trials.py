"""`ovruf trials` and `ovruf reproduce` end to end on real MuJoCo (few, short trials), `--resume` after a
killed run, and every bad input as one line with exit code 2."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ovruf.cli import main
from ovruf.navigation import METHODS
from ovruf.scenes.files import load_scenario
from ovruf.study.aggregates import SUMMARY_COLUMNS

RECORD_KEYS = {"method", "seed", "outcome", "time_to_goal", "path_length", "path_ratio", "min_clearance",
               "danger_share", "case_shares", "turning_effort", "energy"}
OUTCOMES = {"success", "collision", "wall", "timeout", "diverged"}
OVRUF = ["-m", "ovruf.cli"]  # the command line, run as a user would


def lines(path):
    return [json.loads(x) for x in Path(path).read_text().splitlines()]


def check_records(records):
    for r in records:
        assert RECORD_KEYS <= set(r)
        assert r["outcome"] in OUTCOMES
        assert len(r["case_shares"]) == 5 and sum(r["case_shares"]) == pytest.approx(1.0)
        assert (r["time_to_goal"] is None) == (r["outcome"] != "success")


def test_trials_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["trials", "--methods", "ruf,ovruf:weights=1/1/1/0.5", "--trials", "2", "--seed", "3",
                 "--opponents", "1", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    records = lines(out / "trials.jsonl")
    assert sorted((r["method"], r["seed"]) for r in records) == [
        ("ovruf:weights=1/1/1/0.5", 3), ("ovruf:weights=1/1/1/0.5", 4), ("ruf", 3), ("ruf", 4)]
    check_records(records)
    assert all((out / r["log"]).exists() and not Path(r["log"]).is_absolute() for r in records)
    with open(out / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[: len(SUMMARY_COLUMNS)] == list(SUMMARY_COLUMNS)
    assert {r["method"] for r in rows} == {"ruf", "ovruf:weights=1/1/1/0.5"}
    md = (out / "summary.md").read_text()
    assert "exact McNemar" in md and "| ruf | ovruf:weights=1/1/1/0.5 | 2 |" in md
    assert (out / "success.png").stat().st_size > 1000 and (out / "trajectories.png").stat().st_size > 1000
    # stderr is no terminal here, so no bar (tests/test_cli_basics.py draws one on a terminal)
    assert "4/4" not in captured.err and str(out / "summary.md") in captured.out
    # one line per method, in --methods order, from the report's own counts
    said = [line for line in captured.out.splitlines() if " succeeded " in line]
    assert [line.split(": ")[0] for line in said] == ["ruf", "ovruf:weights=1/1/1/0.5"]
    for line, row in zip(said, rows, strict=True):
        k = sum(r["outcome"] == "success" for r in records if r["method"] == row["method"])
        assert line.startswith(f"{row['method']}: {k}/2 succeeded ({50 * k:.0f} %, 95 % interval ")
    # Without --resume an existing run is not overwritten.
    assert main(["trials", "--methods", "ruf", "--trials", "1", "--out", str(out)]) == 2
    assert "pass --resume" in capsys.readouterr().err
    # A resumed run must mean the same thing as the one in DIR.
    assert main(["trials", "--methods", "ruf", "--trials", "2", "--seed", "3", "--opponents", "2",
                 "--out", str(out), "--resume"]) == 2
    assert "--resume: the opponent count differs" in capsys.readouterr().err
    assert len(lines(out / "trials.jsonl")) == 4


def test_config_labels_and_fixed_scenario(tmp_path, capsys):
    cfg = tmp_path / "exp.toml"
    cfg.write_text('trials = 1\nscenario = "crossing"\n[methods]\nbase = "ruf"\n'
                   '"light ovruf" = { method = "ovruf", params = { weights = [1, 1, 1, 0.5] } }\n')
    out = tmp_path / "cfg"
    assert main(["trials", "--config", str(cfg), "--out", str(out)]) == 0, capsys.readouterr().err
    records = lines(out / "trials.jsonl")
    assert {r["method"] for r in records} == {"base", "light ovruf"}
    assert {r["scenario"] for r in records} == {"crossing"}
    light = next(r for r in records if r["method"] == "light ovruf")
    assert light["name"] == "ovruf" and light["params"]["weights"] == [1, 1, 1, 0.5]
    check_records(records)


def test_opponents_beside_a_fixed_scenario_as_ovruf_run_takes_them(tmp_path, capsys):
    # the scene's own count is accepted, as ovruf.run accepts it, and changes nothing; another count is
    # refused, by the flag and by the file's key, before anything is written
    crossing = load_scenario("crossing").n_opponents
    plain, given = tmp_path / "plain", tmp_path / "given"
    assert main(["trials", "--methods", "ruf", "--scenario", "crossing", "--out", str(plain)]) == 0
    assert main(["trials", "--methods", "ruf", "--scenario", "crossing", "--opponents", str(crossing),
                 "--out", str(given)]) == 0, capsys.readouterr().err
    strip = [{k: v for k, v in r.items() if k != "log"} for r in (lines(plain / "trials.jsonl")
                                                                  + lines(given / "trials.jsonl"))]
    assert strip[0] == strip[1] and strip[0]["n_opponents"] == crossing
    capsys.readouterr()
    refused = tmp_path / "refused"
    assert main(["trials", "--methods", "ruf", "--scenario", "crossing", "--opponents", str(crossing + 1),
                 "--out", str(refused)]) == 2
    err = capsys.readouterr().err
    assert f"--opponents: a fixed scenario (--scenario) sets its own opponents ({crossing})" in err
    cfg = tmp_path / "exp.toml"
    cfg.write_text(f'scenario = "crossing"\nopponents = {crossing + 1}\n[methods]\nbase = "ruf"\n')
    assert main(["trials", "--config", str(cfg), "--out", str(refused)]) == 2
    assert f"{cfg}: opponents: a fixed scenario" in capsys.readouterr().err
    assert not refused.exists()


def _strict_json(text):
    def refuse(word):
        raise ValueError(f"not strict JSON: {word}")
    return json.loads(text, parse_constant=refuse)


def test_an_infinite_parameter_keeps_run_json_strict_and_resumable(tmp_path, capsys):
    out = tmp_path / "inf"
    argv = ["trials", "--methods", "ovruf:interference_min_speed=inf", "--trials", "1", "--opponents", "1",
            "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    manifest = _strict_json((out / "run.json").read_text())  # jq and JSON.parse read it too
    params = manifest["methods"]["ovruf:interference_min_speed=inf"]["params"]
    assert params["interference_min_speed"] == "inf"
    assert main([*argv, "--trials", "2", "--resume"]) == 0, capsys.readouterr().err
    assert len(lines(out / "trials.jsonl")) == 2
    resumed = _strict_json((out / "run.json").read_text())
    assert [p["trials"] for p in resumed.pop("provenance")] == [1, 2]
    manifest.pop("provenance")
    assert resumed == manifest


@pytest.mark.slow  # a whole reproduce with its plots and reactive table: 25 s of CPU
def test_reproduce_tiny(tmp_path, capsys):
    out = tmp_path / "repro"
    code = main(["reproduce", "--trials", "1", "--seed", "11", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 0, err
    # the run says how much its logs take, from what is on disk: DIR/logs and each sub-run's
    size = sum(f.stat().st_size for f in out.glob("**/logs/*.npz"))
    assert {f.parent.parent.name for f in out.glob("**/logs/*.npz")} == {"repro", "random", "pursue", "orca",
                                                                         "realistic"}
    assert err.strip().splitlines()[-1] == f"logs: {size / 1e6:.1f} MB in {out} (--no-logs to skip)"
    records = lines(out / "trials.jsonl")
    # the paper's rows and the peers, then OV-RUF blind to interference and with the committed tuned
    # weights (ovruf.study.tuned), blind and not
    from ovruf.study.tuned import load_tuned

    tuned = load_tuned().label
    assert sorted(r["method"] for r in records) == sorted(
        ["ruf", "fruf", "ovruf", "apf", "uvf", "orca", "ovruf:interference_min_speed=inf", tuned,
         f"{tuned},interference_min_speed=inf"])
    check_records(records)
    md = (out / "summary.md").read_text()
    assert md.startswith("# Reproduction of the paper's Table 1 and Table 2")
    assert "| ovruf |" in md and "94 %" in md and "## Where and why they differ" in md
    # the six methods again with opponents that react, on the same seed: a row each in the table
    runs = {"scripted": records}
    for name in ("pursue", "orca"):
        runs[name] = lines(out / name / "trials.jsonl")
        assert sorted(r["method"] for r in runs[name]) == ["apf", "fruf", "orca", "ovruf", "ruf", "uvf"]
        assert {(r["opponent_behavior"], r["seed"]) for r in runs[name]} == {(name, 11)}
    assert "## Opponents that react" in md
    one = {"success": "100 % [21, 100]; 0/0/0", "collision": "0 % [0, 79]; 100/0/0",
           "wall": "0 % [0, 79]; 0/100/0", "timeout": "0 % [0, 79]; 0/0/100"}  # Wilson of 1 of 1, 0 of 1
    for m in ("ruf", "fruf", "ovruf", "apf", "uvf", "orca"):
        cells = [one[next(r["outcome"] for r in runs[b] if r["method"] == m)] for b in runs]
        assert f"| {m} | {' | '.join(cells)} |" in md


# A method whose robot never moves: its trials run to the 20 s limit, so a run that mixes it with
# ruf is surely still going when ruf's first records land, however fast the machine.
STAND_PLUGIN = """
import numpy as np

import ovruf

ovruf.register_method("stand", lambda obs, params: np.zeros_like(obs.H), summary="never moves")
"""


def test_resume_after_a_kill_loses_and_duplicates_nothing(tmp_path):
    out = tmp_path / "killed"
    seeds = 5  # stand's trials outlast ruf's, whatever the count: five keep the three runs short
    plugin = tmp_path / "stand.py"
    plugin.write_text(STAND_PLUGIN)
    cmd = [sys.executable, *OVRUF, "trials", "--plugin", str(plugin), "--methods", "ruf,stand",
           "--trials", str(seeds), "--opponents", "2", "--threads", "1", "--out", str(out)]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    jsonl = out / "trials.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if jsonl.exists() and jsonl.read_bytes().count(b"\n") >= 1:
            break
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = jsonl.read_bytes()
    kept = before.count(b"\n")
    assert 1 <= kept < 2 * seeds, "the run should have been killed part-way"
    # A crash in mid-write leaves a truncated last line: it must be dropped, not kept or choked on.
    with open(jsonl, "ab") as f:
        f.write(b'{"method": "ruf", "seed": 5, "outc')
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    after = jsonl.read_bytes()
    assert after.startswith(before)  # every finished trial kept as it was
    records = lines(jsonl)
    pairs = [(x["method"], x["seed"]) for x in records]
    assert len(pairs) == len(set(pairs)) == 2 * seeds  # nothing lost, nothing twice
    assert set(pairs) == {(m, s) for m in ("ruf", "stand") for s in range(seeds)}
    check_records([x for x in records if x["method"] == "ruf"])  # "stand" has no cases
    assert {x["outcome"] for x in records if x["method"] == "stand"} == {"timeout"}
    # And the pieced-together run holds exactly the records of a run never interrupted.
    clean = tmp_path / "clean"
    r = subprocess.run(cmd[: cmd.index("--out")] + ["--out", str(clean)], capture_output=True, text=True,
                       env=env, timeout=300)
    assert r.returncode == 0, r.stderr

    def keyed(recs):
        return {(x["method"], x["seed"]): {k: v for k, v in x.items() if k != "log"} for x in recs}

    assert keyed(records) == keyed(lines(clean / "trials.jsonl"))


def run_bad(argv, capsys):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err
    return err


def test_bad_input(tmp_path, capsys):
    out = str(tmp_path / "bad")
    assert "--trials: must be at least 1, got 0" in run_bad(
        ["trials", "--methods", "ruf", "--trials", "0", "--out", out], capsys)
    assert "--trials: must be at least 1, got -3" in run_bad(
        ["trials", "--methods", "ruf", "--trials", "-3", "--out", out], capsys)
    err = run_bad(["trials", "--methods", "rufx", "--out", out], capsys)
    assert "rufx" in err and all(name in err for name in METHODS)
    err = run_bad(["trials", "--methods", "ovruf:r=0.9", "--out", out], capsys)
    assert "--methods: ovruf:r=0.9" in err and "R" in err and "r" in err
    assert "nope: not a parameter" in run_bad(["trials", "--methods", "ruf:nope=1", "--out", out], capsys)
    assert "at least one method" in run_bad(["trials", "--out", out], capsys)
    assert "missing.json: no such scenario file" in run_bad(
        ["trials", "--methods", "ruf", "--scenario", str(tmp_path / "missing.json"), "--out", out], capsys)
    bad = tmp_path / "scene.json"
    bad.write_text('{"start": [-2, 0], "target": [2, 0], "opponents": '
                   '[{"start": [0, 1], "segments": [{"duration": -1, "velocity": [0, 0]}]}]}')
    assert "scene.json: opponents[0].segments[0].duration: must be >= 0, got -1" in run_bad(
        ["trials", "--methods", "ruf", "--scenario", str(bad), "--out", out], capsys)
    assert "unknown scenario 'nowhere'" in run_bad(
        ["trials", "--methods", "ruf", "--scenario", "nowhere", "--out", out], capsys)
    assert "--opponents: a fixed scenario (--scenario)" in run_bad(
        ["trials", "--methods", "ruf", "--scenario", "crossing", "--opponents", "2", "--out", out], capsys)
    assert "no such config file" in run_bad(["trials", "--config", str(tmp_path / "x.toml"), "--out", out],
                                            capsys)
    cfg = tmp_path / "c.toml"
    cfg.write_text("trials = \n")
    assert "c.toml: invalid TOML" in run_bad(["trials", "--config", str(cfg), "--out", out], capsys)
    cfg.write_text('trails = 3\n[methods]\na = "ruf"\n')
    assert "c.toml: trails: unknown key" in run_bad(["trials", "--config", str(cfg), "--out", out], capsys)
    cfg.write_text('trials = 0\n[methods]\na = "ruf"\n')
    with_cfg = ["trials", "--config", str(cfg), "--out", out]
    assert "c.toml: trials: must be at least 1, got 0" in run_bad(with_cfg, capsys)
    cfg.write_text('[methods]\na = { method = "ovruf", params = { r = 0.9 } }\n')
    assert "c.toml: methods.a: R: must exceed r" in run_bad(
        ["trials", "--config", str(cfg), "--out", out], capsys)
    assert "no such" in run_bad(["trials", "--methods", "ruf", "--robot", str(tmp_path / "r.xml"),
                                 "--out", out], capsys)
    assert "--threads" in run_bad(["trials", "--methods", "ruf", "--threads", "0", "--out", out], capsys)
    many = ["trials", "--methods", "ruf", "--opponents", "99", "--out", out]
    assert "--opponents: at most" in run_bad(many, capsys)
    assert "given twice" in run_bad(["trials", "--methods", "ruf,ruf", "--out", out], capsys)
    assert not Path(out, "trials.jsonl").exists()  # nothing ran


GOOD_LINE = '{"method": "ruf", "seed": 0, "outcome": "success"}\n'


@pytest.mark.parametrize("line, field", [
    ('{"method": "ruf", "seed": 999}', "line 2: outcome: missing"),
    ('{"method": "ruf", "seed": 1, "outcome": "crashed"}', "line 2: outcome: expected one of success,"),
    ('{"method": "ruf", "seed": "x", "outcome": "success"}',
     'line 2: seed: expected an integer >= 0, got "x"'),
    ('{"method": "ruf", "seed": 1.5, "outcome": "success"}', "line 2: seed: expected an integer"),
    ('{"seed": 1, "outcome": "success"}', "line 2: method: missing"),
    ('[1, 2]', "line 2: not a JSON object"),
])
def test_a_hand_edited_record_stops_resume_naming_the_line_and_field(tmp_path, capsys, line, field):
    # once a KeyError 'outcome' or a ValueError from int(seed) on --resume
    out = tmp_path / "run"
    out.mkdir()
    jsonl = out / "trials.jsonl"
    jsonl.write_text(GOOD_LINE + line + "\n" + GOOD_LINE.replace('"seed": 0', '"seed": 2'))
    before = jsonl.read_bytes()
    err = run_bad(["trials", "--methods", "ruf", "--trials", "1", "--resume", "--out", str(out)], capsys)
    assert err.startswith(f"ovruf trials: error: {jsonl}: {field}")
    assert jsonl.read_bytes() == before  # a bad line is the user's to fix, never cut away
    # the last line too: a complete line (with its newline) that parses is not a crash's cut
    jsonl.write_text(GOOD_LINE + line + "\n")
    assert f"{jsonl}: {field}" in run_bad(["trials", "--methods", "ruf", "--trials", "1", "--resume",
                                            "--out", str(out)], capsys)
    assert jsonl.read_text() == GOOD_LINE + line + "\n"


def test_bad_input_in_a_subprocess_has_no_traceback(tmp_path):
    r = subprocess.run([sys.executable, *OVRUF, "reproduce", "--trials", "0", "--out",
                        str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip() == "ovruf reproduce: error: --trials: must be at least 1, got 0"


def test_trials_and_reproduce_default_out_and_trials():
    from ovruf.cli import build_parser
    from ovruf.cli.common import DEFAULT_TRIALS

    parser = build_parser()
    for command, out in (("trials", "results/trials"), ("reproduce", "results/reproduce")):
        args = parser.parse_args([command])
        assert args.default_out == out and args.out is None
        assert args.trials is None and DEFAULT_TRIALS == 100  # make_plan's default, for both
