"""The built-in camera (ovruf.perception) against oracles of its own: what the methods see, worked out
again from the logged truth alone (np.interp between the control steps, exact rational frame times),
the noise and the misses against their chi-square and binomial bounds, the estimators against
filterpy's KalmanFilter and numpy.polyfit, and the seeds' pairing. Real MuJoCo trials, few and short.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.navigation import Method

CONTROL_RATE = 100  # the protocol's control steps per second: row r of a log is at t = r / 100


def _run(tmp_path, perception, seeds=(0,), method="ovruf", **kw):
    """The records and the logs of one method's trials on `seeds` under `perception`."""
    specs = [TrialSpec(Method(method), s, perception=perception) for s in seeds]
    records = run_trials(specs, threads=kw.pop("threads", 1), log_dir=tmp_path, **kw)
    logs = [dict(np.load(tmp_path / f"{method}_{s}.npz")) for s in seeds]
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
