"""One history file of any supported format -> tidy table + report."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from leonid_core.elements.omm import parse_gp_csv_text, parse_gp_json_text
from leonid_core.elements.report import IngestReport
from leonid_core.elements.tle import parse_tle_text, read_text_file

__all__ = ["FORMATS", "parse_history_file"]

_FORMAT_ALIASES = {
    "3le": "3le",
    "tle": "3le",
    "2le": "2le",
    "spacetrack-gp-history-csv": "csv",
    "gp-history-csv": "csv",
    "omm-csv": "csv",
    "csv": "csv",
    "gp-history-json": "json",
    "spacetrack-gp-history-json": "json",
    "omm-json": "json",
    "json": "json",
}


#: Recognised history format names (``2le``/``3le``/``tle`` text, Space-Track/CelesTrak CSV and JSON).
FORMATS = tuple(sorted(_FORMAT_ALIASES))


def parse_history_file(
    path: str | Path, fmt: str, **kw
) -> tuple[pd.DataFrame, IngestReport]:
    """Parse one history file in format ``fmt`` (``3le``, ``2le``, ``tle``,
    ``spacetrack-gp-history-csv``, ``gp-history-json``, ``omm-csv``, ``omm-json``).
    Raises ``ValueError`` for an unknown format; keywords as in the parsers."""
    kind = _FORMAT_ALIASES.get(str(fmt).strip().lower())
    if kind is None:
        raise ValueError(f"{path}: unknown history format {fmt!r} (known: {', '.join(sorted(_FORMAT_ALIASES))})")
    text = read_text_file(path)
    if kind in ("3le", "2le"):
        return parse_tle_text(text, str(path), kind, **kw)
    if kind == "csv":
        return parse_gp_csv_text(text, str(path), **kw)
    return parse_gp_json_text(text, str(path), **kw)
