"""Many trials in lock-step on `mujoco.batch.Batch` (docs/protocol.md: a trial, its outcome, its log).

The engine owns the simulation slots, the Batch, the log buffers and the files; a Task (ovruf.trial.task,
the protocol's ProtocolTask by default) owns what a trial means. One Batch per opponent count. Each
slot runs one trial at a time; every control step (100 Hz, 5 physics steps of 2 ms) the task reads
the state of all active slots, commands them and writes their log row (task.before_step), judges
them against the outcome registry (task.get_termination), and the engine steps the slots that go
on, with `Batch.rollout` recording the contact sensors of every substep (a touch between two
control steps still ends the trial: docs/protocol.md's "any MuJoCo contact"; rollout costs 1 % over
Batch.step). A trial that ends frees its slot, which the next pending trial takes after a full
reset (task.initialize_episode), so the batch stays full.

A record depends only on (method, parameters, seed, robot): the physics of one simulation is
bit-identical whatever the batch, the navigation and control are elementwise over trials with
per-trial state (ORCA agents, the speed integral) reset when a trial starts, and the opponents follow
paths computed from the scenario alone, or react to the robot through draws of the trial's own seed
(ovruf.opponents.behaviors). The hot path is numpy over the active slots; Python loops
over trials run only when a trial starts or ends.

The physics runs on every core (the Batch's threads), so Python work is not moved to other threads:
on 2 cores a worker thread stepping the batch while the main thread wrote records, or two half
batches taking turns, measured 10 % and 13 % slower than this plain loop (3 x 100 protocol trials,
the three alternated in one process), the cores being busy with physics already.
"""

from __future__ import annotations

import binascii
import contextlib
import io
import os
import struct
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import mujoco.batch
import numpy as np

from ovruf.errors import UserError, quote
from ovruf.opponents.behaviors import DEFAULT as DEFAULT_BEHAVIOR
from ovruf.protocol import CONTROL_SUBSTEPS, PROTOCOL_OPPONENTS
from ovruf.scenes.draw import protocol_scenario
from ovruf.sim import mjlog
from ovruf.sim.control import ControllerParams
from ovruf.sim.world import World, build_world
from ovruf.trial.logfiles import log_name
from ovruf.trial.outcomes import OUTCOMES
from ovruf.trial.records import label as _label
from ovruf.trial.task import ProtocolTask, SlotContext

# Simulations per Batch: the Python of a control step is paid once for all of them, so more is faster
# (closed-loop ratio on 2 cores, 3 methods x 400 protocol trials: 256 slots 0.79, 512 slots 0.82, all
# 1200 at once 0.84), at about 0.4 MB of log and setpoint buffers per slot, touched as trials use them.
DEFAULT_BATCH_SIZE = 512


@dataclass(frozen=True)
class TrialSpec:
    """One trial: a method on a seed. scenario None means the protocol scene protocol_scenario(seed);
    opponent_behavior: what the opponents do (ovruf.opponents.behaviors: scripted, pursue, orca, a user's)."""

    method: Any  # ovruf.navigation.Method
    seed: int
    scenario: Any = None  # ovruf.scenes.model.Scenario
    opponent_behavior: str = DEFAULT_BEHAVIOR

    def __post_init__(self):
        if not isinstance(self.opponent_behavior, str) or not self.opponent_behavior:
            raise TypeError(f"opponent_behavior: expected a behaviour's name, got "
                            f"{quote(self.opponent_behavior)}")

    @property
    def n_opponents(self) -> int:
        return PROTOCOL_OPPONENTS if self.scenario is None else int(self.scenario.n_opponents)

    def resolved_scenario(self):
        return protocol_scenario(self.seed) if self.scenario is None else self.scenario


