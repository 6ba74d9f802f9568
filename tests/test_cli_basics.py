"""What a user reaches for first: --version, provenance in run.json, progress bars only on a terminal
and when wanted, and a fixed scene that is not run (or reported) as if it were a sample."""

import io
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import ovruf
from ovruf.cli import main

REPO = Path(__file__).resolve().parent.parent


def test_version_names_ovruf_and_mujoco(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"ovruf {ovruf.__version__} (MuJoCo {mujoco.__version__})"


def _git_head():
    if not (REPO / ".git").exists():
        return None
    return subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True,
                          check=True).stdout.strip()


def test_run_json_records_provenance_once_per_run(tmp_path):
    out = tmp_path / "run"
    argv = ["trials", "--methods", "ruf", "--trials", "2", "--seed", "5", "--out", str(out), "--no-logs"]
    assert main(argv) == 0
    (prov,) = json.loads((out / "run.json").read_text())["provenance"]
    assert prov["ovruf_version"] == ovruf.__version__
    assert prov["mujoco_version"] == mujoco.__version__
    assert prov["python_version"] == platform.python_version()
    assert prov["platform"] == platform.platform()
    assert prov["cpu_count"] == os.cpu_count()
    assert prov["git_commit"] == _git_head()
    assert prov["seeds"] == {"start": 5, "count": 2}
    assert prov["trials"] == 2
    assert prov["command_line"] == "ovruf " + " ".join(argv)
    # a resumed run adds its own entry and keeps the first
    assert main([*argv[:-1], "--resume", "--no-logs", "--methods", "ruf,fruf"]) == 0
    history = json.loads((out / "run.json").read_text())["provenance"]
    assert [h["trials"] for h in history] == [2, 4] and history[0] == prov


class _Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.mark.parametrize("tty, flag, drawn", [(False, [], False), (True, [], True),
                                              (True, ["--no-progress"], False)])
def test_progress_bar_only_on_a_terminal_and_when_wanted(tmp_path, monkeypatch, tty, flag, drawn):
    err = _Terminal() if tty else io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    assert main(["trials", "--methods", "ruf", "--trials", "1", "--out", str(tmp_path / "o"), "--no-logs",
                 *flag]) == 0
    assert ("trial/s" in err.getvalue() or "1/1" in err.getvalue()) == drawn


@pytest.mark.parametrize("command", ["sweep", "render"])
def test_sweep_and_render_draw_their_bar_on_a_terminal_and_none_with_no_progress(tmp_path, monkeypatch,
                                                                                    command):
    # each run with a terminal for stderr: tqdm's bar, its unit per second, is there without the flag
    config = tmp_path / "sweep.toml"
    config.write_text('method = "ruf"\nseeds = {count = 1}\n[grid]\nR = [0.8]\n')
    argv = {"sweep": ["sweep", "--config", str(config)],
            "render": ["render", "--methods", "ruf", "--fps", "2", "--duration", "1", "--panel", "64x64"]}
    unit = {"sweep": "trial/s", "render": "frame/s"}[command]
    for flag, drawn in (([], True), (["--no-progress"], False)):
        err = _Terminal()
        monkeypatch.setattr(sys, "stderr", err)
        out = tmp_path / f"{command}{len(flag)}"
        target = [str(out) + ".mp4"] if command == "render" else [str(out)]
        assert main([*argv[command], "--out", *target, *flag]) == 0
        assert (unit in err.getvalue()) == drawn, (flag, err.getvalue()[-300:])


def test_a_fixed_scene_runs_once_and_reports_no_interval(tmp_path, capsys):
    out = tmp_path / "fixed"
    assert main(["trials", "--methods", "ruf,ovruf", "--scenario", "crossing", "--out", str(out),
                 "--no-logs"]) == 0
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert sorted(r["method"] for r in records) == ["ovruf", "ruf"]  # one trial per method
    printed = capsys.readouterr().out
    assert "interval" in printed and "95 % interval" not in printed


