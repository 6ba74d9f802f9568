"""Every record read back is checked field by field, and a (method, seed) pair may appear once: a
hand-edited or doubled line is an error naming the line, never a traceback or a skewed mean."""

import copy
import json
import shutil

import pytest

from ovruf.cli import main
from ovruf.engine.rundir import read_records
from ovruf.errors import UserError


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("records") / "run"
    assert main(["trials", "--methods", "ruf,ovruf", "--trials", "3", "--out", str(out), "--no-logs"]) == 0
    return out


@pytest.fixture(scope="module")
def good(run_dir):
    return [json.loads(line) for line in (run_dir / "trials.jsonl").read_text().splitlines()]


def _write(tmp_path, records):
    path = tmp_path / "trials.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    return path


def test_real_records_pass(tmp_path, good):
    assert read_records(_write(tmp_path, good)) == good


@pytest.mark.parametrize("field, value, words", [
    ("path_ratio", "abc", "path_ratio: expected a number or null"),
    ("time_to_goal", -5, "time_to_goal: must be >= 0"),
    ("case_shares", [1], None),  # one share of 1 is a valid list; checked below with a sum
    ("case_shares", [0.5, "x"], "case_shares[1]: expected a number"),
    ("case_shares", [0.2, 0.2], "case_shares: must add up to 1"),
    ("case_shares", "all", "case_shares: expected a list"),
    ("danger_share", 1.5, "danger_share: must be <= 1"),
    ("min_clearance", True, "min_clearance: expected a number"),
    ("steps", -1, "steps: expected an integer >= 0"),
    ("method", "", "method: expected a non-empty string"),
    ("outcome", "won", "outcome: expected one of"),
])
def test_a_wrongly_typed_field_names_the_line_and_the_field(tmp_path, good, field, value, words):
    records = [dict(r) for r in good]
    records[2][field] = value
    path = _write(tmp_path, records)
    if words is None:
        assert read_records(path)[2][field] == value
        return
    with pytest.raises(UserError) as exc:
        read_records(path)
    assert f"line 3: {words}" in str(exc.value) and str(path) in str(exc.value)


def test_a_missing_case_shares_counts_as_none_and_a_success_needs_its_time(tmp_path, good):
    from ovruf.study.aggregates import aggregate

    records = [dict(r) for r in good]
    del records[1]["case_shares"]  # a tool that writes no cases; it reads and aggregates without them
    rows = {r["method"]: r for r in aggregate(read_records(_write(tmp_path, records)))}
    rest = [r for r in good if r["method"] == good[1]["method"] and r is not good[1]]
    steps = sum(r["steps"] for r in rest)
    expected = sum(r["case_shares"][0] * r["steps"] for r in rest) / steps
    assert rows[good[1]["method"]]["case1"] == pytest.approx(expected, rel=1e-12)
    records = [dict(r) for r in good]
    win = next(i for i, r in enumerate(records) if r["outcome"] == "success")
    records[win]["time_to_goal"] = None
    with pytest.raises(UserError, match=f"line {win + 1}: time_to_goal: a successful trial needs its time"):
        read_records(_write(tmp_path, records))


def test_a_duplicate_pair_names_both_lines(tmp_path, good):
    path = _write(tmp_path, [*good, good[1]])
    with pytest.raises(UserError) as exc:
        read_records(path)
    assert f"line {len(good) + 1}:" in str(exc.value) and "first on line 2" in str(exc.value)


