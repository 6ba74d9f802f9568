"""Peers in a fair unit: ovruf's world beside Gymnasium's MuJoCo envs, navground and IR-SIM, in one run.

    python runners/bench_peers.py [--seconds S] [--seeds N] [--nsim N] [--methods LIST] [--repeats N]
                                  [--peers LIST] [--json FILE]

Every row is in two units, from the process's CPU time (every thread, so a Batch's worker threads
count; navground's rows use the thread's clock, as it steps on the calling thread):

- CPU microseconds per physics step: one step of one simulation (a Batch of N simulations takes N
  steps a call);
- CPU milliseconds per simulated second: the same time over the simulated time, summed over the
  simulations. This is the unit in which different step sizes compare.

The rows, by peer (a peer that is not installed is skipped, and the printout says so):

- ovruf: its world (3 opponents, 2 ms) under bare `Batch.step` with constant controls
  (bench_engine.physics_limit), one simulation on one thread and --nsim simulations on every core;
  and `run_trials` on the protocol (every built-in method, or --methods, x --seeds seeds, in
  process, no logs);
- gymnasium: HalfCheetah-v5 and Ant-v5 (10 ms, 5 steps an env step), bare `mj_step` and the env's
  `step`, both with the same uniform random actions, the env reset when it ends;
- navground: 0.7's ORCA in its kinematic simulator on the protocol scenes (runners/navground_kinematic,
  10 ms): its `world.update` alone, and with our runner around it;
- irsim: IR-SIM, one differential-drive robot and 3 moving obstacles on a 5 m x 4 m field, 10 ms steps.

Which rows do the same work: the bare rows and ovruf's one simulation are MuJoCo stepping a model
(of different sizes); the env rows add a Python API's step to the same physics; ovruf's trials add
navigation, control, contact checks and records to it. navground and IR-SIM step kinematics, no
dynamics or contacts: cheaper work, not a faster engine for the same work.

The contenders alternate within each of --repeats rounds (the order reversed every other round, so
that a drifting load falls on all of them alike), after a warm-up round; each figure is the median
of its rounds. The load average is read before and after each measurement, and a row measured at a
load above the core count is marked as not to be quoted. A runner, not a test: tests run it on a
tiny budget and assert no timing.
"""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")  # IR-SIM imports matplotlib: no window, no backend probing

import argparse  # noqa: E402
import datetime  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass  # noqa: E402

if __package__ in (None, ""):
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # the sibling bench modules
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import bench_trust  # noqa: E402
import numpy as np  # noqa: E402


