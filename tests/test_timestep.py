"""--timestep: the physics step changes, control stays at 100 Hz; 2 ms gives today's records to the
bit, and every way in (ovruf.run, trials, its --config file, sweep, render) refuses a step that does
not divide 10 ms with a message naming it. Real MuJoCo throughout.
"""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

import ovruf
from ovruf.cli import main
from ovruf.protocol import control_substeps
from ovruf.sim.world import build_world

SIX = ["ruf", "fruf", "ovruf", "apf", "uvf", "orca"]


@pytest.mark.parametrize("timestep, n", [(0.001, 10), (0.002, 5), (0.0025, 4), (0.005, 2), (0.01, 1),
                                         (0.0005, 20)])
def test_a_timestep_that_divides_10_ms_gives_its_substeps(timestep, n):
    assert control_substeps(timestep) == n
    assert n * timestep == pytest.approx(0.01, abs=1e-15)


@pytest.mark.parametrize("timestep", [0.003, 0.004, 0.0021, 0.0, -0.002, 0.02, math.nan, math.inf, "x"])
def test_a_timestep_that_does_not_is_refused(timestep):
    with pytest.raises(ValueError):
        control_substeps(timestep)


def test_the_world_runs_on_the_timestep_and_control_at_100_hz():
    world = build_world(None, n_opponents=2, timestep=0.005)
    assert world.model.opt.timestep == 0.005 and world.substeps == 2 and world.timestep == 0.005
    data = mujoco.MjData(world.model)
    mujoco.mj_step(world.model, data, nstep=world.substeps)
    assert data.time == pytest.approx(0.01, abs=1e-15)  # one control step
    assert build_world(None, n_opponents=0).model.opt.timestep == 0.002  # the field's own
    with pytest.raises(ValueError, match="^timestep: must divide"):
        build_world(None, timestep=0.003)


def test_2_ms_given_is_todays_physics_to_the_bit(tmp_path):
    """--timestep 0.002 against no flag, all six methods: every record field (but the log path) and
    every log array equal."""
    # one seed: the flag either changes the code path or not, and a changed path shows on any trial
    plain = ovruf.run(SIX, seeds=range(1), out=tmp_path / "plain")
    given = ovruf.run(SIX, seeds=range(1), out=tmp_path / "given", timestep=0.002)
    assert len(plain.records) == len(given.records) == 6
    for a, b in zip(plain.records, given.records, strict=True):
        assert a["timestep"] == b["timestep"] == 0.002
        assert {k: v for k, v in a.items() if k != "log"} == {k: v for k, v in b.items() if k != "log"}
        with np.load(tmp_path / "plain" / a["log"]) as la, np.load(tmp_path / "given" / b["log"]) as lb:
            assert sorted(la.files) == sorted(lb.files)
            for key in la.files:
                assert np.array_equal(la[key], lb[key]), key


def test_5_ms_changes_the_physics_not_the_clock(tmp_path):
    coarse = ovruf.run(["ruf", "uvf"], seeds=range(4), timestep=0.005, out=tmp_path / "c")
    fine = ovruf.run(["ruf", "uvf"], seeds=range(4), out=tmp_path / "f")
    assert {r["timestep"] for r in coarse.records} == {0.005}
    differ = 0
    for a, b in zip(coarse.records, fine.records, strict=True):
        assert a["sim_time"] == pytest.approx(0.01 * (a["steps"] - 1), abs=1e-9)  # 100 Hz rows
        with np.load(tmp_path / "c" / a["log"]) as la, np.load(tmp_path / "f" / b["log"]) as lb:
            n = min(len(la["robot_pose"]), len(lb["robot_pose"]))
            assert np.array_equal(la["robot_pose"][0], lb["robot_pose"][0])  # the same scene
            differ += not np.array_equal(la["robot_pose"][:n], lb["robot_pose"][:n])
            # the same robot: never faster than its top speed (plus the controller's turn margin)
            xy = la["robot_pose"][:, :2]
            assert np.max(np.linalg.norm(np.diff(xy, axis=0), axis=1)) / 0.01 < 1.0
    assert differ == len(coarse.records)  # the physics did change
    assert json.loads((tmp_path / "c" / "run.json").read_text())["timestep"] == 0.005


