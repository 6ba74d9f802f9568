"""Gymnasium environments on ovruf's protocol (docs/envs.md). Importing this module registers

    ovruf/Navigate-v0      NavigateEnv; gymnasium.make_vec(..., vectorization_mode="vector_entry_point")
                           gives NavigateVectorEnv, every sub-env in one mujoco.batch.Batch

so that gymnasium.make("ovruf.envs:ovruf/Navigate-v0") works without importing it first. Needs the
`gym` extra: pip install "ovruf[gym]". `team_env(team=N)`, a team of N robots as a PettingZoo
ParallelEnv (ovruf.envs.team), needs the `marl` extra too: pip install "ovruf[marl]";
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
from ovruf.envs.navigate import NavigateEnv  # noqa: E402
from ovruf.envs.policy import MethodPolicy  # noqa: E402
from ovruf.envs.teamvector import TeamVectorEnv  # noqa: E402
from ovruf.envs.vector import NavigateVectorEnv  # noqa: E402

ENV_ID = "ovruf/Navigate-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="ovruf.envs.navigate:make_env",  # NavigateEnv, or for "human" in a window
        vector_entry_point="ovruf.envs.vector:NavigateVectorEnv",
        # the env ends its own episodes at the protocol's 20 s (truncated): no TimeLimit wrapper
        max_episode_steps=None,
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
           "RewardParams", "TeamEnv", "TeamVectorEnv", "team_env"]
