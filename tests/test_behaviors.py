"""Opponents that react (docs/protocol.md, "Opponent behaviour"), on real MuJoCo.

`pursue` is checked against a scalar re-derivation of its rule (turn toward the robot at 2 rad/s at the
drawn speed, the outward component dropped at the box) and against kinematic bounds on what the
servos are told and on what the bodies do; `orca` against its own Generator PCG64([seed, 1]) drawn
here, pyrvo called directly and the geometry of its promise (goals reached, bodies apart). The robot
stands still in all of them (a method that never asks for speed), so the opponents alone move.
"""

from __future__ import annotations

import math

import numpy as np
import pyrvo
import pytest

import ovruf
from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.navigation import Method, parse_method, unregister_method
from ovruf.opponents.behaviors import OpponentSetup
from ovruf.opponents.orca import OrcaOpponents
from ovruf.opponents.pursue import PursueOpponents
from ovruf.scenes.draw import protocol_scenario
from ovruf.scenes.model import OpponentPath, Scenario, Segment
from ovruf.trial.task import ProtocolTask

DT = 0.01
TURN = 2.0  # rad/s
BOX = ((-2.35, 2.35), (-1.85, 1.85))  # 0.15 m inside the field


@pytest.fixture(scope="module")
def standing():
    def standing(obs):  # faces the target, never asks for speed
        A = obs.T - obs.H
        return A / np.hypot(A[:, 0], A[:, 1])[:, None], np.zeros(len(obs.H))

    ovruf.register_method("standing", standing, summary="never moves")
    yield Method("standing")
    unregister_method("standing")


def _recording(cls):
    """The part as registered, keeping what its command() told the servos of slot 0."""

    class Recording(cls):
        def __init__(self, setup):
            super().__init__(setup)
            self.sent = []

        def command(self, state):
            pos, vel = super().command(state)
            self.sent.append((pos[0].copy(), vel[0].copy()))
            return pos, vel

    return Recording


def _angle(v):
    return np.arctan2(v[..., 1], v[..., 0])


def _between(a, b):
    """|b - a| wrapped to [0, pi]."""
    return np.abs(np.angle(np.exp(1j * (b - a))))


def _run_with(part_cls, spec, tmp_path):
    parts = []

    def task(world, view, specs, nsim, **kw):
        parts.append(part_cls(OpponentSetup(nsim, world.n_opponents, DT, np.arange(2001) * DT)))
        return ProtocolTask(world, view, specs, nsim, opponents=parts[-1], **kw)

    (record,) = run_trials([spec], log_dir=tmp_path, task=task)
    return record, np.load(record["log"]), parts[0]


def _pursuit_oracle(start, velocity, robot, box=True):
    """Setpoints of one pursuer, step by step with floats: heading toward the robot's centre of the
    step (robot: (steps, 2)), turned by at most TURN dt a step, the speed of its first segment; a
    component that would carry the next setpoint out of BOX is dropped."""
    p = list(start)
    speed, heading = math.hypot(*velocity), math.atan2(velocity[1], velocity[0])
    out = []
    for x, y in np.asarray(robot).reshape(-1, 2).tolist():
        want = math.atan2(y - p[1], x - p[0])
        error = (want - heading + math.pi) % (2 * math.pi) - math.pi
        heading += max(-TURN * DT, min(TURN * DT, error))
        v = [speed * math.cos(heading), speed * math.sin(heading)]
        for axis in (0, 1) if box else ():
            lo, hi = BOX[axis]
            nxt = p[axis] + v[axis] * DT
            if (nxt > hi and v[axis] > 0) or (nxt < lo and v[axis] < 0):
                v[axis] = 0.0
        out.append((tuple(p), tuple(v)))
        p = [p[0] + v[0] * DT, p[1] + v[1] * DT]
    return out


