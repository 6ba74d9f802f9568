"""The Task seam on real MuJoCo: a user's outcome and a user's opponents plugged in from outside ovruf.

A new outcome is a registration (ovruf.register_outcome), seen by the records and the summary's
columns; a new opponent behaviour is a part given to ProtocolTask, commanded every control step from
the current state. Neither needs an edit inside ovruf/.
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

import ovruf
from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.engine.rundir import read_records, record_line
from ovruf.navigation import Method, unregister_method
from ovruf.report.summary import summary_markdown, write_csv
from ovruf.scenes.model import OpponentPath, Scenario, Segment
from ovruf.study import aggregates, stats
from ovruf.study.sweep_summary import summary_columns
from ovruf.trial import outcomes
from ovruf.trial.outcomes import OUTCOMES
from ovruf.trial.task import ProtocolTask


@pytest.fixture
def standing_method():
    """A method that faces the target and never asks for speed: the robot stays where it starts."""

    def standstill(obs):
        A = obs.T - obs.H
        return A / np.hypot(A[:, 0], A[:, 1])[:, None], np.zeros(len(obs.H))

    ovruf.register_method("standstill", standstill, summary="faces the target, never moves")
    yield Method("standstill")
    unregister_method("standstill")


@pytest.fixture
def stalled():
    def rule(state):
        # a robot that, a second into its trial, still creeps below 1 cm/s
        return (state.t >= 1.0) & (np.abs(state.v) < 0.01)

    ovruf.register_outcome("stalled", rule, colour=(0.6, 0.4, 0.8))
    yield rule
    outcomes.unregister_outcome("stalled")


def _far_scene():
    far = OpponentPath((0.0, 1.7), (Segment(20.0, (0.0, 0.0)),))
    return Scenario((-2.0, 0.0), (2.0, 0.0), (far,), "far")


def test_a_registered_outcome_ends_trials_and_gets_summary_columns(standing_method, stalled, tmp_path):
    assert "stalled" in OUTCOMES and OUTCOMES[-1] == "stalled"  # after the built-in ones
    specs = [TrialSpec(standing_method, 0, _far_scene()), TrialSpec(Method("ovruf"), 0, _far_scene())]
    still, moving = run_trials(specs, log_dir=tmp_path)
    # the rule first holds at t = 1 s: 100 steps of 10 ms, 101 log rows
    assert still["outcome"] == "stalled" and still["steps"] == 101 and still["sim_time"] == 1.0
    assert still["time_to_goal"] is None and still["path_length"] < 0.01
    assert still["case_shares"] is None  # the method has no cases
    log = np.load(still["log"])
    assert np.all(log["case"] == 0) and np.all(log["obstacle"] == -1)
    assert moving["outcome"] == "success"  # OV-RUF drives off at once: never stalled
    # the summary's columns: a rate and a Wilson interval of the new outcome, after the built-in ones
    assert aggregates.all_columns()[-3:] == ("stalled_rate", "stalled_ci_low", "stalled_ci_high")
    rows = {r["method"]: r for r in aggregates.aggregate([still, moving])}
    assert rows["standstill"]["stalled_rate"] == 1.0 and rows["ovruf"]["stalled_rate"] == 0.0
    assert rows["standstill"]["stalled_ci_low"] == pytest.approx(stats.wilson(1, 1)[0])
    assert all(rows["standstill"][f"case{i}"] is None for i in range(1, 6))
    # the files a run writes: summary.csv and summary.md have its column, trials.jsonl reads back
    write_csv(list(rows.values()), tmp_path / "summary.csv")
    with open(tmp_path / "summary.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [float(r["stalled_rate"]) for r in table] == [1.0, 0.0]
    assert table[0]["case1"] == "" and float(table[1]["case5"]) > 0.5  # none for standstill
    md = summary_markdown(list(rows.values()), [])
    head = next(line for line in md.splitlines() if line.startswith("| method | trials"))
    assert "| diverged | stalled | time to goal (s) |" in head
    assert "| standstill | 1 | 0 % " in md and "| 100 % |" in md
    (tmp_path / "trials.jsonl").write_text(record_line(still) + record_line(moving))
    assert [r["outcome"] for r in read_records(tmp_path / "trials.jsonl")] == ["stalled", "success"]
    assert "stalled_rate" in summary_columns()
    assert outcomes.colour("stalled") == (0.6, 0.4, 0.8)


def test_ties_go_to_the_higher_priority():
    # "arrived" holds exactly where success does, on the same step
    arrived = lambda s: np.hypot(*(s.H - s.T).T) <= 0.1  # noqa: E731
    ovruf.register_outcome("arrived", arrived, colour=(0.1, 0.1, 0.1))
    try:
        (rec,) = run_trials([TrialSpec(Method("ovruf"), 0, _far_scene())])
        assert rec["outcome"] == "arrived"  # the default priority beats success
        ovruf.register_outcome("arrived", arrived, colour=(0.1, 0.1, 0.1), priority=-1, replace=True)
        (again,) = run_trials([TrialSpec(Method("ovruf"), 0, _far_scene())])
        assert again["outcome"] == "success" and again["steps"] == rec["steps"]
    finally:
        outcomes.unregister_outcome("arrived")


def test_bad_outcome_registrations_name_the_field():
    with pytest.raises(ValueError, match="^name: the outcome 'success' is registered already"):
        ovruf.register_outcome("success", lambda s: s.k > 0, colour=(0, 0, 0))
    with pytest.raises(ValueError, match="^name: "):
        ovruf.register_outcome("Stalled!", lambda s: s.k > 0, colour=(0, 0, 0))
    with pytest.raises(ValueError, match="^colour: "):
        ovruf.register_outcome("odd", lambda s: s.k > 0, colour=(0, 0, 2))
    with pytest.raises(ValueError, match="^rule: "):
        ovruf.register_outcome("odd", None, colour=(0, 0, 0))
    with pytest.raises(ValueError, match="^name: 'success' is a built-in outcome"):
        outcomes.unregister_outcome("success")
    assert "odd" not in OUTCOMES


class Pursuers:
    """Opponents that head for the robot's current centre at 0.3 m/s: a behaviour that reacts to the
    robot, written outside ovruf against the opponents part's hooks. Each opponent's servo setpoint
    moves on at the velocity it was given (WorldView.set_opponent_targets), so it is integrated
    here, not reset to the opponent's own position (which would put it a step ahead every step)."""

    name = "pursue"
    speed = 0.3

    def __init__(self, nsim, k, dt):
        self.setpoint = np.zeros((nsim, k, 2))
        self.dt = dt

    def initialize_episode(self, slots, scenes, seeds):
        start = np.array([s.scenario.opponent_states(0.0)[0] for s in scenes]).reshape(len(slots), -1, 2)
        self.setpoint[slots] = start
        return start

    def command(self, state):
        pos = self.setpoint[state.sel]
        d = state.H[:, None, :] - pos
        vel = self.speed * d / np.linalg.norm(d, axis=-1, keepdims=True)
        self.setpoint[state.sel] = pos + vel * self.dt
        return pos, vel

    def end_episode(self, slot):
        pass


