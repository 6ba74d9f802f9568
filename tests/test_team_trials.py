"""A team's trial as one record for the paired comparisons (ovruf.study.teams), worked by hand: its
outcome, means and pooled shares; the claims of a team run judged on its teams, not on one robot's
record; and the trajectories plot drawing every robot of a team."""

from __future__ import annotations

import pytest
from test_claims import LABELS, rec

from ovruf.paper.claims import evaluate
from ovruf.study.teams import by_trial
from ovruf.util.markdown import DASH


def robot(method, seed, j, outcome, team=3, path=None, time=None, steps=100):
    r = rec(method, seed, outcome, path, time, steps=steps)
    r.update(robot_index=j, team=team, team_success=None)
    return r


def team(method, seed, outcomes, **kw):
    recs = [robot(method, seed, j, o, team=len(outcomes), **kw) for j, o in enumerate(outcomes)]
    for r in recs:
        r["team_success"] = all(o == "success" for o in outcomes)
    return recs


def test_a_teams_outcome_means_and_shares_by_hand():
    recs = team("ruf", 4, ["success", "success", "success"])
    recs[0].update(path_length=4.0, time_to_goal=6.0, steps=600, case_shares=[1.0, 0, 0, 0, 0])
    recs[1].update(path_length=5.0, time_to_goal=8.0, steps=800, case_shares=[0, 1.0, 0, 0, 0])
    recs[2].update(path_length=6.0, time_to_goal=10.0, steps=600, case_shares=[0, 0, 0, 1.0, 0])
    (t,) = by_trial(recs[::-1])  # any order of its records
    assert t["outcome"] == "success" and t["robots"] == 3 and "robot_index" not in t
    assert t["path_length"] == pytest.approx(5.0) and t["time_to_goal"] == pytest.approx(8.0)
    assert t["steps"] == 2000
    assert t["case_shares"] == pytest.approx([0.3, 0.4, 0.0, 0.3, 0.0])  # 600, 800, 600 of 2000 steps
    # a collision with an opponent anywhere is the team's, before the other endings
    assert by_trial(team("ruf", 1, ["success", "timeout", "collision"]))[0]["outcome"] == "collision"
    # else the first ending in robot order; no means where a robot has none
    t = by_trial(team("ruf", 1, ["success", "collision_team", "wall"], path=4.0))[0]
    assert t["outcome"] == "collision_team"
    assert t["path_length"] == pytest.approx(4.0)
    assert by_trial(team("ruf", 1, ["success", "wall"]))[0]["time_to_goal"] is None
    # one-robot records are their own trials, the same objects
    one = [rec("ruf", s, "success") for s in range(3)]
    assert all(a is b for a, b in zip(by_trial(one), one, strict=True))
    # two methods, two seeds: four trials, in the order their first records came
    mixed = team("a", 0, ["success"] * 2) + team("b", 0, ["wall", "success"]) + team("a", 1, ["success"] * 2)
    assert [(t["method"], t["seed"], t["outcome"]) for t in by_trial(mixed)] == \
        [("a", 0, "success"), ("b", 0, "wall"), ("a", 1, "success")]


def test_the_claims_of_a_team_run_pair_the_teams_not_one_robot():
    # ov's teams all arrive but for robot 0 of seed s < 10 (a wall); fruf's robot 2 collides on every
    # seed, its other robots arrive. Taking the last robot's record would make fruf fail everywhere;
    # taking robot 0's would make ov fail on 10 seeds. The teams: ov fails 10, fruf all 20.
    records = []
    for s in range(20):
        records += team("ov", s, ["wall" if s < 10 else "success", "success", "success"], path=4.0, time=6.0)
        records += team("fruf", s, ["success", "success", "collision"], path=4.5, time=6.5)
        records += team("ruf", s, ["success"] * 3, path=5.0, time=7.0)
        records += team("blind", s, ["success"] * 3, path=5.0, time=7.0)
    rows = {r.claim.split(":")[0]: r for r in evaluate(records, LABELS)}
    success = rows["Success"]
    assert success.ours == "50 / 0 / 100 %"
    ov_fr, fr_ru = success.comparisons
    assert (ov_fr.favour, ov_fr.against, ov_fr.pairs) == (10, 0, 20)
    assert (fr_ru.favour, fr_ru.against) == (0, 20)
    collision = rows["Collision rate lowest (OV-RUF / RUF / FRUF)"]
    assert collision.ours == "0 / 0 / 100 %"
    path = rows["Path length shortest (OV-RUF / RUF / FRUF)"]
    assert path.ours == f"4.00 / 5.00 / {DASH} m"  # no team of fruf arrived: no path of one
    assert path.comparisons[0].pairs == 10  # the seeds both teams arrived on: ov's last 10


def test_the_trajectories_plot_draws_every_robot_of_a_team(tmp_path):
    from ovruf.engine.batch import TrialSpec, run_trials
    from ovruf.navigation import Method
    from ovruf.report.summary import plot_trajectories

    specs = [TrialSpec(Method("ruf"), s, team=3) for s in (0, 1)]
    records = run_trials(specs, threads=1, log_dir=tmp_path)
    path = tmp_path / "trajectories.png"
    assert plot_trajectories(records, tmp_path, path, seeds=[0, 1]) == 6  # 2 seeds x 3 robots
    assert path.stat().st_size > 10_000
    one = run_trials([TrialSpec(Method("ruf"), 0)], threads=1, log_dir=tmp_path / "one")
    assert plot_trajectories(one, tmp_path / "one", tmp_path / "one.png", seeds=[0]) == 1


def test_a_team_sweep_ranks_by_team_success_and_says_so(tmp_path):
    from ovruf.report.sweep import write_summary
    from ovruf.study.sweep import parse_sweep
    from ovruf.study.sweep_summary import summarize

    sweep = parse_sweep({"method": "ruf", "seeds": {"count": 4}, "team": 2, "grid": {"R": [0.6, 0.8]}},
                        "s.toml")
    a, b = (c.label for c in sweep.configurations)
    records = []
    for s in range(4):
        # a: both robots arrive on seed 0, one of the two on seeds 1-3: 5 of 8 robots, 1 team of 4
        records += team(a, s, ["success", "success"] if s == 0 else ["success", "wall"], time=6.0)
        # b: both on seeds 0 and 1, neither on 2 and 3: 4 of 8 robots, 2 teams of 4
        records += team(b, s, ["success", "success"] if s < 2 else ["wall", "wall"], time=7.0)
    rows = summarize(sweep, records)
    # by robots a would lead; by teams, what the paired test compares, b does
    assert [(r["method"], r["successes"], r["team_successes"]) for r in rows] == [(b, 4, 2), (a, 5, 1)]
    rows = write_summary(sweep, records, tmp_path)
    md = (tmp_path / "summary.md").read_text()
    assert "Best first: team success rate" in md and "| team success | 95 % CI (team) |" in md
    header = (tmp_path / "summary.csv").read_text().splitlines()[0].split(",")
    from ovruf.study.aggregates import TEAM_COLUMNS

    assert header[-len(TEAM_COLUMNS):] == list(TEAM_COLUMNS)
