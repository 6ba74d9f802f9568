"""Scenes: the seeded protocol draw against an independent re-implementation, its constraints over many
seeds, the named scenes, and every bad entry of a scene file."""

import copy
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ovruf.errors import UserError
from ovruf.scenes.draw import protocol_scenario
from ovruf.scenes.files import load_scenario, scene_from_json
from ovruf.scenes.model import OpponentPath, Scenario, Segment
from ovruf.scenes.named import NAMED_SCENARIOS, make_scene

LO = np.array([-2.35, -1.85])  # field less the 0.15 m margin
HI = np.array([2.35, 1.85])


def fold(x, v):
    """Mirror reflection in [LO, HI] by unfolding: a triangle wave. An oracle independent of the
    event-based bounce in the module. Returns the folded position and velocity."""
    span = HI - LO
    y = np.mod(x - LO, 2 * span)
    back = y > span
    return LO + np.where(back, 2 * span - y, y), np.where(back, -v, v)


def reference_draw(seed, k):
    """docs/protocol.md's draw, written again from the text, step by step, with plain Python floats.

    Returns S, T, the opponents' starts and, per opponent, a list of (t0, duration, p0, v) with p0 the
    (unfolded) start of each drawn segment and v its velocity before any bounce."""
    rng = np.random.Generator(np.random.PCG64(seed))
    sy = rng.uniform(-1.5, 1.5)
    ty = rng.uniform(-1.5, 1.5)
    S, T = np.array([-2.0, sy]), np.array([2.0, ty])
    starts = []
    while len(starts) < k:
        x = rng.uniform(-1.5, 1.5)
        y = rng.uniform(-1.8, 1.8)
        p = np.array([x, y])
        if (math.dist(p, S) >= 0.8 and math.dist(p, T) >= 0.3
                and all(math.dist(p, q) >= 0.5 for q in starts)):
            starts.append(p)
    moves = []
    for p0 in starts:
        pos, t, mine = p0, 0.0, []
        while t < 20.0:
            d = rng.uniform(1.0, 3.0)
            speed = rng.uniform(0.2, 0.5)
            u = rng.uniform(0.0, 1.0)
            noise = rng.normal(0.0, math.radians(30))
            d = min(d, 20.0 - t)
            aim = S + u * (T - S)
            h = math.atan2(aim[1] - pos[1], aim[0] - pos[0]) + noise
            v = speed * np.array([math.cos(h), math.sin(h)])
            mine.append((t, d, pos, v))
            pos, _ = fold(pos + v * d, v)
            t += d
        moves.append(mine)
    return S, T, starts, moves


def expected_states(moves, times):
    pos = np.zeros((len(times), len(moves), 2))
    vel = np.zeros_like(pos)
    for j, mine in enumerate(moves):
        for i, t in enumerate(times):
            for t0, d, p0, v in mine:
                if t0 <= t < t0 + d:
                    pos[i, j], vel[i, j] = fold(p0 + v * (t - t0), v)
                    break
            else:  # past the last segment: standing where it ended
                t0, d, p0, v = mine[-1]
                pos[i, j], _ = fold(p0 + v * d, v)
    return pos, vel


@pytest.mark.parametrize("seed", [0, 1, 12345])
def test_protocol_draw_matches_the_spec_step_by_step(seed):
    k = 3
    S, T, starts, moves = reference_draw(seed, k)
    s = protocol_scenario(seed, k)
    assert s.start == (S[0], S[1]) and s.target == (T[0], T[1])  # exact: same draws, same order
    assert [o.start for o in s.opponents] == [(p[0], p[1]) for p in starts]
    # Away from the drawn segments' ends, where the two ways of summing time may round differently.
    times = np.linspace(0.0, 22.0, 2201)
    ends = np.array([t0 + d for mine in moves for t0, d, _, _ in mine])
    times = times[np.min(np.abs(times[:, None] - ends[None, :]), axis=1) > 1e-6]
    want_p, want_v = expected_states(moves, times)
    got_p, got_v = s.opponent_states(times)
    np.testing.assert_allclose(got_p, want_p, atol=1e-9)
    # Velocities agree except within a hair of a bounce, where the fold flips at the same instant.
    near_wall = np.any((np.abs(want_p - LO) < 1e-6) | (np.abs(want_p - HI) < 1e-6), axis=-1)
    np.testing.assert_allclose(got_v[~near_wall], want_v[~near_wall], atol=1e-12)


