"""Golden records and logs: the six built-in methods on 32 protocol seeds (192 trials).

Two files, neither ever rewritten to suit a machine:

- golden/protocol.json.gz, from the golden machine (the engine as it was before the Task seam):
  every record field as its exact JSON repr, every log array as a SHA-256 of its dtype, shape and
  bytes, the log's meta (its scene as a SHA-256 of its JSON).
- golden/protocol_logs.npz, the values behind the digests of the float log arrays that rounding
  touches (LOGGED) and of the scenes, and the records, as another machine gave them: its `writer`
  entry names that machine (CPU, SIMD flags, MuJoCo, numpy, numba). Where its digests equal
  protocol.json.gz's, its values are the golden machine's own.

The physics and the controller repeat bit for bit on one CPU type with one MuJoCo, but another CPU
(numpy's and libm's SIMD paths) or another MuJoCo moves the last bits of the trajectories, and of a
scene's opponent velocities (numpy's trig draws them). So there are two tests over one run of the
trials:

- test_what_carries_over_to_any_machine: outcomes, steps, time_to_goal, case shares, every string
  and integer, the case and obstacle sequences, the time, start and target arrays and the log's meta
  but its scene equal protocol.json.gz exactly; every other float field within RTOL of
  protocol.json.gz's, and every LOGGED array and the scene's floats within RTOL of
  protocol_logs.npz's values, as |mine - theirs| <= RTOL * max(|theirs|, 1) element by element
  (relative, and absolute below 1 in the field's SI unit: a straight run's yaw rate is 1e-9 rad/s of
  round-off whose digits carry nothing). A trial that ends in a contact is held to CONTACT_RTOL in
  its records' floats and its logs' last CONTACT_ROWS rows, where MuJoCo's solver, stopping at its
  tolerance, separates the bodies. It warns with the worst deviations it found, so `pytest -q` shows
  them in the warnings summary.
- test_bit_for_bit_on_a_machine_that_wrote_a_golden_file: the run equals protocol.json.gz in every
  field and digest, or protocol_logs.npz in every record and value. On the machine the logs file names
  a difference fails; on any other machine it is reported (a warning and a skip), not failed.

Fields and meta keys the golden file lacks (added later) are not compared; nor is anything that names
a file of this checkout (the log path, the robot path).

    python tests/test_golden.py --write   # write whichever golden file is missing, never overwrite one
"""

from __future__ import annotations

import gzip
import hashlib
import io
import json
import math
import platform
import sys
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
GOLDEN = HERE / "golden" / "protocol.json.gz"
LOGS = HERE / "golden" / "protocol_logs.npz"
METHODS = ("ruf", "fruf", "ovruf", "apf", "uvf", "orca")
SEEDS = range(32)
# what names a file of this checkout, not a result
UNCOMPARED = {"log", "robot"}
# the float log arrays whose last bits follow the CPU and MuJoCo: compared by value, to RTOL
LOGGED = ("robot_pose", "opp_pos", "opp_vel", "F", "omega", "power")
# float record fields that count steps or are set, not measured: exact on any machine
EXACT_FLOATS = {"time_to_goal", "sim_time", "timestep"}
# measured worst: 5.3e-15 (records, an AMD EPYC without AVX-512 against the golden machine); logs
# 5e-13 with numpy's, glibc's and numba's AVX2 and FMA code switched off, 1e-12 on MuJoCo 4.0.1
# against 4.2.0 (power). 1e-10 leaves room for CPUs further apart and still catches a change of behaviour
RTOL = 1e-10
# A trial that ends in a contact ends in the step where MuJoCo's solver first pushes the bodies apart,
# and its iterations stop at a tolerance (opt.tolerance, 1e-8), so how many run there follows the last
# bits: that step's velocities and torques agree only to about 1e-5, and the sums over the trial to
# about 1e-7 (worst of 1740 trials of `ovruf reproduce`, MuJoCo 4.0.1 against 4.2.0: omega 6.1e-5 in
# the last row, turning_effort 1.4e-7, ovruf seed 72). So the last CONTACT_ROWS rows of its logs and
# its records' floats are held to CONTACT_RTOL; every row before agreed to 1e-12.
CONTACT_OUTCOMES = {"collision", "wall"}
CONTACT_ROWS = 2
CONTACT_RTOL = 1e-3
# the MuJoCo releases the golden trials ran on (tests/test_golden.py, outcomes and times exact)
TESTED_MUJOCO = ("4.0.1", "4.1.0", "4.2.0")


class GoldenDeviation(UserWarning):
    """How far this machine's golden trials are from the golden files (shown by pytest -q)."""


