"""A trial's record (one JSON line of trials.jsonl) and its log's meta, from what the task kept.

The record's fields are docs/internals.md's ("A record"); the metrics come from the log itself
(metrics.trial_metrics), so a record can be recomputed from its log.
"""

from __future__ import annotations

import json

import numpy as np

from ovruf.protocol import DANGER_RADIUS, OPPONENT_RADIUS
from ovruf.trial.metrics import trial_metrics
from ovruf.util.jsonutil import jsonable


def label(method) -> str:
    return str(getattr(method, "label", None) or getattr(method, "name", method))


def scenario_json(scenario):
    # Scenario.to_json already gives plain JSON values
    to_json = getattr(scenario, "to_json", None)
    return to_json() if callable(to_json) else None


def meta_radii(meta: dict) -> float:
    """The sum of the meta's robot_radius and opponent_radius, as metrics reads them from its JSON
    (a float's JSON repr gives it back exactly)."""
    return float(meta["robot_radius"]) + float(meta["opponent_radius"])


def meta_array(meta: dict, scenario_text: str | None = None) -> np.ndarray:
    """np.array(json.dumps(meta)), the log's meta, to the bit. scenario_text: json.dumps of
    meta["scenario"], kept by a caller whose trials share a scene (the scene is most of the text);
    the ASCII of json.dumps is built into the 0-d unicode array without np.array's scan of it."""
    if scenario_text is None:
        text = json.dumps(meta)
    else:
        text = json.dumps({**meta, "scenario": _SCENE_MARK})
        parts = text.split(_SCENE_TOKEN)
        text = scenario_text.join(parts) if len(parts) == 2 else json.dumps(meta)
    if not text.isascii():
        return np.array(text)
    return np.frombuffer(text.encode("utf-32-le"), dtype=f"<U{len(text)}").reshape(()).copy()


_SCENE_MARK = "\x00ovruf scene\x00"
_SCENE_TOKEN = json.dumps(_SCENE_MARK)


def case_meta(info) -> dict:
    """The method's own cases for a log's meta, so that its replay needs no registry: "cases"
    {number: name} and "case_colours" {number: [r, g, b]}; {} each for a method without cases."""
    return {"cases": {str(c): name for c, name in info.cases},
            "case_colours": {str(c): [float(v) for v in rgb] for c, rgb in info.case_colours}}


def trial_meta(spec, scenario, outcome, warning, time_to_goal, robot, dt, behavior="scripted") -> dict:
    """The log's meta: what a replay needs without the record (docs/internals.md, "Trial log");
    behavior: the opponents' (ovruf.opponents.behaviors), which videos name."""
    method = spec.method
    r, R = method.rings
    info = method.info
    return {
        "method": getattr(method, "name", str(method)),
        "label": label(method),
        "params": jsonable(getattr(method, "params", None)),
        "seed": int(spec.seed),
        "outcome": outcome,
        "warning": warning,
        "time_to_goal": time_to_goal,
        "robot": str(getattr(robot, "path", "")),
        "robot_radius": float(getattr(robot, "body_radius", 0.1)),
        "opponent_radius": OPPONENT_RADIUS,
        "dt": dt,
        "r": r,
        "R": R,
        "scenario": scenario_json(scenario),  # the scene itself: the log replays on its own
        **case_meta(info),
        "opponent_behavior": behavior,
    }


def trial_record(spec, scenario, log: dict, outcome, warning, time_to_goal, robot, dt, n,
                 behavior="scripted", radii: float | None = None) -> dict:
    """The record of a trial whose log (meta included) is `log`; "log" (its path) is left None.
    radii: the robot's and the opponents' radii summed, as the meta has them (None: read from it)."""
    method = spec.method
    # the metric's danger zone is the protocol's, whatever the method's own r: sweeps over r
    # stay comparable
    metrics = trial_metrics(log, outcome, time_to_goal, dt_control=dt, r=DANGER_RADIUS,
                            n_cases=method.info.n_cases, radii=radii)
    record = {
        "method": label(method),
        "name": getattr(method, "name", str(method)),
        "params": jsonable(getattr(method, "params", None)),
        "seed": int(spec.seed),
        "scenario": getattr(scenario, "name", None),
        "opponent_behavior": behavior,
        "robot": str(getattr(robot, "path", "")),
        "outcome": outcome,
        "warning": warning,
        "time_to_goal": time_to_goal,
    }
    for key, value in metrics.items():
        record.setdefault(key, value)
    record["steps"] = n  # control steps logged, the final state included: the log's rows
    record["sim_time"] = (n - 1) * dt
    record["log"] = None
    return record
