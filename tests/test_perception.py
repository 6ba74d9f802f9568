"""The built-in camera (ovruf.perception) against oracles of its own: what the methods see, worked out
again from the logged truth alone (np.interp between the control steps, exact rational frame times),
the noise and the misses against their chi-square and binomial bounds, the estimators against
filterpy's KalmanFilter and numpy.polyfit, and the seeds' pairing. Real MuJoCo trials, few and short.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.navigation import Method
from ovruf.trial.drive import TorqueDrive
from ovruf.trial.task import ProtocolTask, protocol_clock

CONTROL_RATE = 100  # the protocol's control steps per second: row r of a log is at t = r / 100


def _run(tmp_path, perception, seeds=(0,), method="ovruf", **kw):
    """The records and the logs of one method's trials on `seeds` under `perception`."""
    specs = [TrialSpec(Method(method), s, perception=perception) for s in seeds]
    records = run_trials(specs, threads=kw.pop("threads", 1), log_dir=tmp_path, **kw)
    logs = [dict(np.load(r["log"])) for r in records]
    return records, logs


def _arrived_frame(rows: int, rate: float, delay: float) -> np.ndarray:
    """The latest frame taken at or before t - delay at each log row, in exact rational arithmetic
    (-1: none yet): floor((r / 100 - delay) * rate)."""
    d, f = Fraction(str(delay)), Fraction(str(rate))
    return np.array([math.floor((Fraction(r, CONTROL_RATE) - d) * f) for r in range(rows)])


def _truth_at(log: dict, times: np.ndarray, channel: str) -> np.ndarray:
    """The logged truth of `channel` at `times`, linear between the control steps (np.interp per
    coordinate); a heading along its short arc (np.unwrap first)."""
    t, x = log["t"], log[channel]
    flat = x.reshape(len(t), -1).copy()
    if channel == "robot_pose":
        flat[:, 2] = np.unwrap(flat[:, 2])
    out = np.stack([np.interp(times, t, flat[:, j]) for j in range(flat.shape[1])], axis=-1)
    return out.reshape((len(times),) + x.shape[1:])


def _exact(**values) -> str:
    """realistic with no noise, no misses and no lost commands, but for `values`."""
    base = {"position_noise": 0, "heading_noise": 0, "missing": 0, "command_loss": 0}
    base.update(values)
    return "realistic:" + ",".join(f"{k}={v}" for k, v in base.items())


def _shown(log: dict, rate: float, delay: float):
    """Each frame the log shows (0 .. the last arrived), and the first row that shows it; every frame
    is shown at 60 Hz, whose frames are further apart than the control steps."""
    last = _arrived_frame(len(log["t"]), rate, delay)
    frames, rows = np.unique(last[last >= 0], return_index=True)
    assert np.array_equal(frames, np.arange(last.max() + 1))
    return frames, rows + np.count_nonzero(last < 0)


# -- none ------------------------------------------------------------------------------------------


def test_none_is_a_run_without_perception_record_for_record_and_log_for_log(tmp_path):
    seeds = (0, 3)
    plain = run_trials([TrialSpec(Method("ovruf"), s) for s in seeds], threads=1, log_dir=tmp_path / "a")
    none, logs = _run(tmp_path / "b", "none", seeds)
    assert [{k: v for k, v in r.items() if k != "log"} for r in plain] == \
        [{k: v for k, v in r.items() if k != "log"} for r in none]
    assert not any(k.startswith(("perception", "opp_pos_error", "frames")) for k in none[0])
    for s, log in zip(seeds, logs, strict=True):
        with np.load(tmp_path / "a" / f"ovruf_{s}.npz") as before:
            assert sorted(before.files) == sorted(log)
            for name in before.files:
                assert np.array_equal(before[name], log[name]), name


# -- the delay: what is seen is the frame taken at or before t - delay, exactly ---------------------