def _digest(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())
    return h.hexdigest()


def _trial(record: dict) -> dict:
    """One trial's golden entry: its record's fields, each log array's digest, the log's meta; and,
    kept in memory only, the LOGGED arrays' values and the scene."""
    log = np.load(record["log"])
    meta = json.loads(str(log["meta"]))
    return {
        "record": {k: v for k, v in record.items() if k not in UNCOMPARED},
        "arrays": {k: _digest(log[k]) for k in sorted(log.files) if k != "meta"},
        # the scene is the seed's protocol scene, long and the same for the six methods: its digest
        "meta": {k: _digest_json(v) if k == "scenario" else v for k, v in meta.items()
                 if k not in UNCOMPARED},
        "values": {k: log[k] for k in LOGGED if k in log.files},
        "scene": meta.get("scenario"),
    }


def _digest_json(x) -> str:
    return hashlib.sha256(_line(x).encode()).hexdigest()


def run_golden(log_dir: Path) -> list[dict]:
    from ovruf.engine.batch import TrialSpec, run_trials
    from ovruf.navigation import parse_method

    specs = [TrialSpec(parse_method(m), seed) for seed in SEEDS for m in METHODS]
    return [_trial(r) for r in run_trials(specs, log_dir=log_dir)]


def _line(x) -> str:
    return json.dumps(x, sort_keys=True, allow_nan=True)


def machine() -> dict:
    """What decides the last bits: the CPU (model and SIMD flags) and the numerical libraries."""
    import mujoco
    import numba

    cpu, flags = platform.processor(), []
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        fields = dict(line.split(":", 1) for line in cpuinfo.read_text().splitlines() if ":" in line)
        fields = {k.strip(): v.strip() for k, v in fields.items()}
        cpu = fields.get("model name", cpu)
        simd = ("sse", "ssse", "avx", "fma")
        flags = sorted(f for f in fields.get("flags", "").split() if f.startswith(simd))
    return {"cpu": cpu, "simd": flags, "arch": platform.machine(), "mujoco": mujoco.__version__,
            "numpy": np.__version__, "numba": numba.__version__}


