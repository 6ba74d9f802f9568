"""ovruf.sweep and ovruf.reproduce: the records and files of `ovruf sweep` and `ovruf reproduce` on the
same seeds, results as ovruf.run gives them, and bad input as one-line UserErrors naming the argument.

The oracle is the command, run on the same study or seeds into another directory.
"""

from __future__ import annotations

import json

import pytest

import ovruf
from ovruf.cli import main
from ovruf.engine.rundir import read_records

STUDY = ('method = "ovruf"\nseeds = {start = 4, count = 2}\nopponents = 1\n[grid]\nweights.1 = [0.5, 3]\n'
         '[holdout]\nseeds = {start = 40, count = 2}\ncompare = ["ruf"]\n')


def _without_log(records):
    return {(r["method"], r["seed"]): {k: v for k, v in r.items() if k != "log"} for r in records}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    where = tmp_path_factory.mktemp("study")
    path = where / "study.toml"
    path.write_text(STUDY, encoding="utf-8")
    assert main(["sweep", "--config", str(path), "--out", str(where / "cli"), "--no-progress"]) == 0
    return path, where / "cli"


def test_sweep_gives_the_commands_records_summary_and_tuned_result(study, tmp_path):
    path, cli = study
    results = ovruf.sweep(path, out=tmp_path / "api")
    assert isinstance(results, ovruf.Results) and results.out == tmp_path / "api"
    assert _without_log(results.records) == _without_log(read_records(cli / "sweep.jsonl"))
    assert len(results.records) == 2 * 2
    for name in ("summary.csv", "tuned_ovruf.json"):
        assert (tmp_path / "api" / name).read_bytes() == (cli / name).read_bytes(), name
    # the summary rows are summary.csv's, best first; the held-out stage ran and is the command's too
    assert [r["rank"] for r in results.rows] == [1, 2]
    assert {r["method"] for r in results.summary()} == {r["method"] for r in results.rows}
    assert _without_log(results.held_out.records) == _without_log(read_records(cli / "holdout.jsonl"))
    assert results.tuned == json.loads((cli / "tuned_ovruf.json").read_text())
    assert results.tuned["label"] == results.rows[0]["method"]


def test_a_sweep_given_as_a_dict_runs_the_same_and_keeps_the_document(study, tmp_path):
    import tomllib

    path, cli = study
    doc = tomllib.loads(path.read_text())
    del doc["holdout"]
    results = ovruf.sweep(doc, out=tmp_path / "doc")
    assert json.loads((tmp_path / "doc" / "sweep.json").read_text()) == doc
    assert _without_log(results.records) == _without_log(read_records(cli / "sweep.jsonl"))
    assert results.held_out is None and results.tuned is None


def test_reproduce_gives_the_commands_records_and_summary(tmp_path, capsys):
    args = dict(trials=1, seed=11, opponent_motion="aimed", reactive_trials=0, logs=False)
    results = ovruf.reproduce(out=tmp_path / "api", **args)
    assert main(["reproduce", "--trials", "1", "--seed", "11", "--opponent-motion", "aimed",
                 "--reactive-trials", "0", "--no-logs", "--no-progress", "--out", str(tmp_path / "cli")]) == 0
    assert "ruf: " in capsys.readouterr().out  # the command prints what the API returns
    theirs = read_records(tmp_path / "cli" / "trials.jsonl")
    assert _without_log(results.records) == _without_log(theirs) and len(theirs) == len(results.order) == 9
    assert (tmp_path / "api" / "summary.csv").read_bytes() == (tmp_path / "cli" / "summary.csv").read_bytes()
    assert [r["method"] for r in results.summary()] == results.order
    assert results.runs == {} and results.tuned.label in results.order


@pytest.mark.parametrize("call, message", [
    (lambda d: ovruf.sweep(d / "none.toml", out=None), "out: required"),
    (lambda d: ovruf.sweep(d / "none.toml", out=d), "none.toml"),
    (lambda d: ovruf.sweep(42, out=d), "study: expected a sweep file"),
    (lambda d: ovruf.reproduce(out=d, opponent_motion="sideways"), "opponent_motion: expected aimed, random"),
    (lambda d: ovruf.reproduce(out=d, reactive_trials=-1), "reactive_trials: must be >= 0"),
    (lambda d: ovruf.reproduce(out=d, trials=0), "trials: must be at least 1"),
    (lambda d: ovruf.reproduce(out=d, opponent_behavior="nobody"), "opponent_behavior: "),
])
def test_bad_arguments_are_one_line_user_errors_naming_them(tmp_path, call, message):
    with pytest.raises(ovruf.UserError) as info:
        call(tmp_path)
    text = str(info.value)
    assert message in text and "\n" not in text
    assert not (tmp_path / "trials.jsonl").exists() and not (tmp_path / "sweep.jsonl").exists()
