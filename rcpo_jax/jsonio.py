"""Strict JSON for every file and printout of the library: what jq, browsers and other
languages parse.

JSON has no NaN or infinity. Here a NaN (a metric that is undefined, e.g. the episode return
before any episode has ended) is written `null`, and the infinities (e.g. `lagrange_max`'s
"no cap") are the strings `"Infinity"` and `"-Infinity"`, which Python's `float()` and
JavaScript's `Number()` both parse. `loads` reads these back, and also the bare `NaN` and
`Infinity` that earlier versions wrote, so older run directories still load and resume.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

INFINITY = {math.inf: "Infinity", -math.inf: "-Infinity"}
_FROM_TEXT = {text: value for value, text in INFINITY.items()}


def strict(obj: Any) -> Any:
    """`obj` with NaN -> None and +-inf -> "Infinity"/"-Infinity" (numpy values as Python's)."""
    if isinstance(obj, np.ndarray):
        obj = obj.tolist()
    elif isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float):
        if math.isnan(obj):
            return None
        return INFINITY.get(obj, obj)
    if isinstance(obj, dict):
        return {k: strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict(v) for v in obj]
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON text of `obj` (see the module docstring)."""
    return json.dumps(strict(obj), allow_nan=False, **kwargs)


def dump(obj: Any, file: Any, **kwargs: Any) -> None:
    """Write `obj` as strict JSON to an open text file."""
    json.dump(strict(obj), file, allow_nan=False, **kwargs)


def decode(obj: Any) -> Any:
    """`obj` (parsed JSON) with the strings "Infinity" and "-Infinity" as floats."""
    if isinstance(obj, str):
        return _FROM_TEXT.get(obj, obj)
    if isinstance(obj, dict):
        return {k: decode(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [decode(v) for v in obj]
    return obj


def loads(text: str) -> Any:
    """Parse JSON written by `dumps` (or the NaN/Infinity of older files): "Infinity" and
    "-Infinity" come back as floats; null stays None (`as_array` makes it NaN)."""
    return decode(json.loads(text))


def load(file: Any) -> Any:
    """`loads` of an open text file."""
    return loads(file.read())


def as_array(values: Any) -> np.ndarray:
    """A (nested) list read back as an array; nulls (NaN when written) become NaN."""
    array = np.asarray(values)
    return array.astype(np.float64) if array.dtype == object else array
