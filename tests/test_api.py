"""ovruf.run, the Python API: the same records as `ovruf trials`, files only when asked, every form
of a method, bad input as one-line UserErrors, and a user's plugin through it, locally and under Ray.

The oracles are the command itself (run in a fresh process, as a user runs it), summary.csv as the
command writes it, and McNemar's exact test worked here from the records with math.comb.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from conftest import REPO

import ovruf
from ovruf.navigation import Method, unregister_method
from ovruf.navigation.params import OVRUFParams
from ovruf.util import plugins

BRAKE = REPO / "examples" / "plugins" / "brake.py"
MEASURED = ("outcome", "time_to_goal", "path_length", "path_ratio", "min_clearance", "danger_share",
            "energy", "turning_effort", "sim_time", "steps", "case_shares")


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "ovruf.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)


def _by_key(records):
    return {(r["method"], r["seed"]): r for r in records}


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """`ovruf trials` on seeds 3-8, in a fresh process."""
    out = tmp_path_factory.mktemp("cli")
    done = _cli("trials", "--methods", "ruf,ovruf:weights=0.5/0.5/1/1", "--seed", "3", "--trials", "6",
                "--out", out, "--no-logs")
    assert done.returncode == 0, done.stderr
    return out


def test_run_gives_the_commands_records_and_writes_nothing_without_out(cli_run, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    results = ovruf.run(["ruf", "ovruf:weights=0.5/0.5/1/1"], seeds=range(3, 9))
    assert list(tmp_path.iterdir()) == []  # no file, no directory
    theirs = _by_key(json.loads(line) for line in (cli_run / "trials.jsonl").read_text().splitlines())
    ours = _by_key(results.records)
    assert set(ours) == set(theirs) and len(results.records) == 12
    for key, rec in ours.items():
        # every field, the measured ones to the bit, but the log path (none without files)
        assert {k: v for k, v in rec.items() if k != "log"} == {k: v for k, v in theirs[key].items()
                                                                if k != "log"}, key
        assert rec["log"] is None

    # summary(): the rows of the command's summary.csv, in the order the methods were given
    with open(cli_run / "summary.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    rows = results.summary()
    assert [r["method"] for r in rows] == ["ruf", "ovruf:weights=0.5/0.5/1/1"]
    for row, written in zip(rows, table, strict=True):
        for key, cell in written.items():
            value = row[key]
            if cell == "":
                assert value is None, key
            elif isinstance(value, str):
                assert value == cell
            else:
                assert float(cell) == pytest.approx(value, rel=1e-12), key


def test_paired_tests_are_mcnemars_exact_test_on_the_shared_seeds():
    results = ovruf.run(["ruf", "uvf", "apf"], seeds=range(20, 40))
    won = {(r["method"], r["seed"]): r["outcome"] == "success" for r in results.records}
    tests = results.paired_tests()
    assert [(t["a"], t["b"]) for t in tests] == [("ruf", "uvf"), ("ruf", "apf"), ("uvf", "apf")]
    for t in tests:
        b = sum(won[(t["a"], s)] and not won[(t["b"], s)] for s in range(20, 40))
        c = sum(won[(t["b"], s)] and not won[(t["a"], s)] for s in range(20, 40))
        n = b + c
        p = 1.0 if n == 0 else min(1.0, 2 * sum(math.comb(n, i) for i in range(min(b, c) + 1)) / 2 ** n)
        assert (t["pairs"], t["a_only"], t["b_only"]) == (20, b, c)
        assert t["p"] == pytest.approx(p, rel=1e-12)
    assert sum(r["successes"] for r in results.summary()) == sum(won.values())


@dataclass(frozen=True)
class _Straight:
    gain: float = 1.0


def test_a_method_is_a_name_a_spec_a_method_a_registration_or_a_labelled_table():
    def straight(obs, params):  # a stateless method: straight at the target
        return params.gain * (obs.T - obs.H)

    info = ovruf.register_method("straight", straight, params=_Straight)
    try:
        tuned = Method("ovruf", OVRUFParams(weights=(0.5, 0.5, 1.0, 1.0)), label="tuned")
        results = ovruf.run(["ruf", "ovruf:R=1.0", tuned, info], seeds=[7, 2])
        assert {r["method"] for r in results.records} == {"ruf", "ovruf:R=1.0", "tuned", "straight"}
        assert sorted({r["seed"] for r in results.records}) == [2, 7]
        by = _by_key(results.records)
        assert by[("ovruf:R=1.0", 7)]["params"]["R"] == 1.0
        assert by[("tuned", 2)]["params"]["weights"] == [0.5, 0.5, 1.0, 1.0]
        assert by[("straight", 2)]["case_shares"] is None  # a method without cases reports none

        labelled = ovruf.run({"mine": "ovruf:weights=0.5/0.5/1/1", "base": "ruf"}, seeds=[2])
        mine = _by_key(labelled.records)[("mine", 2)]
        assert {k: mine[k] for k in MEASURED} == {k: by[("tuned", 2)][k] for k in MEASURED}
        assert [r["method"] for r in labelled.summary()] == ["mine", "base"]
        one = ovruf.run("ruf,uvf", seeds=[2])  # one string, as --methods takes it
        assert [r["method"] for r in one.summary()] == ["ruf", "uvf"]
    finally:
        unregister_method("straight")


def test_with_out_it_writes_what_the_command_writes_and_resumes(tmp_path):
    out = tmp_path / "run"
    first = ovruf.run(["ruf", "fruf"], seeds=range(2), out=out)
    for name in ("trials.jsonl", "run.json", "summary.csv", "summary.md", "success.png"):
        assert (out / name).exists(), name
    assert len(list((out / "logs").glob("*.npz"))) == 4
    assert first.out == out and [r["method"] for r in first.summary()] == ["ruf", "fruf"]
    manifest = json.loads((out / "run.json").read_text())
    assert manifest["command"] == "run" and manifest["provenance"][0]["command_line"].startswith("ovruf.run(")
    assert manifest["provenance"][0]["seeds"] == {"start": 0, "count": 2}
    # resume: the finished pairs stay, the new seed runs; the records are the directory's
    more = ovruf.run(["ruf", "fruf"], seeds=range(3), out=out, resume=True)
    lines = (out / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 6 == len(more.records)
    assert [json.loads(line) for line in lines[:4]] == first.records
    # a seed list that is no range is kept as a list
    ovruf.run(["ruf"], seeds=[5, 1], out=tmp_path / "list", logs=False)
    assert json.loads((tmp_path / "list" / "run.json").read_text())["provenance"][0]["seeds"] == {
        "list": [5, 1], "count": 2}
    assert not (tmp_path / "list" / "logs").exists()


def test_a_fixed_scenario_brings_its_own_opponents_and_behaviour():
    results = ovruf.run(["ruf"], seeds=[0], scenario="crossing")
    assert results.records[0]["scenario"] == "crossing" and results.records[0]["n_opponents"] >= 1
    with pytest.raises(ovruf.UserError, match=r"^opponents: a fixed scenario \(scenario\) sets its own"):
        ovruf.run(["ruf"], seeds=[0], scenario="crossing", opponents=7)


@pytest.mark.parametrize("kwargs, message", [
    ({"methods": ["nope"]}, r"^methods: nope: .*unknown method"),
    ({"methods": ["ovruf:R=-1"]}, r"^methods: ovruf:R=-1: R: "),
    ({"methods": []}, r"^methods: no method given"),
    ({"methods": [3]}, r"^methods: expected a method name"),
    ({"methods": ["ruf", "ruf"]}, r"^methods: the label 'ruf' is given twice"),
    ({"seeds": [1, 1]}, r"^seeds: a seed is given twice"),
    ({"seeds": [-1]}, r"^seeds: seeds must lie in 0"),
    ({"seeds": ["a"]}, r"^seeds: seeds are integers"),
    ({"seeds": []}, r"^seeds: no seed given"),
    ({"opponents": -1}, r"^opponents: must be >= 0"),
    ({"opponents": 2.5}, r"^opponents: expected an integer"),
    ({"opponent_behavior": "dance"}, r"^opponent_behavior: "),
    ({"opponent_motion": "wild"}, r"^opponent_motion: unknown opponent motion"),
    ({"robot": "no_such_robot.xml"}, r"no_such_robot\.xml"),
    ({"backend": "cloud"}, r"^backend: unknown backend"),
    ({"threads": 0}, r"^threads: must be at least 1, got 0"),
    ({"address": "127.0.0.1:1"}, r"^address: only meaningful with backend='ray'"),
    ({"resume": True}, r"^resume: only meaningful with out=DIR"),
    ({"plugins": ["missing_plugin.py"]}, r"missing_plugin\.py: no such plugin file"),
])
def test_bad_arguments_are_one_line_user_errors_naming_them(kwargs, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    kwargs = {"methods": ["ruf"], "seeds": [0], **kwargs}
    with pytest.raises(ovruf.UserError, match=message) as err:
        ovruf.run(**kwargs)
    assert "\n" not in str(err.value)
    assert list(tmp_path.iterdir()) == []  # nothing written before the error


def test_progress_is_drawn_when_asked_even_off_a_terminal(capsys):
    ovruf.run(["ruf"], seeds=[0], progress=True)
    assert "1/1" in capsys.readouterr().err
    ovruf.run(["ruf"], seeds=[0])
    assert capsys.readouterr().err == ""


def _brake_run(**kwargs):
    return _by_key(ovruf.run(["brake:factor=1", "ovruf", "brake"], seeds=range(2), plugins=[str(BRAKE)],
                             **kwargs).records)


def test_a_plugin_file_runs_through_run():
    """examples/plugins/brake.py through ovruf.run(plugins=...): with factor 1 it never brakes, so it
    drives exactly as ovruf."""
    try:
        by = _brake_run()
        for seed in range(2):
            assert {k: by[("brake:factor=1", seed)][k] for k in MEASURED if k != "case_shares"} == {
                k: by[("ovruf", seed)][k] for k in MEASURED if k != "case_shares"}
    finally:
        unregister_method("brake")
        for p in plugins.loaded():
            if p.path and Path(p.path).name == "brake.py":
                plugins.unload(p)


@pytest.mark.slow  # a private Ray instance and its workers: 15 s of the driver's CPU, more of theirs
def test_a_plugin_file_runs_through_run_under_ray_as_locally():
    """Under a private Ray instance, ovruf.run(plugins=...) gives the local records."""
    pytest.importorskip("ray")
    try:
        local = _brake_run()
        assert _brake_run(backend="ray", threads=1) == local
    finally:
        unregister_method("brake")
        for p in plugins.loaded():
            if p.path and Path(p.path).name == "brake.py":
                plugins.unload(p)