@pytest.mark.parametrize("delay", [0.02, 0.1])
def test_what_is_seen_is_the_truth_of_the_latest_frame_taken_at_or_before_t_minus_the_delay(tmp_path, delay):
    rate = 60.0
    _, (log,) = _run(tmp_path, _exact(delay=delay), seeds=(2,))
    last = _arrived_frame(len(log["t"]), rate, delay)
    early = last < 0
    assert early.sum() == math.ceil(delay * CONTROL_RATE)  # the rows before the first frame arrives
    opp = _truth_at(log, last[~early] / rate, "opp_pos")
    robot = _truth_at(log, last[~early] / rate, "robot_pose")
    assert np.abs(log["seen_opp_pos"][~early] - opp).max() < 1e-12
    assert np.abs(log["seen_robot_pose"][~early, :2] - robot[:, :2]).max() < 1e-12
    heading = np.angle(np.exp(1j * (log["seen_robot_pose"][~early, 2] - robot[:, 2])))
    assert np.abs(heading).max() < 1e-12
    # before it: the start state, at rest
    assert (log["seen_opp_pos"][early] == log["opp_pos"][0]).all()
    assert (log["seen_robot_pose"][early] == log["robot_pose"][0]).all()
    assert not log["seen_opp_vel"][early].any()
    # the opponents move, and the seen lag the true by about the delay
    lag = np.linalg.norm(log["seen_opp_pos"] - log["opp_pos"], axis=-1).max()
    assert lag > 0.2 * delay


def test_a_regression_over_frames_faster_than_the_control_steps_sees_every_frame(tmp_path):
    # at 250 Hz two or three frames are taken, and arrive, between two control steps: the camera must
    # keep each of them until the estimator has taken it
    rate, window = 250, 6
    for delay in (0.0, 0.02):
        _, (log,) = _run(tmp_path / str(delay), _exact(rate=rate, delay=delay, estimator="regression"))
        last = _arrived_frame(len(log["t"]), rate, delay)
        worst = 0.0
        for r in np.flatnonzero(last >= 1):
            frames = np.arange(max(last[r] - window + 1, 0), last[r] + 1)
            z = _truth_at(log, frames / rate, "opp_pos")  # (frames, K, 2)
            slope = np.polyfit(frames / rate, z.reshape(len(frames), -1), 1)[0].reshape(z.shape[1:])
            worst = max(worst, float(np.abs(slope - log["seen_opp_vel"][r]).max()))
        assert worst < 1e-9, (delay, worst)


# -- the estimators, driven directly with synthetic frames -------------------------------------------

RATE, SIGMA, N_FRAMES = 60.0, 0.005, 120


def _tracks(n_frames: int) -> np.ndarray:
    """(3 slots, n_frames, 2 objects, 2): straight lines at constant velocity in slot 0, circles (a
    turning track: 0.4 m/s on a 0.5 m radius) in slot 1, one of each in slot 2."""
    t = np.arange(n_frames) / RATE
    line = np.stack([-1.0 + 0.3 * t, 0.5 - 0.2 * t], axis=-1)
    still = np.zeros_like(line) + [0.7, -0.4]
    w = 0.4 / 0.5
    circle = np.stack([0.5 * np.cos(w * t), 0.5 * np.sin(w * t)], axis=-1)
    return np.stack([np.stack([line, still], 1), np.stack([circle, circle[::-1] * 0.5], 1),
                     np.stack([line, circle], 1)])


def _feed(estimator, n_frames: int = N_FRAMES, missing: float = 0.2, seed: int = 7):
    """Every slot's frames (the track plus N(0, SIGMA^2), each detection missed with `missing`) into
    `estimator` in batches of a random subset of the slots at a time, each slot at its own frame;
    yields (slot, frame, z, seen, its velocity) after each frame."""
    rng = np.random.default_rng(seed)
    truth = _tracks(n_frames)
    z = truth + SIGMA * rng.standard_normal(truth.shape)
    seen = rng.random(truth.shape[:3]) >= missing
    estimator.start(np.arange(3), truth[:, 0])
    at = np.zeros(3, dtype=np.int64)
    while (at < n_frames).any():
        rows = np.flatnonzero((at < n_frames) & (rng.random(3) < 0.7))
        if not len(rows):
            continue
        f = at[rows]
        estimator.frame(rows, f, z[rows, f], seen[rows, f])
        v = estimator.velocity(rows)
        for i, (slot, frame) in enumerate(zip(rows, f, strict=True)):
            yield slot, frame, z[slot, frame], seen[slot, frame], v[i]
        at[rows] += 1