def run_trials(
    specs: Iterable[TrialSpec],
    robot=None,
    threads: int | None = None,
    batch_size: int | None = None,
    log_dir: str | Path | None = None,
    on_record: Callable[[dict], Any] | None = None,
    controller_params: ControllerParams | None = None,
    progress: Callable[[int], Any] | None = None,
    task: Callable | None = None,
) -> list[dict]:
    """Run every trial; return their records in the order of specs.

    robot: None (models/robot.xml), a path, a mapping of build_world's keywords (robot or path,
    left_wheel, right_wheel, body, timestep), or a built World (used as is for its opponent count).
    threads: the batch's threads (None: one per CPU). batch_size:
    simulations per Batch (None: DEFAULT_BATCH_SIZE, or fewer if there are fewer trials). log_dir:
    where each trial's `<label>_<seed>.npz` goes (None: logs are not saved). on_record(record) is
    called as each trial ends; progress(1) too (a tqdm bar's `update` fits). task: what a trial is,
    a factory task(world, view, specs, nsim, controller_params=...) -> Task (ovruf.trial.task; None: the
    protocol's ProtocolTask).
    """
    specs = list(specs)
    for i, spec in enumerate(specs):
        if not isinstance(spec, TrialSpec):
            raise TypeError(f"specs[{i}]: expected a TrialSpec, got {type(spec).__name__}")
    if threads is not None and (int(threads) != threads or threads < 1):
        raise ValueError(f"threads: must be an integer >= 1, got {quote(threads)}")
    if batch_size is not None and (int(batch_size) != batch_size or batch_size < 1):
        raise ValueError(f"batch_size: must be an integer >= 1, got {quote(batch_size)}")
    controller_params = controller_params or ControllerParams()
    log_dir = None if log_dir is None else Path(log_dir)
    if log_dir is not None:
        log_dir.mkdir(parents=True, exist_ok=True)
    tick = getattr(progress, "update", progress)  # a tqdm bar, or any callable

    records: list[dict | None] = [None] * len(specs)
    # one Batch per opponent count (a world each) and opponent behaviour (a task's opponents part)
    groups: dict[tuple[int, str], list[int]] = {}
    for i, spec in enumerate(specs):
        groups.setdefault((spec.n_opponents, spec.opponent_behavior), []).append(i)
    worlds: dict[int, World] = {}
    # MuJoCo's console and file log off: every warning is counted per trial and named in its record
    with mjlog.quiet():
        for (k, _), indices in sorted(groups.items()):
            if k not in worlds:
                worlds[k] = _build_world(robot, k)
            world = worlds[k]
            mine = [specs[i] for i in indices]
            nsim = min(batch_size or DEFAULT_BATCH_SIZE, len(mine))
            runner = _BatchRunner(world, mine, threads=threads, nsim=nsim, log_dir=log_dir,
                                  controller_params=controller_params, task=task)
            for j, record in runner.run():
                records[indices[j]] = record
                if on_record is not None:
                    on_record(record)
                if tick is not None:
                    tick(1)
    return records  # type: ignore[return-value]


# ---------------------------------------------------------------------------------------------------
# The lock-stepped loop of one Batch


