"""The example files the README points at run as they are."""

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


def test_the_readme_plugin_example_runs_as_written(tmp_path):
    import re

    readme = (EXAMPLES.parent / "README.md").read_text()
    section = readme[readme.index("## Your own navigation method: plugins"):]
    code = re.findall(r"```python\n(.*?)```", section, re.S)[0]
    plugin = tmp_path / "straight.py"
    plugin.write_text(code)
    out = tmp_path / "straight"
    assert main(["trials", "--plugin", str(plugin), "--methods", "straight,straight:gain=2", "--trials", "2",
                 "--out", str(out), "--no-logs"]) == 0
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert sorted(r["method"] for r in records) == ["straight", "straight", "straight:gain=2",
                                                     "straight:gain=2"]
    assert {r["params"]["gain"] for r in records} == {1.0, 2.0}


def test_the_readme_python_api_example_runs_as_written(capsys):
    """The README's `ovruf.run` example, run as written: its lines are the results' figures."""
    import re

    readme = (EXAMPLES.parent / "README.md").read_text()
    section = readme[readme.index("## From Python: `ovruf.run`"):]
    code = re.findall(r"```python\n(.*?)```", section, re.S)[0]
    exec(compile(code, "README.md", "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines[:3]] == ["printed", "tuned", "ruf"]
    assert all(re.fullmatch(r"\S+ +\d+/30 \[\d+, \d+\] %", line) for line in lines[:3])
    assert len(lines) == 3 + 3 + 1 and lines[3].startswith("printed vs tuned: ")
    assert lines[-1].split()[0] in {"success", "collision", "wall", "timeout", "diverged"}


def test_the_internals_task_example_runs_as_written(capsys, tmp_path):
    """docs/internals.md's complete Task seam example: a ProtocolTask subclass adds a record field;
    the records are otherwise the protocol's, and the figure is the logs' own."""
    import re

    import numpy as np

    import ovruf

    doc = (EXAMPLES.parent / "docs" / "internals.md").read_text()
    section = doc[doc.index("## The Task seam"):]
    code = re.findall(r"```python\n(.*?)```", section, re.S)[0]
    scope = {}
    exec(compile(code, "internals.md", "exec"), scope)
    printed = json.loads(capsys.readouterr().out.strip())
    records = scope["records"]
    assert printed == [round(r["top_speed"], 3) for r in records] and len(records) == 5
    plain = ovruf.run(["ruf"], seeds=range(5)).records
    for mine, theirs in zip(records, plain, strict=True):
        assert {k: v for k, v in mine.items() if k not in ("top_speed", "log")} == {
            k: v for k, v in theirs.items() if k in mine and k != "log"}
        assert 0.3 < mine["top_speed"] < 1.0  # the default robot tops out near 0.7 m/s
    # the figure against the log of the same trial, written by the engine
    again = scope["run_trials"]([scope["TrialSpec"](scope["Method"]("ruf"), 0)], task=scope["TopSpeed"],
                                log_dir=tmp_path)[0]
    with np.load(again["log"]) as log:
        xy = log["robot_pose"][:, :2]
    expected = np.max(np.linalg.norm(np.diff(xy, axis=0), axis=1)) / 0.01
    assert abs(again["top_speed"] - expected) <= 1e-12 * expected
