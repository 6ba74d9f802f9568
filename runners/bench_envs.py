"""The vector env's measurement for runners/bench.py: ovruf/Navigate-v0 on mujoco.batch.

vector_env() steps a NavigateVectorEnv of num_envs sub-envs, driven by MethodPolicy with the bench's
methods in turn (sub-env i runs methods[i % len(methods)], protocol seeds from 0, next-step
autoreset), for a fixed number of vector steps after a warm-up: the navigation, control, contact
checks, records and logs of run_trials, plus the observations, rewards, infos and autoresets of a
Gymnasium step. Physics steps per wall second, counted as the engine's are (the sub-envs that
stepped, times the substeps of a control step), so that bench.py sets it beside the closed loop.
"""

from __future__ import annotations

import time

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
