"""`ovruf.engine.backends`: Ray gives the records and the log files of the local backend, streamed back.

Ray's start-up is slow, so the module starts ONE local instance of 2 CPUs (after a first test that
checks run_specs' own start-and-stop path, and that it listens on loopback only) and every Ray test
shares it. The trials are real MuJoCo protocol trials, a handful of them.
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import ovruf
from ovruf.cli import main
from ovruf.engine import backends
from ovruf.engine.backends import run_specs
from ovruf.engine.batch import TrialSpec
from ovruf.errors import UserError
from ovruf.navigation import parse_method

ray = pytest.importorskip("ray")  # the dev extra installs it; the "missing" case is simulated below


def specs():
    # two methods x three seeds: chunks of 2 then mix methods inside one Batch on a worker
    return [TrialSpec(parse_method(m), seed) for m in ("ovruf", "ruf:R=1.0") for seed in (0, 1, 2)]


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    logs = tmp_path_factory.mktemp("local") / "logs"
    arrived = []
    records = run_specs(specs(), log_dir=logs, on_record=arrived.append)
    return records, {Path(r["log"]).name: Path(r["log"]).read_bytes() for r in records}, arrived


def listening_sockets() -> list[tuple[str, str]]:
    """(process name, address) of every socket that this process and its descendants (a private Ray
    instance's GCS, raylet, workers and agents) listen on."""
    import psutil  # Ray ships it (ray/thirdparty_files, on the path once ray is imported)

    me = psutil.Process()
    found = []
    for proc in [me, *me.children(recursive=True)]:
        with contextlib.suppress(psutil.Error):  # a worker that ended meanwhile
            found += [(proc.name(), c.laddr.ip) for c in proc.net_connections(kind="inet")
                      if c.status == psutil.CONN_LISTEN]
    return found


def is_loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address.split("%")[0])
    return (getattr(ip, "ipv4_mapped", None) or ip).is_loopback  # ::ffff:127.0.0.1 on a dual socket


def test_a_private_ray_instance_gives_the_local_records_listens_on_loopback_only_and_is_stopped(local_run):
    expected, _, _ = local_run
    assert not ray.is_initialized()
    sockets = []

    def look(record):  # while the instance runs
        if not sockets:
            sockets.extend(listening_sockets())

    records = run_specs(specs(), backend="ray", threads=2, chunk_size=3, on_record=look)
    assert not ray.is_initialized()  # we started it, so we stopped it
    assert [{**r, "log": None} for r in expected] == records
    assert {"gcs_server", "raylet"} <= {name for name, _ in sockets}, sockets  # the instance was seen
    assert [(name, ip) for name, ip in sockets if not is_loopback(ip)] == []  # nothing on the network


