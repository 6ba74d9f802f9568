"""Per-trial metrics on hand-worked logs; Wilson and McNemar against independent closed forms."""

import json
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ovruf.study.aggregates import ALL_COLUMNS, SUMMARY_COLUMNS, aggregate, paired_tests
from ovruf.study.stats import mcnemar_exact, wilson
from ovruf.trial.metrics import trial_metrics


def hand_log():
    # The robot goes (0,0) -> (3,4) -> (3,4) -> (6,8): 5 + 0 + 5 = 10 m; the goal circle is 5 m away.
    return {
        "t": np.array([0.0, 0.01, 0.02, 0.03]),
        "robot_pose": np.array([[0, 0, 0], [3, 4, 0.1], [3, 4, 0.2], [6, 8, 0.3]], dtype=float),
        "opp_pos": np.array([[[0.0, 1.0], [10.0, 0.0]],    # nearest 1.0
                             [[3.0, 4.2], [10.0, 0.0]],    # nearest 0.2 (in danger, r = 0.25)
                             [[3.0, 4.25], [3.0, 3.7]],    # nearest 0.25: d <= r counts
                             [[6.0, 8.0], [0.0, 0.0]]]),   # 0.0: overlapping centres
        "opp_vel": np.zeros((4, 2, 2)),
        "case": np.array([1, 1, 2, 5], dtype=np.int8),
        "F": np.ones((4, 2)),
        "obstacle": np.zeros(4, dtype=np.int8),
        "start": np.array([0.0, 0.0]),
        "target": np.array([0.0, 5.1]),
        "omega": np.array([1.0, -1.0, 2.0, 0.0]),
        "power": np.array([1.0, 2.0, 3.0, 4.0]),
    }


def test_trial_metrics_hand_worked():
    m = trial_metrics(hand_log(), "collision", 3.0, dt_control=0.01, r=0.25)
    assert m["outcome"] == "collision" and m["time_to_goal"] is None  # only a success has a time
    assert m["path_length"] == pytest.approx(10.0)
    assert m["path_ratio"] == pytest.approx(2.0)
    assert m["min_clearance"] == pytest.approx(-0.2)  # centres together: minus both radii
    assert m["danger_share"] == pytest.approx(0.75)
    assert m["case_shares"] == pytest.approx([0.5, 0.25, 0.0, 0.0, 0.25])
    assert m["turning_effort"] == pytest.approx(1.0)
    assert m["energy"] == pytest.approx(0.1)
    assert m["steps"] == 4
    assert trial_metrics(hand_log(), "success", 0.03)["time_to_goal"] == 0.03


def test_trial_metrics_reads_the_robot_radius_from_meta():
    log = hand_log()
    log["meta"] = np.array(json.dumps({"robot_radius": 0.15, "opponent_radius": 0.1}))
    assert trial_metrics(log, "collision", None)["min_clearance"] == pytest.approx(-0.25)


def test_trial_metrics_without_opponents_and_bad_input():
    log = hand_log()
    log["opp_pos"] = np.zeros((4, 0, 2))
    m = trial_metrics(log, "timeout", None)
    assert m["min_clearance"] is None and m["danger_share"] == 0.0
    with pytest.raises(ValueError, match="outcome"):
        trial_metrics(hand_log(), "crashed", None)
    log = hand_log()
    log["case"] = np.array([0, 1, 1, 1])
    with pytest.raises(ValueError, match="case"):
        trial_metrics(log, "timeout", None)


def wilson_by_quadratic(k, n, z):
    # The interval is where |p_hat - p| = z sqrt(p (1 - p) / n): a quadratic in p, solved directly.
    ph = k / n
    a, b, c = 1 + z * z / n, -(2 * ph + z * z / n), ph * ph
    disc = math.sqrt(b * b - 4 * a * c)
    return (-b - disc) / (2 * a), (-b + disc) / (2 * a)


def test_wilson_closed_forms():
    z = 1.96
    assert wilson(0, 10) == pytest.approx((0.0, z * z / (10 + z * z)))
    assert wilson(10, 10) == pytest.approx((10 / (10 + z * z), 1.0))
    lo, hi = wilson(50, 100)
    assert lo + hi == pytest.approx(1.0) and hi - lo < 0.2
    assert wilson(0, 0) == (0.0, 1.0)
    for n in range(1, 200):  # the ends at k = 0 and k = n are exact, not a rounding inside
        assert wilson(0, n)[0] == 0.0 and wilson(n, n)[1] == 1.0
    with pytest.raises(ValueError):
        wilson(5, 3)


@settings(max_examples=100, deadline=None)
@given(n=st.integers(1, 2000), frac=st.floats(0, 1), z=st.sampled_from([1.0, 1.645, 1.96, 2.576]))
def test_wilson_matches_the_quadratic(n, frac, z):
    k = round(frac * n)
    assert wilson(k, n, z) == pytest.approx(wilson_by_quadratic(k, n, z), abs=1e-12)


