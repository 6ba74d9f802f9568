"""The typed seams: Task is abstract, the parts fit their Protocols, a method's Obs is a read-only view
of the trial's state, and a ProtocolTask takes its scene provider and parts as given."""

import numpy as np
import pytest

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.envs.task import CommandDrive, CommandNavigation, EpisodeScenes, RunningOpponents
from ovruf.navigation import Method
from ovruf.navigation.obs import Obs, State
from ovruf.opponents.behaviors import OpponentSetup, make_opponents
from ovruf.sim.world import build_world
from ovruf.trial.drive import TorqueDrive
from ovruf.trial.navigation import MethodNavigation
from ovruf.trial.protocols import DrivePart, NavigationPart, OpponentsPart, SceneProvider
from ovruf.trial.provider import SpecScenes, draw_scene
from ovruf.trial.task import ProtocolTask, Task, TrialState, protocol_clock


def test_a_task_without_its_hooks_cannot_be_made():
    class Half(Task):
        def initialize_episode(self, slots, trials):
            pass

    with pytest.raises(TypeError, match="abstract"):
        Half()


def test_the_parts_fit_their_protocols():
    world = build_world(None, n_opponents=2)
    view = None  # the parts below only keep it
    _, dt, _, t_grid = protocol_clock(world)
    opponents = make_opponents("scripted", OpponentSetup(3, 2, dt, t_grid))
    assert isinstance(MethodNavigation([Method("ruf")], 3), NavigationPart)
    assert isinstance(CommandNavigation(3), NavigationPart)
    assert isinstance(opponents, OpponentsPart)
    assert isinstance(RunningOpponents(opponents, 3, 2), OpponentsPart)
    assert isinstance(TorqueDrive(world, view, 3, dt), DrivePart)
    assert isinstance(CommandDrive(world, view, 3, dt), DrivePart)
    specs = [TrialSpec(Method("ruf"), 0)]
    assert isinstance(SpecScenes(specs, 2), SceneProvider)
    assert isinstance(EpisodeScenes(specs[0], 3, 2), SceneProvider)
    assert not isinstance(object(), NavigationPart)


def _state(m=4, k=2):
    rng = np.random.default_rng(0)
    return TrialState(rng.normal(size=(m, 2)), rng.normal(size=m), rng.normal(size=m), rng.normal(size=m),
                      rng.normal(size=(m, 2)), rng.normal(size=(m, 2)), rng.normal(size=(m, k, 2)),
                      rng.normal(size=(m, k, 2)), np.arange(m), 0.01, 2000, np.arange(m), slice(None),
                      np.zeros(m, bool), np.zeros(m, bool), np.zeros((m, 8), np.int64))


def test_obs_is_a_read_only_view_of_the_trial_state():
    state = _state()
    assert isinstance(state, State)
    obs = Obs(state, 0.7)
    for name in State.FIELDS:
        mine, theirs = getattr(obs, name), getattr(state, name)
        if isinstance(theirs, np.ndarray):
            assert np.shares_memory(mine, theirs) and not mine.flags.writeable, name
        else:
            assert mine == theirs, name
    np.testing.assert_array_equal(obs.t, np.arange(4) * 0.01)
    with pytest.raises(ValueError, match="read-only"):
        obs.H[0, 0] = 1.0
    state.H[0, 0] = 5.0  # the task's own arrays stay writable, and the view shows them
    assert obs.H[0, 0] == 5.0


def test_a_task_draws_its_scenes_from_the_provider_it_is_given():
    """A provider that gives every trial the scene of seed 3: the records are seed 3's, under the
    specs' seeds 0 and 1 (the task asked the provider, not the specs)."""
    method = Method("ruf")

    class Seed3(SpecScenes):
        def scene(self, i):
            return draw_scene(("seed", 3), TrialSpec(method, 3), self.k)

    def task(world, view, specs, nsim, **kw):
        return ProtocolTask(world, view, specs, nsim, scenes=Seed3(specs, world.n_opponents), **kw)

    given = run_trials([TrialSpec(method, 0), TrialSpec(method, 1)], threads=1, task=task)
    plain = run_trials([TrialSpec(method, 3)], threads=1)[0]
    for rec in given:
        assert rec["scenario"] == plain["scenario"] and rec["outcome"] == plain["outcome"]
        assert rec["time_to_goal"] == plain["time_to_goal"]
    assert [r["seed"] for r in given] == [0, 1]