def test_pursuers_close_on_a_standing_robot_within_their_speed_and_turn_rate(standing, tmp_path):
    robot = np.array([-2.0, 0.0])
    moves = {  # start: first segment's velocity (its speed and opening heading)
        (0.5, 1.0): (0.4, 0.0),    # opens heading away from the robot: a half turn first
        (0.0, -1.0): (0.0, -0.3),
        (-1.95, 1.7): (0.0, 0.5),  # opens toward the top wall: its turn would leave the box
    }
    paths = tuple(OpponentPath(s, (Segment(0.1, v),)) for s, v in moves.items())
    scene = Scenario(tuple(robot), (2.0, 0.0), paths, "chase")
    rec, log, part = _run_with(_recording(PursueOpponents), TrialSpec(standing, 0, scene, "pursue"), tmp_path)
    assert rec["outcome"] == "collision" and rec["opponent_behavior"] == "pursue"
    H = log["robot_pose"][:, :2]
    assert np.abs(H - robot).max() < 1e-3  # it stood, so each pursuer chased a fixed point
    n = len(part.sent)
    assert n == rec["steps"]
    sent_pos = np.array([p for p, _ in part.sent])
    sent_vel = np.array([v for _, v in part.sent])
    for j, (start, velocity) in enumerate(moves.items()):
        oracle = _pursuit_oracle(start, velocity, H[:n])
        # what the servos were told: the rule exactly
        np.testing.assert_allclose(sent_pos[:, j], [p for p, _ in oracle], atol=1e-9)
        np.testing.assert_allclose(sent_vel[:, j], [v for _, v in oracle], atol=1e-9)
        speed = np.hypot(*sent_vel[:, j].T)
        assert speed.max() <= math.hypot(*velocity) + 1e-12
        # turn rate: the heading of consecutive commands (where the speed is whole: no box)
        whole = np.flatnonzero(np.isclose(speed, math.hypot(*velocity), rtol=0, atol=1e-12))
        whole = whole[np.isin(whole + 1, whole)]
        assert _between(_angle(sent_vel[whole, j]), _angle(sent_vel[whole + 1, j])).max() <= TURN * DT + 1e-12
        # the bodies: on their setpoints, and within the bounds once the start from rest is over
        track = np.hypot(*(log["opp_pos"][:, j] - sent_pos[:, j]).T)
        assert track.max() < 0.01
        body = log["opp_vel"][30:-1, j]
        assert np.hypot(*body.T).max() <= 1.01 * math.hypot(*velocity)
        if len(whole) == n - 1:  # never cut at the box (a cut turns the velocity at once, by design)
            body_heading = np.unwrap(np.arctan2(body[:, 1], body[:, 0]))
            assert (np.abs(np.diff(body_heading)) / DT).max() <= 1.01 * TURN
        # closing in: once it faces the robot, every step brings it nearer
        gap = np.hypot(*(log["opp_pos"][:, j] - robot).T)
        facing = np.flatnonzero(_between(_angle(robot - sent_pos[:, j]), _angle(sent_vel[:, j])) < 1e-6)
        assert len(facing) and np.all(np.diff(gap[facing[0] + 10:]) < 0)
    # the third pursuer's turn was cut at the box's top and left edges, and so stayed off the walls
    assert sent_pos[:, 2, 1].max() <= BOX[1][1] + 1e-12
    assert sent_pos[:, 2, 1].max() > BOX[1][1] - 0.005 and sent_pos[:, 2, 0].min() < BOX[0][0] + 0.005
    free = _pursuit_oracle((-1.95, 1.7), (0.0, 0.5), [robot] * 200, box=False)
    assert max(p[1] for p, _ in free) > BOX[1][1] + 0.05  # uncut, it would have gone on
    # the body kept clear of the walls (inner faces at y = 2, x = -2.5; its radius 0.1 m)
    third = log["opp_pos"][:, 2]
    assert third[:, 1].max() < 2.0 - 0.1 - 0.03 and third[:, 0].min() > -2.5 + 0.1 + 0.03
    # it ended as the first pursuer reached the robot: contact at the two radii, 0.2 m
    reach = []
    for start, velocity in moves.items():
        path = np.array([p for p, _ in _pursuit_oracle(start, velocity, [robot] * (n + 50))])
        reach += np.flatnonzero(np.hypot(*(path - robot).T) <= 0.2).tolist()[:1]
    assert abs(rec["steps"] - 1 - min(reach)) <= 3