def test_opponents_that_react_to_the_robot_plug_into_the_default_task(standing_method, tmp_path):
    def task(world, view, specs, nsim, **kw):
        return ProtocolTask(world, view, specs, nsim, opponents=Pursuers(nsim, world.n_opponents, 0.01), **kw)

    start = OpponentPath((0.5, 1.0), (Segment(20.0, (0.0, 0.0)),))  # scripted, it would stand there
    scene = Scenario((-2.0, 0.0), (2.0, 0.0), (start,), "chase")
    (rec,) = run_trials([TrialSpec(standing_method, 0, scene)], log_dir=tmp_path, task=task)
    # the robot stands still at its start, so the pursuer comes to it: 2.5 m at 0.3 m/s, less the radii
    assert rec["outcome"] == "collision"
    gap = math.dist((0.5, 1.0), (-2.0, 0.0)) - 0.2
    assert rec["sim_time"] == pytest.approx(gap / Pursuers.speed, rel=0.03)
    log = np.load(rec["log"])
    towards = log["robot_pose"][:, None, :2] - log["opp_pos"]
    heading = np.sum(towards * log["opp_vel"], axis=-1) / (
        np.linalg.norm(towards, axis=-1) * np.linalg.norm(log["opp_vel"], axis=-1) + 1e-12)
    assert np.all(heading[50:-5] > 0.99)  # after the servo's transient, straight at the robot
