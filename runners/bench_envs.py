"""The envs' measurements for runners/bench.py: the vector env on mujoco.batch, and a single env
against the bare physics of its own episodes.

vector_env() steps a NavigateVectorEnv of num_envs sub-envs, driven by MethodPolicy with the bench's
methods in turn (sub-env i runs methods[i % len(methods)], protocol seeds from 0, next-step
autoreset), for a fixed number of vector steps after a warm-up: the navigation, control, contact
checks, records and logs of run_trials, plus the observations, rewards, infos and autoresets of a
Gymnasium step. Physics steps per wall second, counted as the engine's are (the sub-envs that
stepped, times the substeps of a control step), so that bench.py sets it beside the closed loop.

single_env() measures one env as Gymnasium's Ant-v5 figure is measured (gymnasium.make, random
actions, reset on every end) and sets it over its reference: the same episodes' controls, recorded
once, replayed into a plain MjData with nothing but `mujoco.mj_step` between them. The replay ends in
the env's own state to the bit, so the reference is the env's physics exactly, contacts and all
(the robot's start, a gentle turn, would flatter or wrong the env by its different physics).
"""

from __future__ import annotations

import time

import bench_trust
import numpy as np

try:
    from ovruf.envs import MethodPolicy, NavigateVectorEnv
except ImportError:  # the gym extra is not installed: bench.py reports NaN
    NavigateVectorEnv = None


def available() -> bool:
    return NavigateVectorEnv is not None


def vector_env(num_envs: int = 256, methods=("ruf", "fruf", "ovruf"), control_steps: int = 600,
               threads=None, warmup: int = 5, timestep=None) -> dict:
    env = NavigateVectorEnv(num_envs, threads=threads, **({} if timestep is None else {"timestep": timestep}))
    policy = MethodPolicy([methods[i % len(methods)] for i in range(num_envs)], env)
    core = env.unwrapped.core
    obs, _ = env.reset(seed=0)
    for _ in range(warmup):
        obs, *_ = env.step(policy(obs))
    stepped = ends = 0
    t0 = time.perf_counter()
    for _ in range(control_steps):
        # the slots that step now: those running, not those that autoreset instead
        stepped += int(core.running.sum())
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        ends += int((terminated | truncated).sum())
    wall = time.perf_counter() - t0
    env.close()
    physics_steps = stepped * core.substeps
    return {"vector_env_steps_per_s": physics_steps / wall, "wall_s": wall, "physics_steps": physics_steps,
            "env_steps": num_envs * control_steps, "episodes_ended": ends, "num_envs": num_envs}


# -- a single env against its bare physics ----------------------------------------------------------

def _episodes(make, actions_of, steps: int) -> dict:
    """A recording pass of `steps` env steps (untimed): env = make(), reset(seed=0), stepped with
    actions_of(policy_state, obs), reset(seed=i) whenever an episode ends, as Gymnasium's Ant figure
    resets. Records what the bare run replays: each episode's start (MuJoCo's integration state after
    the reset) and every control step's ctrl and act as the env wrote them before its physics."""
    import mujoco

    env = make()
    policy = actions_of(env)
    getattr(policy, "restart", lambda: None)()
    ring = env.unwrapped.core.ring
    model, data = ring.model, ring.data
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    ctrl, act = np.zeros((steps, model.nu)), np.zeros((steps, model.na))
    starts, marks = [], []
    physics = ring.step_watching_contacts
    k = [0]

    def recorded(nstep, *args, **kwargs):
        ctrl[k[0]], act[k[0]] = data.ctrl, data.act
        k[0] += 1
        return physics(nstep, *args, **kwargs)

    def start(seed):
        obs, _ = env.reset(seed=seed)
        state = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, state, spec)
        starts.append(state)
        marks.append(k[0])
        return obs

    ring.step_watching_contacts = recorded
    try:
        obs, seed = start(0), 0
        for _ in range(steps):
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            if terminated or truncated:
                seed += 1
                obs = start(seed)
    finally:
        ring.step_watching_contacts = physics
    marks.append(k[0])
    return {"env": env, "policy": policy, "starts": starts, "marks": marks, "ctrl": ctrl[:k[0]],
            "act": act[:k[0]], "steps": steps, "qpos": data.qpos.copy()}


class RandomActions:
    """Uniform random actions, drawn beforehand (a table, cycled): the same every run."""

    def __init__(self, table: np.ndarray):
        self.table, self.i = table, 0

    def restart(self) -> None:
        self.i = 0

    def __call__(self, _obs) -> np.ndarray:
        self.i += 1
        return self.table[self.i % len(self.table)]


def _env_run(rec: dict) -> float:
    """The recorded episodes again through the env (its step, and the policy's call), process CPU s."""
    env, policy, steps = rec["env"], rec["policy"], rec["steps"]
    getattr(policy, "restart", lambda: None)()
    obs, seed = env.reset(seed=0)[0], 0
    cpu0 = time.process_time()
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        if terminated or truncated:
            seed += 1
            obs = env.reset(seed=seed)[0]
    return time.process_time() - cpu0


