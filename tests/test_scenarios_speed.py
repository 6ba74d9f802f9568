"""protocol_scenario on plain floats and opponent_states by binary search give, bit for bit, what the
numpy-vector versions they replaced gave: the same draws, the same scenes."""

import math

import numpy as np
import pytest

from ovruf import protocol
from ovruf.scenes import draw as sc
from ovruf.scenes.draw import protocol_scenario
from ovruf.scenes.files import load_scenario
from ovruf.scenes.model import OpponentPath, Scenario, Segment


def _reflect_vectors(pos, velocity, duration, lo, hi):
    """The bounce as it was written on numpy 2-vectors (the oracle)."""
    pieces = []
    p, v, remaining = pos.copy(), velocity.copy(), duration
    while remaining > 0:
        with np.errstate(divide="ignore", invalid="ignore"):
            hit = np.where(v > 0, (hi - p) / v, np.where(v < 0, (lo - p) / v, np.inf))
        hit = np.maximum(hit, 0.0)
        th = float(hit.min())
        if th >= remaining:
            pieces.append(Segment(remaining, (float(v[0]), float(v[1]))))
            p = p + v * remaining
            break
        if th > 0:
            pieces.append(Segment(th, (float(v[0]), float(v[1]))))
            p = p + v * th
            remaining -= th
        v = np.where(hit <= th, -v, v)
    return pieces, p


def _draw_vectors(seed, k):
    """protocol_scenario as it was written on numpy 2-vectors (the oracle)."""
    rng = np.random.Generator(np.random.PCG64(seed))
    s = np.array([sc.START_X, rng.uniform(*sc.START_Y_RANGE)])
    t = np.array([sc.TARGET_X, rng.uniform(*sc.START_Y_RANGE)])
    starts = []
    while len(starts) < k:
        p = np.array([rng.uniform(*sc.OPPONENT_X_RANGE), rng.uniform(*sc.OPPONENT_Y_RANGE)])
        if (math.dist(p, s) >= sc.OPPONENT_MIN_FROM_START and math.dist(p, t) >= sc.OPPONENT_MIN_FROM_TARGET
                and all(math.dist(p, q) >= sc.OPPONENT_MIN_SEPARATION for q in starts)):
            starts.append(p)
    (x0, x1), (y0, y1) = protocol.FIELD
    lo = np.array([x0 + sc.REFLECT_MARGIN, y0 + sc.REFLECT_MARGIN])
    hi = np.array([x1 - sc.REFLECT_MARGIN, y1 - sc.REFLECT_MARGIN])
    paths = []
    for start in starts:
        p, elapsed, segments = start.copy(), 0.0, []
        while elapsed < protocol.TIME_LIMIT:
            duration = rng.uniform(*sc.SEGMENT_DURATION_RANGE)
            speed = rng.uniform(*sc.OPPONENT_SPEED_RANGE)
            u = rng.uniform()
            noise = rng.normal(0.0, sc.HEADING_NOISE)
            duration = min(duration, protocol.TIME_LIMIT - elapsed)
            aim = s + u * (t - s)
            heading = math.atan2(aim[1] - p[1], aim[0] - p[0]) + noise
            velocity = speed * np.array([math.cos(heading), math.sin(heading)])
            pieces, p = _reflect_vectors(p, velocity, duration, lo, hi)
            segments.extend(pieces)
            elapsed += duration
        paths.append(OpponentPath((float(start[0]), float(start[1])), tuple(segments)))
    return Scenario((float(s[0]), float(s[1])), (float(t[0]), float(t[1])), tuple(paths), f"protocol:{seed}")


def _states_by_counting(scene, t):
    """opponent_states' segment lookup as it was: count the breakpoints <= t (the oracle)."""
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    times, pos, vel = scene.breakpoint_tables
    idx = np.maximum((times[None, :, :] <= tt[:, None, None]).sum(axis=-1) - 1, 0)
    rows = np.arange(scene.n_opponents)[None, :]
    elapsed = np.maximum(tt[:, None] - times[rows, idx], 0.0)
    v = vel[rows, idx]
    return pos[rows, idx] + v * elapsed[..., None], v


@pytest.mark.parametrize("k", [0, 1, 3, 5])
def test_the_float_draw_is_the_vector_draw_bit_for_bit(k):
    bounces = 0
    for seed in range(120):
        got, want = protocol_scenario(seed, k), _draw_vectors(seed, k)
        assert got == want, seed  # frozen dataclasses of floats: exact equality
        for o in got.opponents:  # a bounce ends a segment on the reflecting box
            _, ends, _ = o.breakpoints()
            bounces += int(np.isclose(np.abs(ends), (2.5 - sc.REFLECT_MARGIN, 2.0 - sc.REFLECT_MARGIN),
                                      rtol=0, atol=1e-12).any())
    assert k == 0 or bounces > 0  # the bounce path is exercised, not only straight moves


def test_binary_search_lookup_is_the_counting_lookup_bit_for_bit():
    t_grid = np.arange(2001) * 0.01  # the engine's control grid
    odd = np.array([-1.0, 0.0, 1e-300, 3.0, 19.999999, 20.0, 25.0, np.inf])
    scenes = [protocol_scenario(seed) for seed in range(40)]
    scenes += [load_scenario(name) for name in ("crossing", "crowd")]
    for scene in scenes:
        for t in (t_grid, odd):
            with np.errstate(invalid="ignore"):  # t = inf: inf - inf in the elapsed time, as before
                got, want = scene.opponent_states(t), _states_by_counting(scene, t)
            np.testing.assert_array_equal(got[0], want[0])
            np.testing.assert_array_equal(got[1], want[1])
    with np.errstate(invalid="ignore"):  # NaN times count no breakpoint, as before
        got = protocol_scenario(1).opponent_states(np.array([np.nan, 1.0]))
        want = _states_by_counting(protocol_scenario(1), np.array([np.nan, 1.0]))
    np.testing.assert_array_equal(got[0], want[0])
