"""OncePerState over a team's stage (ovruf.envs.seen): a SceneState of the active slots cut by its rows'
positions, the headings a camera shows held with the rest. The oracle: a second camera asked about
each state once.
"""

import numpy as np

from ovruf.envs.seen import OncePerState
from ovruf.perception.registry import make_stage, parse_perception
from ovruf.perception.stage import PerceptionSetup, SceneState


def _scene(ids, k, t):
    """A SceneState of slots ids at steps k: two robots and two opponents moving, time t (m,)."""
    t = np.asarray(t, dtype=np.float64)[:, None]
    ids = np.asarray(ids)
    base = ids[:, None].astype(np.float64)
    H = np.concatenate([0.3 * t - 1.0 + base, 0.1 * t], axis=1)
    theta = (0.4 * t + base)[:, 0]
    O = np.stack([np.concatenate([0.2 * t + j, -0.1 * t - base], axis=1) for j in range(3)], axis=1)
    Vo = np.broadcast_to([[0.2, -0.1]], (len(ids), 3, 2)).copy()
    O_theta = np.stack([np.zeros(len(ids)), np.zeros(len(ids)), (0.3 * t - base)[:, 0]], axis=1)
    return SceneState(H, theta, np.full(len(ids), 0.4), np.broadcast_to([[0.3, 0.1]], (len(ids), 2)).copy(),
                      np.zeros((len(ids), 2)), O, Vo, ids, 0.01, np.asarray(k), O_theta=O_theta)


def test_once_per_state_holds_a_scene_and_its_headings_and_cuts_it_by_position():
    # slots 1 and 2 of 3 run (slot 0 idle): the rows' positions are not their ids. Slot 2 is seen
    # first alone, then with slot 1 at the same step: the camera takes slot 2's frames once, and
    # what both see is what a camera asked once per state shows, the teammate's heading included
    perception = parse_perception("realistic:missing=0.3")
    setup = PerceptionSetup(3, 3, 0.01, np.arange(2001) * 0.01)
    once, plain = OncePerState(make_stage(perception, setup), 3), make_stage(perception, setup)
    start = np.zeros((2, 4, 3))
    for stage in (once, plain):
        stage.initialize_episode(np.array([1, 2]), start, np.array([7, 8]))
    for k in range(60):
        both = _scene([1, 2], [k, k], [k * 0.01] * 2)
        if k % 3 == 0:
            alone = once.see(_scene([2], [k], [k * 0.01]))
        got, want = once.see(both), plain.see(both)
        if k % 3 == 0:
            assert np.array_equal(alone.H, want.H[1:]) and np.array_equal(alone.O_theta, want.O_theta[1:])
        again = once.see(both)  # the same state again: held, not seen twice
        for seen in (got, again):
            assert isinstance(seen, SceneState)
            for name in ("H", "theta", "Vr", "O", "Vo", "O_theta"):
                assert np.array_equal(getattr(seen, name), getattr(want, name)), (k, name)
        lost = once.command_lost(both), once.command_lost(both)
        assert np.array_equal(lost[0], plain.command_lost(both)) and not lost[1].any()
    assert once.record_fields(2) == plain.record_fields(2) and once.record_fields(2)["frames"] > 0
