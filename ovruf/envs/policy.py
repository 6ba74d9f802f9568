"""MethodPolicy: any registered navigation method as a policy of an ovruf env (docs/envs.md).

    env = gymnasium.make("ovruf.envs:ovruf/Navigate-v0")
    policy = MethodPolicy("ovruf", env)
    obs, info = env.reset(seed=0)
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            break          # info["record"] is ovruf trials' record of OV-RUF on seed 0, bit for bit

The policy reads the env's state itself (a method needs the world's positions, which the
observation has only relative and rounded to float32) and navigates with the task's own part
(ovruf.trial.navigation.MethodNavigation), as `ovruf trials` does. Its action stands for the method's
command; given back to step() unchanged it applies that command itself, unrounded, so the episode is
the method's trial. Any other action is applied as the action it is, and the episode is then the
policy's (its record carries the env's label).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ovruf.errors import quote
from ovruf.navigation import Method, parse_method
from ovruf.trial.navigation import MethodNavigation


def _method(value, where: str) -> Method:
    if isinstance(value, Method):
        return value
    if isinstance(value, str):
        try:
            return parse_method(value)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
    raise ValueError(f"{where}: expected a method name such as 'ovruf' or a Method, got {quote(value)}")


def _core(env):
    core = getattr(getattr(env, "unwrapped", env), "core", None)
    if core is None:
        raise ValueError(f"env: expected an ovruf env (ovruf/Navigate-v0, single or vector, or a team "
                         f"env), got {quote(env)}")
    return core


class MethodPolicy:
    """A registered method (built-in or a plugin's) driving an ovruf env, as `ovruf trials` drives it.

    `policy(obs)` is the action for the env's current state (the obs argument is taken for the usual
    signature; the env's state is what counts). The env navigates every state it reads while the
    policy is attached (as `ovruf trials` navigates every state, the last included), so a call costs
    nothing and any number of calls return the same action. Attaching it to the env replaces any
    policy attached before; episodes already under way when it attaches are not the method's.

    Args:
        name_or_method: A method string ("ovruf", "ovruf:weights=1/1/1/0.5"), a Method, or for a
            vector env a sequence of them, one per sub-env, None for a sub-env it does not drive
            (its action rows are then 0, for the caller to fill).
        env: The env (NavigateEnv or NavigateVectorEnv, wrapped or not) it drives.

    Raises:
        ValueError: An unknown method, or a sequence whose length is not the env's sub-env count.
        RuntimeError: When called before the env's reset, or after another policy was attached.
    """

    def __init__(self, name_or_method, env):
        core = _core(env)
        n = core.nsim
        if isinstance(name_or_method, Sequence) and not isinstance(name_or_method, str):
            methods = [None if m is None else _method(m, f"name_or_method[{i}]")
                       for i, m in enumerate(name_or_method)]
            if len(methods) != n:
                raise ValueError(f"name_or_method: {len(methods)} methods for {n} sub-env(s); give one "
                                 "method, or one per sub-env")
            if all(m is None for m in methods):
                raise ValueError("name_or_method: no method for any sub-env")
        else:
            methods = [_method(name_or_method, "name_or_method")] * n
        self.methods: list[Method] = []
        index = []
        for m in methods:
            if m is not None and m not in self.methods:
                self.methods.append(m)
            index.append(-1 if m is None else self.methods.index(m))
        self.slot_method = np.array(index, dtype=np.int64)
        self.core = core
        self.navigation = MethodNavigation(self.methods, n)
        # every slot keeps its method for good (the env never ends the part's trials, it starts them
        # again): the part's groups of rows by method then hold for any rows the env hands it
        self.navigation.slot_method[:] = self.slot_method
        core.attach(self)

    @property
    def method(self) -> Method | list[Method]:
        """The method, or for several the list, one per sub-env (None where it drives none)."""
        if len(self.methods) == 1 and (self.slot_method >= 0).all():
            return self.methods[0]
        return [self.methods[i] if i >= 0 else None for i in self.slot_method]

    def method_of(self, slot: int) -> Method:
        return self.methods[int(self.slot_method[slot])]

    def initialize_episode(self, slots: np.ndarray) -> None:
        """The env started episodes in these slots: the methods' trials start again (ORCA's agents)."""
        self.navigation.initialize_episode(slots, self.slot_method[slots])

    def navigate(self, state):
        """The methods' command of every slot from the env's state (the env asks, once per state)."""
        return self.navigation.command(state)

    def __call__(self, obs=None) -> np.ndarray:
        core = self.core
        if core.state is None:
            raise RuntimeError("MethodPolicy: reset the env before asking for an action")
        if core.policy is not self:
            raise RuntimeError("MethodPolicy: another policy was attached to this env since")
        return core.as_actions(core.offered.copy())
