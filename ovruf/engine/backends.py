"""Where trials run: in this process (`local`) or as Ray tasks on one machine or a cluster (`ray`).

Both backends give the same records for the same specs, because a record depends only on (method,
parameters, seed, robot), never on the batch it ran in. The Ray backend sends the specs out in chunks,
each chunk one `engine.run_trials` call (one lock-stepped `mujoco.batch.Batch`) on a worker, and hands
each record to `on_record` as its chunk comes back, so `trials.jsonl` is appended exactly as it is
locally and `--resume` works the same way.

Logs travel back with the records and the driver writes them: on a real cluster the workers' disks
are not ours, so only the driver's `log_dir` is known to exist. Plugins travel out with each chunk
(ovruf.util.plugins.loaded(): a file's source, a module's name), and the worker loads them before it
unpickles the chunk's specs, whose parameters may be a plugin's dataclass.

`ray` is an optional extra and is imported only when the Ray backend is asked for.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import pickle
import socket
import sys
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from ovruf.engine import batch as engine
from ovruf.errors import UserError, quote
from ovruf.util import plugins
from ovruf.util.atomic import atomic_path

BACKENDS = ("local", "ray")

# Chunks bound how many trials share one Batch on a worker; more chunks than CPUs keep every CPU busy
# to the end and let records stream back while others still run.
MAX_CHUNK = 64
# threads of a batch or CPUs of a private Ray instance: MuJoCo's pool takes a C int, and past the
# largest machines' core counts more threads only switch
MAX_THREADS = 1024
DEFAULT_RETRIES = 1  # reruns of a chunk whose worker died (a node lost, memory), before giving up
CHUNKS_PER_CPU = 2

LOOPBACK = "127.0.0.1"  # a private Ray instance's address: nothing off this machine can reach it

# A refused or silent address should fail in seconds, not after Ray's own minute-long retries.
CONNECT_TIMEOUT_S = 3.0

_RAY_MISSING = 'the Ray backend needs the ray package: pip install "ovruf[ray]"'


def run_specs(
    specs: Iterable,
    backend: str = "local",
    address: str | None = None,
    threads: int | None = None,
    robot=None,
    log_dir=None,
    on_record: Callable[[dict], None] | None = None,
    chunk_size: int | None = None,
    progress=None,
    retries: int | None = None,
) -> list[dict]:
    """Run every spec and return the records in the order of `specs`.

    `on_record(record)` is called once per finished trial, as it arrives, then `progress(1)` (a tqdm
    bar's `update` fits, as for `engine.run_trials`, and so does the bar itself).

    With `backend="ray"`, `address=None` starts a private Ray instance of `threads` (default: all) CPUs
    and stops it at the end; `"auto"` or `"host:port"` joins a running cluster, which is left running,
    as is a Ray session the caller opened already. Each chunk of `chunk_size` specs (default: enough
    chunks for two per CPU, at most 64 specs each) is one task of one CPU, which Ray runs again up to
    `retries` times (None: DEFAULT_RETRIES) when its worker dies.
    """
    specs = list(specs)
    check_options(backend, threads, address, retries)
    if chunk_size is not None and chunk_size < 1:
        raise UserError(f"chunk size: must be at least 1, got {chunk_size}")
    if backend == "local":
        return _run_local(specs, threads, robot, log_dir, _deliver(on_record, progress))
    # Ray's own reports (a worker died, a task is retried) are printed on stdout, where they would mix
    # with the command's results: they go to stderr while it runs
    with contextlib.redirect_stdout(sys.stderr):
        return _run_ray(specs, address, threads, robot, log_dir, _deliver(on_record, progress), chunk_size,
                        retries)


def add_retries_flag(parser) -> None:
    # None unless given, so that --retries with the local backend is refused rather than ignored
    parser.add_argument("--retries", type=int, default=None, metavar="N",
                        help="with --backend ray: how often Ray reruns a chunk of trials whose worker died "
                        f"(default {DEFAULT_RETRIES}); then the run stops, keeping the finished records")


def check_options(backend: str, threads: int | None, address: str | None,
                  retries: int | None = None, flag: str = "--") -> None:
    """The --backend, --threads, --address and --retries flags, as UserErrors; the commands call it
    before they write anything, and run_specs again for callers that come straight here. `flag`
    prefixes the names in messages ("": the keyword arguments of ovruf.run). An address or retries
    (None: not given) with the local backend is refused: a run that ignored them would not be the
    run asked for."""
    if retries is not None and (isinstance(retries, bool) or not isinstance(retries, int) or retries < 0):
        raise UserError(f"{flag}retries: must be an integer >= 0, got {quote(retries)}")
    if backend not in BACKENDS:
        raise UserError(f"{flag}backend: unknown backend {quote(backend)}; choose one of "
                        f"{', '.join(BACKENDS)}")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
        raise UserError(f"{flag}threads: must be at least 1, got {quote(threads)}")
    if threads is not None and threads > MAX_THREADS:
        raise UserError(f"{flag}threads: must be at most {MAX_THREADS}, got {quote(threads)}")
    ray = "--backend ray" if flag else "backend='ray'"
    if backend == "local" and address is not None:
        raise UserError(f"{flag}address: only meaningful with {ray}")
    if backend == "local" and retries is not None:
        raise UserError(f"{flag}retries: only meaningful with {ray}")


def _deliver(on_record, progress):
    step = getattr(progress, "update", progress)  # a tqdm bar itself, or a callable such as bar.update

    def deliver(record):
        if on_record is not None:
            on_record(record)
        if step is not None:
            step(1)

    return deliver


def _run_local(specs, threads, robot, log_dir, deliver):
    if not specs:
        return []
    return engine.run_trials(specs, robot=robot, threads=threads, log_dir=log_dir, on_record=deliver)


# ---------------------------------------------------------------------------------------------- Ray


def import_ray():
    """The `ray` module, or a UserError that says how to install it."""
    try:
        import ray
    except ImportError as exc:
        raise UserError(_RAY_MISSING) from exc
    return ray


def check_address(address: str) -> None:
    """Fail fast, with a UserError, when nothing listens at a `host:port` (or `ray://host:port`)."""
    if address == "auto":
        return
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit():
        raise UserError(f"--address: expected auto or HOST:PORT, got {quote(address)}")
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise UserError(f"--address: no Ray cluster reachable at {address} ({reason})") from None


def _connect(ray, address, threads):
    """Start or join Ray; returns True when we started it (and must stop it)."""
    quiet = dict(logging_level=logging.ERROR, log_to_driver=False)
    if address is not None:
        check_address(address)
    if ray.is_initialized():
        return False  # the caller's own Ray session (a script, a notebook): use it, leave it running
    if address is None:
        _start_private(ray, threads, quiet)
        return True
    try:
        ray.init(address=address, **quiet)
    except (ConnectionError, TimeoutError, RuntimeError, ValueError) as exc:
        if address == "auto" and isinstance(exc, ConnectionError):
            raise UserError("--address auto: no running Ray cluster found from this machine; start one "
                            "with `ray start --head`, or give HOST:PORT") from None
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        hint = ""
        if address != "auto" and os.environ.get("RAY_AUTH_MODE") is None:
            # Ray >= 2.59 starts clusters with token authentication, but never sends a token to an
            # explicit address unless told to.
            hint = "; if the cluster uses token authentication, set RAY_AUTH_MODE=token here as well"
        raise UserError(f"--address: could not join the Ray cluster at {address}: {first}{hint}") from None
    return False


@contextlib.contextmanager
def _loopback_node(ray):
    """Ray's servers (GCS, raylet, object manager, workers, runtime-env agent) listen on the node's IP
    address, and ray.init turns a loopback _node_ip_address into the machine's network address,
    unless Ray clusters are off, as RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 turns them off (read once,
    when ray is imported): off for the start of a private instance only, since a driver that joins a
    cluster must be reachable from the other nodes."""
    constants = getattr(getattr(ray, "_private", None), "ray_constants", None)
    if constants is None or not hasattr(constants, "ENABLE_RAY_CLUSTER"):
        yield  # another Ray: _start_private checks the address it got
        return
    before = constants.ENABLE_RAY_CLUSTER
    constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        constants.ENABLE_RAY_CLUSTER = before


def _start_private(ray, threads, quiet) -> None:
    """Start this run's own Ray instance, reachable from this machine only (every server on
    127.0.0.1, no dashboard), or a UserError with Ray's cause: a temporary directory that cannot be
    written, a machine too loaded for Ray's start-up deadline. Ray raises any kind of exception for
    these (even a bare Exception), and an OSError would otherwise read as a record that could not be
    written."""
    try:
        with _loopback_node(ray):
            # "local": a new instance even if RAY_ADDRESS or a `ray start` on this machine names another
            ray.init(address="local", num_cpus=threads or os.cpu_count(), include_dashboard=False,
                     dashboard_host=LOOPBACK, _node_ip_address=LOOPBACK, **quiet)
        node = ray.util.get_node_ip_address()
        if node != LOOPBACK:  # fail closed: a Ray that ignored us must not serve the network
            raise RuntimeError(f"Ray listens on {node}, not {LOOPBACK}; join a cluster with --address")
    except Exception as exc:  # whatever Ray raised: the user gets its cause, in one line
        with contextlib.suppress(Exception):
            ray.shutdown()  # whatever part of the instance did start
        text = " ".join(str(exc).split()) or "no message"
        raise UserError(f"--backend ray: the private Ray instance did not start ({type(exc).__name__}: "
                        f"{text[:200]}); the finished records are kept, and --resume runs the rest once "
                        "Ray starts (or use --backend local)") from None


def _chunk_size(n_specs, cluster_cpus):
    per_cpu = math.ceil(n_specs / max(1, CHUNKS_PER_CPU * cluster_cpus))
    return max(1, min(MAX_CHUNK, per_cpu))


def _run_chunk(specs_pickle, robot, want_logs, plugin_list=()):
    """One Ray task: run the pickled specs as one engine call on this worker; return records and log
    bytes.

    The driver's plugins are loaded first (a file from the source it sent), so that the specs'
    methods and parameters exist here. Logs are written to a private temporary directory and
    returned as bytes, so that the driver writes files identical to the local backend's. A UserError
    comes back as a value, so that its short message, not a remote traceback, reaches the user.
    """
    try:
        plugins.load_all(plugin_list)
        try:
            specs = pickle.loads(specs_pickle)
        except (AttributeError, ImportError) as exc:
            return {"error": f"--backend ray: a worker cannot rebuild the trials' methods ({exc}); a method "
                    "or parameter class defined in a script or notebook must come from a plugin file "
                    "(--plugin FILE.py) or an installed package to reach the workers"}
        with tempfile.TemporaryDirectory(prefix="ovruf-chunk-") as tmp:
            records = engine.run_trials(
                specs, robot=robot, threads=1, log_dir=tmp if want_logs else None
            )
            logs = []
            for record in records:
                path = record.get("log")
                if path:
                    logs.append((str(Path(path).relative_to(tmp)), Path(path).read_bytes()))
                else:
                    logs.append(None)
    except UserError as exc:
        return {"error": str(exc)}
    return {"records": records, "logs": logs}


def _chunk_failure(exc: Exception, n: int, retries: int) -> str:
    """The one line a user gets for a chunk Ray gave up on."""
    text = " ".join(str(exc).split())
    if "No module named 'ovruf'" in text:
        return ("--backend ray: a worker of the cluster has no ovruf (No module named 'ovruf'); install "
                "the same ovruf on every node")
    tries = f"{retries} retr{'y' if retries == 1 else 'ies'}"
    return (f"--backend ray: a chunk of {n} trials failed on its worker after {tries} "
            f"({type(exc).__name__}: {text[:160]}); the finished records are kept, --resume runs the "
            "rest, and --retries sets how often Ray tries again")


def _run_ray(specs, address, threads, robot, log_dir, deliver, chunk_size, retries=None):
    retries = DEFAULT_RETRIES if retries is None else retries
    ray = import_ray()
    if not specs:
        return []
    started = _connect(ray, address, threads)
    pending = []
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        size = chunk_size or _chunk_size(len(specs), cpus)
        task = ray.remote(num_cpus=1, max_retries=retries)(_run_chunk)
        want_logs = log_dir is not None
        loaded = plugins.loaded()
        starts = {}
        for start in range(0, len(specs), size):
            chunk = pickle.dumps(specs[start : start + size])
            ref = task.remote(chunk, robot, want_logs, loaded)
            starts[ref] = start
            pending.append(ref)
        results: list[dict | None] = [None] * len(specs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    reply = ray.get(ref)
                except ray.exceptions.RayError as exc:  # a worker that died, or a task that raised
                    n = min(size, len(specs) - starts[ref])
                    raise UserError(_chunk_failure(exc, n, retries)) from None
                if "error" in reply:
                    raise UserError(reply["error"])
                start = starts[ref]
                for offset, (record, log) in enumerate(zip(reply["records"], reply["logs"], strict=True)):
                    if log is not None:
                        record["log"] = _write_log(log_dir, *log)
                    results[start + offset] = record
                    deliver(record)
        return results
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


def _write_log(log_dir, relative, data):
    """Write one returned log under `log_dir` and return the path the local backend would record."""
    path = Path(log_dir) / relative
    with atomic_path(path, "trial log") as tmp:
        tmp.write_bytes(data)
    return str(path)