def mcnemar_by_enumeration(b, c):
    # Two-sided exact binomial test by the "as likely or less" rule, summing every outcome of
    # Binomial(n, 1/2) no more probable than the observed one.
    n = b + c
    prob = [Fraction(math.comb(n, i), 2**n) for i in range(n + 1)]
    return float(min(Fraction(1), sum(p for p in prob if p <= prob[b])))


def pairs(b, c, both=3, neither=2):
    a = [True] * b + [False] * c + [True] * both + [False] * neither
    bb = [False] * b + [True] * c + [True] * both + [False] * neither
    return np.array(a), np.array(bb)


def test_mcnemar_known_values():
    assert mcnemar_exact(*pairs(1, 6)) == pytest.approx(16 / 128)  # 2 (1 + 7) / 2^7
    assert mcnemar_exact(*pairs(0, 0)) == 1.0
    assert mcnemar_exact(*pairs(3, 3)) == 1.0
    assert mcnemar_exact(*pairs(0, 10)) == pytest.approx(2 / 1024)
    assert mcnemar_exact(*pairs(0, 1000)) == pytest.approx(2.0 ** -999, rel=1e-9)  # no underflow on the way
    with pytest.raises(ValueError):
        mcnemar_exact([True], [True, False])


@settings(max_examples=80, deadline=None)
@given(b=st.integers(0, 60), c=st.integers(0, 60))
def test_mcnemar_matches_enumeration(b, c):
    p = mcnemar_exact(*pairs(b, c))
    assert p == pytest.approx(mcnemar_by_enumeration(b, c), rel=1e-12)
    assert p == mcnemar_exact(*pairs(c, b))  # symmetric in the two methods


def record(method, seed, outcome, t=None, length=5.0, ratio=1.2, shares=(1, 0, 0, 0, 0), steps=100):
    return {"method": method, "seed": seed, "outcome": outcome, "time_to_goal": t,
            "path_length": length, "path_ratio": ratio, "case_shares": list(shares), "steps": steps,
            "min_clearance": 0.5, "danger_share": 0.0, "turning_effort": 0.1, "energy": 2.0}


def test_aggregate_hand_worked():
    recs = [
        record("a", 0, "success", 6.0, 5.0, 1.2, (1, 0, 0, 0, 0), 100),
        record("a", 1, "success", 8.0, 7.0, 1.6, (0, 1, 0, 0, 0), 300),
        record("a", 2, "collision", None, 2.0, 0.5, (0, 0, 1, 0, 0), 100),
        record("a", 3, "timeout", None, 9.0, 2.0, (0, 0, 0, 1, 0), 2000),
        record("b", 0, "wall", None, 1.0, 0.3, (0, 0, 0, 0, 1), 50),
        record("b", 1, "diverged", None, 1.0, 0.3, (0, 0, 0, 0, 1), 50),
    ]
    rows = aggregate(recs)
    assert [r["method"] for r in rows] == ["a", "b"]
    assert tuple(rows[0]) == ALL_COLUMNS and ALL_COLUMNS[: len(SUMMARY_COLUMNS)] == SUMMARY_COLUMNS
    a, b = rows
    assert a["trials"] == 4 and a["success_rate"] == 0.5
    assert (a["success_ci_low"], a["success_ci_high"]) == pytest.approx(wilson(2, 4))
    assert a["collision_rate"] == 0.25 and a["timeout_rate"] == 0.25 and a["wall_rate"] == 0.0
    assert a["mean_time_to_goal"] == 7.0 and a["mean_path_length"] == 6.0
    assert a["mean_path_ratio"] == pytest.approx(1.4)
    assert a["std_time_to_goal"] == pytest.approx(math.sqrt(2.0))  # sample std of 6 and 8
    # Pooled by steps: 100 + 300 + 100 + 2000 = 2500 steps.
    assert [a[f"case{i}"] for i in range(1, 6)] == pytest.approx([0.04, 0.12, 0.04, 0.8, 0.0])
    assert b["success_rate"] == 0.0 and b["mean_time_to_goal"] is None and b["std_path_length"] is None
    assert b["wall_rate"] == 0.5 and b["diverged_rate"] == 0.5 and b["case5"] == 1.0


def test_paired_tests_use_shared_seeds():
    recs = [record("a", s, "success") for s in range(8)]
    recs += [record("b", s, "collision") for s in range(2, 10)]  # seeds 2..7 are shared
    (row,) = paired_tests(recs)
    assert (row["a"], row["b"], row["pairs"], row["a_only"], row["b_only"]) == ("a", "b", 6, 6, 0)
    assert row["p"] == pytest.approx(mcnemar_by_enumeration(6, 0))
