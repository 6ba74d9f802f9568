"""--opponent-behavior on the command line, in experiment, sweep and scene files, and a user's behaviour
as a plugin file, on real MuJoCo."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from conftest import REPO

from ovruf.cli import main
from ovruf.opponents.behaviors import BEHAVIORS, unregister_behavior
from ovruf.scenes.draw import protocol_scenario
from ovruf.util import plugins

KEEPER = REPO / "examples" / "plugins" / "keeper.py"


def _records(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]


def _log(out: Path, record: dict):
    return np.load(out / record["log"])


def test_scripted_by_name_is_no_flag_at_all_bit_for_bit(tmp_path):
    runs = {"none": [], "named": ["--opponent-behavior", "scripted"]}
    for name, flag in runs.items():
        assert main(["trials", "--methods", "ovruf,ruf", "--trials", "2", "--seed", "5", "--no-progress",
                     "--out", str(tmp_path / name), *flag]) == 0
    a, b = ((tmp_path / n / "trials.jsonl").read_text() for n in runs)
    assert a == b and '"opponent_behavior": "scripted"' in a
    for rec in _records(tmp_path / "none"):
        with _log(tmp_path / "none", rec) as x, _log(tmp_path / "named", rec) as y:
            assert x.files == y.files and all(np.array_equal(x[k], y[k]) for k in x.files)
    manifests = [json.loads((tmp_path / n / "run.json").read_text()) for n in runs]
    assert manifests[0]["opponent_behavior"] == manifests[1]["opponent_behavior"] == "scripted"


def test_a_users_behaviour_is_a_plugin_file(tmp_path):
    out = tmp_path / "keeper"
    try:
        assert main(["trials", "--plugin", str(KEEPER), "--opponent-behavior", "keeper", "--methods", "ruf",
                     "--trials", "2", "--no-progress", "--out", str(out)]) == 0
    finally:
        unregister_behavior("keeper")
        for p in plugins.loaded():
            if p.path == str(KEEPER):
                plugins.unload(p)
    assert "keeper" not in BEHAVIORS
    assert json.loads((out / "run.json").read_text())["opponent_behavior"] == "keeper"
    assert "`keeper`: a plugin behaviour" in (out / "summary.md").read_text()
    for rec in _records(out):
        assert rec["opponent_behavior"] == "keeper" and rec["log"].endswith(".keeper.npz")
        with _log(out, rec) as log:
            P, V, H = log["opp_pos"], log["opp_vel"], log["robot_pose"][:, :2]
        # each keeper keeps its start's x and slides at its first segment's speed toward the robot's
        # y; from the end of its start from rest to 0.1 s before the trial ended (a touch, maybe)
        scene = protocol_scenario(rec["seed"])
        run = slice(30, len(H) - 10)
        for j, path in enumerate(scene.opponents):
            speed = math.hypot(*path.segments[0].velocity)
            assert np.abs(P[run, j, 0] - path.start[0]).max() < 0.01
            # at its speed, but for the servo's transients where the robot's y crosses its own
            assert np.quantile(np.hypot(*V[run, j].T), 0.95) <= 1.02 * speed
            gap = (H[:, 1] - P[:, j, 1])[run]
            far = np.abs(gap) > 0.05
            assert far.sum() > 50 and np.all(np.sign(V[run, j, 1][far]) == np.sign(gap[far]))


def test_the_behaviour_comes_from_the_flag_then_the_file_then_the_scene(tmp_path):
    scene = tmp_path / "scene.json"
    crosser = {"start": [0.0, 1.2], "segments": [{"duration": 1.0, "velocity": [0, -0.3]}]}
    scene.write_text(json.dumps({"start": [-2, 0], "target": [2, 0], "opponent_behavior": "pursue",
                                 "opponents": [crosser]}))
    config = tmp_path / "exp.toml"
    config.write_text('scenario = "scene.json"\nopponent_behavior = "orca"\n[methods]\nplain = "ovruf"\n')
    cases = {"scene": (["--scenario", str(scene)], "pursue"),
             "file": (["--config", str(config)], "orca"),
             "flag": (["--config", str(config), "--opponent-behavior", "scripted"], "scripted")}
    for name, (flags, wanted) in cases.items():
        methods = [] if "--config" in flags else ["--methods", "ovruf"]
        out = tmp_path / name
        assert main(["trials", *methods, *flags, "--no-logs", "--no-progress", "--out", str(out)]) == 0
        (rec,) = _records(tmp_path / name)
        assert rec["opponent_behavior"] == wanted, name
    # the scene keeps the behaviour it asked for: run.json's scene says it
    manifest = json.loads((tmp_path / "scene" / "run.json").read_text())
    assert manifest["scenario"]["opponent_behavior"] == "pursue"


def test_bad_behaviours_and_a_resume_under_another_are_one_line_errors(tmp_path, capsys):
    assert main(["trials", "--methods", "ovruf", "--opponent-behavior", "chase", "--out",
                 str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--opponent-behavior" in err and "'chase'" in err and "pursue" in err
    assert not (tmp_path / "x").exists()  # refused before anything was written
    broken = tmp_path / "broken.py"
    broken.write_text("import numpy as np\nimport ovruf\n\n\nclass Flat:\n    def __init__(self, setup):\n"
                      "        self.k = setup.k\n\n    def initialize_episode(self, slots, scenes, seeds):\n"
                      "        return np.zeros((len(slots), self.k, 2))\n\n    def command(self, state):\n"
                      "        return np.zeros((state.m, 2)), np.zeros((state.m, 2))\n\n\n"
                      "ovruf.register_behavior('flat', Flat)\n")
    try:
        code = main(["trials", "--plugin", str(broken), "--opponent-behavior", "flat", "--methods", "ovruf",
                     "--trials", "1", "--no-progress", "--out", str(tmp_path / "flat")])
    finally:
        unregister_behavior("flat")
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0
    assert "opponent behaviour flat: command must give positions of shape (1, 3, 2), got (1, 2)" in err
    out = tmp_path / "run"
    ruf = ["trials", "--methods", "ruf", "--no-logs", "--no-progress", "--out", str(out)]
    assert main([*ruf, "--trials", "1", "--opponent-behavior", "pursue"]) == 0
    for flag in ([], ["--opponent-behavior", "orca"]):
        before = (out / "run.json").read_text()
        assert main([*ruf, "--trials", "2", "--resume", *flag]) == 2
        assert "opponent behaviour" in capsys.readouterr().err and (out / "run.json").read_text() == before
    (out / "run.json").unlink()  # the records alone still tell
    assert main([*ruf, "--trials", "2", "--resume"]) == 2
    assert "line 1 is a record of another experiment (opponent behaviour: pursue there, scripted now)" in \
        capsys.readouterr().err


def test_a_sweep_file_names_its_behaviour(tmp_path):
    config = tmp_path / "s.toml"
    config.write_text('method = "ruf"\nseeds = {start = 2, count = 1}\nopponent_behavior = "pursue"\n'
                      '[grid]\nR = [0.7, 0.9]\n', encoding="utf-8")
    assert main(["sweep", "--config", str(config), "--out", str(tmp_path / "s"), "--no-progress"]) == 0
    records = [json.loads(x) for x in (tmp_path / "s" / "sweep.jsonl").read_text().splitlines()]
    assert [r["opponent_behavior"] for r in records] == ["pursue", "pursue"]
    assert json.loads((tmp_path / "s" / "run.json").read_text())["opponent_behavior"] == "pursue"
    assert "pursue opponents" in (tmp_path / "s" / "summary.md").read_text()
    assert main(["sweep", "--config", str(config), "--out", str(tmp_path / "s"), "--resume", "--no-progress",
                 "--opponent-behavior", "orca"]) == 2


def test_methods_lists_the_opponent_behaviours_a_plugins_among_them(capsys):
    try:
        assert main(["methods", "--plugin", str(KEEPER)]) == 0
        out = capsys.readouterr().out
        # the behaviours' block, up to the blank line before the perceptions'
        block = out[out.index("opponent behaviours (--opponent-behavior NAME"):].split("\n\n")[0]
        listed = block.splitlines()[1:]
        names = [line.split(":")[0].strip() for line in listed]
        assert names == list(BEHAVIORS) and names[:3] == ["scripted", "pursue", "orca"] and "keeper" in names
        assert any(line.strip().startswith("keeper:") and "keeper.py" in line for line in listed)
        assert main(["methods", "--json"]) == 0
        assert "scripted" not in json.loads(capsys.readouterr().out)  # --json stays the methods
    finally:
        unregister_behavior("keeper")
        for p in plugins.loaded():
            if p.path and Path(p.path).name == "keeper.py":
                plugins.unload(p)