def test_a_private_ray_instance_that_cannot_start_is_one_line_with_rays_cause(tmp_path, monkeypatch, capsys):
    # Ray keeps its sessions under $RAY_TMPDIR/ray: a file there is a directory Ray cannot create
    assert not ray.is_initialized()
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("RAY_TMPDIR", str(tmp_path / "file"))
    out = tmp_path / "run"
    assert main(["trials", "--methods", "ruf", "--trials", "1", "--backend", "ray", "--threads", "1",
                 "--out", str(out), "--no-logs"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("ovruf trials: error: --backend ray: the private Ray instance did not start "
                          "(NotADirectoryError: ")
    assert "--resume runs the rest" in err
    assert not ray.is_initialized() and (out / "trials.jsonl").read_text() == ""


@pytest.fixture(scope="module")
def ray_session():
    ray.init(address="local", num_cpus=2, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_records_and_logs_equal_local_ones_streamed_as_chunks_finish(ray_session, local_run, tmp_path):
    expected, expected_logs, _ = local_run
    logs = tmp_path / "logs"
    arrived, ticks = [], []
    records = run_specs(specs(), backend="ray", log_dir=logs, chunk_size=2, on_record=arrived.append,
                        progress=ticks.append)
    assert ray.is_initialized()  # the caller's session is left running
    # same records, in the order of the specs; each log path is where the local backend puts it
    for mine, theirs in zip(records, expected, strict=True):
        assert {**mine, "log": Path(mine["log"]).name} == {**theirs, "log": Path(theirs["log"]).name}
        assert Path(mine["log"]).parent == logs
    assert {p.name: p.read_bytes() for p in logs.iterdir()} == expected_logs  # byte for byte
    # on_record saw every record once, chunk by chunk (a chunk's two records side by side)
    assert sorted(json.dumps(r, sort_keys=True) for r in arrived) == sorted(
        json.dumps(r, sort_keys=True) for r in records)
    chunks = [{(r["method"], r["seed"]) for r in arrived[i:i + 2]} for i in range(0, 6, 2)]
    wanted = [{(s.method.label, s.seed) for s in specs()[i:i + 2]} for i in range(0, 6, 2)]
    assert sorted(map(sorted, chunks)) == sorted(map(sorted, wanted))
    assert ticks == [1] * 6


def test_a_sweep_on_ray_writes_the_records_of_a_local_sweep(ray_session, tmp_path):
    config = tmp_path / "s.toml"
    config.write_text('method = "ovruf"\nseeds = {start = 3, count = 2}\n[grid]\nR = [0.7, 0.9]\n',
                      encoding="utf-8")
    for backend in ("local", "ray"):
        assert main(["sweep", "--config", str(config), "--out", str(tmp_path / backend),
                     "--backend", backend, "--logs"]) == 0
    local, remote = ([json.loads(line) for line in (tmp_path / b / "sweep.jsonl").read_text().splitlines()]
                     for b in ("local", "ray"))
    key = lambda r: (r["method"], r["seed"])  # noqa: E731
    for r in local + remote:  # relative to each run's own --out: the same text
        assert r["log"] == f"logs/{Path(r['log']).name}"
    assert len(remote) == 4 and sorted(remote, key=key) == sorted(local, key=key)
    assert (tmp_path / "ray" / "summary.csv").read_text() == (tmp_path / "local" / "summary.csv").read_text()
    logs = {b: {p.name: p.read_bytes() for p in (tmp_path / b / "logs").iterdir()} for b in ("local", "ray")}
    assert len(logs["ray"]) == 4 and logs["ray"] == logs["local"]


def test_reactive_opponents_on_ray_give_the_local_records_and_logs(ray_session, tmp_path):
    # pursue and orca, whose opponents react to the robot each step (orca through a pyrvo simulator per
    # trial and draws of PCG64([seed, 1])): chunks of 3 split a behaviour's trials between workers
    reactive = [TrialSpec(parse_method(m), seed, None, behavior)
                for behavior in ("pursue", "orca") for seed in (4, 5) for m in ("ovruf", "orca")]
    local = run_specs(reactive, log_dir=tmp_path / "local")
    remote = run_specs(reactive, backend="ray", log_dir=tmp_path / "ray", chunk_size=3)
    strip = lambda records: [{**r, "log": Path(r["log"]).name} for r in records]  # noqa: E731
    assert strip(remote) == strip(local)
    assert {r["opponent_behavior"] for r in remote} == {"pursue", "orca"}
    for mine, theirs in zip(remote, local, strict=True):  # array by array (a zip stamps its write time)
        with np.load(mine["log"]) as a, np.load(theirs["log"]) as b:
            assert a.files == b.files and all(np.array_equal(a[k], b[k]) for k in a.files)


def test_trials_on_ray_write_the_trials_jsonl_of_local(ray_session, tmp_path):
    for backend in ("local", "ray"):
        assert main(["trials", "--methods", "ruf,ovruf", "--trials", "2", "--seed", "7", "--no-logs",
                     "--out", str(tmp_path / backend), "--backend", backend]) == 0
    local, remote = (sorted((tmp_path / b / "trials.jsonl").read_text().splitlines())
                     for b in ("local", "ray"))
    assert len(remote) == 4 and remote == local


def test_a_bundled_robot_name_resolves_on_the_workers(ray_session):
    # the name travels, not a path: each worker finds the robot in its own installed package
    local = run_specs(specs()[:2], robot={"robot": "vss"})
    remote = run_specs(specs()[:2], backend="ray", robot={"robot": "vss"}, chunk_size=1)
    assert remote == local and [r["robot"] for r in remote] == ["vss", "vss"]


def test_an_unreachable_address_is_a_short_error_at_once(tmp_path, capsys):
    start = time.monotonic()
    with pytest.raises(UserError, match=r"--address: no Ray cluster reachable at 127\.0\.0\.1:1"):
        run_specs(specs()[:1], backend="ray", address="127.0.0.1:1")
    config = tmp_path / "s.toml"
    config.write_text('method = "ovruf"\nseeds = {count = 1}\n[grid]\nR = [0.9]\n', encoding="utf-8")
    code = main(["sweep", "--config", str(config), "--out", str(tmp_path / "o"), "--backend", "ray",
                 "--address", "127.0.0.1:1"])
    assert code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "127.0.0.1:1" in err and "--address" in err
    assert time.monotonic() - start < 30  # Ray's own retries would take minutes
    with pytest.raises(UserError, match="HOST:PORT"):
        backends.check_address("nowhere")


def test_a_missing_ray_says_how_to_install_it(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    with pytest.raises(UserError, match=r'pip install "ovruf\[ray\]"'):
        run_specs(specs()[:1], backend="ray")
    config = tmp_path / "s.toml"
    config.write_text('method = "ovruf"\nseeds = {count = 1}\n[grid]\nR = [0.9]\n', encoding="utf-8")
    assert main(["sweep", "--config", str(config), "--out", str(tmp_path / "o"), "--backend", "ray"]) == 2
    err = capsys.readouterr().err
    assert 'pip install "ovruf[ray]"' in err and "Traceback" not in err


def test_bad_backend_arguments_are_user_errors():
    with pytest.raises(UserError, match="--backend"):
        run_specs([], backend="spark")
    with pytest.raises(UserError, match="--address"):
        run_specs([], backend="local", address="auto")
    with pytest.raises(UserError, match="--threads"):
        run_specs([], threads=0)
    with pytest.raises(UserError, match="retries: only meaningful with backend='ray'"):
        ovruf.run("ruf", seeds=[0], retries=0)


@pytest.mark.parametrize("flags, words", [
    (["--threads", "0"], "--threads: must be at least 1, got 0"),
    (["--address", "auto"], "--address: only meaningful with --backend ray"),
    (["--retries", "2"], "--retries: only meaningful with --backend ray"),
])
@pytest.mark.parametrize("command", ["trials", "reproduce", "sweep"])
def test_every_command_checks_the_backend_flags_before_writing(tmp_path, capsys, command, flags, words):
    # one check (backends.check_options) for every command that runs trials
    out = tmp_path / "out"
    argv = [command, "--out", str(out), *flags]
    if command == "trials":
        argv += ["--methods", "ruf"]
    if command == "sweep":
        config = tmp_path / "s.toml"
        config.write_text('method = "ruf"\nseeds = {count = 1}\n[grid]\nR = [0.9]\n', encoding="utf-8")
        argv += ["--config", str(config)]
    assert main(argv) == 2
    assert capsys.readouterr().err == f"ovruf {command}: error: {words}\n"
    assert not out.exists()


CRASH_PLUGIN = '''
import os

import ovruf


def crash(obs, params):
    os._exit(7)  # the worker process dies, as on a node lost or killed for memory


ovruf.register_method("crash", crash, summary="kills the worker it runs in")
'''


# a second private Ray instance, in a subprocess, that loses its workers: the longest test here
@pytest.mark.slow
def test_a_chunk_whose_worker_dies_after_its_retries_is_one_line_and_ray_keeps_off_stdout(tmp_path):
    plugin = tmp_path / "crash.py"
    plugin.write_text(CRASH_PLUGIN)
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "ovruf.cli", "trials", "--plugin", str(plugin), "--methods",
                        "crash", "--trials", "2", "--backend", "ray", "--threads", "2", "--retries", "0",
                        "--out", str(out), "--no-logs"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr[-2000:]
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("ovruf trials: error: --backend ray: a chunk of") and "after 0 retries" in last
    assert "WorkerCrashedError" in last and "Traceback" not in r.stderr
    assert "raylet" not in r.stdout and "worker died" not in r.stdout.lower()
    assert (out / "trials.jsonl").read_text() == ""  # nothing finished, nothing claimed


def test_retries_must_be_a_count(capsys):
    assert main(["trials", "--methods", "ruf", "--retries", "-1", "--backend", "ray"]) == 2
    assert "--retries: must be an integer >= 0" in capsys.readouterr().err
