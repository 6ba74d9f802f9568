"""What a robot is made of on disk, for the experiment identity (ovruf.engine.rundir): its MJCF file and
every file that file makes MuJoCo read.

A robot file may <include> other MJCF files (nested, each relative to the main file's directory, as
MuJoCo resolves them) and load meshes, skins and height fields (from the compiler's meshdir) and
textures (from its texturedir, a cube's six faces included). Editing any of them makes another
robot, so `robot_digest` covers them all: for a file that loads nothing else it is the file's
SHA-256, what `sha256sum` prints (and what ovruf recorded before it looked further); otherwise a
SHA-256 over the file's bytes and each further file's own SHA-256, in the order `robot_files` lists
them. Only content counts: moving the robot's directory elsewhere keeps its digest.

Not followed: <model> sub-models of the asset section, and files a MuJoCo plugin reads.
"""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco

from ovruf.errors import UserError

# MjSpec lists, and the compiler directory their `file` is relative to
_MESHDIR = ("meshes", "skins", "hfields")
_TEXTUREDIR = ("textures",)


def robot_files(path: str | Path) -> list[Path]:
    """The robot file first, then each further file it reads, once each, in document order: the
    included MJCF files, then the asset files. The robot file must load (MjSpec.from_file): a file
    MuJoCo cannot read raises UserError naming it."""
    main = Path(path)
    home = main.parent
    files = [main]
    seen = {main.resolve()}

    def add(p: Path) -> bool:
        key = p.resolve()
        if key in seen:
            return False
        seen.add(key)
        files.append(p)
        return True

    def includes(xml: Path) -> None:
        try:
            root = ET.parse(xml).getroot()
        except (OSError, ET.ParseError):
            return  # MuJoCo read it, or says why below
        for element in root.iter("include"):
            name = element.get("file")
            if name:
                child = home / name
                if add(child):  # a file included twice (MuJoCo refuses it) is read once here
                    includes(child)

    includes(main)
    try:
        spec = mujoco.MjSpec.from_file(str(main))
    except ValueError as exc:
        raise UserError(f"{main}: {' '.join(str(exc).split())}") from None
    for kinds, folder in ((_MESHDIR, spec.meshdir), (_TEXTUREDIR, spec.texturedir)):
        for kind in kinds:
            for asset in getattr(spec, kind):
                names = [asset.file, *getattr(asset, "cubefiles", ())]
                for name in names:
                    if name:
                        p = Path(name)
                        add(p if p.is_absolute() else home / folder / p)
    return files


def robot_digest(path: str | Path) -> str:
    """The SHA-256 of a robot's files (the module's docstring); UserError naming a file it cannot read."""
    main, *rest = [_read(f) for f in robot_files(path)]
    whole = hashlib.sha256(main)
    for data in rest:
        whole.update(hashlib.sha256(data).digest())
    return whole.hexdigest()


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise UserError(f"{path}: cannot read the robot file: {exc.strerror or exc}") from None