def test_every_extra_piece_of_a_protocol_path_is_a_bounce_off_a_wall():
    # A stored path has more pieces than draws only where an opponent bounces: each extra piece starts
    # on a wall, with the velocity's component across that wall reversed and the other one kept, and
    # no piece leaves the field. Some early seed must bounce, or the reflection goes unexercised.
    bounced = 0
    for seed in range(40):
        _, _, _, moves = reference_draw(seed, 3)
        for path, drawn in zip(protocol_scenario(seed, 3).opponents, moves, strict=True):
            p = np.array(path.start)
            reflections = 0
            for piece, after in zip(path.segments, path.segments[1:] + (None,), strict=True):
                p = p + np.array(piece.velocity) * piece.duration
                assert np.all(p >= LO - 1e-9) and np.all(p <= HI + 1e-9), (seed, p)
                if after is None:
                    continue
                v, w = np.array(piece.velocity), np.array(after.velocity)
                flipped = (w == -v) & (v != 0)
                if flipped.any() and np.all(flipped | (w == v)):
                    reflections += 1
                    at_wall = np.isclose(p, LO, atol=1e-9) | np.isclose(p, HI, atol=1e-9)
                    assert np.all(at_wall[flipped]), (seed, p)
                    # it turns back into the field
                    assert np.all(np.where(p[flipped] > 0, w[flipped] < 0, w[flipped] > 0)), (seed, p, w)
            assert reflections == len(path.segments) - len(drawn), seed
            bounced += reflections
    assert bounced > 0


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**63 - 1), k=st.integers(0, 8))
def test_protocol_constraints_hold(seed, k):
    s = protocol_scenario(seed, k)
    assert s.n_opponents == k
    assert s.start[0] == -2.0 and -1.5 <= s.start[1] <= 1.5
    assert s.target[0] == 2.0 and -1.5 <= s.target[1] <= 1.5
    starts = [np.array(o.start) for o in s.opponents]
    for i, p in enumerate(starts):
        assert -1.5 <= p[0] <= 1.5 and -1.8 <= p[1] <= 1.8
        assert math.dist(p, s.start) >= 0.8 and math.dist(p, s.target) >= 0.3
        assert all(math.dist(p, q) >= 0.5 for q in starts[:i])
    for o in s.opponents:
        assert math.isclose(sum(g.duration for g in o.segments), 20.0, abs_tol=1e-9)
        for g in o.segments:
            assert 0.0 < g.duration <= 3.0
            assert 0.2 - 1e-12 <= math.hypot(*g.velocity) <= 0.5 + 1e-12
    t = np.linspace(0.0, 21.0, 1051)
    pos, vel = s.opponent_states(t)
    assert pos.shape == vel.shape == (len(t), k, 2)
    assert np.all(pos >= LO - 1e-9) and np.all(pos <= HI + 1e-9)
    if k:
        assert np.all(vel[t > 20.0] == 0.0)  # stands still after its last segment
        speed = np.linalg.norm(vel[t < 20.0], axis=-1)
        assert np.all((speed >= 0.2 - 1e-12) & (speed <= 0.5 + 1e-12))


def test_protocol_is_repeatable_and_seed_dependent():
    assert protocol_scenario(5) == protocol_scenario(5)
    assert protocol_scenario(5) != protocol_scenario(6)


def test_opponent_states_are_exact_and_shaped():
    seg = (Segment(2.0, (0.5, 0.0)), Segment(1.0, (0.0, -0.25)))
    s = Scenario((-2, 0), (2, 0), (OpponentPath((0.0, 1.0), seg), OpponentPath((1.0, -1.0))))
    p, v = s.opponent_states(2.5)
    assert p.shape == (2, 2)
    np.testing.assert_allclose(p, [[1.0, 0.875], [1.0, -1.0]], atol=1e-15)
    np.testing.assert_allclose(v, [[0.0, -0.25], [0.0, 0.0]])
    p, v = s.opponent_states(np.array([-1.0, 0.0, 1.0, 2.0, 3.0, 10.0]))
    np.testing.assert_allclose(p[:, 0], [[0, 1], [0, 1], [0.5, 1], [1, 1], [1, 0.75], [1, 0.75]])
    np.testing.assert_allclose(v[:, 0], [[0.5, 0], [0.5, 0], [0.5, 0], [0, -0.25], [0, 0], [0, 0]])


def test_json_round_trip_is_exact():
    s = protocol_scenario(3)
    back = scene_from_json(json.loads(json.dumps(s.to_json())))
    assert back == s
    t = np.linspace(0, 20, 401)
    assert np.array_equal(back.opponent_states(t)[0], s.opponent_states(t)[0])


