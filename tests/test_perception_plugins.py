"""A user's perception, added without editing ovruf: through --plugin, ovruf.run(plugins=...) and the
Ray backend, with the trial logs as the oracle of what the methods saw."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import ovruf
from ovruf.cli import main
from ovruf.engine.batch import TrialSpec
from ovruf.navigation import parse_method
from ovruf.perception.registry import PERCEPTIONS, unregister_perception
from ovruf.scenes.model import OpponentPath, Scenario, Segment
from ovruf.util import plugins

# Opponents nearer the robot than `reach` are seen exactly; farther ones where they were last seen,
# standing. Wrapping a camera is the same shape: call its hooks, then change what see() returns.
PLUGIN = '''
from dataclasses import dataclass

import numpy as np

import ovruf
from ovruf.navigation.obs import State


@dataclass(frozen=True)
class NearsightedParams:
    reach: float = 1.0  # m


class Nearsighted:
    def __init__(self, params, setup):
        self.reach = params.reach
        self.last = np.zeros((setup.nsim, setup.k, 2))

    def initialize_episode(self, slots, start, seeds):
        self.last[slots] = start[:, 1:, :2]

    def see(self, state):
        near = np.linalg.norm(state.O - state.H[:, None, :], axis=-1) <= self.reach
        self.last[state.ids] = np.where(near[..., None], state.O, self.last[state.ids])
        Vo = np.where(near[..., None], state.Vo, 0.0)
        return State(state.H, state.theta, state.omega, state.Vr, state.T, self.last[state.ids].copy(), Vo,
                     state.ids, state.dt, state.k)


class Broken(Nearsighted):
    def see(self, state):
        return State(state.H, state.theta, state.omega, state.Vr, state.T, state.O[:, :1], state.Vo,
                     state.ids, state.dt, state.k)


ovruf.register_perception("nearsighted", Nearsighted, NearsightedParams, summary="opponents within reach")
ovruf.register_perception("broken", Broken, NearsightedParams)
'''

# two opponents, one crossing near the robot's line, one far off it: a trial of about 2 s
SCENE = Scenario((-1.0, 0.0), (0.2, 0.0),
                 (OpponentPath((-0.3, 0.7), (Segment(5.0, (0.0, -0.3)),)),
                  OpponentPath((0.0, -1.6), (Segment(5.0, (0.2, 0.0)),))), "two")


@pytest.fixture
def plugin_file(tmp_path) -> Path:
    path = tmp_path / "nearsighted.py"
    path.write_text(PLUGIN)
    yield path
    for name in ("nearsighted", "broken"):
        if name in PERCEPTIONS:
            unregister_perception(name)
    for p in plugins.loaded():
        if p.path == str(path):
            plugins.unload(p)


def _scene_file(tmp_path) -> Path:
    path = tmp_path / "two.json"
    path.write_text(json.dumps(SCENE.to_json()))
    return path


def test_a_plugin_file_through_the_command_line_and_what_the_logs_say(plugin_file, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["trials", "--plugin", str(plugin_file), "--perception", "nearsighted:reach=0.6",
                 "--methods", "ovruf", "--scenario", str(_scene_file(tmp_path)), "--no-progress",
                 "--out", str(out)]) == 0
    (record,) = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert record["perception"] == "nearsighted:reach=0.6" and record["perception_params"] == {"reach": 0.6}
    with np.load(out / record["log"]) as log:
        H, O, V = log["robot_pose"][:, None, :2], log["opp_pos"], log["opp_vel"]
        seen_O, seen_V = log["seen_opp_pos"], log["seen_opp_vel"]
    near = np.linalg.norm(O - H, axis=-1) <= 0.6
    assert near.any() and (~near).any()
    np.testing.assert_array_equal(seen_O[near], O[near])
    np.testing.assert_array_equal(seen_V[near], V[near])
    assert not seen_V[~near].any()
    # the far opponent is never within reach: held at its start all along, though it moves
    assert not near[:, 1].any() and np.array_equal(seen_O[:, 1], np.broadcast_to(O[0, 1], seen_O[:, 1].shape))
    assert "nearsighted" in (out / "summary.md").read_text()
    assert main(["methods", "--plugin", str(plugin_file)]) == 0
    listing = capsys.readouterr().out
    assert f"nearsighted: opponents within reach  [{plugin_file}]" in listing and "reach = 1.0" in listing
    # a stage's mistake is one line naming the perception and what it got wrong, exit 2
    assert main(["trials", "--plugin", str(plugin_file), "--perception", "broken", "--methods", "ovruf",
                 "--scenario", str(_scene_file(tmp_path)), "--no-progress",
                 "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("perception broken: see gave O of shape (1, 1, 2), expected (1, 2, 2)"), err


def test_a_plugin_through_ovruf_run(plugin_file):
    results = ovruf.run("ovruf", seeds=[0], scenario=SCENE, plugins=[str(plugin_file)],
                        perception="nearsighted")
    (record,) = results.records
    assert record["perception"] == "nearsighted" and record["perception_params"] == {"reach": 1.0}
    # the far opponent, seen standing at its start, is the whole of the position error it adds
    assert record["opp_pos_error_mean"] > 0


@pytest.mark.slow  # a private Ray instance and its workers; the plugin file's own test runs by default
def test_ray_workers_run_a_perception_that_only_the_driver_has(plugin_file, tmp_path):
    pytest.importorskip("ray")
    plugin = plugins.load_plugin(str(plugin_file))
    plugin_file.unlink()  # the workers cannot read it: its source travels with the chunks
    from ovruf.engine.backends import run_specs

    specs = [TrialSpec(parse_method("ovruf"), seed, SCENE, perception=seen)
             for seed in (0, 1) for seen in ("nearsighted", "nearsighted:reach=0.5")]
    local = run_specs(specs)
    remote = run_specs(specs, backend="ray", threads=2, chunk_size=1)
    assert [{**r, "log": None} for r in local] == remote
    assert {r["perception"] for r in remote} == {"nearsighted", "nearsighted:reach=0.5"}
    plugins.unload(plugin)
