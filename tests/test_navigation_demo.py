"""`ovruf demo`: runs, shows every case, agrees with the library, and turns bad input into exit 2."""

import math
import re
import subprocess
import sys

import pytest

from ovruf.cli import main
from ovruf.cli.commands.demo import ROBOT, SCENES, TARGET
from ovruf.navigation import METHODS, ov_ruf


def _rows(text):
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("---")) + 1
    return lines[start:]


def test_demo_prints_one_scene_per_case(capsys):
    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    rows = _rows(out)
    assert len(rows) == len(SCENES)
    cases = []
    for row, (what, O, Vo) in zip(rows, SCENES, strict=True):
        F, case = ov_ruf(ROBOT, TARGET, O, Vo)
        # OV-RUF passes the dead-ahead obstacle on the side away from its +y motion: below.
        assert row.startswith(what.replace("{side}", "pass below"))
        assert f"  {int(case)}  " in row
        assert f"({F[0]:+.3f}, {F[1]:+.3f})" in row
        cases.append(int(case))
    assert sorted(set(cases)) == [1, 2, 3, 4, 5]


def _tie_row(capsys, method):
    assert main(["demo", "--method", method]) == 0
    (row,) = [r for r in _rows(capsys.readouterr().out) if r.startswith("dead ahead")]
    heading = float(re.search(r"  ([+-]\d+\.\d) deg", row).group(1))
    return row, heading


@pytest.mark.parametrize("method", list(METHODS))
def test_the_tie_label_names_the_side_the_heading_takes(capsys, method):
    row, heading = _tie_row(capsys, method)
    said = re.search(r"\(tie: ([a-z ]+)\)", row).group(1)
    if heading > 0.05:
        assert said == "pass above"
    elif heading < -0.05:
        assert said == "pass below"
    else:
        assert said == "straight on"


def test_ruf_breaks_the_tie_clockwise_and_passes_above(capsys):
    # By hand: n = unit(H - O) = (-1, 0), t = rot90(n) = (0, -1), no velocity so s = -1 and
    # RV = (0, 1); w = (0.8 - 0.5) / (0.8 - 0.25) = 6/11, F = unit(5/11, 6/11): +50.2 deg, above.
    row, heading = _tie_row(capsys, "ruf")
    assert heading == pytest.approx(math.degrees(math.atan2(6, 5)), abs=0.05)
    assert "(tie: pass above)" in row


def test_demo_other_methods(capsys):
    assert main(["demo", "--method", "ruf"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("method ruf:") and len(_rows(out)) == len(SCENES)
    assert main(["demo", "--method", "ovruf:weights=1/1/1/0.5"]) == 0
    assert "ovruf:weights=1/1/1/0.5" in capsys.readouterr().out


def test_demo_bad_method_exits_2_without_traceback():
    r = subprocess.run([sys.executable, "-m", "ovruf.cli", "demo", "--method", "ovruf:R=abc"],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert r.stderr.strip() == "ovruf demo: error: --method: R: expected a number, got 'abc'"
    r = subprocess.run([sys.executable, "-m", "ovruf.cli", "demo", "--method", "nope"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "unknown method 'nope'" in r.stderr and "Traceback" not in r.stderr


def _demo(*argv):
    r = subprocess.run([sys.executable, "-m", "ovruf.cli", "demo", *argv], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_demo_does_what_its_help_says():
    # the help promises one scene per case and OV-RUF by default: the command, run as a user runs it,
    # prints a row per scene, every case among them, and the same table as --method ovruf
    said = " ".join(_demo("--help").split())
    assert "one per case" in said and "(default ovruf)" in said
    out = _demo()
    assert out == _demo("--method", "ovruf") != _demo("--method", "ruf")
    assert out.startswith("method ovruf")
    rows = _rows(out)
    assert len(rows) == len(SCENES)
    cases = {int(ov_ruf(ROBOT, TARGET, O, Vo)[1]) for _, O, Vo in SCENES}
    assert cases == {1, 2, 3, 4, 5} and all(any(f"  {c}  " in row for row in rows) for c in cases)