def test_scenes_load_without_the_navigation_package():
    # crossing() imports V_MAX when it runs; importing the scenes must not load every method
    import subprocess
    import sys

    code = ("import sys, ovruf.scenes.files, ovruf.scenes.draw; "
            "sys.exit(sorted({'ovruf.navigation', 'pyrvo', 'mujoco'} & set(sys.modules)) or None)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def test_named_scenarios():
    assert set(NAMED_SCENARIOS) == {"crossing", "head_on", "overtake", "static", "crowd"}
    for name in NAMED_SCENARIOS:
        s = make_scene(name)
        assert s.name == name and load_scenario(name) == s
        scene_from_json(s.to_json())  # valid as a file too
    c = make_scene("crossing")
    meet = math.dist(c.start, (0.0, 0.0)) / 0.7  # the robot at 0.7 m/s reaches the midpoint then
    p, v = c.opponent_states(meet)
    np.testing.assert_allclose(p[0], [0.0, 0.0], atol=1e-9)
    assert abs(v[0] @ np.subtract(c.target, c.start)) < 1e-12  # moving across the path
    h = make_scene("head_on")
    p, v = h.opponent_states(0.0)
    assert v[0] @ np.subtract(h.start, p[0]) > 0.99 * np.linalg.norm(v[0]) * math.dist(h.start, p[0])
    o = make_scene("overtake")
    p, v = o.opponent_states(0.0)
    assert p[0][1] == o.start[1] and p[0][0] > o.start[0] and 0 < v[0][0] < 0.7 and v[0][1] == 0
    st_ = make_scene("static")
    p, v = st_.opponent_states(np.linspace(0, 20, 11))
    assert np.all(v == 0) and np.all(p == p[0])
    assert any(abs(q[1]) < 0.2 for q in p[0])  # one stands on the straight line y = 0
    assert make_scene("crowd").n_opponents == 8


GOOD = {"start": [-2.0, 0.0], "target": [2.0, 0.0],
        "opponents": [{"start": [0.0, 1.2], "segments": [{"duration": 4.0, "velocity": [0.0, -0.4]}]},
                      {"start": [1.0, -1.0], "segments": [{"duration": 2.0, "velocity": [0.1, 0.0]}]}]}


def _set(obj, path, value):
    *head, last = path
    for key in head:
        obj = obj[key]
    if value is KeyError:
        del obj[last]
    else:
        obj[last] = value


SEG0 = ("opponents", 0, "segments", 0)
BAD = [
    (("opponents", 1, "segments", 0, "duration"), -1,
     "scene.json: opponents[1].segments[0].duration: must be >= 0, got -1"),
    (SEG0 + ("duration",), "4", "opponents[0].segments[0].duration: expected a number"),
    (SEG0 + ("duration",), True, "opponents[0].segments[0].duration: expected a number"),
    (SEG0 + ("velocity",), [0.0], "opponents[0].segments[0].velocity: expected [x, y]"),
    (SEG0 + ("velocity",), KeyError, "opponents[0].segments[0]: missing key 'velocity'"),
    (SEG0 + ("speed",), 1.0, "opponents[0].segments[0].speed: unknown key"),
    (("opponents", 0, "segments"), KeyError, "opponents[0]: missing key 'segments'"),
    (("opponents", 0, "segments"), {}, "opponents[0].segments: expected a list"),
    (("opponents", 1, "start"), [3.0, 0.0], "opponents[1].start: outside the field"),
    (("opponents", 1, "start"), [0.05, 1.15], "opponents[1].start: overlaps opponents[0]"),
    (("opponents", 0, "start"), [-1.85, 0.0], "opponents[0].start: overlaps the robot"),
    (SEG0 + ("duration",), 10.0, "opponents[0].segments[0]: the path leaves the field"),
    (("opponents",), "none", "opponents: expected a list"),
    (("start",), KeyError, "top level: missing key 'start'"),
    (("start",), [-2.6, 0.0], "start: the robot must be inside the field"),
    (("target",), [2.0, "0"], "target[1]: expected a number"),
    (("target",), [2.0, 2.5], "target: must be reachable inside the field"),
    (("target",), [-1.95, 0.0], "target: must be more than 0.1 m from start"),
    (("oponents",), [], "oponents: unknown key"),
]


@pytest.mark.parametrize(("path", "value", "message"), BAD)
def test_bad_scene_entry_is_named(tmp_path, path, value, message):
    obj = copy.deepcopy(GOOD)
    _set(obj, path, value)
    f = tmp_path / "scene.json"
    f.write_text(json.dumps(obj))
    with pytest.raises(UserError) as err:
        load_scenario(f)
    assert str(err.value).startswith(str(f) + ": ")
    assert message.removeprefix("scene.json: ") in str(err.value)


def test_good_scene_file_and_file_errors(tmp_path):
    f = tmp_path / "scene.json"
    f.write_text(json.dumps(GOOD))
    s = load_scenario(f)
    assert s.n_opponents == 2 and s.name == "scene"
    np.testing.assert_allclose(s.opponent_states(4.0)[0][0], [0.0, -0.4])
    bad = tmp_path / "broken.json"
    bad.write_text('{"start": [0, 0],\n "target": }')
    with pytest.raises(UserError, match=r"broken.json: invalid JSON at line 2"):
        load_scenario(bad)
    with pytest.raises(UserError, match=r"missing.json: no such scenario file"):
        load_scenario(tmp_path / "missing.json")
    with pytest.raises(UserError, match=r"unknown scenario 'crosing'.*crossing, head_on, overtake"):
        load_scenario("crosing")
    with pytest.raises(UserError, match=r"top level: expected an object"):
        scene_from_json([1, 2], source="x.json")


def test_dataclasses_validate_themselves():
    with pytest.raises(ValueError, match="duration: must be >= 0"):
        Segment(-0.5, (0, 0))
    with pytest.raises(ValueError, match="n_opponents"):
        protocol_scenario(0, -1)
    with pytest.raises(ValueError, match="n_opponents: cannot place"):
        protocol_scenario(0, 200)
    with pytest.raises(ValueError, match="seed"):
        protocol_scenario(-3)
