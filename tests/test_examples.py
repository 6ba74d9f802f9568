"""The example files the docs point at run as they are (the docs' own examples: tests/test_docs.py)."""

import json
from pathlib import Path

from ovruf.cli import main
from ovruf.scenes.files import load_scenario

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_the_example_scene_runs_once_per_method(tmp_path):
    scene = load_scenario(EXAMPLES / "scenes" / "two_crossers.json")
    assert scene.name == "two_crossers" and scene.n_opponents == 2
    out = tmp_path / "scene"
    path = EXAMPLES / "scenes" / "two_crossers.json"
    assert main(["trials", "--methods", "ruf,ovruf", "--scenario", str(path), "--out", str(out),
                 "--no-logs"]) == 0
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert sorted(r["method"] for r in records) == ["ovruf", "ruf"]
    assert {r["scenario"] for r in records} == {"two_crossers"}


def test_the_example_experiment_runs_its_labels_on_the_vss_robot(tmp_path):
    out = tmp_path / "experiment"
    assert main(["trials", "--config", str(EXAMPLES / "experiment.toml"), "--trials", "1", "--out", str(out),
                 "--no-logs"]) == 0
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert sorted(r["method"] for r in records) == ["ORCA", "OV-RUF (paper)", "OV-RUF light"]
    assert {r["robot"] for r in records} == {"vss"}
    light = next(r for r in records if r["method"] == "OV-RUF light")
    assert light["params"]["weights"] == [1.0, 1.0, 1.0, 0.5]
