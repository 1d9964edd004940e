"""The one JSON coercer: numpy scalars and arrays, paths, dates, enums and dataclasses to
plain JSON values, recursively, naming the location of anything that cannot be written.

Non-finite floats are never written as the invalid JSON tokens ``NaN``/``Infinity``:
``non_finite="error"`` (artefact payloads: write ``None`` with a status field instead)
raises, ``non_finite="null"`` (reports, printed results) writes ``null``.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import enum
import math
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["to_jsonable"]


def to_jsonable(value: Any, where: str = "value", *, non_finite: str = "error") -> Any:
    """``value`` as JSON-ready Python objects (see the module docstring); TypeError for an
    unsupported type or a non-str mapping key, ValueError for a non-finite float when
    ``non_finite="error"``; ``where`` names the location in messages. Integer mapping keys
    become strings (as :func:`json.dumps` writes them)."""
    if non_finite not in ("error", "null"):
        raise ValueError(f"non_finite must be 'error' or 'null', not {non_finite!r}")
    return _convert(value, where, non_finite)


def _convert(value: Any, where: str, non_finite: str) -> Any:
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if math.isfinite(x):
            return x
        if non_finite == "null":
            return None
        raise ValueError(
            f"{where}: non-finite float {x!r} cannot be written as JSON; "
            "write None (null) with an explicit status field instead"
        )
    if isinstance(value, pathlib.PurePath):
        return value.as_posix()
    if isinstance(value, (_dt.datetime, _dt.date)):
        return value.isoformat()
    if isinstance(value, np.datetime64):
        return str(value)
    if isinstance(value, enum.Enum):
        return _convert(value.value, where, non_finite)
    if isinstance(value, np.ndarray):
        return [_convert(v, f"{where}[{i}]", non_finite) for i, v in enumerate(value.tolist())]
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if isinstance(k, (int, np.integer)) and not isinstance(k, (bool, np.bool_)):
                k = str(int(k))  # as json.dumps writes int keys (e.g. NORAD ids)
            if not isinstance(k, str):
                raise TypeError(f"{where}: JSON object key {k!r} is not a str")
            out[k] = _convert(v, f"{where}.{k}", non_finite)
        return out
    if isinstance(value, (list, tuple)):
        return [_convert(v, f"{where}[{i}]", non_finite) for i, v in enumerate(value)]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _convert(dataclasses.asdict(value), where, non_finite)
    raise TypeError(f"{where}: cannot write a {type(value).__qualname__} as JSON")
