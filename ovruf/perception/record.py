"""What a trial's record says of its perception: the estimation errors, from its log."""

from __future__ import annotations

import numpy as np


def _stats(err: np.ndarray) -> tuple[float | None, float | None]:
    if not err.size:
        return None, None
    return float(err.mean()), float(np.percentile(err, 95))


def perception_record(perception, log: dict, fields: dict) -> dict:
    """The record's perception fields: its label and parameters, the mean and 95th percentile over
    the control steps and opponents of |seen - true| of the opponents' positions (m) and velocities
    (m/s), the robot's mean position error (m), and the stage's own figures (`fields`: the built-in
    camera's frames, missed detections and lost commands)."""
    pos = np.linalg.norm(log["seen_opp_pos"] - log["opp_pos"], axis=-1)
    vel = np.linalg.norm(log["seen_opp_vel"] - log["opp_vel"], axis=-1)
    robot = np.linalg.norm(log["seen_robot_pose"][:, :2] - log["robot_pose"][:, :2], axis=-1)
    pos_mean, pos_p95 = _stats(pos)
    vel_mean, vel_p95 = _stats(vel)
    return {"perception": str(perception.label), "perception_params": perception.params_dict(),
            "opp_pos_error_mean": pos_mean, "opp_pos_error_p95": pos_p95,
            "opp_vel_error_mean": vel_mean, "opp_vel_error_p95": vel_p95,
            "robot_pos_error_mean": float(robot.mean()) if robot.size else None, **fields}
