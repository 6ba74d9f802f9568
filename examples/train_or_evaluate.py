"""Evaluate policies on ovruf's protocol through Gymnasium, and report them beside the built-in methods.

    python examples/train_or_evaluate.py --out results/env_eval             # 100 seeds
    python examples/train_or_evaluate.py --seeds 5 --out results/env_quick  # a quick look
    python examples/train_or_evaluate.py --opponent-behavior pursue        # opponents that chase

Each policy runs once on every protocol seed 0 .. N-1, in one vector env (ovruf/Navigate-v0, every
sub-env in one mujoco.batch.Batch): a random policy, and OV-RUF through MethodPolicy, labelled
"ovruf-env". The built-in methods run the same seeds through ovruf's engine (--baselines). Every
record goes to OUT/trials.jsonl, one line per episode, the format of `ovruf trials`; then ovruf's
report reads it like any other run: OUT/summary.md and summary.csv, with Wilson intervals and exact
McNemar tests between every pair on the shared seeds. "ovruf-env" and "ovruf" are the same trials
(McNemar p = 1, no discordant seed): the env is the benchmark. --opponent-behavior NAME runs every
episode and every baseline under that behaviour (scripted, pursue, orca, as ovruf trials takes it).

To evaluate a trained policy, add it to POLICIES: a function of the vector env returning a function
from the batched observation to the batched action (a Stable-Baselines3 model: lambda env: lambda obs:
model.predict(obs, deterministic=True)[0]).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.engine.rundir import read_records, record_line
from ovruf.envs import ENV_ID, MethodPolicy
from ovruf.navigation import Method, parse_method
from ovruf.report.summary import write_report


def random_policy(env):
    env.action_space.seed(0)
    return lambda obs: env.action_space.sample()


def ovruf_policy(env):
    return MethodPolicy(Method("ovruf", label="ovruf-env"), env)


# label -> make(env) -> policy(obs) -> actions. A label is the records' method label: not a method's name.
POLICIES = {"random": random_policy, "ovruf-env": ovruf_policy}


def evaluate(label: str, make_policy, seeds: list[int], behavior: str = "scripted") -> list[dict]:
    """One episode per seed, all at once, under the opponent behaviour: the records, in seed order."""
    env = gym.make_vec(f"ovruf.envs:{ENV_ID}", num_envs=len(seeds), vectorization_mode="vector_entry_point",
                       autoreset_mode="disabled", label=label, opponent_behavior=behavior)
    policy = make_policy(env)
    obs, _ = env.reset(seed=seeds)
    records: dict[int, dict] = {}
    while len(records) < len(seeds):
        obs, _, _, _, info = env.step(policy(obs))
        for i in np.flatnonzero(info.get("_record", [])):
            records[int(i)] = info["record"][i]
    env.close()
    return [records[i] for i in range(len(seeds))]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=100, metavar="N",
                   help="protocol seeds 0 .. N-1 (default 100)")
    p.add_argument("--out", default="results/env_eval", metavar="DIR", help="output directory")
    p.add_argument("--baselines", default="ruf,fruf,ovruf,apf,uvf,orca", metavar="METHODS",
                   help="built-in methods run through the engine on the same seeds, comma-separated "
                   "('' for none)")
    p.add_argument("--opponent-behavior", default="scripted", metavar="NAME",
                   help="what the opponents do: scripted (default), pursue, orca")
    a = p.parse_args(argv)
    if a.seeds < 1:
        p.error("--seeds: must be >= 1")
    seeds = list(range(a.seeds))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    records = []
    for label, make in POLICIES.items():
        mine = evaluate(label, make, seeds, a.opponent_behavior)
        print(f"{label}: {sum(r['outcome'] == 'success' for r in mine)}/{len(seeds)} successes")
        records += mine
    baselines = [parse_method(m) for m in a.baselines.split(",") if m.strip()]
    records += run_trials([TrialSpec(m, s, None, a.opponent_behavior) for m in baselines for s in seeds])
    jsonl = out / "trials.jsonl"
    jsonl.write_text("".join(record_line(r) for r in records))
    # read back as any run is read (each record checked field by field), then reported
    title = "Policies in ovruf/Navigate-v0" + ("" if a.opponent_behavior == "scripted"
                                               else f", {a.opponent_behavior} opponents")
    paths, rows = write_report(read_records(jsonl, repair=False), out, title=title)
    for row in rows:
        print(f"  {row['method']:<12} success {row['success_rate']:.0%}")
    print(f"wrote {jsonl} and {paths['md']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