def test_the_kalman_estimator_is_filterpys_kalman_filter_set_up_by_hand():
    from filterpy.common import Q_continuous_white_noise
    from filterpy.kalman import KalmanFilter

    from ovruf.perception.estimators import Kalman

    h, q = 1.0 / RATE, 1.0
    truth = _tracks(N_FRAMES)[:, 0]
    filters = {}
    for slot in range(3):
        for obj in range(2):
            for axis in range(2):
                kf = KalmanFilter(dim_x=2, dim_z=1)
                kf.F = np.array([[1.0, h], [0.0, 1.0]])
                kf.H = np.array([[1.0, 0.0]])
                kf.Q = Q_continuous_white_noise(dim=2, dt=h, spectral_density=q)
                kf.R = np.array([[SIGMA**2]])
                kf.x = np.array([[truth[slot, obj, axis]], [0.0]])  # the start, at rest
                kf.P = np.zeros((2, 2))  # known exactly
                filters[slot, obj, axis] = kf
    checked = detected = 0
    for slot, frame, z, seen, v in _feed(Kalman(3, 2, h, q, SIGMA**2)):
        for obj in range(2):
            for axis in range(2):
                kf = filters[slot, obj, axis]
                if frame > 0:
                    kf.predict()
                if seen[obj]:
                    kf.update(np.array([[z[obj, axis]]]))
                assert abs(v[obj, axis] - kf.x[1, 0]) < 1e-9, (slot, frame, obj, axis)
                checked += 1
        detected += int(seen.sum())
    assert checked == 3 * N_FRAMES * 2 * 2 and 0 < detected < 3 * N_FRAMES * 2
    # the turning tracks' filters have moved off rest: the comparison is not of zeros
    assert max(abs(kf.x[1, 0]) for kf in filters.values()) > 0.2


@pytest.mark.parametrize("estimator, window", [("regression", 6), ("difference", 2)])
def test_the_regression_and_the_difference_are_numpys_polyfit_over_the_last_detections(estimator, window):
    from ovruf.perception.estimators import Regression

    detections: dict[tuple[int, int], list[tuple[float, np.ndarray]]] = {}
    moved = False
    for slot, frame, z, seen, v in _feed(Regression(3, 2, 1.0 / RATE, window)):
        for obj in range(2):
            if seen[obj]:
                detections.setdefault((slot, obj), []).append((frame / RATE, z[obj]))
            last = detections.get((slot, obj), [])[-window:]
            if len(last) < 2:
                expected = np.zeros(2)
            else:
                t = np.array([d[0] for d in last])
                expected = np.polyfit(t, np.array([d[1] for d in last]), 1)[0]
            assert np.abs(v[obj] - expected).max() < 1e-9, (slot, frame, obj)
            moved |= bool(np.abs(expected).max() > 0.1)
    assert moved


# -- the noise, the misses and the lost commands against their distributions -----------------------


