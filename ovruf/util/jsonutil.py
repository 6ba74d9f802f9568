"""Python values as JSON values, for the files ovruf writes (records' params, run.json, sweep.jsonl)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np


def jsonable(x):
    """Parameter values as strict JSON: dataclasses and mappings as dicts (keys as strings), tuples
    and arrays as lists, numpy scalars as Python's, and non-finite floats as the strings "inf",
    "-inf", "nan", so that `interference_min_speed = inf` stays inf in a record's params, run.json and
    sweep.jsonl. Records' own metrics are not this: rundir.record_line writes NaN and infinities
    there as null."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: jsonable(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, Mapping):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple | np.ndarray):
        return [jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return jsonable(x.item())
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return x