@dataclass(frozen=True)
class Budget:
    """How much each measurement runs. seconds: CPU seconds a stepping loop runs for (chunks of an
    env step or a control step, until spent); seeds: protocol seeds for the trial rows; nsim: the
    simulations of ovruf's Batch row; methods: the methods of ovruf's trials (None: every built-in)."""

    seconds: float = 1.0
    seeds: int = 10
    nsim: int = 300
    methods: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if not self.seconds > 0:
            raise ValueError(f"seconds: must be > 0, got {self.seconds!r}")
        for name in ("seeds", "nsim"):
            if int(getattr(self, name)) != getattr(self, name) or getattr(self, name) < 1:
                raise ValueError(f"{name}: must be an integer >= 1, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class Sample:
    """One measurement of one row: CPU seconds over physics steps and simulated seconds."""

    cpu_s: float
    steps: int
    simulated_s: float


@dataclass(frozen=True)
class Contender:
    """A peer's measurement: `module` must be importable; measure(budget) -> {row: Sample}."""

    peer: str
    module: str
    install: str
    measure: Callable[[Budget], dict]


def _until_spent(step: Callable[[int], tuple[int, float]], seconds: float) -> Sample:
    """Call step(i) (one chunk: its physics steps and simulated seconds) until `seconds` of CPU."""
    cpu0 = time.process_time()
    steps, simulated, i = 0, 0.0, 0
    while True:
        n, dt = step(i)
        steps, simulated, i = steps + n, simulated + dt, i + 1
        cpu = time.process_time() - cpu0
        if cpu >= seconds:
            return Sample(cpu, steps, simulated)


# ovruf -------------------------------------------------------------------------------------------

def _ovruf(budget: Budget) -> dict:
    import bench_engine

    from ovruf.engine.batch import TrialSpec, run_trials
    from ovruf.navigation import METHODS, parse_method
    from ovruf.protocol import control_substeps
    from ovruf.sim.world import build_world

    world = build_world(n_opponents=3)
    rows = {}
    bare = (("ovruf world, bare Batch.step, 1 simulation, 1 thread", 1, 1),
            (f"ovruf world, bare Batch.step, {budget.nsim} simulations", budget.nsim, None))
    for label, nsim, threads in bare:
        # a short probe sizes the run to the budget (its wall rate: the CPU clock is too coarse here)
        probe = bench_engine.physics_limit(nsim, threads=threads, control_steps=2, world=world)
        per_call = nsim * world.substeps / probe["physics_limit_steps_per_s"]
        calls = max(2, int(budget.seconds / per_call))
        out = bench_engine.physics_limit(nsim, threads=threads, control_steps=calls, world=world)
        steps = nsim * calls * world.substeps
        cpu = out["physics_limit_cpu_us_per_step"] * 1e-6 * steps
        rows[label] = Sample(cpu, steps, steps * world.timestep)
    # the built-ins only: plugins (navground's, when installed) would change the row's work
    methods = budget.methods or tuple(name for name, info in METHODS.items() if info.built_in)
    specs = [TrialSpec(parse_method(m), seed) for m in methods for seed in range(budget.seeds)]
    cpu0 = time.process_time()
    records = run_trials(specs, robot=world)
    cpu = time.process_time() - cpu0
    steps = sum((r["steps"] - 1) * control_substeps(r["timestep"]) for r in records)
    label = f"ovruf trials, {len(methods)} methods x {budget.seeds} seeds"
    rows[label] = Sample(cpu, steps, steps * world.timestep)
    return rows


# Gymnasium ---------------------------------------------------------------------------------------

def _gym_rows(name: str, budget: Budget) -> dict:
    """One Gymnasium MuJoCo env: bare mj_step on its model and data, then its step, same actions."""
    import gymnasium as gym
    import mujoco

    env = gym.make(name)
    env.reset(seed=0)
    sim = env.unwrapped
    low, high = env.action_space.low, env.action_space.high
    actions = np.random.default_rng(0).uniform(low, high, (1000, low.size))
    skip, dt = sim.frame_skip, sim.model.opt.timestep
    model, data = sim.model, sim.data

    def bare(i):
        data.ctrl[:] = actions[i % len(actions)]
        mujoco.mj_step(model, data, nstep=skip)
        return skip, skip * dt

    def step(i):
        _, _, terminated, truncated, _ = env.step(actions[i % len(actions)])
        if terminated or truncated:
            env.reset()
        return skip, skip * dt

    rows = {f"{name}, bare mj_step": _until_spent(bare, budget.seconds)}
    env.reset(seed=0)
    rows[f"{name}, env step (random actions)"] = _until_spent(step, budget.seconds)
    env.close()
    return rows


def _gymnasium(budget: Budget) -> dict:
    return {**_gym_rows("HalfCheetah-v5", budget), **_gym_rows("Ant-v5", budget)}


# navground ---------------------------------------------------------------------------------------

def _navground(budget: Budget) -> dict:
    import navground_kinematic

    c = navground_kinematic.cost("ORCA", budget.seeds, dt=0.01)
    n, simulated = c["updates"], c["simulated_s"]
    return {f"navground ORCA, world.update alone, {budget.seeds} seeds": Sample(c["update_s"], n, simulated),
            f"navground ORCA, with our runner, {budget.seeds} seeds": Sample(c["runner_s"], n, simulated)}


# IR-SIM ------------------------------------------------------------------------------------------

# One robot crossing the field to a goal, three obstacles crossing it the other ways at 0.3 m/s, on
# the protocol's 5 m x 4 m field, at a 10 ms step; collisions are noted, not resolved.
IRSIM_WORLD = """\
world:
  height: 4
  width: 5
  step_time: 0.01
  sample_time: 0.01
  offset: [-2.5, -2]
  collision_mode: 'unobstructed'
robot:
  - kinematics: {name: 'diff'}
    shape: {name: 'circle', radius: 0.1}
    state: [-2.2, -1.7, 0]
    goal: [2.2, 1.7, 0]
    behavior: {name: 'dash'}
    vel_max: [0.7, 1.0]
obstacle:
  - number: 3
    distribution: {name: 'manual'}
    kinematics: {name: 'omni'}
    shape: {name: 'circle', radius: 0.1}
    state: [[-2.2, 1.7], [2.2, -1.7], [0.0, 1.8]]
    goal: [[2.2, -1.7], [-2.2, 1.7], [0.0, -1.8]]
    behavior: {name: 'dash'}
    vel_max: [0.3, 0.3]
"""


def _irsim(budget: Budget) -> dict:
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):  # its import prints each GUI backend it lacks
        import irsim

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "peers.yaml")
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(IRSIM_WORLD)
        env = irsim.make(path, headless=True, log_level="ERROR", seed=0)
    dt = env.step_time

    def step(_):
        env.step()
        if env.done():
            env.reset()
        return 1, dt

    return {"IR-SIM, 1 robot, 3 moving obstacles, 10 ms": _until_spent(step, budget.seconds)}


CONTENDERS = (
    Contender("ovruf", "ovruf", "pip install -e .", _ovruf),
    Contender("gymnasium", "gymnasium", 'pip install "gymnasium[mujoco]"', _gymnasium),
    Contender("navground", "navground", 'pip install "ovruf[navground]"', _navground),
    Contender("irsim", "irsim", "pip install ir-sim", _irsim),
)


def available(contender: Contender) -> bool:
    return importlib.util.find_spec(contender.module) is not None


def _median(xs):
    return float(statistics.median(xs))