def test_the_command_and_its_file_refuse_a_bad_timestep_and_resume_keeps_it(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["trials", "--methods", "ruf", "--trials", "1", "--timestep", "0.003",
                 "--out", str(out)]) == 2
    assert "--timestep: must divide the 10 ms control period" in capsys.readouterr().err
    assert not out.exists()
    config = tmp_path / "exp.toml"
    config.write_text('timestep = "fast"\n[methods]\na = "ruf"\n')
    assert main(["trials", "--config", str(config), "--out", str(out)]) == 2
    assert f"{config}: timestep: expected a number of seconds" in capsys.readouterr().err
    config.write_text('timestep = 0.004\n[methods]\na = "ruf"\n')
    assert main(["trials", "--config", str(config), "--out", str(out)]) == 2
    assert f"{config}: timestep: must divide" in capsys.readouterr().err
    config.write_text('timestep = 0.005\ntrials = 1\n[methods]\na = "ruf"\n')
    assert main(["trials", "--config", str(config), "--out", str(out), "--no-logs"]) == 0
    record = json.loads((out / "trials.jsonl").read_text())
    assert record["timestep"] == 0.005
    capsys.readouterr()
    # a resumed run at another step would mix two physics: refused, by run.json and by the records
    assert main(["trials", "--config", str(config), "--timestep", "0.002", "--resume", "--out", str(out),
                 "--no-logs"]) == 2
    assert "physics timestep: 0.005 there, 0.002 now" in capsys.readouterr().err
    (out / "run.json").unlink()  # the records alone tell
    assert main(["trials", "--config", str(config), "--timestep", "0.002", "--resume", "--out", str(out),
                 "--no-logs"]) == 2
    assert "physics timestep: 0.005 there, 0.002 now" in capsys.readouterr().err
    # run.json alone tells too (its records lost)
    assert main(["trials", "--config", str(config), "--out", str(tmp_path / "two"), "--no-logs"]) == 0
    (tmp_path / "two" / "trials.jsonl").write_text("")
    capsys.readouterr()
    assert main(["trials", "--config", str(config), "--timestep", "0.002", "--resume", "--out",
                 str(tmp_path / "two"), "--no-logs"]) == 2
    assert "the physics timestep differs" in capsys.readouterr().err


def test_run_names_the_timestep_keyword():
    with pytest.raises(ovruf.UserError, match=r"^timestep: must divide"):
        ovruf.run(["ruf"], seeds=[0], timestep=0.003)
    with pytest.raises(ovruf.UserError, match=r"^timestep: expected a number of seconds"):
        ovruf.run(["ruf"], seeds=[0], timestep="2ms")


def test_a_sweep_runs_on_its_files_timestep_and_the_flag_wins(tmp_path, capsys):
    study = tmp_path / "sweep.toml"
    study.write_text('method = "ovruf"\nseeds = {start = 0, count = 1}\ntimestep = 0.005\n'
                     '[grid]\nR = [0.8, 1.0]\n')
    assert main(["sweep", "--config", str(study), "--out", str(tmp_path / "s"), "--no-progress"]) == 0
    records = [json.loads(x) for x in (tmp_path / "s" / "sweep.jsonl").read_text().splitlines()]
    assert {r["timestep"] for r in records} == {0.005}
    assert main(["sweep", "--config", str(study), "--out", str(tmp_path / "s2"), "--timestep", "0.0025",
                 "--no-progress"]) == 0
    records = [json.loads(x) for x in (tmp_path / "s2" / "sweep.jsonl").read_text().splitlines()]
    assert {r["timestep"] for r in records} == {0.0025}
    study.write_text('method = "ovruf"\nseeds = {start = 0, count = 1}\ntimestep = 0.007\n'
                     '[grid]\nR = [0.8]\n')
    capsys.readouterr()
    assert main(["sweep", "--config", str(study), "--out", str(tmp_path / "s3")]) == 2
    assert f"{study}: timestep: must divide" in capsys.readouterr().err