def test_orca_opponents_reach_their_goals_and_keep_apart(standing, tmp_path):
    seed, k = 3, 5
    starts = [o.start for o in protocol_scenario(seed, k).opponents]
    # the robot stands in a corner, out of the goals' area: an empty field for the opponents
    scene = Scenario((2.35, 1.85), (2.35, -1.85), tuple(OpponentPath(s, ()) for s in starts), "empty")
    recording = _recording(OrcaOpponents)
    events = []

    class Watched(recording):
        def initialize_episode(self, slots, scenes, seeds):
            out = super().initialize_episode(slots, scenes, seeds)
            self.first = (self.goal[0].copy(), self.pref_speed[0].copy())
            return out

        def command(self, state):
            before = self.goal[0].copy()
            out = super().command(state)
            for i in np.flatnonzero((self.goal[0] != before).any(axis=-1)):
                events.append((int(state.k[0]), int(i), before[i], self.goal[0, i].copy(),
                               float(self.pref_speed[0, i])))
            return out

    rec, log, part = _run_with(Watched, TrialSpec(standing, seed, scene, "orca"), tmp_path)
    assert rec["outcome"] == "timeout" and rec["opponent_behavior"] == "orca"
    # the goals are the documented draws of the trial's own Generator, in the documented order
    rng = np.random.Generator(np.random.PCG64([seed, 1]))
    draws = [(rng.uniform(-1.5, 1.5), rng.uniform(-1.8, 1.8), rng.uniform(0.2, 0.5)) for _ in range(k)]
    assert [tuple(g) + (s,) for g, s in zip(*part.first, strict=True)] == draws
    for _, _, _, goal, speed in events:
        assert (goal[0], goal[1], speed) == (rng.uniform(-1.5, 1.5), rng.uniform(-1.8, 1.8),
                                               rng.uniform(0.2, 0.5))
    # each reached its goals: a new one is drawn where the body stands within 0.1 m of the old
    reached = np.bincount([i for _, i, _, _, _ in events], minlength=k)
    assert reached.min() >= 2
    for step, i, old, _, _ in events:
        assert math.dist(log["opp_pos"][step, i], old) <= 0.1 + 0.01
    # apart: ORCA keeps centres 2 x 0.12 m apart; the bodies track within a centimetre
    P = log["opp_pos"]
    pairs = [np.hypot(*(P[:, a] - P[:, b]).T).min() for a in range(k) for b in range(a + 1, k)]
    assert min(pairs) >= 0.24 - 0.01
    assert np.hypot(*(P - log["robot_pose"][:, None, :2]).transpose(2, 0, 1)).min() >= 0.24 - 0.01
    speeds = np.hypot(*np.array([v for _, v in part.sent]).transpose(2, 0, 1))
    assert speeds.max() <= 0.5 + 1e-6
    # the first command is pyrvo's own answer, asked directly
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(DT)
    for s in starts:
        sim.add_agent(tuple(s), 2.5, k, 1.5, 1.5, 0.12, 0.5, (0.0, 0.0))
    sim.add_agent((2.35, 1.85), 2.5, k, 1.5, 1.5, 0.12, 0.7, (0.0, 0.0))
    for i, (x, y, speed) in enumerate(draws):
        gap = np.array([x, y]) - starts[i]
        sim.set_agent_pref_velocity(i, tuple(speed * gap / np.hypot(*gap)))
    sim.do_step()
    direct = [(sim.get_agent_velocity(i).x, sim.get_agent_velocity(i).y) for i in range(k)]
    np.testing.assert_allclose(part.sent[0][1], direct, atol=1e-7)


def _stripped(records):
    return [{key: v for key, v in r.items() if key != "log"} for r in records]


def test_reactive_records_repeat_on_one_and_two_threads_and_keep_the_scene(tmp_path):
    specs = [TrialSpec(parse_method(m), seed, None, behavior)
             for behavior in ("pursue", "orca") for seed in (0, 1, 2) for m in ("ovruf", "orca")]
    one = run_trials(specs, threads=1, batch_size=4, log_dir=tmp_path / "one")
    two = run_trials(specs, threads=2, log_dir=tmp_path / "two")
    assert _stripped(one) == _stripped(two)
    assert [r["opponent_behavior"] for r in one] == [s.opponent_behavior for s in specs]
    # the behaviours change what the opponents do, never the scene the seed draws: the same start
    # and opponents' starts as the scripted trial of the seed, and then other opponent paths
    plain = run_trials([TrialSpec(parse_method("ovruf"), seed) for seed in (0, 1, 2)], log_dir=tmp_path / "s")
    scripted = {r["seed"]: np.load(r["log"]) for r in plain}
    assert len({r["log"] for r in one}) == len(one)  # a log each, the behaviour in its name
    for r in one:
        log, theirs = np.load(r["log"]), scripted[r["seed"]]
        np.testing.assert_array_equal(log["opp_pos"][0], theirs["opp_pos"][0])
        np.testing.assert_array_equal(log["robot_pose"][0], theirs["robot_pose"][0])
        rows = min(len(log["t"]), len(theirs["t"]))
        assert np.abs(log["opp_pos"][:rows] - theirs["opp_pos"][:rows]).max() > 0.05