def _shuffled(arrays: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The arrays' float64 bytes grouped by significance: sign, exponent and leading mantissa bytes
    repeat along a trajectory, so zlib packs the 18.9 MB of logs into about 5 MB instead of 8.5."""
    flat = np.concatenate([np.asarray(a, "<f8").ravel() for a in arrays])
    return flat.view(np.uint8).reshape(-1, 8).T.copy(), np.array([a.shape for a in arrays])


def _unshuffled(data: np.ndarray, shapes: np.ndarray) -> list[np.ndarray]:
    flat = data.T.copy().view("<f8").ravel()
    ends = np.cumsum(np.prod(shapes, axis=1))
    return [part.reshape(shape) for part, shape in zip(np.split(flat, ends[:-1]), shapes, strict=True)]


def load_logs() -> tuple[dict, list[dict], list[dict], list[dict]]:
    """protocol_logs.npz: its writer, its records, each trial's LOGGED arrays and its scene."""
    with np.load(LOGS) as f:
        columns = {k: _unshuffled(f[k], f[f"{k}_shapes"]) for k in LOGGED}
        writer, records, scenes = (json.loads(str(f[k])) for k in ("writer", "records", "scenes"))
    values = [{k: columns[k][i] for k in LOGGED} for i in range(len(records))]
    return writer, records, values, scenes


def deviation(mine, theirs) -> float:
    """The largest |mine - theirs| / max(|theirs|, 1) over the elements; equal values (NaN and NaN
    too) deviate by 0, a mismatch of shape or of a non-finite value by inf."""
    a, b = np.asarray(mine, dtype=float), np.asarray(theirs, dtype=float)
    if a.shape != b.shape:
        return math.inf
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    with np.errstate(invalid="ignore", over="ignore"):
        d = np.where(same, 0.0, np.abs(a - b) / np.maximum(np.abs(b), 1.0))
    return float(np.nan_to_num(d, nan=math.inf).max(initial=0.0))


def _floats_apart(x) -> tuple[str, list[float]]:
    """x's JSON with every float set to 0.0, to compare exactly, and its floats in order, to RTOL."""
    floats = []

    def strip(v):
        if isinstance(v, float):
            floats.append(v)
            return 0.0
        if isinstance(v, dict):
            return {k: strip(u) for k, u in v.items()}
        return [strip(u) for u in v] if isinstance(v, list) else v

    return _line(strip(x)), floats


def _near(key: str, value) -> bool:
    return isinstance(value, float) and key not in EXACT_FLOATS


@pytest.fixture(scope="module")
def golden_run(tmp_path_factory) -> list[dict]:
    return run_golden(tmp_path_factory.mktemp("golden"))


def _golden() -> dict:
    golden = json.loads(gzip.decompress(GOLDEN.read_bytes()))
    assert golden["methods"] == list(METHODS) and golden["seeds"] == list(SEEDS)
    return golden


def test_what_carries_over_to_any_machine(golden_run):
    golden, (writer, their_records, their_values, their_scenes) = _golden(), load_logs()
    assert len(golden_run) == len(golden["trials"]) == len(their_records) == len(METHODS) * len(SEEDS)
    worst = {"records": (0.0, "-"), "logs": (0.0, "-"), "contact": (0.0, "-")}

    def within(part, where, key, mine, theirs, tol=RTOL):
        d = deviation(mine, theirs)
        assert d <= tol, f"{where}: {key} deviates by {d:.3g} (> {tol:g}): {mine!r} against {theirs!r}"
        if part and d > worst[part][0]:
            worst[part] = (d, f"{key}, {where}")

    bits_kept = 0
    for mine, theirs, logs_record, logs_values, logs_scene in zip(
            golden_run, golden["trials"], their_records, their_values, their_scenes, strict=True):
        where = f"{theirs['record']['method']} seed {theirs['record']['seed']}"
        contact = theirs["record"]["outcome"] in CONTACT_OUTCOMES
        record_tol = CONTACT_RTOL if contact else RTOL
        # the logs file is of these trials: its records agree with the golden ones as any machine's must
        for key, value in theirs["record"].items():
            assert key in mine["record"], f"{where}: record lost {key}"
            for part, record in (("contact" if contact else "records", mine["record"]), (None, logs_record)):
                if _near(key, value):
                    within(part, where, key, record[key], value, record_tol)
                else:
                    assert _line(record[key]) == _line(value), f"{where}: record {key}"
        for key, digest in theirs["arrays"].items():
            assert key in mine["arrays"], f"{where}: log lost {key}"
            if key in LOGGED:
                bits_kept += _digest(logs_values[key]) == digest
                ours, theirs_ = mine["values"][key], logs_values[key]
                if contact:
                    within("contact", where, key, ours[-CONTACT_ROWS:], theirs_[-CONTACT_ROWS:], CONTACT_RTOL)
                    ours, theirs_ = ours[:-CONTACT_ROWS], theirs_[:-CONTACT_ROWS]
                within("logs", where, key, ours, theirs_)
            else:
                assert mine["arrays"][key] == digest, f"{where}: log {key}"
        for key, value in theirs["meta"].items():
            assert key in mine["meta"], f"{where}: meta lost {key}"
            if key == "scenario":
                assert _digest_json(logs_scene) == value, f"{where}: {LOGS.name} has another scene"
                (shape, floats), (their_shape, their_floats) = map(_floats_apart, (mine["scene"], logs_scene))
                assert shape == their_shape, f"{where}: meta {key}"
                within("logs", where, "scene", floats, their_floats)
            else:
                assert _line(mine["meta"][key]) == _line(value), f"{where}: meta {key}"
    here = machine()
    warnings.warn(GoldenDeviation(
        f"golden trials on {here['cpu']}, MuJoCo {here['mujoco']}: outcomes, steps, cases and times exact; "
        f"worst deviation {worst['records'][0]:.2g} ({worst['records'][1]}) from protocol.json.gz's "
        f"records, {worst['logs'][0]:.2g} ({worst['logs'][1]}) from protocol_logs.npz's logs and scenes "
        f"(written on {writer['machine']['cpu']}, MuJoCo {writer['machine']['mujoco']}; "
        f"{bits_kept} of {len(LOGGED) * len(golden_run)} of its arrays are the golden machine's bits); "
        f"tolerance {RTOL:g}; where a trial ends in a contact, its records and last {CONTACT_ROWS} rows "
        f"{worst['contact'][0]:.2g} ({worst['contact'][1]}), tolerance {CONTACT_RTOL:g}"), stacklevel=1)
    # not vacuous: the golden trials differ from each other and end in more than one way
    outcomes = {t["record"]["outcome"] for t in golden["trials"]}
    assert {"success", "collision"} <= outcomes
    for m in METHODS:
        paths = {t["arrays"]["robot_pose"] for t in golden["trials"] if t["record"]["name"] == m}
        assert len(paths) == len(SEEDS), m


def _bits_off(golden_run: list[dict], golden: dict, records=None, values=None) -> list[str]:
    """What of the run is not bit-identical to protocol.json.gz, or with records and values given, to
    protocol_logs.npz (its LOGGED arrays by value, the rest still by protocol.json.gz's digests)."""
    off = []
    for i, (mine, theirs) in enumerate(zip(golden_run, golden["trials"], strict=True)):
        where = f"{theirs['record']['method']} seed {theirs['record']['seed']}"
        record = theirs["record"] if records is None else records[i]
        off += [f"{where}: {key}" for key, value in record.items()
                if _line(mine["record"].get(key)) != _line(value)]
        for key, digest in theirs["arrays"].items():
            if values is not None and key in LOGGED:
                digest = _digest(values[i][key])
            off += [f"{where}: log {key}"] * (mine["arrays"].get(key) != digest)
        off += [f"{where}: meta {key}" for key, value in theirs["meta"].items()
                if _line(mine["meta"].get(key)) != _line(value)]
    return off


def test_bit_for_bit_on_a_machine_that_wrote_a_golden_file(golden_run):
    golden = _golden()
    off_golden = _bits_off(golden_run, golden)
    if not off_golden:
        return  # the golden machine's bits
    writer, records, values, _ = load_logs()
    off_logs = _bits_off(golden_run, golden, records, values)
    if not off_logs:
        return  # the bits of the machine that wrote protocol_logs.npz
    here = machine()
    assert here != writer["machine"], (
        f"this machine is the one that wrote {LOGS.name}, and yet {len(off_logs)} fields differ from it, "
        f"first {off_logs[0]}")
    theirs = writer["machine"]
    differs = ", ".join(f"{k} {here[k]} (not {theirs.get(k)})" for k in here if here[k] != theirs.get(k))
    message = (f"not bit-identical to either golden file: {len(off_golden)} fields differ from "
               f"protocol.json.gz in their last bits (first {off_golden[0]}), {len(off_logs)} from "
               f"{LOGS.name}, whose machine differs in {differs}; "
               f"test_what_carries_over_to_any_machine holds them to {RTOL:g}")
    warnings.warn(GoldenDeviation(message), stacklevel=1)
    pytest.skip(message)


def test_the_installed_mujoco_is_in_the_tested_range_that_pyproject_declares():
    import mujoco
    from packaging.requirements import Requirement
    from packaging.version import Version

    project = tomllib.loads((HERE.parent / "pyproject.toml").read_text())["project"]
    (mj,) = [r for r in map(Requirement, project["dependencies"]) if r.name == "mujoco"]
    bounds = {s.operator: Version(s.version) for s in mj.specifier}
    tested = sorted(map(Version, TESTED_MUJOCO))
    # a lower bound that was run, and an upper one just past the newest minor release that was
    assert set(bounds) == {">=", "<"}, mj
    assert bounds[">="] == tested[0], mj
    assert bounds["<"] == Version(f"{tested[-1].major}.{tested[-1].minor + 1}"), mj
    assert all(mj.specifier.contains(v) for v in tested)
    assert mj.specifier.contains(mujoco.__version__), f"mujoco {mujoco.__version__} is outside {mj}"


def _write() -> None:
    import tempfile

    if GOLDEN.exists() and LOGS.exists():
        sys.exit(f"{GOLDEN.name} and {LOGS.name} exist: delete them first, only for a deliberate change "
                 f"of results (never to suit one machine)")
    with tempfile.TemporaryDirectory() as tmp:
        trials = run_golden(Path(tmp))
    GOLDEN.parent.mkdir(exist_ok=True)
    if not GOLDEN.exists():
        # one trial a line: a changed trial is a one-line diff
        body = ",\n".join(_line({k: v for k, v in t.items() if k not in ("values", "scene")}) for t in trials)
        text = (f'{{"methods": {_line(list(METHODS))}, "seeds": {_line(list(SEEDS))}, '
                f'"trials": [\n{body}\n]}}\n')
        GOLDEN.write_bytes(gzip.compress(text.encode(), mtime=0))  # the same bytes for the same trials
        print(GOLDEN, len(trials), "trials")
    if not LOGS.exists():
        columns = {}
        for k in LOGGED:
            columns[k], columns[f"{k}_shapes"] = _shuffled([t["values"][k] for t in trials])
        out = io.BytesIO()
        np.savez_compressed(out, writer=json.dumps({"machine": machine()}),
                            records=json.dumps([t["record"] for t in trials]),
                            scenes=json.dumps([t["scene"] for t in trials]), **columns)
        LOGS.write_bytes(out.getvalue())
        print(LOGS, len(trials), "trials,", LOGS.stat().st_size, "bytes")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(__doc__)
    _write()
