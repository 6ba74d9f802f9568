"""Benchmark of the navigation library: one call on many robots, nearest-obstacle selection included.

    python runners/bench_navigation.py [--robots 1000] [--obstacles 3] [--repeats 500]

bench_navigation() returns the median wall time per call and per robot, in microseconds, for OV-RUF
(the figure the issue's target is about: under 1 ms for 1000 robots x 3 obstacles) and for each other
method. Timings on a shared machine are noisy: the median of many repeats, after a warm-up, is quoted.
Never assert on these numbers in tests.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from ovruf.navigation import (  # noqa: E402
    Navigator,
    OVRUFParams,
    answer_nearest,
    apf,
    fruf,
    ov_ruf,
    ruf,
    uvf,
)


def _scene(n_robots: int, n_obstacles: int, seed: int = 0):
    """Robots, targets and opponents spread over the 5 m x 4 m field, opponents at 0.2-0.5 m/s."""
    rng = np.random.default_rng(seed)
    H = rng.uniform((-2.5, -2.0), (2.5, 2.0), (n_robots, 2))
    T = rng.uniform((-2.5, -2.0), (2.5, 2.0), (n_robots, 2))
    O = rng.uniform((-2.5, -2.0), (2.5, 2.0), (n_robots, n_obstacles, 2))
    speed = rng.uniform(0.2, 0.5, (n_robots, n_obstacles, 1))
    angle = rng.uniform(-np.pi, np.pi, (n_robots, n_obstacles, 1))
    Vo = speed * np.concatenate((np.cos(angle), np.sin(angle)), axis=-1)
    Vr = rng.uniform(-0.5, 0.5, (n_robots, 2))
    theta = rng.uniform(-np.pi, np.pi, n_robots)
    return H, T, O, Vo, Vr, theta


def _median_us(fn, repeats: int) -> float:
    for _ in range(max(3, repeats // 20)):  # warm-up: caches, allocator
        fn()
    times = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter_ns()
        fn()
        times[i] = time.perf_counter_ns() - t0
    return float(np.median(times)) / 1000.0


def bench_navigation(n_robots: int = 1000, n_obstacles: int = 3, repeats: int = 500) -> dict:
    """Median microseconds per call and per robot.

    The headline figure ("median_us_per_call") is one answer_nearest(ov_ruf, ...) call: the nearest
    of n_obstacles opponents for every robot, then OV-RUF on it. "methods" gives the same for every
    stateless method and for a whole Navigator step (speed law included).
    """
    H, T, O, Vo, Vr, theta = _scene(n_robots, n_obstacles)
    p = OVRUFParams()
    calls = {
        "ovruf": lambda: answer_nearest(ov_ruf, H, T, O, Vo, p),
        "ruf": lambda: answer_nearest(ruf, H, T, O, Vo, p),
        "fruf": lambda: answer_nearest(fruf, H, T, O, Vo, p),
        "apf": lambda: apf(H, T, O, Vo),
        "uvf": lambda: answer_nearest(uvf, H, T, O, Vo, Vr=Vr),
    }
    nav = Navigator("ovruf", n_robots)
    calls["navigator_ovruf_step"] = lambda: nav.step(H, theta, Vr, T, O, Vo, 0.01)
    methods = {}
    for name, fn in calls.items():
        us = _median_us(fn, repeats)
        methods[name] = {"median_us_per_call": us, "median_us_per_robot": us / n_robots}
    head = methods["ovruf"]
    return {
        "n_robots": n_robots,
        "n_obstacles": n_obstacles,
        "repeats": repeats,
        "median_us_per_call": head["median_us_per_call"],
        "median_us_per_robot": head["median_us_per_robot"],
        "target_us_per_call": 1000.0,
        "methods": methods,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Time one navigation call on many robots (median of repeats).")
    ap.add_argument("--robots", type=int, default=1000, help="robots per call (default 1000)")
    ap.add_argument("--obstacles", type=int, default=3, help="obstacles per robot (default 3)")
    ap.add_argument("--repeats", type=int, default=500, help="timed calls per method (default 500)")
    args = ap.parse_args(argv)
    if args.robots < 1 or args.obstacles < 0 or args.repeats < 1:
        ap.error("--robots and --repeats must be >= 1, --obstacles >= 0")
    result = bench_navigation(args.robots, args.obstacles, args.repeats)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
