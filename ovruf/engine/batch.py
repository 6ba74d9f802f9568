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
the cores are busy with physics already (docs/performance.md has the measurements).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ovruf.engine.logwrite import write_log
from ovruf.engine.slots import SlotRing
from ovruf.errors import quote
from ovruf.opponents.behaviors import DEFAULT as DEFAULT_BEHAVIOR
from ovruf.perception.registry import NONE, parse_perception
from ovruf.protocol import MAX_TEAM, PROTOCOL_OPPONENTS
from ovruf.scenes.draw import protocol_scenario
from ovruf.sim import mjlog
from ovruf.sim.control import ControllerParams
from ovruf.sim.world import World, build_world
from ovruf.trial.logfiles import log_name
from ovruf.trial.records import label as _label
from ovruf.trial.task import ProtocolTask
from ovruf.trial.team import TeamTask

# Simulations per Batch: the Python of a control step is paid once for all of them, so more is faster
# (docs/performance.md), at about 0.4 MB of log and setpoint buffers per slot, touched as trials use
# them.
DEFAULT_BATCH_SIZE = 512


@dataclass(frozen=True)
class TrialSpec:
    """One trial: a method on a seed. scenario None means the protocol scene protocol_scenario(seed);
    opponent_behavior: what the opponents do (ovruf.opponents.behaviors: scripted, pursue, orca, a user's);
    perception: what the methods see (ovruf.perception: a Perception or its text; None: the exact state);
    team: robots of ours in the trial, 1 to 6 (docs/protocol.md, "Teams"; a scene that lists its robots
    sets it: 1 then takes the scene's count)."""

    method: Any  # ovruf.navigation.Method
    seed: int
    scenario: Any = None  # ovruf.scenes.model.Scenario
    opponent_behavior: str = DEFAULT_BEHAVIOR
    perception: Any = None
    team: int = 1

    def __post_init__(self):
        seen = NONE if self.perception is None else parse_perception(self.perception)
        object.__setattr__(self, "perception", seen)
        team = self.team
        if isinstance(team, bool) or not isinstance(team, int | np.integer) or not 1 <= team <= MAX_TEAM:
            raise ValueError(f"team: must be 1 to {MAX_TEAM} robots, got {quote(team)}")
        listed = 1 if self.scenario is None else int(getattr(self.scenario, "n_robots", 1))
        if listed > 1:
            if team not in (1, listed):
                raise ValueError(f"team: the scene lists {listed} robots, got team {team}")
            team = listed
        object.__setattr__(self, "team", int(team))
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
    # one Batch per opponent count (a world each), opponent behaviour (a task's opponents part) and
    # perception (its stage)
    # and team size (a world each)
    groups: dict[tuple[int, int, str, str, str], list[int]] = {}
    for i, spec in enumerate(specs):
        seen = spec.perception  # by its parameters too: a label is the user's to choose
        key = (spec.n_opponents, spec.team, spec.opponent_behavior, seen.label, repr(seen.params))
        groups.setdefault(key, []).append(i)
    worlds: dict[tuple[int, int], World] = {}
    # MuJoCo's console and file log off: every warning is counted per trial and named in its record
    with mjlog.quiet():
        for (k, team, *_), indices in sorted(groups.items()):
            if (k, team) not in worlds:
                worlds[k, team] = _build_world(robot, k, team)
            world = worlds[k, team]
            mine = [specs[i] for i in indices]
            nsim = min(batch_size or DEFAULT_BATCH_SIZE, len(mine))
            runner = _BatchRunner(world, mine, threads=threads, nsim=nsim, log_dir=log_dir,
                                  controller_params=controller_params, task=task)
            for j, record in runner.run():
                records[indices[j]] = record
                # a team's trial gives a record per robot
                for one in record if isinstance(record, list) else (record,):
                    if on_record is not None:
                        on_record(one)
                if tick is not None:
                    tick(1)
    if any(isinstance(r, list) for r in records):
        return [one for r in records for one in (r if isinstance(r, list) else (r,))]
    return records  # type: ignore[return-value]


# ---------------------------------------------------------------------------------------------------
# The lock-stepped loop of one Batch