def test_render_takes_the_timestep_for_its_own_trials_only(tmp_path, capsys):
    assert main(["render", "--results", str(tmp_path), "--timestep", "0.005", "--out",
                 str(tmp_path / "v.mp4")]) == 2
    assert "--timestep does not apply" in capsys.readouterr().err
    assert main(["render", "--methods", "ruf", "--timestep", "0.003", "--out", str(tmp_path / "v.mp4")]) == 2
    assert "--timestep: must divide" in capsys.readouterr().err


def _study_module():
    import importlib.util

    from conftest import REPO

    spec = importlib.util.spec_from_file_location("timestep_study", REPO / "runners" / "timestep_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_study_rule_picks_the_coarsest_step_that_keeps_agreement_and_never_diverges():
    study = _study_module()

    def row(robot, ts, agreement, diverged=0):
        return {"robot": robot, "timestep": ts, "agreement": agreement, "diverged": diverged}

    rows = [row("a", 0.001, 1.0), row("a", 0.002, 0.997), row("a", 0.0025, 0.996), row("a", 0.005, 0.995),
            row("b", 0.001, 1.0), row("b", 0.002, 0.990), row("b", 0.0025, 0.989), row("b", 0.005, 0.9899)]
    assert study.recommend(rows) == 0.005  # 0.2 points below 2 ms's on both, no divergence
    rows[-1] = row("b", 0.005, 0.9879)  # 0.21 points below on b
    assert study.recommend(rows) == 0.0025
    rows[-2] = row("b", 0.0025, 0.995, diverged=1)  # agreement is not enough: it diverged once
    assert study.recommend(rows) == 0.002
    assert study.recommend([r for r in rows if r["timestep"] != 0.002]) is None  # no baseline


def test_the_study_compares_each_step_with_the_finest_on_real_trials():
    study = _study_module()
    rows = study.study({"default": None}, [0.001, 0.005], ["ruf"], range(3), progress=False)
    ref, coarse = rows
    assert (ref["timestep"], coarse["timestep"]) == (0.001, 0.005)
    assert ref["agreement"] == 1.0 and ref["methods"]["ruf"]["p"] == 1.0 and ref["trials"] == 3
    fine = {r["seed"]: r["outcome"] for r in ovruf.run(["ruf"], seeds=range(3), timestep=0.001).records}
    mine = {r["seed"]: r["outcome"] for r in ovruf.run(["ruf"], seeds=range(3), timestep=0.005).records}
    assert coarse["agreement"] == sum(fine[s] == mine[s] for s in range(3)) / 3
    assert coarse["methods"]["ruf"]["successes"] == sum(o == "success" for o in mine.values())
    assert coarse["cpu_ms_per_trial"] > 0
    assert "| default | 5 ms |" in study.markdown(rows, ["ruf"], range(3))


def _springy_robot(tmp_path):
    """The bundled vss robot with a springy antenna: a hinge of 0.49 N m/rad on 1e-6 kg m^2, 700 rad/s,
    which an explicit spring cannot integrate at 5 ms (700 x 0.005 > 2) but can at 2 ms (1.4 < 2)."""
    from ovruf.sim.assets import model_path

    src = model_path("robots/vss/vss.xml").read_text()
    antenna = ('<body name="antenna" pos="0 0 0.05"><joint name="antenna" type="hinge" axis="0 0 1" '
               'stiffness="0.49" armature="1e-6" damping="0"/><geom type="capsule" fromto="0 0 0 0.02 0 0" '
               'size="0.002" mass="0.0001" contype="0" conaffinity="0"/></body>\n      <site name="imu"')
    path = tmp_path / "springy.xml"
    path.write_text(src.replace('<site name="imu"', antenna, 1))
    return path


def test_check_robot_checks_the_step_and_names_a_finer_one(tmp_path, capsys):
    assert main(["check-robot", "default", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["step_check"] == {"timestep": 0.002, "reference": 0.001, "seeds": 20, "diverged": 0,
                                     "disagree": summary["step_check"]["disagree"], "ok": True}
    assert summary["step_check"]["disagree"] <= 1
    springy = _springy_robot(tmp_path)
    assert main(["check-robot", str(springy), "--timestep", "0.005"]) == 1
    line = capsys.readouterr().out.splitlines()[-1]
    assert line.startswith("step check: 20 protocol trials of uvf at 5 ms and at 1 ms: 20 diverged at 5 ms")
    assert line.endswith("this robot needs a finer step: try --timestep 0.0025")
    assert main(["check-robot", "vss", "--no-step-check"]) == 0
    assert "step check" not in capsys.readouterr().out


@pytest.mark.slow  # 20 trials at 2 ms and at 1 ms again: 6 s of CPU
def test_the_finer_step_check_robot_names_is_fine(tmp_path, capsys):
    assert main(["check-robot", str(_springy_robot(tmp_path))]) == 0
    assert capsys.readouterr().out.splitlines()[-1].endswith(": fine")


def test_trials_that_diverge_say_what_may_cure_them(tmp_path, capsys):
    springy = _springy_robot(tmp_path)
    assert main(["trials", "--methods", "uvf", "--trials", "2", "--robot", str(springy),
                 "--timestep", "0.005",
                 "--out", str(tmp_path / "run"), "--no-logs"]) == 0
    err = capsys.readouterr().err
    assert "note: 2 trials diverged (MuJoCo: mjWARN_BADQACC" in err
    assert "a finer --timestep (0.0025, say) may cure it" in err


_QUIET_PROBE = """
import json, sys
import mujoco, numpy as np
from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.navigation import parse_method
specs = [TrialSpec(parse_method("uvf"), seed) for seed in range(2)]
records = run_trials(specs, robot={"robot": sys.argv[1], "timestep": 0.005}, threads=2)
# after the run MuJoCo's log is as it was: a NaN state warns on stderr and into MUJOCO_LOG.TXT
model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body>"
                                       "</worldbody></mujoco>")
data = mujoco.MjData(model)
data.qpos[0] = np.nan
mujoco.mj_step(model, data)
warnings = [r["warning"] for r in records]
# the Gymnasium env too, when gymnasium is installed
try:
    import gymnasium
    import ovruf.envs  # noqa: F401 - registers ovruf/Navigate-v0
except ImportError:
    gymnasium = None
if gymnasium is not None:
    env = gymnasium.make("ovruf/Navigate-v0", robot=sys.argv[1], timestep=0.005)
    env.reset(seed=0)
    for _ in range(2000):
        _, _, terminated, truncated, info = env.step(env.action_space.sample() * 0)
        if terminated or truncated:
            break
    warnings.append(info["record"]["warning"])
print(json.dumps(warnings))
"""


def test_diverging_trials_leave_mujocos_console_and_log_file_alone(tmp_path):
    # MuJoCo's default handler would print each trial's (and each env episode's) QACC warning and
    # append it to MUJOCO_LOG.TXT in the current directory; ovruf names them in the records instead,
    # and restores MuJoCo's log after
    import subprocess
    import sys

    springy = _springy_robot(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    done = subprocess.run([sys.executable, "-c", _QUIET_PROBE, str(springy)], cwd=work,
                          capture_output=True, text=True, check=True)
    import importlib.util

    said = json.loads(done.stdout)  # two trials, and the env's episode where gymnasium is installed
    assert said == ["mjWARN_BADQACC"] * (3 if importlib.util.find_spec("gymnasium") else 2)
    assert "QACC" not in done.stderr and done.stderr.count("WARNING: Nan, Inf or huge value in QPOS") == 1
    log = (work / "MUJOCO_LOG.TXT").read_text()
    assert "QPOS" in log and "QACC" not in log