def test_repeats_of_a_fixed_scene_say_so_instead_of_intervals_and_p_values(tmp_path, capsys):
    out = tmp_path / "repeats"
    assert main(["trials", "--methods", "ruf,ovruf", "--scenario", "crossing", "--trials", "4",
                 "--out", str(out), "--no-logs"]) == 0
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert len(records) == 8
    md = (out / "summary.md").read_text()
    table = [line for line in md.splitlines() if line.startswith(("| ruf ", "| ovruf "))][:2]
    assert len(table) == 2 and all("4 identical" in row and "[" not in row for row in table)
    assert "no interval or paired test" in md
    assert "| A | B |" not in md  # no McNemar table: its p-value would be an artefact of repeats
    rows = {r.split(",")[0]: r.split(",") for r in (out / "summary.csv").read_text().splitlines()[1:]}
    header = (out / "summary.csv").read_text().splitlines()[0].split(",")
    assert rows["ruf"][header.index("success_ci_low")] == ""
    # a seeded run keeps its intervals and tests
    seeded = tmp_path / "seeded"
    assert main(["trials", "--methods", "ruf,ovruf", "--trials", "3", "--out", str(seeded), "--no-logs"]) == 0
    md = (seeded / "summary.md").read_text()
    assert "| A | B |" in md and "identical" not in md


# ---------------------------------------------------------------------------------------------------
# One writer per run directory

OVRUF = [sys.executable, "-m", "ovruf.cli"]


def _start_writer(out, seeds=40):
    cmd = [*OVRUF, "trials", "--methods", "ruf,ovruf", "--trials", str(seeds), "--opponents", "2",
           "--threads", "1", "--out", str(out), "--no-logs"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lock = out / ".ovruf.lock"
    import time

    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if lock.exists() and lock.read_text().strip() == str(proc.pid):
            return proc, cmd
        time.sleep(0.01)
    raise AssertionError(f"the first writer never took its lock: {proc.communicate()[1]}")


def test_a_second_writer_is_refused_and_the_first_keeps_every_record(tmp_path, capsys):
    out = tmp_path / "shared_out"
    proc, cmd = _start_writer(out)
    try:
        for extra in ([], ["--resume"]):
            assert main(["trials", "--methods", "ruf", "--trials", "2", "--out", str(out), "--no-logs",
                         *extra]) == 2
            err = capsys.readouterr().err
            assert f"PID {proc.pid}" in err and str(out) in err and len(err.strip().splitlines()) == 1
    finally:
        _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    pairs = [(r["method"], r["seed"]) for r in records]
    assert len(pairs) == len(set(pairs)) == 80


def test_a_killed_writer_leaves_no_stale_lock(tmp_path):
    import signal

    out = tmp_path / "killed_out"
    proc, cmd = _start_writer(out, seeds=4)  # killed at once: the resume below runs them all
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert (out / ".ovruf.lock").read_text().strip() == str(proc.pid)  # the file stays; its lock went
    assert main(["trials", "--methods", "ruf", "--trials", "1", "--out", str(out / "x"), "--no-logs"]) == 0
    assert main([*cmd[cmd.index("trials"):], "--resume"]) == 0


@pytest.mark.parametrize("argv", [["robots", "--json"], ["robots"], ["--help"]])
def test_a_reader_that_goes_away_is_no_traceback(argv):
    # `ovruf robots --json | head -c 10`: the pipe is closed before ovruf writes
    proc = subprocess.Popen([sys.executable, "-m", "ovruf.cli", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipe" not in err, err


def test_render_works_without_mujoco_gl_set(tmp_path):
    # MuJoCo picks its OpenGL backend when first imported, which every command does before it renders
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    out = tmp_path / "v.mp4"
    r = subprocess.run([sys.executable, "-m", "ovruf.cli", "render", "--methods", "ruf", "--fps", "2",
                        "--duration", "1", "--panel", "64x64", "--out", str(out), "--no-progress"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-1500:]
    # an H.264 video of 2 frames (1 s at 2 fps) of one 64 x 64 panel, which shows the field: not blank
    import imageio.v2 as imageio

    with imageio.get_reader(str(out), format="FFMPEG") as reader:
        assert reader.get_meta_data()["codec"] == "h264"
        frames = np.stack(list(reader.iter_data()))
    assert frames.shape == (2, 64, 64, 3) and frames.std() > 5
