"""The engine's fast paths give the records of the plain ones (issue 6: same seed, same record)."""

import numpy as np

from ovruf.engine import TrialSpec, run_trials
from ovruf.navigation import parse_method
from ovruf.scenarios import load_scenario
from ovruf.world import build_world


def _strip(records):
    return [{k: v for k, v in r.items() if k != "log"} for r in records]


def test_a_built_world_runs_the_same_trials_as_building_one():
    specs = [TrialSpec(parse_method(m), seed) for m in ("ruf", "ovruf") for seed in (3, 4)]
    world = build_world(None, n_opponents=3)
    built = run_trials(specs, robot=world, batch_size=3)
    plain = run_trials(specs, batch_size=3)
    assert _strip(built) == _strip(plain)
    assert all(r["steps"] > 1 for r in plain)
    # a World with another opponent count lends its robot only
    one = build_world(None, n_opponents=1)
    crossing = TrialSpec(parse_method("ovruf"), 0, load_scenario("crossing"))
    assert _strip(run_trials([specs[0], crossing], robot=one)) == _strip(run_trials([specs[0], crossing]))
    assert np.isfinite(plain[0]["path_length"])
