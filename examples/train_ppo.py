"""Train PPO (Stable-Baselines3) on ovruf/Navigate-v0's batched env, then judge it as ovruf judges a method.

    python examples/train_ppo.py --out results/ppo_quick                    # 20,000 steps: a quick look
    python examples/train_ppo.py --timesteps 250000 --out results/ppo       # about 5 minutes on 2 cores

Training: --envs sub-envs in one mujoco.batch.Batch (ovruf.envs.sb3.make_vec_env), each episode a
protocol scene on a seed drawn from the sub-env's generator (seeded by --seed), the action a heading
and a speed in [-1, 1] (normalize_actions) held for --action-repeat control steps of 10 ms, the
env's own reward (docs/envs.md, "Reward"). Every episode's return, length and outcome go to
OUT/learning_curve.csv and OUT/learning_curve.png.

Judging: the trained model (ModelPolicy) and the --baselines methods (MethodPolicy, at the protocol's
100 Hz, each episode the method's trial of `ovruf trials`) drive the same env on the held-out
protocol seeds 0 .. --eval-seeds - 1, one episode each; no training episode ran on one of them
(checked). The records go to OUT/trials.jsonl, and ovruf's report reads them like any run:
OUT/summary.md and summary.csv, with Wilson intervals and exact McNemar tests on the shared seeds.
The model is saved as OUT/ppo_model.zip. Needs the rl extra: pip install -e ".[rl]".
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

from ovruf.engine.rundir import read_records, record_line  # noqa: E402
from ovruf.envs import MethodPolicy, NavigateVectorEnv  # noqa: E402
from ovruf.envs.sb3 import ModelPolicy, make_vec_env  # noqa: E402
from ovruf.report.summary import write_report  # noqa: E402

LABEL = "ppo"  # the records' method label of the trained policy
# sub-env i's first training scene is protocol seed FIRST_SCENE + i (+ --seed x --envs), far from the
# held-out seeds 0 .. N-1; every later one is drawn from [0, 2**63) by the sub-env's generator
FIRST_SCENE = 10**9


class Episodes(BaseCallback):
    """Every training episode as it ends: the step count so far, its return, length, outcome, seed."""

    def __init__(self):
        super().__init__()
        self.rows: list[dict] = []

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            if done:
                record = info["record"]
                self.rows.append({"timesteps": self.num_timesteps, "return": info["episode"]["r"],
                                  "length": info["episode"]["l"], "outcome": record["outcome"],
                                  "seed": record["seed"]})
        return True


def train(a) -> tuple[PPO, list[dict], float]:
    venv = make_vec_env(a.envs, threads=a.threads, action_repeat=a.action_repeat, normalize_actions=True)
    # the policy is a small MLP: one torch thread, the cores left to the Batch's physics (torch's
    # default of one thread per core made PPO 4 times slower on a loaded 2-core machine)
    torch.set_num_threads(1)
    # one rollout is n_steps x envs steps; minibatches of a quarter of it
    n_steps = max(16, min(128, a.timesteps // (4 * a.envs)))
    # the actions' initial spread: e^-1 = 0.37 (SB3's default of 1 is a heading anywhere in +-pi at every
    # 0.1 s, which goes nowhere and collides: PPO then learns to stand still); the mean action, [0, 0],
    # is straight ahead at half speed
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=max(64, n_steps * a.envs // 4), n_epochs=5,
                gamma=0.99, learning_rate=3e-4, seed=a.seed, device="cpu", verbose=0,
                policy_kwargs={"log_std_init": a.log_std_init})
    # PPO's seed seeds the env too (VecEnv.seed(seed): scenes seed + i): the training's own come after
    venv.seed(FIRST_SCENE + a.seed * a.envs)
    episodes = Episodes()
    began = time.perf_counter()
    model.learn(total_timesteps=a.timesteps, callback=episodes)
    seconds = time.perf_counter() - began
    venv.close()
    return model, episodes.rows, seconds


def evaluate(make_policy, seeds: list[int], **env_kwargs) -> list[dict]:
    """One episode per seed, all at once in one vector env: the records, in seed order."""
    env = NavigateVectorEnv(len(seeds), autoreset_mode="disabled", **env_kwargs)
    policy = make_policy(env)
    obs, _ = env.reset(seed=seeds)
    records: dict[int, dict] = {}
    while len(records) < len(seeds):
        obs, _, _, _, info = env.step(policy(obs))
        for i in np.flatnonzero(info.get("_record", [])):
            records[int(i)] = info["record"][i]
    env.close()
    return [records[i] for i in range(len(seeds))]


def plot_curve(rows: list[dict], path: Path, window: int = 50) -> None:
    """The training episodes' return and success share, each a running mean over `window` episodes."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True, constrained_layout=True)
    if rows:
        x = np.array([r["timesteps"] for r in rows])
        ret = np.array([r["return"] for r in rows])
        won = np.array([r["outcome"] == "success" for r in rows], dtype=float)
        w = max(1, min(window, len(rows)))
        kernel = np.ones(w) / w
        top.plot(x, ret, ".", ms=2, color="0.7", label="episode")
        top.plot(x[w - 1:], np.convolve(ret, kernel, "valid"), color="C0", label=f"mean of {w}")
        bottom.plot(x[w - 1:], np.convolve(won, kernel, "valid"), color="C2")
        top.legend(loc="lower right", fontsize=8)
    top.set_ylabel("episode return")
    bottom.set_ylabel("success share")
    bottom.set_ylim(-0.02, 1.02)
    bottom.set_xlabel("environment steps (each held for the control period)")
    top.set_title("PPO on ovruf/Navigate-v0: training episodes")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--timesteps", type=int, default=20_000, metavar="N",
                   help="PPO's environment steps (default 20000, a quick look; 250000: about 5 minutes)")
    p.add_argument("--envs", type=int, default=16, metavar="N", help="sub-envs in the Batch (default 16)")
    p.add_argument("--action-repeat", type=int, default=10, metavar="K",
                   help="control steps of 10 ms an action is held (default 10: 10 Hz)")
    p.add_argument("--seed", type=int, default=0, help="the training's seed: scenes, PPO (default 0)")
    p.add_argument("--eval-seeds", type=int, default=100, metavar="N",
                   help="held-out protocol seeds 0 .. N-1 to judge on (default 100)")
    p.add_argument("--baselines", default="ovruf,ruf", metavar="METHODS",
                   help="methods judged beside it through the same env, comma-separated (default ovruf,ruf)")
    p.add_argument("--log-std-init", type=float, default=-1.0, metavar="X",
                   help="the log of the actions' initial standard deviation (default -1.0)")
    p.add_argument("--threads", type=int, default=None, help="the Batch's threads (default: every CPU)")
    p.add_argument("--out", default="results/ppo", metavar="DIR", help="output directory")
    a = p.parse_args(argv)
    for flag, value in (("--timesteps", a.timesteps), ("--envs", a.envs),
                        ("--action-repeat", a.action_repeat), ("--eval-seeds", a.eval_seeds)):
        if value < 1:
            p.error(f"{flag}: must be >= 1")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)

    model, rows, seconds = train(a)
    model.save(out / "ppo_model.zip")
    with open(out / "learning_curve.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["timesteps", "return", "length", "outcome", "seed"])
        writer.writeheader()
        writer.writerows(rows)
    plot_curve(rows, out / "learning_curve.png")
    held_out = list(range(a.eval_seeds))
    trained_on = {r["seed"] for r in rows}
    if trained_on & set(held_out):  # scene seeds are drawn from [0, 2**63): never, in practice
        print(f"error: training episodes ran on held-out seeds {sorted(trained_on & set(held_out))}")
        return 1
    print(f"trained {model.num_timesteps} steps in {seconds:.0f} s ({model.num_timesteps / seconds:.0f} "
          f"steps/s), {len(rows)} episodes on {len(trained_on)} seeds, none of them held out")

    began = time.perf_counter()
    records = evaluate(lambda env: ModelPolicy(model, env), held_out, label=LABEL,
                       action_repeat=a.action_repeat, normalize_actions=True)
    for method in [m.strip() for m in a.baselines.split(",") if m.strip()]:
        records += evaluate(lambda env, m=method: MethodPolicy(m, env), held_out)
    print(f"judged on {len(held_out)} held-out seeds in {time.perf_counter() - began:.0f} s")
    jsonl = out / "trials.jsonl"
    jsonl.write_text("".join(record_line(r) for r in records))
    paths, summary = write_report(read_records(jsonl, repair=False), out,
                                  title=f"PPO ({model.num_timesteps} steps) beside the built-ins, "
                                        f"held-out seeds 0-{a.eval_seeds - 1}")
    for row in summary:
        print(f"  {row['method']:<8} success {row['success_rate']:.0%}")
    print(f"wrote {jsonl}, {paths['md']} and {out / 'learning_curve.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
