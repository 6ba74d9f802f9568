"""A trial stepped live for the viewer: ovruf/Navigate-v0 (NavigateEnv) driven by the method's
MethodPolicy, one control step at a time on the env's one MjData, which the window shows.

An action equal to the policy's offer applies the method's own command, so the trial watched is the
trial `ovruf trials` runs for that method and seed, record for record (tests/test_viewer.py holds
the two equal).
"""

from __future__ import annotations

from ovruf.engine.plan import DEFAULT_MOTION, Plan
from ovruf.envs.navigate import NavigateEnv
from ovruf.envs.policy import MethodPolicy
from ovruf.scenes.draw import protocol_scenario
from ovruf.video.triallog import TrialLog


class LiveTrials:
    """The plan's methods, live, on any seed: one env for all of them (its world is the plan's)."""

    def __init__(self, plan: Plan):
        self.plan = plan
        robot = (plan.robot or {}).get("robot")
        self.env = NavigateEnv(robot=robot, n_opponents=plan.opponents,
                               opponent_behavior=plan.opponent_behavior, timestep=plan.timestep,
                               perception=plan.perception)
        self.core = self.env.core
        self.world = self.core.world
        self.data = self.core.batch  # the env's one MjData (envs.single.SingleRing)
        self.labels = [m.label for m in plan.methods]
        self._policy: MethodPolicy | None = None
        self._method = None

    def seeds(self, seed: int, step: int) -> int:
        """The seed `step` away from `seed` (live: any seed from 0 on)."""
        return max(0, seed + step)

    def open(self, index: int, seed: int) -> LiveTrial:
        method = self.plan.methods[index]
        if method != self._method:  # attaching replaces the policy before; the reset below starts afresh
            self._policy, self._method = MethodPolicy(method, self.env), method
        return LiveTrial(self, method, seed)

    def close(self) -> None:
        self.env.close()


class LiveTrial:
    def __init__(self, trials: LiveTrials, method, seed: int):
        self.trials, self.method, self.seed = trials, method, seed
        self.world, self.data = trials.world, trials.data
        self.restart()

    def restart(self) -> None:
        plan = self.trials.plan
        scene = plan.scenario if plan.scenario is not None else protocol_scenario(
            self.seed, plan.opponents, plan.opponent_motion or DEFAULT_MOTION)
        self.obs, _ = self.trials.env.reset(seed=self.seed, options={"scenario": scene})
        self.ended, self.record = False, None

    @property
    def t(self) -> float:
        core = self.trials.core
        return float(core.ctx.step[0]) * core.dt

    def step(self) -> None:
        """One control step, unless the trial has ended."""
        if self.ended:
            return
        env = self.trials.env
        self.obs, _, terminated, truncated, info = env.step(self.trials._policy(self.obs))
        if terminated or truncated:
            self.ended, self.record = True, info["record"]

    def seek(self, t: float, most: int) -> None:
        """Steps until time t (at most `most` of them: a slow step drops behind, never freezes the window)."""
        dt = self.trials.core.dt
        for _ in range(most):
            if self.ended or self.t + 0.5 * dt > t:
                return
            self.step()

    def log(self) -> TrialLog:
        log = self.trials.core.episode_log(0)
        if not self.ended:  # the running episode's meta lacks the radii the engine writes at its end
            r, R = self.method.rings
            log = {**log, "meta": {**log["meta"], "r": r, "R": R}}
        return TrialLog.load(log)

    def frame(self) -> tuple[TrialLog, int]:
        """The log so far and the row shown: its last."""
        lg = self.log()
        return lg, len(lg.t) - 1