class _BatchRunner:
    """One Batch, its slots and their log buffers, for the trials that share an opponent count; the
    task (ovruf.trial.task) says what the trials are."""

    def __init__(self, world, specs, threads, nsim, log_dir, controller_params, task=None):
        self.world = world
        self.specs = specs
        self.log_dir = log_dir
        self.nsim = nsim
        self.batch = mujoco.batch.Batch(world.model, nsim, nthread=0 if threads is None else int(threads))
        self.view = world.view(self.batch)
        make = ProtocolTask if task is None else task
        self.task = make(world, self.view, specs, nsim, controller_params=controller_params)
        self.dt = float(self.task.dt)
        self.substeps = int(self.task.substeps)
        self.outcome_names = [o.name for o in self.task.outcomes]
        # log buffers, preallocated at the control rate as a ring over loop iterations: iteration g
        # writes row g % rows of every slot at once (plain row copies, no scatter), and a trial
        # that started at iteration g0 reads its rows g0 .. g0 + n - 1 (n <= rows) when it ends
        self.rows = rows = int(self.task.max_steps) + 1
        self.log = {name: np.zeros((rows, nsim, *shape), dtype=dtype)
                    for name, (shape, dtype) in self.task.log_channels.items()}
        self.warning_number = self.batch.warning[..., 1]  # live (nsim, mjNWARNING) counters
        self.ctx = SlotContext(nsim, self.log, self.warning_number)
        self.step = self.ctx.step
        self.slot_trial = np.full(nsim, -1, dtype=np.int64)
        self.g = 0  # loop iterations so far
        self.slot_g0 = np.zeros(nsim, dtype=np.int64)
        self.pending = list(range(len(specs)))[::-1]  # popped from the end: trials in spec order
        self.to_finish: deque = deque()  # ended trials (their copied log rows), records to write

    def _step(self, ids) -> dict[int, str]:
        """The physics steps of ids (None: every slot), watching for touches at every substep; the
        simulations that raised, with their messages (they kept their state; the others stepped)."""
        opponent, wall, failed = self.view.step_watching_contacts(self.substeps, ids)
        rows = slice(None) if ids is None else ids
        self.ctx.touched_opponent[rows] = opponent
        self.ctx.touched_wall[rows] = wall
        return failed

    # -- slots -------------------------------------------------------------------------------------

    def _start(self, slots: np.ndarray) -> np.ndarray:
        """Give free slots the next pending trials (the task resets them); return them."""
        slots = slots[: len(self.pending)]
        if len(slots) == 0:
            return slots
        trials = np.array([self.pending.pop() for _ in range(len(slots))], dtype=np.int64)
        order = np.argsort(slots)
        slots, trials = slots[order], trials[order]
        self.slot_trial[slots] = trials
        self.step[slots] = 0
        self.slot_g0[slots] = self.g
        self.task.initialize_episode(slots, trials)
        # the forward pass of the start state: its sensors (a scene never starts touching, but a
        # custom robot might)
        self.ctx.touched_opponent[slots] = self.view.robot_opponent_contact()[slots]
        self.ctx.touched_wall[slots] = self.view.robot_wall_contact()[slots]
        return slots

    def _set_active(self, active: np.ndarray) -> None:
        self.active = active
        self.ctx.active = active
        # rows of the slot arrays that are active: a slice while the batch is full (no copies)
        self.ctx.sel = slice(None) if len(active) == self.nsim else active

    # -- the loop ----------------------------------------------------------------------------------

    def run(self):
        """Yield (trial index, record) as trials end."""
        self._set_active(self._start(np.arange(self.nsim)))
        ctx, task = self.ctx, self.task
        while len(self.active):
            ctx.row = self.g % self.rows
            ctx.prev_row = (self.g - 1) % self.rows
            state = task.before_step(ctx)
            codes = task.get_termination(state)
            active = self.active
            live = active if codes is None else active[codes == 0]
            failed = self._step(None if len(live) == self.nsim else live) if len(live) else {}
            self._after_step(live, codes, failed)
            while self.to_finish:
                trial, job = self.to_finish.popleft()
                yield trial, self._complete(job)

    def _after_step(self, live, codes, failed: dict[int, str]) -> None:
        """The step is done: advance the slots that stepped, end trials, refill their slots."""
        if len(live):
            self.step[live] += 1
        self.g += 1
        if codes is None and not failed:
            return
        # trials that ended: their record, and their slot for the next trial
        active = self.active
        ended = []
        if codes is not None:
            for row in np.flatnonzero(codes):
                s = int(active[row])
                name = self.outcome_names[int(codes[row]) - 1]
                warning = None
                if name == "diverged":
                    warning = self._warning_text(s) or "non-finite state"
                ended.append((s, name, warning))
        for s, message in failed.items():
            self.step[s] -= 1  # its last command was never applied
            ended.append((s, "diverged", f"SimulationError: {message}"))
        freed = []
        for s, name, warning in ended:
            trial = int(self.slot_trial[s])
            self.to_finish.append((trial, self._gather(s, name, warning)))
            self.slot_trial[s] = -1
            self.task.end_episode(s)
            freed.append(s)
        freed = np.array(sorted(freed), dtype=np.int64)
        started = self._start(freed)
        # the slots running now, sorted: those that stepped and did not end, and those started
        running = np.zeros(self.nsim, dtype=bool)
        running[live] = True
        running[freed] = False
        running[started] = True
        self._set_active(np.flatnonzero(running))

    def _warning_text(self, s: int) -> str | None:
        counts = self.warning_number[s]
        names = [mujoco.mjtWarning(i).name for i in np.flatnonzero(counts)]
        return ", ".join(names) if names else None

    # -- the end of a trial ------------------------------------------------------------------------

    def _gather(self, s: int, outcome: str, warning: str | None) -> dict:
        """Slot s's trial as it ended: copies of its log rows (the ring reuses them)."""
        trial = int(self.slot_trial[s])
        n = int(self.step[s]) + 1  # rows 0..step: the last is the state the outcome was read from
        g0 = int(self.slot_g0[s]) % self.rows
        wrap = g0 + n - self.rows  # rows past the ring's end continue at its start

        def rows(a: np.ndarray) -> np.ndarray:
            # one or two strided slices, copied (the same values as a fancy index over the ring)
            if wrap <= 0:
                return a[g0:g0 + n, s].copy()
            return np.concatenate((a[g0:, s], a[:wrap, s]))

        log = self.task.trial_log(trial, s, {name: rows(a) for name, a in self.log.items()}, n)
        return {"trial": trial, "outcome": outcome, "warning": warning, "n": n, "log": log}

    def _complete(self, job: dict) -> dict:
        """The trial's log file and its record, from what _gather copied."""
        trial = job["trial"]
        log, record = self.task.record(trial, job["log"], job["outcome"], job["warning"], job["n"])
        if self.log_dir is not None:
            spec = self.specs[trial]
            log_path = self.log_dir / log_name(_label(spec.method), spec.seed, spec.opponent_behavior)
            # built in memory, written in one go, under a temporary name, so that a full disk or a
            # kill never leaves half a log
            _write_whole(log_path, npz_bytes(log))
            record["log"] = str(log_path)
        return record


