"""Gymnasium environments on ovruf's protocol (docs/envs.md). Importing this module registers

    ovruf/Navigate-v0      NavigateEnv; gymnasium.make_vec(..., vectorization_mode="vector_entry_point")
                           gives NavigateVectorEnv, every sub-env in one mujoco.batch.Batch

so that gymnasium.make("ovruf.envs:ovruf/Navigate-v0") works without importing it first. Needs the
`gym` extra: pip install "ovruf[gym]". For learning (docs/learning.md): the options action_repeat,
normalize_actions and episode_statistics, max_episode_steps(action_repeat), and ovruf.envs.sb3 (the
`rl` extra), the batched env as a Stable-Baselines3 VecEnv. `team_env(team=N)`, a team of N robots as
a PettingZoo ParallelEnv (ovruf.envs.team), needs the `marl` extra too: pip install "ovruf[marl]";
TeamVectorEnv, many teams in one Batch (ovruf.envs.teamvector), only gymnasium.
"""

import os

# before mujoco loads, which fixes its GL backend: render_mode="rgb_array" draws offscreen
os.environ.setdefault("MUJOCO_GL", "egl")

try:
    import gymnasium
except ImportError:  # pragma: no cover - the extra is installed in every test environment
    raise ImportError('ovruf.envs needs gymnasium: pip install "ovruf[gym]"') from None

from ovruf.envs.config import EnvConfig, PolicyDriver, RewardParams  # noqa: E402
from ovruf.envs.navigate import CONTROL_STEPS, NavigateEnv, max_episode_steps  # noqa: E402
from ovruf.envs.policy import MethodPolicy  # noqa: E402
from ovruf.envs.teamvector import TeamVectorEnv  # noqa: E402
from ovruf.envs.vector import NavigateVectorEnv  # noqa: E402

ENV_ID = "ovruf/Navigate-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="ovruf.envs.navigate:make_env",  # NavigateEnv, or for "human" in a window
        vector_entry_point="ovruf.envs.vector:NavigateVectorEnv",
        # the protocol's 20 s in control steps, at which the env ends its own episodes (truncated);
        # with action_repeat=k it ends them by env step ceil(2000 / k) (max_episode_steps(k)), so that
        # make's TimeLimit(2000) never cuts one short, and make_vec hands 2000 to NavigateVectorEnv,
        # which takes any count at or above its own
        max_episode_steps=CONTROL_STEPS,
    )


try:  # the team env needs pettingzoo, the marl extra: ovruf.envs works without it
    from ovruf.envs.team import TeamEnv, team_env  # noqa: E402
except ImportError as exc:
    if exc.name != "pettingzoo":
        raise
    TeamEnv = None

    def team_env(team: int = 3, **kwargs):
        """The team env needs PettingZoo: pip install "ovruf[marl]"."""
        raise ImportError('ovruf.envs.team_env needs pettingzoo: pip install "ovruf[marl]"')


__all__ = ["ENV_ID", "EnvConfig", "MethodPolicy", "NavigateEnv", "NavigateVectorEnv", "PolicyDriver",
           "RewardParams", "max_episode_steps", "TeamEnv", "TeamVectorEnv", "team_env"]