class _TorqueRecorder(TorqueDrive):
    """The protocol's drive, keeping each command's wheel torques before and after it, and which rows
    kept theirs (a lost command)."""

    def __init__(self, *args):
        super().__init__(*args)
        self.steps: list[tuple[np.ndarray, ...]] = []

    def command(self, state, F, v_des, keep=None) -> None:
        before = np.stack([self.tau_left[state.sel], self.tau_right[state.sel]], axis=-1)
        super().command(state, F, v_des, keep=keep)
        after = np.stack([self.tau_left[state.sel], self.tau_right[state.sel]], axis=-1)
        lost = np.zeros(state.m, dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
        self.steps.append((before, after, lost))


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    """Three seeds with no delay, 5 mm and 0.02 rad of noise, 10 % missed and 20 % of commands lost:
    their records, logs and every command's torques."""
    drives = []

    def task(world, view, specs, nsim, controller_params=None):
        drive = _TorqueRecorder(world, view, nsim, protocol_clock(world)[1], controller_params)
        drives.append(drive)
        return ProtocolTask(world, view, specs, nsim, controller_params=controller_params, drive=drive)

    perception = "realistic:delay=0,position_noise=0.005,heading_noise=0.02,missing=0.1,command_loss=0.2"
    records, logs = _run(tmp_path_factory.mktemp("noisy"), perception, seeds=(0, 1, 2), task=task)
    (drive,) = drives
    return records, logs, drive.steps


def _frames(log: dict, rate: float, delay: float):
    """Each frame's rows in the log (the first that shows it), what it shows of the robot (x, y) and
    the opponents, (frames, K + 1, 2), and (frames, K + 1) which detections it missed: a missed one
    shows what the frame before showed, bit for bit (the start state before frame 0), a detected one
    a new draw of the noise."""
    frames, rows = _shown(log, rate, delay)
    seen = np.concatenate([log["seen_robot_pose"][rows, None, :2], log["seen_opp_pos"][rows]], axis=1)
    start = np.concatenate([log["robot_pose"][:1, None, :2], log["opp_pos"][:1]], axis=1)
    missed = (seen == np.concatenate([start, seen[:-1]])).all(axis=-1)
    return frames, rows, seen, missed


def _detections(log: dict, rate: float, delay: float):
    """(frames, K + 1, 3) seen - true of the robot (x, y, heading) and of the opponents (x, y, 0) at
    each frame, and (frames, K + 1) which detections were missed."""
    frames, rows, seen, missed = _frames(log, rate, delay)
    true = np.concatenate([_truth_at(log, frames / rate, "robot_pose")[:, None, :2],
                           _truth_at(log, frames / rate, "opp_pos")], axis=1)
    heading = log["seen_robot_pose"][rows, 2]
    heading_before = np.concatenate([log["robot_pose"][:1, 2], heading[:-1]])
    assert np.array_equal(missed[:, 0], heading == heading_before)  # a frame misses the whole robot
    err = np.zeros(seen.shape[:2] + (3,))
    err[..., :2] = seen - true
    err[:, 0, 2] = np.angle(np.exp(1j * (heading - _truth_at(log, frames / rate, "robot_pose")[:, 2])))
    return err, missed


def _chi2_sigma_ok(err: np.ndarray, sigma: float) -> bool:
    """Zero-mean normal errors of standard deviation sigma: their sum of squares within chi-square's
    99.9 % interval, their mean within the normal's."""
    from scipy import stats

    n = err.size
    low, high = stats.chi2.ppf([0.0005, 0.9995], n)
    mean_ok = abs(err.mean()) < stats.norm.ppf(0.9995) * sigma / math.sqrt(n)
    return bool(low < (err**2).sum() / sigma**2 < high and mean_ok)


def test_the_noise_has_its_sigma_and_the_misses_their_rate(noisy):
    from scipy import stats

    records, logs, _ = noisy
    pos, heading, missed_total, detections = [], [], 0, 0
    for record, log in zip(records, logs, strict=True):
        err, missed = _detections(log, 60.0, 0.0)
        assert record["frames"] == len(missed)
        assert record["missed_detections"] == missed.sum()
        pos.append(err[~missed][:, :2].ravel())
        heading.append(err[:, 0, 2][~missed[:, 0]])
        missed_total += int(missed.sum())
        detections += missed.size
    pos, heading = np.concatenate(pos), np.concatenate(heading)
    assert pos.size > 5000 and heading.size > 800
    assert _chi2_sigma_ok(pos, 0.005), pos.std()
    assert _chi2_sigma_ok(heading, 0.02), heading.std()
    assert not _chi2_sigma_ok(pos, 0.0045) and not _chi2_sigma_ok(pos, 0.0055)  # the bounds bite
    low, high = stats.binom.interval(0.999, detections, 0.1)
    assert low <= missed_total <= high, (missed_total, detections)


def test_a_lost_command_keeps_the_last_torques_and_losses_have_their_rate(noisy):
    from scipy import stats

    records, _, steps = noisy
    before = np.concatenate([b for b, _, _ in steps])
    after = np.concatenate([a for _, a, _ in steps])
    lost = np.concatenate([k for _, _, k in steps])
    assert np.array_equal(after[lost], before[lost])
    assert (after[~lost] != before[~lost]).any(axis=-1).mean() > 0.9  # the others are new torques
    assert lost.sum() == sum(r["lost_commands"] for r in records)
    low, high = stats.binom.interval(0.999, len(lost), 0.2)
    assert low <= lost.sum() <= high, (lost.sum(), len(lost))


def _filterpy_velocities(seen, missed, start, sigma: float, rate: float) -> np.ndarray:
    """(frames, objects, 2): each object's velocity after each frame, by filterpy's KalmanFilter set
    up by hand per object and axis over the frames `seen` (frames, objects, 2), detections ~`missed`,
    from `start` (objects, 2) at rest, known exactly."""
    from filterpy.common import Q_continuous_white_noise
    from filterpy.kalman import KalmanFilter

    h = 1.0 / rate
    velocity = np.zeros(seen.shape)
    for obj in range(seen.shape[1]):
        for axis in range(2):
            kf = KalmanFilter(dim_x=2, dim_z=1)
            kf.F, kf.H = np.array([[1.0, h], [0.0, 1.0]]), np.array([[1.0, 0.0]])
            kf.Q = Q_continuous_white_noise(dim=2, dt=h, spectral_density=1.0)
            kf.R = np.array([[sigma**2]])
            kf.x, kf.P = np.array([[start[obj, axis]], [0.0]]), np.zeros((2, 2))
            for f in range(len(seen)):
                if f > 0:
                    kf.predict()
                if not missed[f, obj]:
                    kf.update(np.array([[seen[f, obj, axis]]]))
                velocity[f, obj, axis] = kf.x[1, 0]
    return velocity


@pytest.fixture
def watcher():
    """A method heading straight for the target at 0.3 m/s that keeps a copy of all it is shown."""
    import ovruf
    from ovruf.navigation import unregister_method

    shown: list[dict] = []

    def straight(obs):
        shown.append({name: np.array(getattr(obs, name)) for name in ("H", "theta", "omega", "Vr", "T", "O",
                                                                        "Vo")})
        A = obs.T - obs.H
        return A / np.hypot(A[:, 0], A[:, 1])[:, None], np.full(len(obs.H), 0.3)

    ovruf.register_method("watcher", straight, summary="straight for the target, watching")
    yield shown
    unregister_method("watcher")


def test_a_trials_seen_velocities_are_filterpys_over_the_frames_it_logged(tmp_path, watcher):
    # the frames are read back from the log (what each showed, and which detections it missed), then
    # replayed through filterpy; the method is shown what the log says it saw, the robot's own
    # velocity from the same filter, and the true yaw rate and target
    rate, delay, sigma = 60.0, 0.045, 0.005
    _, (log,) = _run(tmp_path, f"realistic:position_noise={sigma},missing=0.1", seeds=(4,), method="watcher")
    _, _, seen, missed = _frames(log, rate, delay)
    assert 0.05 < missed.mean() < 0.15
    start = np.concatenate([log["robot_pose"][:1, :2], log["opp_pos"][0]])
    velocity = _filterpy_velocities(seen, missed, start, sigma, rate)
    last = _arrived_frame(len(log["t"]), rate, delay)
    expected = np.where((last >= 0)[:, None, None], velocity[np.maximum(last, 0)], 0.0)
    assert np.abs(log["seen_opp_vel"] - expected[:, 1:]).max() < 1e-9
    assert np.abs(expected).max() > 0.2

    shown = {name: np.concatenate([step[name] for step in watcher]) for name in watcher[0]}
    assert len(shown["H"]) == len(log["t"])
    assert np.array_equal(shown["H"], log["seen_robot_pose"][:, :2])
    assert np.array_equal(shown["theta"], log["seen_robot_pose"][:, 2])
    assert np.array_equal(shown["O"], log["seen_opp_pos"])
    assert np.array_equal(shown["Vo"], log["seen_opp_vel"])
    assert np.array_equal(shown["omega"], log["omega"])
    assert (shown["T"] == log["target"]).all()
    assert np.abs(shown["Vr"] - expected[:, 0]).max() < 1e-9
    assert np.abs(shown["Vr"]).max() > 0.2


def _state(k: int, slots, H, O):
    """A State of `slots` at control step k: the robot at H facing +x, the opponents at O."""
    from ovruf.navigation.obs import State

    m = len(slots)
    zeros = np.zeros((m, 2))
    return State(np.array(H, dtype=float), np.zeros(m), np.zeros(m), zeros, zeros + 2.0,
                 np.array(O, dtype=float), np.zeros_like(np.array(O, dtype=float)), np.asarray(slots), 0.01,
                 np.full(m, k))


def test_a_slot_seen_again_at_the_same_step_takes_no_frame_twice():
    # the Gymnasium env observes every slot when some of them restart: the others are seen again at
    # the step they are at, and must see the same, their estimators untouched
    from ovruf.perception.camera import Camera
    from ovruf.perception.params import PerceptionParams
    from ovruf.perception.stage import PerceptionSetup

    params = PerceptionParams(delay=0.0, missing=0.0, command_loss=0.0)
    setup = PerceptionSetup(2, 1, 0.01, np.arange(301) / CONTROL_RATE)
    once, twice = Camera(params, setup), Camera(params, setup)
    start = np.zeros((2, 2, 3))
    start[:, 1, :2] = [1.0, 0.5]
    for camera in (once, twice):
        camera.initialize_episode(np.array([0, 1]), start, np.array([3, 4]))
    for k in range(40):
        H = [[0.004 * k, 0.0], [0.0, -0.003 * k]]
        O = [[[1.0 - 0.005 * k, 0.5]], [[1.0, 0.5 + 0.004 * k]]]
        a = once.see(_state(k, [0, 1], H, O))
        b = twice.see(_state(k, [0, 1], H, O))
        again = twice.see(_state(k, [1], H[1:], O[1:]))  # slot 1 seen again, alone
        for name in ("H", "theta", "Vr", "O", "Vo"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), (k, name)
            assert np.array_equal(getattr(a, name)[1:], getattr(again, name)), (k, name)
    assert np.abs(a.Vo).max() > 0.2
    assert once.record_fields(1) == twice.record_fields(1)
