"""Tuned weights: the result of a study with a [holdout] table (`ovruf sweep` writes it as
DIR/tuned_METHOD.json), and the OV-RUF study committed with ovruf, which `ovruf reproduce` runs beside
the paper's printed weights.

The committed file is package data (ovruf/study/tuned_ovruf.json), so an installed wheel has it too; the
repository's runners/tuned_ovruf.json is the same file, beside the study that writes it
(runners/tune_ovruf.toml).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

from ovruf.errors import UserError, quote
from ovruf.navigation import Method
from ovruf.util.files import read_json

FORMAT = "ovruf-tuned/1"
NAME = "tuned_ovruf.json"
COMMITTED = f"ovruf/{NAME}"  # in the checkout; left out of the code commit a study records


@dataclass(frozen=True)
class Tuned:
    """A study's result, read and checked: the chosen parameters and what they were chosen on."""

    path: str
    method: str  # the registry name
    label: str  # the chosen configuration's sweep label
    params: dict
    training_seeds: range
    holdout_seeds: range
    robot: str  # the robot the study ran ("default", a bundled name or a file)
    opponent_motion: str
    opponents: int
    document: dict  # the whole file

    def as_method(self, label: str | None = None, **overrides) -> Method:
        """The chosen configuration as a Method (parameters changed by `overrides`), under `label`."""
        return Method.from_mapping(self.method, {**self.params, **overrides}, label=label or self.label)


def committed_path() -> Path:
    return Path(str(files("ovruf.study").joinpath(NAME)))


def load_tuned(path: str | Path | None = None) -> Tuned:
    """Read a study's result (default: the committed one); every problem names the file and the field."""
    path = committed_path() if path is None else Path(path)
    if not path.is_file():
        raise UserError(f"{path}: the tuned study's result is missing from the installed package; "
                        "reinstall ovruf, or derive it again with `ovruf reproduce --retune`")
    doc = read_json(path, "tuned result")

    def fail(key, why):
        raise UserError(f"{path}: {key}: {why}")

    if not isinstance(doc, dict):
        fail("top level", "expected a JSON object")
    if doc.get("format") != FORMAT:
        fail("format", f"expected {FORMAT!r}, got {quote(doc.get('format'))}")
    for key, kind in (("method", str), ("label", str), ("params", dict), ("study", dict),
                      ("training", dict), ("holdout", dict), ("provenance", dict), ("robot", str)):
        if not isinstance(doc.get(key), kind):
            fail(key, f"expected a {'string' if kind is str else 'JSON object'}, got {quote(doc.get(key))}")
    seeds = {}
    for part in ("training", "holdout"):
        s = doc[part].get("seeds")
        ok = (isinstance(s, dict) and all(isinstance(s.get(k), int) and not isinstance(s.get(k), bool)
                                          for k in ("start", "count")))
        if not ok or s["start"] < 0 or s["count"] < 1:
            fail(f"{part}.seeds", f"expected {{\"start\": S, \"count\": N}}, got {quote(s)}")
        seeds[part] = range(s["start"], s["start"] + s["count"])
    motion = doc["study"].get("opponent_motion", "aimed")
    opponents = doc["study"].get("opponents", 3)
    tuned = Tuned(str(path), doc["method"], doc["label"], doc["params"], seeds["training"],
                  seeds["holdout"], doc["robot"], motion, opponents, doc)
    try:
        tuned.as_method()
    except (ValueError, TypeError) as exc:
        fail("params", str(exc))
    return tuned