def _bare_run(rec: dict, model, data) -> tuple[float, bool]:
    """The same episodes' physics alone: from each episode's start, every control step's recorded
    ctrl and act written into a plain MjData and `mujoco.mj_step(model, data, nstep=substeps)`.
    Process CPU s of the stepping loops (the episodes' starts set outside the clock), and whether the
    replay ended in the env's own state (the same physics, to the bit)."""
    import mujoco

    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    substeps = rec["env"].unwrapped.core.substeps
    ctrl, act, marks = rec["ctrl"], rec["act"], rec["marks"]
    cpu = 0.0
    for e, state in enumerate(rec["starts"]):
        mujoco.mj_setState(model, data, state, spec)
        cpu0 = time.process_time()
        for k in range(marks[e], marks[e + 1]):
            data.ctrl[:] = ctrl[k]
            data.act[:] = act[k]
            mujoco.mj_step(model, data, nstep=substeps)
        cpu += time.process_time() - cpu0
    return cpu, bool(np.array_equal(data.qpos, rec["qpos"]))


def single_env(steps: int = 2000, repeats: int = 3, timestep=None, loads=None) -> dict:
    """single_env_ratio: process CPU per simulated second of one ovruf/Navigate-v0 env
    (gymnasium.make, its wrappers included) stepped with uniform random actions (a seeded generator,
    reset on every end, as Gymnasium's Ant figure), over the bare physics of the same episodes: their
    controls replayed into one MjData with plain mj_step, 5 substeps of 2 ms per 10 ms control step
    (_bare_run). single_env_method_ratio: the same with MethodPolicy("ovruf") choosing the actions,
    its own cost included. The two alternate within each of `repeats` rounds after a warm-up; the
    ratios are of the medians. loads: a bench_trust.LoadLog (the names single_env, single_env_bare).
    Also, what Gymnasium's wrappers add a step (wrappers_us_per_step)."""
    import gymnasium as gym
    import mujoco

    loads = loads or bench_trust.LoadLog()
    kw = {} if timestep is None else {"timestep": timestep}

    def make():
        return gym.make("ovruf.envs:ovruf/Navigate-v0", **kw)

    def random_actions(env):
        low, high = env.action_space.low, env.action_space.high
        return RandomActions(np.random.default_rng(0).uniform(low, high, (997, low.size)).astype(np.float32))

    recs = {"random": _episodes(make, random_actions, steps),
            "method": _episodes(make, lambda env: MethodPolicy("ovruf", env), steps)}
    world = recs["random"]["env"].unwrapped.core.world
    data = mujoco.MjData(world.model)
    simulated = steps * recs["random"]["env"].unwrapped.core.dt
    for rec in recs.values():  # warm-up
        _env_run(rec)
        _bare_run(rec, world.model, data)
    times = {f"{name}_{part}": [] for name in recs for part in ("env", "bare")}
    replayed = True
    for _ in range(repeats):
        for name, rec in recs.items():
            cpu, same = loads.around("single_env_bare", _bare_run, rec, world.model, data)
            times[f"{name}_bare"].append(1e3 * cpu / simulated)
            replayed &= same
            times[f"{name}_env"].append(1e3 * loads.around("single_env", _env_run, rec) / simulated)
    med = {k: float(np.median(v)) for k, v in times.items()}
    wrappers = wrappers_us_per_step(recs["random"]["env"])
    for rec in recs.values():
        rec["env"].close()
    return {"single_env_ratio": med["random_env"] / med["random_bare"],
            "single_env_method_ratio": med["method_env"] / med["method_bare"],
            "cpu_ms_per_sim_s": med, "wrappers_us_per_step": wrappers,
            "replay_is_the_env_physics": replayed, "steps": steps,
            "episodes": {name: len(rec["starts"]) for name, rec in recs.items()}}


def wrappers_us_per_step(env, steps: int = 20000, rounds: int = 5) -> float:
    """What the wrappers gymnasium.make put around the env (OrderEnforcing, PassiveEnvChecker:
    Gymnasium's, not ovruf's) cost a step: the same stack around a stand-in env whose step does
    nothing, against the stand-in alone, process CPU us per step (the smallest of the rounds: a cost
    this small drowns in an env step's noise)."""
    import copy

    import gymnasium as gym
    from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker

    obs = env.observation_space.sample()
    action = env.action_space.sample()

    class StandIn(gym.Env):
        observation_space, action_space = env.observation_space, env.action_space

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return copy.deepcopy(obs), {}  # new arrays each call, as the checker asks

        def step(self, action):
            return copy.deepcopy(obs), 0.0, False, False, {}

    def cost(e):
        e.reset(seed=0)
        e.step(action)  # the checker's first step, outside the clock
        cpu0 = time.process_time()
        for _ in range(steps):
            e.step(action)
        return (time.process_time() - cpu0) / steps

    bare, stack = StandIn(), OrderEnforcing(PassiveEnvChecker(StandIn()))
    best = min(cost(stack) - cost(bare) for _ in range(rounds))
    return 1e6 * best


def single_env_line(se: dict) -> str:
    """bench.py's line on single_env()'s details."""
    ms = se["cpu_ms_per_sim_s"]
    return (f"single env, CPU ms per simulated second: random actions {ms['random_env']:.2f} over bare "
            f"{ms['random_bare']:.2f}, MethodPolicy {ms['method_env']:.2f} over bare "
            f"{ms['method_bare']:.2f}; Gymnasium's wrappers (OrderEnforcing, PassiveEnvChecker) add "
            f"{se['wrappers_us_per_step']:.1f} us a step; {se['steps']} steps a run; "
            f"the bare replay is the env's physics to the bit: {se['replay_is_the_env_physics']}")