def peers(contenders=CONTENDERS, budget: Budget = Budget(), repeats: int = 3, load_reader=None) -> dict:
    """Measure every installed contender in alternating rounds after a warm-up round.

    Returns {"rows": {row: {"peer", "us_per_step", "ms_per_sim_s", "load": [low, high],
    "not_to_quote": why or ""}}, "skipped": {peer: message}, "cores", "repeats", "budget"}.
    """
    if repeats < 1:
        raise ValueError(f"repeats: must be >= 1, got {repeats!r}")
    skipped = {c.peer: f"skipped: {c.peer} is not installed ({c.module} cannot be imported; {c.install})"
               for c in contenders if not available(c)}
    running = [c for c in contenders if c.peer not in skipped]
    warm = Budget(seconds=min(budget.seconds, 0.05), seeds=1, nsim=min(budget.nsim, 4),
                  methods=budget.methods)
    for c in running:  # first calls (imports, compiled kernels, allocators) outside every clock
        c.measure(warm)
    loads = bench_trust.LoadLog(load_reader)
    samples: dict[str, list[Sample]] = {}
    peer_of = {}
    for rnd in range(repeats):
        for c in (running if rnd % 2 == 0 else running[::-1]):
            for row, sample in loads.around(c.peer, c.measure, budget).items():
                samples.setdefault(row, []).append(sample)
                peer_of[row] = c.peer
    cores = os.cpu_count() or 1
    rows = {}
    for row, ss in samples.items():
        peak = loads.peak(peer_of[row])
        why = f"load average {peak:.2f} above the {cores} cores" if peak > cores else ""
        rows[row] = {"peer": peer_of[row],
                     "us_per_step": _median([1e6 * s.cpu_s / s.steps for s in ss]),
                     "ms_per_sim_s": _median([1e3 * s.cpu_s / s.simulated_s for s in ss]),
                     "load": loads.span(peer_of[row]),
                     "not_to_quote": why}
    return {"rows": rows, "skipped": skipped, "cores": cores, "repeats": repeats,
            "budget": {"seconds": budget.seconds, "seeds": budget.seeds, "nsim": budget.nsim,
                       "methods": list(budget.methods) if budget.methods else None}}


def table(result: dict, machine: dict | None = None) -> str:
    """The rows as a Markdown table, the skipped peers and the machine below it."""
    lines = ["| contender | us per physics step | CPU ms per simulated second | load |",
             "|---|---|---|---|"]
    for row, r in result["rows"].items():
        load = "-".join(f"{x:.2f}" for x in r["load"])
        mark = f" (not to be quoted: {r['not_to_quote']})" if r["not_to_quote"] else ""
        lines.append(f"| {row} | {r['us_per_step']:.1f} | {r['ms_per_sim_s']:.2f} | {load}{mark} |")
    lines.append("")
    lines += list(result["skipped"].values())
    if machine:
        lines.append(f"{datetime.date.today().isoformat()}; {machine['cpus']} CPUs, {machine['cpu']}, "
                     f"Python {machine['python']}; medians of {result['repeats']} alternating rounds")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                epilog="Figures from a shared machine: compare rows of one run, never runs.")
    p.add_argument("--seconds", type=float, default=1.0,
                   help="CPU seconds each stepping measurement runs for (default 1.0)")
    p.add_argument("--seeds", type=int, default=10,
                   help="protocol seeds of the trial rows: ovruf's (every built-in method) and navground's "
                   "(default 10)")
    p.add_argument("--nsim", type=int, default=300, help="simulations of ovruf's Batch row (default 300)")
    p.add_argument("--methods", default=None, metavar="LIST",
                   help="comma-separated methods of ovruf's trials (default: every built-in method)")
    p.add_argument("--repeats", type=int, default=3, help="alternating rounds (default 3)")
    p.add_argument("--peers", default=None, metavar="LIST",
                   help="comma-separated peers to measure (default all: "
                   f"{', '.join(c.peer for c in CONTENDERS)})")
    p.add_argument("--json", metavar="FILE", default=None, help="also write the result as JSON")
    a = p.parse_args(argv)
    chosen = CONTENDERS
    if a.peers is not None:
        names = [n.strip() for n in a.peers.split(",") if n.strip()]
        known = {c.peer: c for c in CONTENDERS}
        unknown = [n for n in names if n not in known]
        if unknown or not names:
            p.error(f"--peers: unknown peer {unknown[0]!r} (known: {', '.join(known)})" if unknown
                    else "--peers: name at least one peer")
        chosen = tuple(known[n] for n in names)
    if a.repeats < 1:
        p.error("--repeats: must be >= 1")
    methods = None
    if a.methods is not None:
        from ovruf.navigation import parse_method

        methods = tuple(m.strip() for m in a.methods.split(",") if m.strip())
        try:
            for m in methods:
                parse_method(m)
        except ValueError as exc:
            p.error(f"--methods: {exc}")
        if not methods:
            p.error("--methods: name at least one method")
    try:
        budget = Budget(a.seconds, a.seeds, a.nsim, methods)
    except ValueError as exc:
        p.error(f"--{exc}")
    result = peers(chosen, budget, a.repeats)
    from bench import machine

    result["machine"] = machine()
    result["date"] = datetime.date.today().isoformat()
    print(table(result, result["machine"]))
    if a.json:
        with open(a.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=2)
            fh.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
