"""A trial log read back for a replay (docs/internals.md, 'Trial log'): its arrays checked, and its meta
parsed into what a panel shows (the method's label, cases and colours, the scene, the outcome).

numpy only, no MuJoCo: a log is read, and refused with a message naming the file and field, before
any world is built.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ovruf.errors import UserError
from ovruf.navigation import METHODS, OVRUFParams
from ovruf.navigation.palette import default_case_colours
from ovruf.scenes.draw import scene_caption


@dataclass(frozen=True)
class TrialLog:
    """One trial's log (docs/internals.md, 'Trial log'), with its meta parsed."""

    t: np.ndarray
    robot_pose: np.ndarray
    opp_pos: np.ndarray
    case: np.ndarray
    obstacle: np.ndarray
    target: np.ndarray
    meta: dict
    source: str
    F: np.ndarray | None = None  # (N, 2) the method's heading, when the log has it
    # what the method saw, in a log of a trial run under a perception (None in one without)
    seen_robot_pose: np.ndarray | None = None  # (N, 3)
    seen_opp_pos: np.ndarray | None = None  # (N, K, 2)
    seen_opp_vel: np.ndarray | None = None  # (N, K, 2)
    # a team's trial: every robot's pose (robot 0 first) over this robot's rows (None in a one-robot log)
    team_pose: np.ndarray | None = None  # (N, team, 3)

    @property
    def team(self) -> int:
        """Robots of ours in the trial (1 for a one-robot log)."""
        return 1 if self.team_pose is None else int(self.team_pose.shape[1])

    @property
    def robot_index(self) -> int:
        """Which of the team this log's robot is (0 for a one-robot log)."""
        return int(self.meta.get("robot_index", 0))

    @property
    def label(self) -> str:
        return str(self.meta.get("label") or self.meta.get("method") or Path(self.source).stem)

    @property
    def outcome(self) -> str:
        return str(self.meta.get("outcome") or "")

    @property
    def behavior(self) -> str:
        """What the opponents did (ovruf.opponents.behaviors), from the meta; a log written by hand that
        names none ran the trials' default, scripted."""
        return str(self.meta.get("opponent_behavior") or "scripted")

    @property
    def perception(self) -> str:
        """What the method saw, in words: the meta's perception label ("" for the exact state, or a
        log that names none)."""
        seen = self.meta.get("perception")
        if isinstance(seen, dict):
            seen = seen.get("label") or seen.get("name")
        return "" if not seen or seen == "none" else str(seen)

    @property
    def scene(self) -> str:
        """The panel's scene and seed in words (scenarios.scene_caption), from the meta."""
        scene = self.meta.get("scenario")
        name = scene.get("name") if isinstance(scene, dict) else None
        seed = self.meta.get("seed")
        # the seed shapes a fixed scene's trial where its opponents react or its perception draws noise
        seeded = self.behavior != "scripted" or bool(self.perception) or self.seen_opp_pos is not None
        return scene_caption(name if isinstance(name, str) else None, seed if isinstance(seed, int) else None,
                             seeded=seeded)

    @property
    def rings(self) -> tuple[float, float]:
        """(r, R) drawn around the obstacle answered to: the meta's (the engine writes Method.rings
        there), else OV-RUF's defaults, as Method.rings falls back for a method without radii."""
        default = OVRUFParams()
        return float(self.meta.get("r", default.r)), float(self.meta.get("R", default.R))

    @property
    def case_names(self) -> dict[int, str]:
        """The method's own cases, {number: "number name"}, from the meta (the engine writes them);
        {} for a method without cases, or a log that names none: its case boxes show the number."""
        return {int(c): f"{c} {name}" for c, name in self._cases.items()}

    @property
    def _cases(self) -> dict:
        cases = self.meta.get("cases", {})
        if not isinstance(cases, dict):
            raise UserError(f"{self.source}: meta cases is not a JSON object {{number: name}}")
        return cases

    @cached_property  # read every frame: worked out once
    def case_colours(self) -> dict[int, tuple[float, float, float]]:
        """The method's own colour of each case, {number: rgb}: the meta's (the engine writes them),
        else its registry entry's, else the user palette's over the meta's cases ({} for none: a case
        it does not name is grey)."""
        cases = self._cases
        colours = self.meta.get("case_colours")
        if isinstance(colours, dict):
            try:
                return {int(c): _rgb(v) for c, v in colours.items()}
            except (TypeError, ValueError):
                raise UserError(f"{self.source}: meta case_colours holds a colour that is not 3 "
                                "numbers in [0, 1]") from None

        info = METHODS.get(str(self.meta.get("method")))
        if info is not None and {str(c): name for c, name in info.cases} == cases:
            return info.case_rgb
        return default_case_colours(int(c) for c in cases)

    @property
    def t_end(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    @classmethod
    def load(cls, log) -> TrialLog:
        if isinstance(log, TrialLog):
            return log
        source = "<dict>"
        if not isinstance(log, dict):
            source = str(log)
            try:
                with np.load(source, allow_pickle=False) as z:
                    log = {k: z[k] for k in z.files}
            except FileNotFoundError:
                raise UserError(f"{source}: trial log not found") from None
            except Exception as exc:  # a cut or corrupt zip fails in zipfile, in zlib or in numpy
                raise UserError(f"{source}: not a readable .npz trial log ({type(exc).__name__}: "
                                f"{' '.join(str(exc).split())[:120]})") from None
        missing = [k for k in ("t", "robot_pose", "opp_pos", "case", "target") if k not in log]
        if missing:
            raise UserError(f"{source}: trial log lacks field(s) {', '.join(missing)}")
        meta = log.get("meta", {})
        if isinstance(meta, np.ndarray):
            meta = meta.item() if meta.shape == () else str(meta)
        if isinstance(meta, bytes):
            meta = meta.decode()
        if isinstance(meta, str):
            try:
                meta = json.loads(meta) if meta else {}
            except json.JSONDecodeError:
                raise UserError(f"{source}: field meta is not JSON") from None
        if not isinstance(meta, dict):
            raise UserError(f"{source}: field meta is not a JSON object")

        def field(key, shape, dtype=float, default=None):
            """log[key] as `shape` (-1: any length), finite; a UserError naming the field otherwise."""
            value = log.get(key, default)
            try:
                array = np.asarray(value, dtype=dtype)
                if array.size == 0:  # reshape cannot infer the -1 of an empty array
                    shape = tuple(0 if s == -1 else s for s in shape)
                array = array.reshape(shape)
            except (ValueError, TypeError):
                got = getattr(np.asarray(value), "shape", "?")
                raise UserError(f"{source}: field {key} has shape {got}, expected "
                                f"{tuple('K' if s == -1 else s for s in shape)}") from None
            if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
                raise UserError(f"{source}: field {key} holds NaN or infinite values")
            return array

        t = field("t", (-1,))
        n = len(t)
        if n == 0:
            raise UserError(f"{source}: trial log has no steps")
        if np.any(np.diff(t) <= 0):
            raise UserError(f"{source}: field t must increase step by step")
        opp_pos = field("opp_pos", (n, -1, 2))  # a scene may have no opponents
        k = opp_pos.shape[1]
        return cls(
            t=t,
            robot_pose=field("robot_pose", (n, 3)),
            opp_pos=opp_pos,
            case=field("case", (n,), np.int64),
            obstacle=field("obstacle", (n,), np.int64, np.full(n, -1)),
            target=field("target", (2,)),
            meta=dict(meta),
            source=source,
            F=field("F", (n, 2)) if "F" in log else None,
            seen_robot_pose=field("seen_robot_pose", (n, 3)) if "seen_robot_pose" in log else None,
            seen_opp_pos=field("seen_opp_pos", (n, k, 2)) if "seen_opp_pos" in log else None,
            seen_opp_vel=field("seen_opp_vel", (n, k, 2)) if "seen_opp_vel" in log else None,
            team_pose=field("team_pose", (n, -1, 3)) if "team_pose" in log else None,
        )


def _rgb(value) -> tuple[float, float, float]:
    rgb = tuple(float(v) for v in value)
    if len(rgb) != 3 or not all(0.0 <= v <= 1.0 for v in rgb):
        raise ValueError(value)
    return rgb  # type: ignore[return-value]
