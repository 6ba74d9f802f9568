"""Many trials in lock-step on `mujoco.batch.Batch` (PROTOCOL.md: a trial, its outcome, its log).

One Batch per opponent count. Each simulation slot runs one trial at a time; every control step
(100 Hz, 5 physics steps of 2 ms) reads the state of all active slots through the world's named
bindings, runs each method's Navigator once over its active slots, the Controller once over all of
them, writes the wheel torques and the opponents' servo targets, and steps only the active slots,
with `Batch.rollout` recording the contact sensors of every substep (a touch between two control
steps still ends the trial: PROTOCOL.md's "any MuJoCo contact"; rollout costs 1 % over Batch.step). A
trial that ends (success, collision, wall, timeout, diverged) frees its slot, which the next pending
trial takes after a full reset, so the batch stays full.

A record depends only on (method, parameters, seed, robot): the physics of one simulation is
bit-identical whatever the batch, the navigation and control are elementwise over trials with
per-trial state (ORCA agents, the speed integral) reset when a trial starts, and the opponents follow
paths computed from the scenario alone. The hot path is numpy over the active slots; Python loops
over trials run only when a trial starts or ends.

The physics runs on every core (the Batch's threads), so Python work is not moved to other threads:
on 2 cores a worker thread stepping the batch while the main thread wrote records, or two half
batches taking turns, measured 10 % and 13 % slower than this plain loop (3 x 100 protocol trials,
the three alternated in one process), the cores being busy with physics already.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import re
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import mujoco.batch
import numpy as np

from ovruf.control import Controller, ControllerParams
from ovruf.metrics import trial_metrics
from ovruf.navigation import Navigator
from ovruf.protocol import (
    CONTROL_SUBSTEPS,
    DANGER_RADIUS,
    GOAL_TOLERANCE,
    OPPONENT_RADIUS,
    OUTCOMES,
    PROTOCOL_OPPONENTS,
    TIME_LIMIT,
)
from ovruf.scenarios import protocol_scenario
from ovruf.world import World, build_world, forward_speed

# Simulations per Batch: the Python of a control step is paid once for all of them, so more is faster
# (closed-loop ratio on 2 cores, 3 methods x 400 protocol trials: 256 slots 0.79, 512 slots 0.82, all
# 1200 at once 0.84), at about 0.4 MB of log and setpoint buffers per slot, touched as trials use them.
DEFAULT_BATCH_SIZE = 512

# outcome codes in the hot path; 0 = still running
_RUNNING, _SUCCESS, _COLLISION, _WALL, _TIMEOUT, _DIVERGED = range(6)
_OUTCOME_NAMES = {_SUCCESS: "success", _COLLISION: "collision", _WALL: "wall", _TIMEOUT: "timeout",
                  _DIVERGED: "diverged"}


@dataclass(frozen=True)
class TrialSpec:
    """One trial: a method on a seed. scenario None means the protocol scene protocol_scenario(seed)."""

    method: Any  # ovruf.navigation.Method
    seed: int
    scenario: Any = None  # ovruf.scenarios.Scenario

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
) -> list[dict]:
    """Run every trial; return their records in the order of specs.

    robot: None (models/robot.xml), a path, a mapping of build_world's keywords (robot or path,
    left_wheel, right_wheel, body), or a built World (used as is for its opponent count).
    threads: the batch's threads (None: one per CPU). batch_size:
    simulations per Batch (None: DEFAULT_BATCH_SIZE, or fewer if there are fewer trials). log_dir:
    where each trial's `<label>_<seed>.npz` goes (None: logs are not saved). on_record(record) is
    called as each trial ends; progress(1) too (a tqdm bar's `update` fits).
    """
    specs = list(specs)
    for i, spec in enumerate(specs):
        if not isinstance(spec, TrialSpec):
            raise TypeError(f"specs[{i}]: expected a TrialSpec, got {type(spec).__name__}")
    if threads is not None and (int(threads) != threads or threads < 1):
        raise ValueError(f"threads: must be an integer >= 1, got {threads!r}")
    if batch_size is not None and (int(batch_size) != batch_size or batch_size < 1):
        raise ValueError(f"batch_size: must be an integer >= 1, got {batch_size!r}")
    controller_params = controller_params or ControllerParams()
    log_dir = None if log_dir is None else Path(log_dir)
    if log_dir is not None:
        log_dir.mkdir(parents=True, exist_ok=True)
    tick = getattr(progress, "update", progress)  # a tqdm bar, or any callable

    records: list[dict | None] = [None] * len(specs)
    by_k: dict[int, list[int]] = {}
    for i, spec in enumerate(specs):
        by_k.setdefault(spec.n_opponents, []).append(i)
    for k, indices in sorted(by_k.items()):
        world = _build_world(robot, k)
        mine = [specs[i] for i in indices]
        nsim = min(batch_size or DEFAULT_BATCH_SIZE, len(mine))
        runner = _BatchRunner(world, mine, threads=threads, nsim=nsim, log_dir=log_dir,
                              controller_params=controller_params)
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
    """One Batch, its slots and their log buffers, for the trials that share an opponent count."""

    def __init__(self, world, specs, threads, nsim, log_dir, controller_params):
        self.world = world
        self.specs = specs
        self.scenarios: list = [None] * len(specs)  # drawn when each trial starts
        self.log_dir = log_dir
        self.k = int(world.n_opponents)
        model = world.model
        self.dt = CONTROL_SUBSTEPS * float(model.opt.timestep)
        self.max_steps = int(round(TIME_LIMIT / self.dt))
        rows = self.max_steps + 1  # state at t = 0, dt, ..., TIME_LIMIT
        self.nsim = nsim
        self.batch = mujoco.batch.Batch(model, nsim, nthread=0 if threads is None else int(threads))
        self.view = world.view(self.batch)
        self.warning_number = self.batch.warning[..., 1]  # live (nsim, mjNWARNING) counters

        # methods: one Navigator each, over all slots; a slot belongs to one method at a time and
        # steps with its method's Navigator under its own index (ORCA keeps an agent per slot)
        self.methods: list = []
        self.spec_method = np.empty(len(specs), dtype=np.int64)
        for i, spec in enumerate(specs):
            for j, m in enumerate(self.methods):
                if m == spec.method:
                    self.spec_method[i] = j
                    break
            else:
                self.methods.append(spec.method)
                self.spec_method[i] = len(self.methods) - 1
        self.navigators = [Navigator(m, nsim) for m in self.methods]
        self.controller = Controller(world.robot, controller_params, nsim)

        # per-slot trial state
        self.slot_trial = np.full(nsim, -1, dtype=np.int64)
        self.slot_method = np.full(nsim, -1, dtype=np.int64)
        self.step = np.zeros(nsim, dtype=np.int64)
        self.target = np.zeros((nsim, 2))
        # the opponents' servo setpoints at every control step, one table per scene in use: the
        # methods compared on a seed share its table (a third of the memory and of the copies in
        # the protocol). slot_table: each slot's table; scene_table: key -> [table, slots on it]
        self.table_pos = np.zeros((nsim, rows, self.k, 2))
        self.table_vel = np.zeros((nsim, rows, self.k, 2))
        self.free_tables = list(range(nsim))[::-1]
        self.scene_table: dict = {}
        self.slot_table = np.zeros(nsim, dtype=np.int64)
        self.slot_key: list = [None] * nsim
        self.tau_left = np.zeros(nsim)
        self.tau_right = np.zeros(nsim)
        self.cmd_pos = np.zeros((nsim, self.k, 2))
        self.cmd_vel = np.zeros((nsim, self.k, 2))
        # a touch at any physics step since the last control step (PROTOCOL.md: "any MuJoCo contact")
        self.touched_opponent = np.zeros(nsim, dtype=bool)
        self.touched_wall = np.zeros(nsim, dtype=bool)

        # log buffers, preallocated at the control rate as a ring over loop iterations: iteration g
        # writes row g % rows of every slot at once (plain row copies, no scatter), and a trial
        # that started at iteration g0 reads its rows g0 .. g0 + n - 1 (n <= rows) when it ends
        self.rows = rows
        self.g = 0  # loop iterations so far
        self.slot_g0 = np.zeros(nsim, dtype=np.int64)
        self.log_pose = np.zeros((rows, nsim, 3))
        self.log_opp_pos = np.zeros((rows, nsim, self.k, 2))
        self.log_opp_vel = np.zeros((rows, nsim, self.k, 2))
        self.log_case = np.zeros((rows, nsim), dtype=np.int8)
        self.log_F = np.zeros((rows, nsim, 2))
        self.log_obstacle = np.zeros((rows, nsim), dtype=np.int8)
        self.log_omega = np.zeros((rows, nsim))
        self.log_power = np.zeros((rows, nsim))
        # the wheels' work over each hold: a torque held for a control step does |tau| |d angle| of
        # work on a wheel that does not reverse within it, the exact integral of |tau omega| dt
        self.wheel_angle = np.zeros((nsim, 2))  # at the last control step

        self.t_grid = np.arange(rows) * self.dt
        # a scene is a function of the seed (protocol) or the spec's own Scenario object
        self.scene_key = [("seed", int(sp.seed)) if sp.scenario is None else ("scene", id(sp.scenario))
                          for sp in specs]
        self.scene_uses: dict = {}
        for key in self.scene_key:
            self.scene_uses[key] = self.scene_uses.get(key, 0) + 1
        self._scenes: dict = {}  # key -> [prepared tables, trials that took them]
        self.pending = list(range(len(specs)))[::-1]  # popped from the end: trials in spec order
        self.to_finish: deque = deque()  # ended trials (their copied log rows), records to write

    # -- scenes --------------------------------------------------------------------------------------

    def _prepare(self, i: int) -> tuple:
        """Trial i's scene, start, heading, target and opponent setpoint tables (no slot touched).

        Methods compared on one seed share its scene: it is drawn and tabulated once, kept until
        the last trial using it starts (the tables are read-only here; slots get copies)."""
        key = self.scene_key[i]
        entry = self._scenes.get(key)
        if entry is None:
            entry = self._scenes[key] = [self._tabulate(i), 0]
        entry[1] += 1
        if entry[1] == self.scene_uses[key]:
            del self._scenes[key]
        return entry[0]

    def _tabulate(self, i: int) -> tuple:
        sc = self.specs[i].resolved_scenario()
        if sc.n_opponents != self.k:
            raise ValueError(f"scenario {sc.name!r}: {sc.n_opponents} opponents, the world has {self.k}")
        S = np.asarray(sc.start, dtype=float)
        T = np.asarray(sc.target, dtype=float)
        yaw = math.atan2(T[1] - S[1], T[0] - S[0])
        pos, vel = sc.opponent_states(self.t_grid)
        # the servos' setpoint moves on at the commanded velocity between control steps: the path's
        # mean velocity over each hold puts it back on the path at every step
        cmd_vel = np.empty_like(pos)
        cmd_vel[:-1] = np.diff(pos, axis=0) / self.dt
        cmd_vel[-1] = vel[-1]
        return sc, S, T, yaw, pos, cmd_vel

    def _step(self, ids) -> dict[int, str]:
        """The physics steps of ids (None: every slot), watching for touches at every substep; the
        simulations that raised, with their messages (they kept their state; the others stepped)."""
        opponent, wall, failed = self.view.step_watching_contacts(CONTROL_SUBSTEPS, ids)
        rows = slice(None) if ids is None else ids
        self.touched_opponent[rows] = opponent
        self.touched_wall[rows] = wall
        return failed

    # -- slots -------------------------------------------------------------------------------------

    def _start(self, slots: np.ndarray) -> np.ndarray:
        """Give free slots the next pending trials (full reset, initial state, forward); return them."""
        slots = slots[: len(self.pending)]
        if len(slots) == 0:
            return slots
        trials = np.array([self.pending.pop() for _ in range(len(slots))], dtype=np.int64)
        order = np.argsort(slots)
        slots, trials = slots[order], trials[order]
        m = len(slots)
        start = np.zeros((m, 2))
        yaw = np.zeros(m)
        opp0 = np.zeros((m, self.k, 2))
        for j, (s, i) in enumerate(zip(slots, trials, strict=True)):
            sc, S, T, yaw[j], pos, cmd_vel = self._prepare(int(i))
            self.scenarios[i] = sc
            start[j] = S
            self.target[s] = T
            self._hold_table(int(s), self.scene_key[i], pos, cmd_vel)
            opp0[j] = pos[0]
        self.slot_trial[slots] = trials
        self.slot_method[slots] = self.spec_method[trials]
        self.step[slots] = 0
        self.slot_g0[slots] = self.g
        self.tau_left[slots] = 0.0
        self.tau_right[slots] = 0.0
        # a reused slot must not remember anything of its last trial: set_initial_state resets the
        # simulation (state, warnings, warm-start), writes the start and runs the forward dynamics
        self.view.set_initial_state(slots, start, yaw, opp0)
        self.wheel_angle[slots] = self.view.wheel_angles()[slots]
        # the forward pass of the start state: its sensors (a scene never starts touching, but a
        # custom robot might)
        self.touched_opponent[slots] = self.view.robot_opponent_contact()[slots]
        self.touched_wall[slots] = self.view.robot_wall_contact()[slots]
        self.controller.reset(slots)
        for j, nav in enumerate(self.navigators):
            mine = slots[self.slot_method[slots] == j]
            if len(mine):
                nav.reset(mine)
        return slots

    def _hold_table(self, s: int, key, pos, cmd_vel) -> None:
        """Slot s reads the setpoint table of scene key, written now if no running slot holds it."""
        held = self.scene_table.get(key)
        if held is None:
            table = self.free_tables.pop()  # never empty: each held table has a slot of its own
            self.table_pos[table] = pos
            self.table_vel[table] = cmd_vel
            held = self.scene_table[key] = [table, 0]
        held[1] += 1
        self.slot_table[s] = held[0]
        self.slot_key[s] = key

    def _release_table(self, s: int) -> None:
        held = self.scene_table[self.slot_key[s]]
        held[1] -= 1
        if held[1] == 0:
            del self.scene_table[self.slot_key[s]]
            self.free_tables.append(held[0])
        self.slot_key[s] = None

    # -- the loop ----------------------------------------------------------------------------------

    def run(self):
        """Yield (trial index, record) as trials end."""
        self._begin()
        while len(self.active):
            live = self._before_step()
            failed = self._step(None if len(live) == self.nsim else live) if len(live) else {}
            self._after_step(failed)
            while self.to_finish:
                trial, job = self.to_finish.popleft()
                yield trial, self._complete(job)

    def _begin(self) -> None:
        self.active = self._start(np.arange(self.nsim))
        self.groups = self._groups(self.active)

    def _before_step(self) -> np.ndarray:
        """Read, navigate, control, judge and command every active slot; return the slots to step.

        What the step after it needs is written into the batch; what _after_step needs is kept."""
        active, groups = self.active, self.groups
        view = self.view
        nsim = self.nsim
        # rows of the slot arrays that are active: a slice while the batch is full (no copies)
        sel = slice(None) if len(active) == nsim else active
        m = len(active)
        r = self.g % self.rows

        # 1. state of every slot, through the world's named bindings; logged as read
        H_all = view.robot_position()
        theta_all, omega_all = view.robot_yaw_and_rate()
        Vr_all = view.robot_velocity()
        O_all = view.opponent_positions()
        Vo_all = view.opponent_velocities()
        self.log_pose[r, :, :2] = H_all
        self.log_pose[r, :, 2] = theta_all
        self.log_opp_pos[r] = O_all
        self.log_opp_vel[r] = Vo_all
        self.log_omega[r] = omega_all
        # the power of the hold that has just ended, on its row. Written for every slot: the rows of
        # a slot that did not step in it belong to no running trial (one that ended was copied out,
        # one that started begins at this row), and a fresh slot's angle has not moved
        angle = view.wheel_angles()
        turned = np.abs(angle - self.wheel_angle)
        self.log_power[(self.g - 1) % self.rows] = (
            np.abs(self.tau_left) * turned[:, 0] + np.abs(self.tau_right) * turned[:, 1]) / self.dt
        self.wheel_angle = angle
        H, theta, Vr, omega = H_all[sel], theta_all[sel], Vr_all[sel], omega_all[sel]
        O, Vo = O_all[sel], Vo_all[sel]
        v = forward_speed(Vr, theta)  # WorldView.robot_forward_speed, without reading the yaw again
        k = self.step[sel]
        T = self.target[sel]

        # 2. navigation: each method once over its active slots (check=False: the arrays are
        # float64 of the right shapes by construction)
        if len(groups) == 1:
            j, _ = groups[0]
            out = self.navigators[j].step(H, theta, Vr, T, O, Vo, self.dt, ids=active, check=False)
            F, v_des, case, obstacle = out.F, out.v_des, out.case, out.obstacle
        else:
            F = np.empty((m, 2))
            v_des = np.empty(m)
            case = np.empty(m, dtype=np.int8)
            obstacle = np.empty(m, dtype=np.int8)
            for j, rows in groups:
                out = self.navigators[j].step(H[rows], theta[rows], Vr[rows], T[rows], O[rows], Vo[rows],
                                              self.dt, ids=active[rows], check=False)
                F[rows] = out.F
                v_des[rows] = out.v_des
                case[rows] = out.case
                obstacle[rows] = out.obstacle

        # 3. control, once over all active slots
        tl, tr = self.controller.torques(F, v_des, theta, omega, v, self.dt,
                                         ids=None if m == nsim else active)
        self.log_F[r, sel] = F
        self.log_case[r, sel] = case
        self.log_obstacle[r, sel] = obstacle

        # 4. outcome of the state just read; ties go to the worse outcome. A NaN or inf
        # anywhere in the state read makes the sum non-finite.
        state_sum = (H[:, 0] + H[:, 1] + theta + omega + v
                     + O.reshape(m, -1).sum(axis=1) + Vo.reshape(m, -1).sum(axis=1))
        diverged = ~np.isfinite(state_sum) | self.warning_number[sel].any(axis=1)
        reached = np.hypot(H[:, 0] - T[:, 0], H[:, 1] - T[:, 1]) <= GOAL_TOLERANCE
        timeout = k >= self.max_steps
        wall = self.touched_wall[sel]
        collision = self.touched_opponent[sel]
        done = diverged | collision | wall | reached | timeout
        any_done = bool(done.any())
        outcome = None  # most steps end no trial: the outcomes are only sorted out when one does
        if any_done:
            outcome = np.where(timeout, _TIMEOUT, _RUNNING)
            outcome = np.where(reached, _SUCCESS, outcome)
            outcome = np.where(wall, _WALL, outcome)
            outcome = np.where(collision, _COLLISION, outcome)
            outcome = np.where(diverged, _DIVERGED, outcome)

        # 5. the others step
        live = active[~done] if any_done else active
        if len(live):
            if any_done:
                self.tau_left[live] = tl[~done]
                self.tau_right[live] = tr[~done]
            else:
                self.tau_left[sel] = tl
                self.tau_right[sel] = tr
            view.set_wheel_torques(self.tau_left, self.tau_right)
            kl = self.step[live]
            tables = self.slot_table[live]
            self.cmd_pos[live] = self.table_pos[tables, kl]
            self.cmd_vel[live] = self.table_vel[tables, kl]
            view.set_opponent_targets(self.cmd_pos, self.cmd_vel)
        self._live, self._done, self._outcome, self._any_done = live, done, outcome, any_done
        return live

    def _after_step(self, failed: dict[int, str]) -> None:
        """The step is done: advance the slots that stepped, end trials, refill their slots."""
        active, live, done, outcome = self.active, self._live, self._done, self._outcome
        any_done = self._any_done
        if len(live):
            self.step[live] += 1
        self.g += 1
        # 6. trials that ended: their record, and their slot for the next trial
        if any_done or failed:
            ended = []
            for row in np.flatnonzero(done):
                s = int(active[row])
                name = _OUTCOME_NAMES[int(outcome[row])]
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
                self._release_table(s)
                self.slot_method[s] = -1
                freed.append(s)
            freed = np.array(sorted(freed), dtype=np.int64)
            started = self._start(freed)
            # the slots running now, sorted: those that stepped and did not end, and those started
            running = np.zeros(self.nsim, dtype=bool)
            running[live] = True
            running[freed] = False
            running[started] = True
            active = np.flatnonzero(running)
            groups = self._groups(active)
            self.active, self.groups = active, groups

    def _groups(self, active: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """(method, rows of active) for every method with active slots."""
        methods = self.slot_method[active]
        return [(j, np.flatnonzero(methods == j)) for j in range(len(self.methods)) if (methods == j).any()]

    def _warning_text(self, s: int) -> str | None:
        counts = self.warning_number[s]
        names = [mujoco.mjtWarning(i).name for i in np.flatnonzero(counts)]
        return ", ".join(names) if names else None

    # -- the end of a trial ------------------------------------------------------------------------

    def _gather(self, s: int, outcome: str, warning: str | None) -> dict:
        """Slot s's trial as it ended: copies of its log rows (the ring reuses them), its scene."""
        trial = int(self.slot_trial[s])
        spec = self.specs[trial]
        scenario = self.scenarios[trial]
        self.scenarios[trial] = None  # done with it
        n = int(self.step[s]) + 1  # rows 0..step: the last is the state the outcome was read from
        g0 = int(self.slot_g0[s]) % self.rows
        wrap = g0 + n - self.rows  # rows past the ring's end continue at its start

        def rows(a: np.ndarray) -> np.ndarray:
            # one or two strided slices, copied (the same values as a fancy index over the ring)
            if wrap <= 0:
                return a[g0:g0 + n, s].copy()
            return np.concatenate((a[g0:, s], a[:wrap, s]))

        power = rows(self.log_power)
        power[-1] = 0.0  # the final command is never applied (the row holds a slot's old power)
        log = {
            "t": self.t_grid[:n].copy(),
            "robot_pose": rows(self.log_pose),
            "opp_pos": rows(self.log_opp_pos),
            "opp_vel": rows(self.log_opp_vel),
            "case": rows(self.log_case),
            "F": rows(self.log_F),
            "obstacle": rows(self.log_obstacle),
            "target": self.target[s].copy(),
            "start": np.asarray(scenario.start, dtype=float),
            "omega": rows(self.log_omega),
            "power": power,
        }
        return {"spec": spec, "scenario": scenario, "outcome": outcome, "warning": warning, "n": n,
                "log": log}

    def _complete(self, job: dict) -> dict:
        """The trial's log file and its record, from what _gather copied."""
        spec, scenario, outcome, warning = job["spec"], job["scenario"], job["outcome"], job["warning"]
        n = job["n"]
        method = spec.method
        params = _jsonable(getattr(method, "params", None))
        r, R = method.rings
        time_to_goal = (n - 1) * self.dt if outcome == "success" else None
        robot_path = str(getattr(self.world.robot, "path", ""))
        meta = {
            "method": getattr(method, "name", str(method)),
            "label": _label(method),
            "params": params,
            "seed": int(spec.seed),
            "outcome": outcome,
            "warning": warning,
            "time_to_goal": time_to_goal,
            "robot": robot_path,
            "robot_radius": float(getattr(self.world.robot, "body_radius", 0.1)),
            "opponent_radius": OPPONENT_RADIUS,
            "dt": self.dt,
            "r": r,
            "R": R,
            "scenario": _scenario_json(scenario),  # the scene itself: the log replays on its own
        }
        log = {**job["log"], "meta": np.array(json.dumps(meta))}
        log_path = None
        if self.log_dir is not None:
            log_path = self.log_dir / f"{_safe(_label(method))}_{int(spec.seed)}.npz"
            # built in memory, written in one go: np.savez on a path seeks back over the file for
            # every array's header (12 of them), which costs more than the arrays
            buffer = io.BytesIO()
            np.savez(buffer, **log)
            log_path.write_bytes(buffer.getbuffer())
        # the metric's danger zone is the protocol's, whatever the method's own r: sweeps over r
        # stay comparable
        metrics = trial_metrics(log, outcome, time_to_goal, dt_control=self.dt, r=DANGER_RADIUS)
        record = {
            "method": _label(method),
            "name": getattr(method, "name", str(method)),
            "params": params,
            "seed": int(spec.seed),
            "scenario": getattr(scenario, "name", None),
            "robot": robot_path,
            "outcome": outcome,
            "warning": warning,
            "time_to_goal": time_to_goal,
        }
        for key, value in metrics.items():
            record.setdefault(key, value)
        record["steps"] = n  # control steps logged, the final state included: the log's rows
        record["sim_time"] = (n - 1) * self.dt
        record["log"] = None if log_path is None else str(log_path)
        return record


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


def _label(method) -> str:
    return str(getattr(method, "label", None) or getattr(method, "name", method))


def _safe(label: str) -> str:
    """A label as a file name: path separators and the like become '_'."""
    return re.sub(r"[^A-Za-z0-9._=+-]", "_", label)


def _scenario_json(scenario):
    # Scenario.to_json already gives plain JSON values
    to_json = getattr(scenario, "to_json", None)
    return to_json() if callable(to_json) else None


def _jsonable(x):
    """Parameters as JSON values: dataclasses to dicts, tuples and arrays to lists."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: _jsonable(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return x


__all__ = ["TrialSpec", "run_trials", "OUTCOMES", "CONTROL_SUBSTEPS"]
