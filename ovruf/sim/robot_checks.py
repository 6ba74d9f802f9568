"""Finding a robot's parts in its MJCF file, and refusing a robot that cannot work: each with a
message that names the file and the element (ovruf.sim.robot's contract, its checks).

- the robot body (the first free-jointed body under worldbody, or the one named) and its free joint;
- the two wheels: the only two parallel horizontal hinges along the robot's y axis, or the hinges
  named, with a message saying why any other hinge is no wheel;
- a pose that is finite, and a robot that stands on the floor at the file's pose;
- collision geoms where a robot and a wheel need them.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ovruf.errors import UserError, quote

# Axes within 5 degrees of horizontal count as horizontal, within 5 degrees of each other as
# parallel; a wheel axis must be within 10 degrees of the robot's y axis.
_HORIZONTAL = math.sin(math.radians(5.0))
_PARALLEL = math.cos(math.radians(5.0))
_ALONG_Y = math.cos(math.radians(10.0))


def one_line(exc: Exception) -> str:
    # MuJoCo's messages span lines ("... \nElement 'geom', line 4"); keep them, on one line.
    return " ".join(str(exc).split())


def compile_spec(spec: mujoco.MjSpec, where: str) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as exc:
        raise UserError(f"{where}: {one_line(exc)}") from None


def has_free_joint(body: mujoco.MjsBody) -> bool:
    return any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in body.joints)


def find_body(spec: mujoco.MjSpec, name: str | None, where: str) -> mujoco.MjsBody:
    free = [b for b in spec.worldbody.bodies if has_free_joint(b)]
    if name is None:
        if not free:
            raise UserError(f"{where}: no body under worldbody has a free joint (the robot needs one)")
        return free[0]
    body = spec.body(name)
    if body is None:
        listed = ", ".join(repr(b.name) for b in free) or "none"
        raise UserError(f"{where}: --body {quote(name)}: no such body (free-jointed bodies: {listed})")
    if body.parent is None or body.parent.name != spec.worldbody.name or not has_free_joint(body):
        raise UserError(f"{where}: --body {quote(name)}: not a free-jointed body under worldbody")
    return body


def free_joint_name(spec: mujoco.MjSpec, body: mujoco.MjsBody) -> str:
    joint = next(j for j in body.joints if j.type == mujoco.mjtJoint.mjJNT_FREE)
    if not joint.name:
        name = "root"
        while spec.joint(name) is not None:
            name += "_"
        joint.name = name
    return joint.name


def subtree_bodies(model: mujoco.MjModel, root: int) -> set[int]:
    out = {root}
    for b in range(root + 1, model.nbody):
        if model.body_parentid[b] in out:
            out.add(b)
    return out


def find_wheels(model, data, frame, origin, hinges, left_name, right_name, where, body) -> tuple[int, int]:
    def axis(j):
        return frame.T @ data.xaxis[j]

    def local_y(j):
        return float((frame.T @ (data.xanchor[j] - origin))[1])

    names = {model.joint(j).name: j for j in hinges}

    def named(name, flag):
        if name not in names:
            listed = ", ".join(repr(n) for n in names) or "none"
            raise UserError(f"{where}: {flag} {quote(name)}: no such hinge joint in the robot "
                            f"(hinges: {listed})")
        return names[name]

    candidates = [j for j in hinges if abs(axis(j)[2]) < _HORIZONTAL]
    given = [named(n, f) for n, f in ((left_name, "--left-wheel"), (right_name, "--right-wheel")) if n]
    if len(given) == 2:
        pair = given
    else:
        # Wheel candidates: horizontal hinges parallel to every given wheel.
        pool = [j for j in candidates if j not in given
                and all(abs(axis(j) @ axis(g)) > _PARALLEL for g in given)]
        if len(given) == 0:
            listed = ", ".join(repr(model.joint(j).name) for j in pool) or "none"
            if len(pool) != 2:
                lead = (f"{where}: need exactly two wheel candidates (hinge joints with parallel, horizontal "
                        f"axes) in body {body!r}, found {len(pool)}: {listed}")
                if len(pool) > 2:
                    raise UserError(f"{lead}; name them with --left-wheel and --right-wheel")
                others = [j for j in hinges if j not in pool]
                why = _why_not_wheels(model, others, axis, model.body(body).id, bool(pool))
                raise UserError(f"{lead}; {why}")
            if abs(axis(pool[0]) @ axis(pool[1])) <= _PARALLEL:
                raise UserError(f"{where}: the only horizontal hinges in body {body!r}, {listed}, "
                                "are not parallel, so they are not a pair of wheels")
            pair = pool
        else:
            if len(pool) != 1:
                listed = ", ".join(repr(model.joint(j).name) for j in pool) or "none"
                raise UserError(
                    f"{where}: need exactly one other wheel candidate parallel to "
                    f"{model.joint(given[0]).name!r}, found {len(pool)}: {listed}"
                )
            pair = [given[0], pool[0]]

    for j in pair:
        a = axis(j)
        if abs(a[1]) < _ALONG_Y:
            raise UserError(
                f"{where}: wheel joint {model.joint(j).name!r}: its axis {np.round(a, 3).tolist()} is not "
                "along the robot's y axis (the robot drives along +x of its body)"
            )
    if pair[0] == pair[1]:
        raise UserError(f"{where}: --left-wheel and --right-wheel name the same joint")
    if left_name or right_name:
        left = names[left_name] if left_name else None
        right = names[right_name] if right_name else None
        if left is None:
            left = next(j for j in pair if j != right)
        if right is None:
            right = next(j for j in pair if j != left)
        if local_y(left) <= local_y(right):
            raise UserError(
                f"{where}: --left-wheel {model.joint(left).name!r} is not at +y of "
                f"--right-wheel {model.joint(right).name!r} in the robot's frame (+x forward)"
            )
        return left, right
    a, b = pair
    if local_y(a) == local_y(b):
        raise UserError(f"{where}: wheel joints {model.joint(a).name!r} and {model.joint(b).name!r} "
                        "share one anchor: a differential drive needs them apart")
    return (a, b) if local_y(a) > local_y(b) else (b, a)


def _why_not_wheels(model, others: list[int], axis, root: int, one_found: bool) -> str:
    """What is wrong with the hinges that are not wheel candidates, or that there are none."""
    if not others:
        # a wheel body without a joint is welded to the robot: name it, it is the likely mistake
        welded = [model.body(b).name for b in sorted(subtree_bodies(model, root) - {root})
                  if model.body_jntnum[b] == 0]
        listed = ", ".join(map(repr, welded))
        fixed = ("" if not welded else f" (body {listed} has no joint: it is welded to the robot)"
                 if len(welded) == 1 else f" (bodies {listed} have no joint: they are welded to the robot)")
        other = " other" if one_found else ""
        return (f"the robot has no{other} hinge joint{fixed}: each wheel turns on a hinge of its own, its "
                "axis along the robot's y axis")
    parts = []
    for j in others:
        a = axis(j)
        tilt = math.degrees(math.asin(min(1.0, abs(float(a[2])))))
        what = "vertical" if tilt > 85 else f"{tilt:.0f} degrees from horizontal"
        parts.append(f"hinge {model.joint(j).name!r} is no wheel: its axis {np.round(a, 3).tolist()} is "
                     f"{what} in the robot's frame")
    return ("; ".join(parts) + "; a wheel's axis is horizontal, along the robot's y axis "
            f"(within {math.degrees(math.asin(_HORIZONTAL)):.0f} degrees)")


def _collides(model: mujoco.MjModel, g: int) -> bool:
    return bool(model.geom_contype[g] or model.geom_conaffinity[g])


def check_finite(model: mujoco.MjModel, data: mujoco.MjData, where: str) -> None:
    """A NaN or an infinity in a pos, quat or size (MuJoCo parses "nan") would give NaN gains and
    NaN figures: name the first body or geom it reaches."""
    bodies = ~np.isfinite(data.xpos).all(axis=1)
    geoms = ~(np.isfinite(data.geom_xpos).all(axis=1) & np.isfinite(model.geom_size).all(axis=1))
    for kind, bad in (("body", bodies), ("geom", geoms)):
        if bad.any():
            i = int(np.argmax(bad))
            name = getattr(model, kind)(i).name or f"#{i}"
            raise UserError(f"{where}: {kind} {name!r}: its position or size is not a number "
                            "(NaN or infinity in the file)")


# How far the robot's lowest collision point may be from the floor at the file's pose: it starts
# there, so a robot under the floor never drives and one above it drops when the trial starts.
FLOOR_TOLERANCE = (-0.005, 0.02)  # m, below and above z = 0


def check_on_floor(model: mujoco.MjModel, data: mujoco.MjData, geoms: list[int], where: str) -> None:
    """The lowest point of the geoms' boxes (MuJoCo's geom_aabb, turned into the world) at qpos0."""
    lowest = math.inf
    for g in geoms:
        up = data.geom_xmat[g].reshape(3, 3)[2]  # the world z axis in the geom's frame
        centre, half = model.geom_aabb[g][:3], model.geom_aabb[g][3:]
        lowest = min(lowest, float(data.geom_xpos[g][2] + up @ centre - np.abs(up) @ half))
    if not FLOOR_TOLERANCE[0] <= lowest <= FLOOR_TOLERANCE[1]:
        side = "below" if lowest < 0 else "above"
        raise UserError(f"{where}: the robot's lowest collision geom is {abs(lowest):.3g} m {side} the floor "
                        "at the file's pose; place the robot's body so that its wheels rest on z = 0")


def collision_geoms(model: mujoco.MjModel, bodies: set[int], where: str, missing: str) -> list[int]:
    """The collision geoms of `bodies`, in model order; none raises UserError "where: missing".

    The one place that lists them and the one check, so no measure can run on an empty list.
    """
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies and _collides(model, g)]
    if not geoms:
        raise UserError(f"{where}: {missing}")
    return geoms


def wheel_geoms(model: mujoco.MjModel, j: int, where: str) -> list[int]:
    """What wheel joint j's body rolls on: its radius and its centre both come from these geoms."""
    body = model.jnt_bodyid[j]
    return collision_geoms(model, {body}, where, f"wheel joint {model.joint(j).name!r}: its body "
                            f"{model.body(body).name!r} has no collision geom to roll on")