class _BatchRunner:
    """One Batch, its slots and their log ring (ovruf.engine.slots), for the trials that share an
    opponent count; the task (ovruf.trial.task) says what the trials are."""

    def __init__(self, world, specs, threads, nsim, log_dir, controller_params, task=None):
        self.world = world
        self.specs = specs
        self.log_dir = log_dir
        self.nsim = nsim
        make = (ProtocolTask if world.team == 1 else TeamTask) if task is None else task
        self.ring = ring = SlotRing(world, nsim, threads, lambda view: make(
            world, view, specs, nsim, controller_params=controller_params))
        self.batch, self.view, self.task = ring.batch, ring.view, ring.task
        self.outcome_names = [o.name for o in self.task.outcomes]
        self.ctx = ring.ctx
        self.step = ring.step
        self.slot_trial = np.full(nsim, -1, dtype=np.int64)
        self.pending = list(range(len(specs)))[::-1]  # popped from the end: trials in spec order
        self.to_finish: deque = deque()  # ended trials (their copied log rows), records to write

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
        self.task.initialize_episode(slots, trials)
        self.ring.started(slots)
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
        ring, task = self.ring, self.task
        while len(self.active):
            ring.begin_iteration()
            state = task.before_step(self.ctx)
            codes = task.get_termination(state)
            active = self.active
            live = active if codes is None else active[codes == 0]
            failed = ring.physics(None if len(live) == self.nsim else live) if len(live) else {}
            self._after_step(live, codes, failed)
            while self.to_finish:
                trial, job = self.to_finish.popleft()
                yield trial, self._complete(job)

    def _after_step(self, live, codes, failed: dict[int, str]) -> None:
        """The step is done: advance the slots that stepped, end trials, refill their slots."""
        if len(live):
            self.step[live] += 1
        self.ring.g += 1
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
                    warning = self.ring.warning_text(s) or "non-finite state"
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

    # -- the end of a trial ------------------------------------------------------------------------

    def _gather(self, s: int, outcome: str, warning: str | None) -> dict:
        """Slot s's trial as it ended: copies of its log rows (the ring reuses them)."""
        trial = int(self.slot_trial[s])
        n = int(self.step[s]) + 1  # rows 0..step: the last is the state the outcome was read from
        log = self.task.trial_log(trial, s, self.ring.trial_rows(s), n)
        return {"trial": trial, "outcome": outcome, "warning": warning, "n": n, "log": log}

    def _complete(self, job: dict) -> dict:
        """The trial's log file and its record, from what _gather copied."""
        trial = job["trial"]
        log, record = self.task.record(trial, job["log"], job["outcome"], job["warning"], job["n"])
        if isinstance(record, list):  # a team's: a log and a record per robot
            for j, (one_log, one) in enumerate(zip(log, record, strict=True)):
                self._write(trial, one_log, one, robot=j)
            return record
        self._write(trial, log, record)
        return record

    def _write(self, trial: int, log: dict, record: dict, robot: int | None = None) -> None:
        if self.log_dir is not None:
            spec = self.specs[trial]
            log_path = self.log_dir / log_name(_label(spec.method), spec.seed, spec.opponent_behavior,
                                                 spec.perception.label, robot=robot)
            write_log(log_path, log)
            record["log"] = str(log_path)


# ---------------------------------------------------------------------------------------------------
# Glue to the other modules


def _build_world(robot, n_opponents: int, team: int = 1):
    if isinstance(robot, World) and robot.n_opponents == n_opponents and robot.team == team:
        return robot  # already compiled (runners/bench.py: the limit and the loop share one model)
    if isinstance(robot, World):  # its robot, with another opponent count
        info = robot.robot
        robot = {"robot": info.path, "left_wheel": info.left_wheel, "right_wheel": info.right_wheel,
                 "body": info.body}
    if robot is None or isinstance(robot, (str, Path)):
        return build_world(robot, n_opponents=n_opponents, team=team)
    if isinstance(robot, Mapping):
        kw = dict(robot)
        path = kw.pop("robot", kw.pop("path", None))
        return build_world(path, n_opponents=n_opponents, team=team, **kw)
    raise TypeError(f"robot: expected None, a path or a mapping, got {type(robot).__name__}")


__all__ = ["TrialSpec", "run_trials"]
