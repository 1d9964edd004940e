"""The ``leonid`` command vocabulary: argparse types and shared options, defined once.

Every list flag is parsed by an argparse ``type`` here, so a bad value is reported by
argparse as ``leonid CMD: error: argument --FLAG: <what is wrong>`` (exit status 2) before
anything starts. Conventions used by every subcommand:

* ``--norad-ids 25544,43155`` (comma list of NORAD catalogue numbers);
* ``--out DIR`` is always a directory (created if needed);
* ``--space-weather-file FILE``: the observed space-weather file (default: the newest of
  the cached download and the packaged files);
* ``--lookback-days DAYS|all``: ``all`` is the one spelling of "all data";
* dates are UTC ISO 8601 (``2024-01-01`` or ``2024-01-01T12:00:00``);
* dispersions are fractions (``0.25`` = 25 %) or ``auto``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

ALL = "all"


def _number(text: str, kind=float) -> float:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
    if kind is float and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    v = _number(text, int)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text}")
    return v


def nonnegative_int(text: str) -> int:
    """An integer >= 0."""
    v = _number(text, int)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text}")
    return v


def positive_float(text: str) -> float:
    """A finite number > 0."""
    v = _number(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v


def nonnegative_float(text: str) -> float:
    """A finite number >= 0."""
    v = _number(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return v


def float_in(lo: float, hi: float, *, unit: str = ""):
    """A finite number in [lo, hi]."""

    def parse(text: str) -> float:
        v = _number(text)
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"must be in [{lo:g}, {hi:g}]{unit}, got {text}")
        return v

    parse.__name__ = f"number in [{lo:g}, {hi:g}]"
    return parse


def lookback_days(text: str) -> float | None:
    """``all`` (-> None: every element set up to the date) or a window length > 0 [days]."""
    if text.strip().lower() == ALL:
        return None
    try:
        return positive_float(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"must be a number of days > 0 or '{ALL}', got {text!r}") from None


def norad_ids(text: str) -> list[int]:
    """A comma list of NORAD catalogue numbers (1 .. 999999999), e.g. ``25544,43155``."""
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if not part.isdigit() or not 1 <= int(part) <= 999_999_999:
            raise argparse.ArgumentTypeError(f"{part!r} is not a NORAD catalogue number (an integer >= 1)")
        out.append(int(part))
    if not out:
        raise argparse.ArgumentTypeError(f"no NORAD id in {text!r}")
    return list(dict.fromkeys(out))


def float_list(text: str, *, lo: float = -math.inf, hi: float = math.inf) -> list[float]:
    vals = []
    for part in text.split(","):
        if part.strip():
            v = _number(part.strip())
            if not lo <= v <= hi:
                raise argparse.ArgumentTypeError(f"{part.strip()} is outside [{lo:g}, {hi:g}]")
            vals.append(v)
    if not vals:
        raise argparse.ArgumentTypeError(f"no number in {text!r}")
    return vals


def dispersions(text: str) -> list[float]:
    """``auto`` (-> []: the calibrated d per scenario) or a comma list of fractions in [0, 10)."""
    if text.strip().lower() == "auto":
        return []
    vals = float_list(text, lo=0.0, hi=10.0)
    if any(v >= 10.0 for v in vals):
        raise argparse.ArgumentTypeError("a dispersion is a fraction (0.25 = 25 %) below 10")
    return vals


def dispersion_or_auto(text: str) -> float | str:
    """``auto`` (-> "auto": resolved later for the C_B method) or one fraction in [0, 10)."""
    if text.strip().lower() == "auto":
        return "auto"
    vals = dispersions(text)
    if len(vals) != 1:
        raise argparse.ArgumentTypeError(f"one dispersion expected, got {text!r}")
    return vals[0]


def positive_floats(text: str) -> list[float]:
    """A comma list of numbers > 0 (e.g. lookback windows 7,30,365)."""
    vals = float_list(text)
    bad = [v for v in vals if v <= 0]
    if bad:
        raise argparse.ArgumentTypeError(f"values must be > 0, got {bad[0]:g}")
    return vals


def scenarios(text: str) -> list[str]:
    """perfect, historical, predictive, all, or a comma list."""
    from leonid_core.backtest.scenarios import resolve_scenarios

    try:
        return resolve_scenarios(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def stages(text: str) -> list[str]:
    """A comma list of stage names, or ``all``."""
    from leonid_core.backtest.scenarios import STAGES

    names = [s.strip() for s in text.split(",") if s.strip()]
    if ALL in names:
        return list(STAGES)
    bad = [s for s in names if s not in STAGES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown stage(s) {', '.join(map(repr, bad)) or repr(text)}; "
                                         f"choose from {', '.join(STAGES)} or {ALL}")
    return names


def utc_date(text: str) -> str:
    """A UTC date or date-time in ISO 8601 (``2024-01-01``, ``2024-01-01T06:00:00``, ``...Z``)."""
    import datetime as dt

    t = text.strip()
    try:
        d = dt.datetime.fromisoformat(t[:-1] if t.endswith("Z") else t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an ISO 8601 UTC date (e.g. 2024-01-01 or "
                                         "2024-01-01T12:00:00)") from None
    if d.tzinfo is not None and d.utcoffset() != dt.timedelta(0):
        raise argparse.ArgumentTypeError(f"{text!r}: give the time in UTC")
    return t


def existing_file(text: str) -> str:
    p = Path(text).expanduser()
    if not p.exists():
        raise argparse.ArgumentTypeError(f"{text}: no such file")
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a directory; give one file")
    return str(p)


def existing_dir(text: str) -> str:
    p = Path(text).expanduser()
    if not p.exists():
        raise argparse.ArgumentTypeError(f"{text}: no such directory")
    if not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is not a directory")
    return str(p)


def histories_dir(text: str) -> str:
    """A histories directory: ``DIR/index.csv`` (norad_id, decay_date, format, ...) + ``DIR/histories/``."""
    d = existing_dir(text)
    if not (Path(d) / "index.csv").is_file():
        raise argparse.ArgumentTypeError(f"{text}: no index.csv (a histories directory holds index.csv "
                                         "and histories/<norad_id>.tle|.csv|.json)")
    return d


def output_dir(text: str) -> str:
    """A directory to write into (created if needed); an existing file is refused."""
    p = Path(text).expanduser()
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file; --out is a directory")
    return str(p)


# --------------------------------------------------------------------------- shared options
def add_norad_ids(p, help_text: str = "comma list of NORAD ids: only these objects (default: all)") -> None:
    p.add_argument("--norad-ids", type=norad_ids, default=None, metavar="ID[,ID...]", help=help_text)


def add_space_weather_file(p) -> None:
    p.add_argument("--space-weather-file", type=existing_file, default=None, metavar="FILE",
                   help="observed space-weather file, CelesTrak SW-All.csv/.txt or CSSI "
                        "SpaceWeather-All-v1.2.txt (default: the newest of the cached download and the "
                        "packaged files; `leonid spaceweather` shows which)")


def add_out_dir(p, *, required: bool = False, what: str = "outputs") -> None:
    p.add_argument("--out", type=output_dir, required=required, default=None, metavar="DIR",
                   help=f"output directory for the {what} (created if needed)")


def check_norad_ids_in_index(histories: str, ids: list[int] | None, flag: str = "--norad-ids") -> None:
    """Usage error when any of ``ids`` is not in ``histories/index.csv`` (it would silently not be run)."""
    if not ids:
        return
    import pandas as pd

    from leonid_core.errors import UsageError

    path = Path(histories) / "index.csv"
    try:
        known = set(pd.read_csv(path, usecols=["norad_id"])["norad_id"].astype(int))
    except (ValueError, KeyError) as exc:
        from leonid_core.errors import InputDataError

        raise InputDataError(f"{path}: cannot read the norad_id column ({exc})") from None
    missing = [i for i in ids if i not in known]
    if missing:
        raise UsageError(f"{flag}: {', '.join(map(str, missing))} not in {path} "
                         f"({len(known)} objects listed there)")


def check_discos_table(path) -> None:
    """Read a ``--discos`` table once before any server, cluster or stage starts: a damaged or
    wrong file is one data error naming it (exit 1) instead of failing after the set-up stage."""
    if path:
        from leonid_core.catalog.discos import load_discos_cb

        load_discos_cb(path)
