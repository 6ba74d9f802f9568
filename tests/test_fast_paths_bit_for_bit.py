"""The engine's fast paths give what the plain ones give, bit for bit: a World built once runs the same
trials as one built for the run (same seed, same record), the yaw rate without cross products is the
rotation's, and yaw and rate from one read are the two getters'."""

import numpy as np

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.navigation import parse_method
from ovruf.scenes.files import load_scenario
from ovruf.sim.world import build_world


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


def test_the_yaw_rate_without_crosses_is_the_rotation_bit_for_bit():
    from ovruf.sim.world import _rotate, _rotated_z

    rng = np.random.default_rng(1)
    q = rng.normal(size=(5000, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    v = rng.normal(size=(5000, 3)) * 5.0
    np.testing.assert_array_equal(_rotated_z(q, v), _rotate(q, v)[:, 2])
    # a pure yaw turns nothing about z: the rate is the local z rate
    half = rng.uniform(-np.pi, np.pi, 50) / 2
    qz = np.stack([np.cos(half), 0 * half, 0 * half, np.sin(half)], axis=-1)
    np.testing.assert_allclose(_rotated_z(qz, v[:50]), v[:50, 2], atol=1e-12)


def test_yaw_and_rate_together_equal_the_two_getters():
    import mujoco.batch

    world = build_world(None, n_opponents=3)
    batch = mujoco.batch.Batch(world.model, 4, nthread=1)
    view = world.view(batch)
    view.set_initial_state(None, [[-2.0, 0.0], [-1.0, 0.5], [0.0, -0.5], [1.0, 1.0]],
                           [0.3, -2.0, 3.0, 1.0], [[(1, 1.5), (-1, -1.5), (0.5, 0.9)]] * 4)
    tau = world.robot.torque_limit
    view.set_wheel_torques(np.array([0.2, -0.5, 0.9, 0.1]) * tau, np.array([0.8, 0.5, -0.3, 0.1]) * tau)
    batch.step(nstep=40)
    yaw, rate = view.robot_yaw_and_rate()
    np.testing.assert_array_equal(yaw, view.robot_yaw())
    np.testing.assert_array_equal(rate, view.robot_yaw_rate())
    assert np.abs(rate).max() > 0.1  # the robots do turn