_LOCAL = struct.Struct("<IHHHHHIIIHH")
_CENTRAL = struct.Struct("<IHHHHHHIIIHHHHHII")
_END = struct.Struct("<IHHHHIIH")
_DOS_DATE = 0x21  # 1980-01-01, 00:00: the same bytes for the same arrays


def npz_bytes(arrays: dict) -> bytes:
    """The .npz archive np.savez would write of arrays (a stored zip of one .npy per key), built
    directly: zipfile's per-member Python cost a trial as much as the rest of its end. np.load reads
    it as it reads np.savez's; members of 4 GiB or more, or more than 65535 of them, go through
    np.savez (ZIP64)."""
    parts, central, offset = [], [], 0
    for key, value in arrays.items():
        head, data = _npy(np.asanyarray(value))
        name = f"{key}.npy".encode()
        size = len(head) + data.nbytes
        flags = 0 if name.isascii() else 0x800  # UTF-8 names
        if size >= 0xFFFFFFFF or offset + size >= 0xFFFFFFFF or len(central) >= 0xFFFF:
            return _savez(arrays)
        crc = binascii.crc32(data, binascii.crc32(head))
        header = _LOCAL.pack(0x04034B50, 20, flags, 0, 0, _DOS_DATE, crc, size, size, len(name), 0)
        central.append(_CENTRAL.pack(0x02014B50, 0x0314, 20, flags, 0, 0, _DOS_DATE, crc, size, size,
                                     len(name), 0, 0, 0, 0, 0o100600 << 16, offset) + name)
        parts += (header, name, head, data)
        offset += len(header) + len(name) + size
    directory = b"".join(central)
    end = _END.pack(0x06054B50, 0, 0, len(central), len(central), len(directory), offset, 0)
    return b"".join((*parts, directory, end))


_NPY_MAGIC = b"\x93NUMPY\x01\x00"
_NO_DATA = memoryview(b"")


def _npy(a: np.ndarray) -> tuple[bytes, memoryview]:
    """a as a .npy file, (header, data): for a C-contiguous array of a plain dtype, numpy.lib.format's
    version 1.0 header (its dict, padded as write_array pads it to 64 bytes) and the array's own
    buffer; anything else (Fortran order, objects, a header past 64 KiB) as write_array's bytes."""
    if a.flags.c_contiguous and not a.dtype.hasobject:
        d = np.lib.format.header_data_from_array_1_0(a)
        text = f"{{'descr': {d['descr']!r}, 'fortran_order': False, 'shape': {d['shape']!r}, }}"
        hlen = len(text) + 1
        padlen = 64 - (len(_NPY_MAGIC) + 2 + hlen) % 64
        if hlen + padlen < 0xFFFF and text.isascii():
            header = (_NPY_MAGIC + struct.pack("<H", hlen + padlen) + text.encode() + b" " * padlen + b"\n")
            return header, memoryview(a).cast("B") if a.size else _NO_DATA
    buf = io.BytesIO()
    np.lib.format.write_array(buf, a, allow_pickle=True)
    return buf.getvalue(), _NO_DATA


def _savez(arrays: dict) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _write_whole(path: Path, data) -> None:
    """data under `path`, whole or not at all, as atomic.atomic_path gives it: a temporary file beside
    it, renamed over it. Without atomic_path's touch and size checks, which are for writers that can
    fail without raising (ffmpeg); a trial ends in one of these calls. A full disk is a UserError
    naming the log."""
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.partial{path.suffix}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise UserError(f"{path}: cannot write the trial log: {exc.strerror or exc}") from None


# ---------------------------------------------------------------------------------------------------
# Glue to the other modules


def _build_world(robot, n_opponents: int):
    if isinstance(robot, World) and robot.n_opponents == n_opponents:
        return robot  # already compiled (runners/bench.py: the limit and the loop share one model)
    if isinstance(robot, World):  # its robot, with another opponent count
        info = robot.robot
        robot = {"robot": info.path, "left_wheel": info.left_wheel, "right_wheel": info.right_wheel,
                 "body": info.body}
    if robot is None or isinstance(robot, (str, Path)):
        return build_world(robot, n_opponents=n_opponents)
    if isinstance(robot, Mapping):
        kw = dict(robot)
        path = kw.pop("robot", kw.pop("path", None))
        return build_world(path, n_opponents=n_opponents, **kw)
    raise TypeError(f"robot: expected None, a path or a mapping, got {type(robot).__name__}")


__all__ = ["TrialSpec", "run_trials", "OUTCOMES", "CONTROL_SUBSTEPS"]