def test_the_cli_reports_a_bad_record_in_one_line(tmp_path, good, capsys):
    out = tmp_path / "run"
    out.mkdir()
    records = [dict(r) for r in good]
    records[0]["path_ratio"] = "abc"
    _write(out, records)
    assert main(["trials", "--methods", "ruf,ovruf", "--trials", "3", "--out", str(out), "--resume",
                 "--no-logs"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "line 1: path_ratio" in err



# --resume takes a record's (label, seed) as done and pools the record into its label's summary: a
# record that run.json does not describe is refused, naming its line, before anything is written.


def _resume_refused(run_dir, tmp_path, capsys, edit=None, text=None):
    """The one line `trials --resume` refuses run_dir's records with, once edit(records) or with the
    file's text replaced; the message's start (the command and the file) cut off."""
    out = tmp_path / "run"
    shutil.copytree(run_dir, out)
    jsonl = out / "trials.jsonl"
    if text is None:
        records = copy.deepcopy([json.loads(line) for line in jsonl.read_text().splitlines()])
        edit(records)
        text = "".join(json.dumps(r) + "\n" for r in records)
    jsonl.write_text(text)
    manifest = (out / "run.json").read_bytes()
    assert main(["trials", "--methods", "ruf,ovruf", "--trials", "3", "--out", str(out), "--resume",
                 "--no-logs"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert jsonl.read_text() == text and (out / "run.json").read_bytes() == manifest  # nothing written
    return err.removeprefix("ovruf trials: error: ").removeprefix("--resume: ").removeprefix(f"{jsonl}: ")


def test_resume_refuses_a_label_that_run_json_does_not_hold(run_dir, tmp_path, capsys):
    err = _resume_refused(run_dir, tmp_path, capsys, lambda records: records[4].update(method="foo"))
    assert err.startswith("line 5: label 'foo' is not in run.json")


def test_resume_refuses_a_record_whose_params_are_not_its_labels(run_dir, tmp_path, capsys):
    manifest = json.loads((run_dir / "run.json").read_text())
    label = json.loads((run_dir / "trials.jsonl").read_text().splitlines()[1])["method"]
    R = manifest["methods"][label]["params"]["R"]
    err = _resume_refused(run_dir, tmp_path, capsys, lambda records: records[1]["params"].update(R=R + 0.5))
    assert err.startswith(f"line 2: label {label!r} has other parameters than in run.json "
                          f"(R: {R + 0.5} there, {R} in run.json)")


def test_resume_refuses_case_shares_of_another_length_than_the_methods_cases(run_dir, tmp_path, capsys):
    # RUF has five cases (the paper's Table I); [1] is a list of shares that adds up to 1, which
    # read_records alone accepts
    lines = (run_dir / "trials.jsonl").read_text().splitlines()
    row = next(i for i, line in enumerate(lines) if json.loads(line)["method"] == "ruf")
    err = _resume_refused(run_dir, tmp_path, capsys, lambda records: records[row].update(case_shares=[1]))
    assert err.startswith(f"line {row + 1}: case_shares: 1 share, but method 'ruf' has 5 cases")


def test_a_complete_last_line_that_is_not_json_is_refused_and_a_torn_one_dropped(run_dir, tmp_path,
                                                                                 capsys):
    text = (run_dir / "trials.jsonl").read_text()
    torn = '{"method": "ruf", "se'
    path = tmp_path / "torn.jsonl"
    path.write_text(text + torn)  # no newline: a write cut by a crash, dropped and cut away
    assert read_records(path) == [json.loads(line) for line in text.splitlines()]
    assert path.read_text() == text
    err = _resume_refused(run_dir, tmp_path, capsys, text=text + torn + "\n")  # complete: a hand edit
    assert err.startswith("line 7 is not a trial record")


def test_a_records_log_path_is_stored_relative_and_read_back_within_its_run(tmp_path):
    from ovruf.trial.logfiles import log_file, relative_log

    run, outside = tmp_path / "run", tmp_path / "elsewhere" / "a_0.npz"
    stored = relative_log({"log": str(run / "logs" / "a_0.npz")}, run)
    assert stored["log"] == "logs/a_0.npz"
    assert log_file(stored, tmp_path / "moved") == tmp_path / "moved" / "logs" / "a_0.npz"
    kept = relative_log({"log": str(outside)}, run)  # a log outside the run keeps its absolute path
    assert log_file(kept, run) == outside.resolve()
    assert log_file({"log": None}, run) is None and relative_log({"log": None}, run) == {"log": None}


def test_jsonable_writes_parameters_as_strict_json_with_infinities_as_strings():
    import math
    from dataclasses import dataclass

    import numpy as np

    from ovruf.util.jsonutil import jsonable

    @dataclass(frozen=True)
    class P:
        weights: tuple = (3.0, 2.0)
        speed: float = math.inf

    value = {"p": P(), 1: (np.float64(-math.inf), np.int64(2)), "n": np.float64(math.nan),
             "a": np.array([0.5, math.inf])}
    out = jsonable(value)
    assert out == {"p": {"weights": [3.0, 2.0], "speed": "inf"}, "1": ["-inf", 2], "n": "nan",
                   "a": [0.5, "inf"]}
    assert json.loads(json.dumps(out, allow_nan=False)) == out
    assert type(out["1"][1]) is int
