"""navground's HL, HRVO and ORCA as ovruf methods (the navground extra), on real MuJoCo: they run from the
command line like any method, and their heading is navground's own answer, asked of navground here."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

from ovruf.cli import main

pytestmark = pytest.mark.skipif(importlib.util.find_spec("navground") is None,
                                reason="navground is not installed (pip install -e \".[navground]\")")


def test_navgrounds_planners_run_as_methods(tmp_path):
    from navground import core

    from ovruf.navigation.navground import NavgroundOrcaParams, NavgroundParams, make_behavior

    out = tmp_path / "ng"
    assert main(["trials", "--methods", "ng-hl,ng-hrvo,ng-orca,ovruf", "--trials", "2", "--no-progress",
                 "--out", str(out)]) == 0
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert sorted({r["method"] for r in records}) == ["ng-hl", "ng-hrvo", "ng-orca", "ovruf"]
    kinds = {"ng-hl": "HL", "ng-hrvo": "HRVO", "ng-orca": "ORCA"}
    for rec in records:
        if rec["method"] not in kinds:
            continue
        assert rec["case_shares"] is None and rec["outcome"] in ("success", "collision", "timeout", "wall")
        with np.load(out / rec["log"]) as log:
            pose, F, O, Vo, T = log["robot_pose"], log["F"], log["opp_pos"], log["opp_vel"], log["target"]
        # the first command, asked of navground directly: its desired velocity is the heading
        params = NavgroundOrcaParams() if kinds[rec["method"]] == "ORCA" else NavgroundParams()
        b = make_behavior(kinds[rec["method"]], params)
        b.target = core.Target.Point(T, params.target_tolerance)
        b.position, b.orientation, b.velocity, b.angular_speed = pose[0, :2], pose[0, 2], (0.0, 0.0), 0.0
        b.environment_state.neighbors = [core.Neighbor(o, 0.1, v, j)
                                         for j, (o, v) in enumerate(zip(O[0], Vo[0], strict=True))]
        b.compute_cmd(0.01)
        np.testing.assert_allclose(F[0], b.desired_velocity, atol=1e-6)
        assert np.hypot(*F[0]) > 0.5  # a real heading, not a stop
        assert rec["path_length"] > 0.5


def test_the_entry_point_lists_them_with_their_settings(capsys):
    assert main(["methods", "--json"]) == 0
    methods = json.loads(capsys.readouterr().out)
    assert {"ng-hl", "ng-hrvo", "ng-orca"} <= set(methods)
    orca = {p["key"]: p["default"] for p in methods["ng-orca"]["parameters"]}
    assert orca["time_horizon"] == 1.5 and orca["safety_margin"] == 0.1 and orca["wheel_axis"] == 0.15
    assert not methods["ng-hl"]["built_in"] and methods["ng-hl"]["cases"] == {}
