"""CelesTrak/CSSI space-weather file formats: parsers into a :class:`SpaceWeatherHistory`.

Two file layouts carry the same daily records (CelesTrak, https://celestrak.org/SpaceData/,
format documented at https://celestrak.org/SpaceData/SpaceWx-format.php):

* the legacy fixed-width layout (``SW-All.txt`` from CelesTrak, ``SpaceWeather-All-v1.2.txt``
  from AGI/CSSI), Fortran ``FORMAT(I4,I3,I3,I5,I3,8I3,I4,8I4,I4,F4.1,I2,I4,F6.1,I2,5F6.1)``,
  records grouped in ``BEGIN OBSERVED`` / ``BEGIN DAILY_PREDICTED`` / ``BEGIN MONTHLY_PREDICTED``
  (and, in the AGI file, ``BEGIN MONTHLY_FIT``) sections, each preceded by a
  ``NUM_<SECTION>_POINTS n`` keyword. The three F10.7 groups after ISN are
  *adjusted* F10.7, Q, adjusted Ctr81, adjusted Lst81, then *observed* F10.7, Ctr81, Lst81;
* the CSV layout (``SW-All.csv``), one header line, ``F10.7_DATA_TYPE`` = ``OBS`` (observed),
  ``INT`` (observed period, F10.7 interpolated by the provider), ``PRD`` (45-day daily
  prediction) or ``PRM`` (monthly prediction).

Rules applied by the parsers (both layouts):

* Kept rows: observed rows (``observed=True``; OBSERVED section, CSV ``OBS``/``INT``) followed by
  daily-predicted rows (``observed=False``). They must form one consecutive daily series; a
  gap, a duplicate or an out-of-order date is an error naming the file and line.
* Monthly rows (``MONTHLY_PREDICTED``, ``MONTHLY_FIT``, CSV ``PRM``) are **excluded**: they are
  one record per month (CelesTrak leaves their Kp/ap blank; AGI fills in a constant), so they
  are neither daily nor history. Their number is reported in ``SpaceWeatherHistory.source``
  and logged. Backtests only use the observed rows.
* Every kept field is required; a blank or malformed value raises :class:`ValueError` naming
  the file, line number and field. ``NUM_*_POINTS`` counts are checked against the sections.

Units: F10.7 in solar flux units (sfu, 1e-22 W m^-2 Hz^-1); ap and Ap in the dimensionless
ap-unit scale (~2 nT). Days are UTC calendar days.
"""

from __future__ import annotations

import csv
import functools
import logging
from pathlib import Path

import numpy as np

from leonid_core.spaceweather.history import MJD_OF_UNIX_EPOCH, SpaceWeatherHistory

__all__ = ["load_sw_txt", "load_sw_csv", "load_space_weather", "parse_space_weather"]

log = logging.getLogger(__name__)

# ----------------------------------------------------------------------------------------
# Parsers
# ----------------------------------------------------------------------------------------

# Fixed-width columns (0-based half-open slices) from the Fortran FORMAT above; the CelesTrak
# documentation numbers them 1-based (e.g. "048-050 ap 0000-0300 UT" is the I4 at 47-50).
_TXT_COLS: dict[str, tuple[int, int]] = {
    "year": (0, 4),
    "month": (4, 7),
    "day": (7, 10),
    **{f"ap{i + 1}": (46 + 4 * i, 50 + 4 * i) for i in range(8)},
    "Ap": (78, 82),
    "F10.7_adj": (92, 98),
    "F10.7_adj_ctr81": (100, 106),
    "F10.7_adj_lst81": (106, 112),
    "F10.7_obs": (112, 118),
    "F10.7_obs_ctr81": (118, 124),
    "F10.7_obs_lst81": (124, 130),
}
_AP_FIELDS = [f"ap{i + 1}" for i in range(8)]
_DAILY_SECTIONS = {"OBSERVED": True, "DAILY_PREDICTED": False}
_MONTHLY_SECTIONS = {"MONTHLY_PREDICTED", "MONTHLY_FIT"}


class _Rows:
    """Accumulates parsed daily rows and checks they are consecutive."""

    def __init__(self, path: Path):
        self.path = path
        self.day: list[int] = []  # days since 1970-01-01
        self.f107_obs: list[float] = []
        self.f107_adj: list[float] = []
        self.ctr81: list[float] = []
        self.lst81: list[float] = []
        self.ap_daily: list[float] = []
        self.ap_3h: list[list[float]] = []
        self.observed: list[bool] = []

    def add(self, lineno, day, f_obs, f_adj, ctr, lst, ap_d, ap8, observed):
        if self.day and day != self.day[-1] + 1:
            prev = np.datetime64(self.day[-1], "D")
            this = np.datetime64(day, "D")
            what = "gap in the daily series" if day > self.day[-1] + 1 else "date out of order"
            raise ValueError(
                f"{self.path}:{lineno}: {what}: {this} follows {prev}; "
                "the daily series must be consecutive"
            )
        if self.observed and observed and not self.observed[-1]:
            raise ValueError(f"{self.path}:{lineno}: observed row after predicted rows")
        self.day.append(day)
        self.f107_obs.append(f_obs)
        self.f107_adj.append(f_adj)
        self.ctr81.append(ctr)
        self.lst81.append(lst)
        self.ap_daily.append(ap_d)
        self.ap_3h.append(ap8)
        self.observed.append(observed)

    def history(self, layout: str, excluded: dict[str, int]) -> SpaceWeatherHistory:
        if not self.day:
            raise ValueError(f"{self.path}: no daily (observed or daily-predicted) rows found")
        dates = np.array(self.day, dtype="datetime64[D]")
        observed = np.array(self.observed, dtype=bool)
        n_obs = int(observed.sum())
        if n_obs == 0:
            raise ValueError(f"{self.path}: no observed rows found")
        parts = [f"{self.path} [{layout}", f"observed {dates[0]}..{dates[n_obs - 1]}"]
        if n_obs < len(dates):
            parts.append(f"{len(dates) - n_obs} daily-predicted rows to {dates[-1]}")
        for what, count in excluded.items():
            if count:
                parts.append(f"{count} {what} rows excluded")
        source = "; ".join(parts) + "]"
        for what, count in excluded.items():
            if count:
                log.info("%s: excluded %d %s rows (monthly, not daily history)", self.path, count, what)
        return SpaceWeatherHistory(
            mjd0=self.day[0] + MJD_OF_UNIX_EPOCH,
            dates=dates,
            f107_obs=np.array(self.f107_obs),
            f107_adj=np.array(self.f107_adj),
            f107_obs_ctr81=np.array(self.ctr81),
            f107_obs_lst81=np.array(self.lst81),
            ap_daily=np.array(self.ap_daily),
            ap_3h=np.array(self.ap_3h, dtype=float).reshape(-1, 8),
            observed=observed,
            source=source,
        )


def _day_number(path, lineno, y: int, m: int, d: int) -> int:
    try:
        return int(np.datetime64(f"{y:04d}-{m:02d}-{d:02d}", "D").astype(np.int64))
    except ValueError:
        raise ValueError(f"{path}:{lineno}: invalid date {y:04d}-{m:02d}-{d:02d}") from None


#: Plausible daily F10.7 [sfu] (observed or adjusted): the quietest Sun measured ~60 sfu (the
#: files' minimum 52.5 adjusted), flare-contaminated daily values reach ~1000 (938.6 on
#: 2011-03-07 in CelesTrak's file); anything outside is a damaged or missing value.
F107_DAILY_RANGE_SFU = (30.0, 2000.0)
#: Plausible 81-day F10.7 averages [sfu] (the files: 65.8..279.6)
F107_AVERAGE_RANGE_SFU = (30.0, 600.0)
#: ap / Ap scale [-] (defined on 0..400)
AP_RANGE = (0.0, 400.0)


def _check_values(path, lineno, f_obs, f_adj, ap8, ap_d, ctr=None, lst=None):
    """Value ranges of one daily row; ValueError naming file, line, field and value."""
    daily = (("F10.7_obs", f_obs), ("F10.7_adj", f_adj))
    averages = (("F10.7_obs_ctr81", ctr), ("F10.7_obs_lst81", lst))
    for fields, (lo, hi), unit in ((daily, F107_DAILY_RANGE_SFU, " sfu"),
                                   (averages, F107_AVERAGE_RANGE_SFU, " sfu"),
                                   (tuple(zip(_AP_FIELDS + ["Ap"], ap8 + [ap_d])), AP_RANGE, "")):
        for name, v in fields:
            if v is not None and not lo <= v <= hi:  # NaN fails too
                raise ValueError(f"{path}:{lineno}: field {name}: {v:g}{unit} outside the plausible "
                                 f"{lo:g}..{hi:g}{unit} (missing or damaged value?)")


def load_sw_txt(path) -> SpaceWeatherHistory:
    """Parse the fixed-width CelesTrak/CSSI layout (``SW-All.txt``, ``SpaceWeather-All-v1.2.txt``).

    See the module docstring for the sections, columns and the rules applied. Not cached: use
    :func:`load_space_weather` for the cached, format-dispatching entry point.
    """
    path = Path(path)
    rows = _Rows(path)
    section: str | None = None
    section_count = 0
    declared: dict[str, tuple[int, int]] = {}  # section -> (count, line)
    counted: dict[str, int] = {}
    excluded = {s: 0 for s in sorted(_MONTHLY_SECTIONS)}
    cols = _TXT_COLS

    def field(line, lineno, name, conv):
        a, b = cols[name]
        s = line[a:b]
        try:
            return conv(s)
        except ValueError:
            what = "blank" if not s.strip() else f"not a number: {s.strip()!r}"
            raise ValueError(
                f"{path}:{lineno}: field {name} (columns {a + 1}-{b}) is {what}"
            ) from None

    with open(path, encoding="ascii", errors="replace") as fh:
        for lineno, raw in enumerate(fh, start=1):
            line = raw.rstrip("\r\n")
            stripped = line.strip()
            if section is None:
                if not stripped or stripped.startswith("#"):
                    continue
                key = stripped.split()
                if key[0] == "BEGIN":
                    if len(key) != 2 or (key[1] not in _DAILY_SECTIONS and key[1] not in _MONTHLY_SECTIONS):
                        raise ValueError(f"{path}:{lineno}: unknown section {stripped!r}")
                    section, section_count = key[1], 0
                    if section in counted:
                        raise ValueError(f"{path}:{lineno}: section {section} appears twice")
                    continue
                if key[0].startswith("NUM_") and key[0].endswith("_POINTS"):
                    try:
                        declared[key[0][4:-7]] = (int(key[1]), lineno)
                    except (IndexError, ValueError):
                        raise ValueError(f"{path}:{lineno}: malformed keyword line {stripped!r}") from None
                    continue
                if key[0][0].isdigit():
                    raise ValueError(f"{path}:{lineno}: data line outside a BEGIN/END section")
                continue  # other keyword lines: DATATYPE, VERSION, UPDATED, MONTHLY_FIT_TYPE
            if stripped.startswith("END"):
                if stripped != f"END {section}":
                    raise ValueError(f"{path}:{lineno}: {stripped!r} does not close section {section}")
                counted[section] = section_count
                section = None
                continue
            if not stripped:
                raise ValueError(f"{path}:{lineno}: blank line inside section {section}")
            section_count += 1
            y = field(line, lineno, "year", int)
            m = field(line, lineno, "month", int)
            d = field(line, lineno, "day", int)
            day = _day_number(path, lineno, y, m, d)
            if section in _MONTHLY_SECTIONS:
                excluded[section] += 1
                continue
            ap8 = [float(field(line, lineno, n, int)) for n in _AP_FIELDS]
            ap_d = float(field(line, lineno, "Ap", int))
            f_adj = field(line, lineno, "F10.7_adj", float)
            f_obs = field(line, lineno, "F10.7_obs", float)
            ctr = field(line, lineno, "F10.7_obs_ctr81", float)
            lst = field(line, lineno, "F10.7_obs_lst81", float)
            _check_values(path, lineno, f_obs, f_adj, ap8, ap_d, ctr, lst)
            rows.add(lineno, day, f_obs, f_adj, ctr, lst, ap_d, ap8, _DAILY_SECTIONS[section])
    if section is not None:
        raise ValueError(f"{path}: file ends inside section {section} (missing 'END {section}')")
    if "OBSERVED" not in counted:
        raise ValueError(f"{path}: no 'BEGIN OBSERVED' section (not a CelesTrak/CSSI space-weather file?)")
    for sec, (count, lineno) in declared.items():
        if sec in counted and counted[sec] != count:
            raise ValueError(
                f"{path}:{lineno}: NUM_{sec}_POINTS says {count} but the section has {counted[sec]} rows"
            )
    return rows.history("fixed-width CelesTrak/CSSI layout", excluded)


_CSV_REQUIRED = [
    "DATE",
    *[f"AP{i + 1}" for i in range(8)],
    "AP_AVG",
    "F10.7_OBS",
    "F10.7_ADJ",
    "F10.7_DATA_TYPE",
    "F10.7_OBS_CENTER81",
    "F10.7_OBS_LAST81",
]
_CSV_TYPES = {"OBS": True, "INT": True, "PRD": False}


def load_sw_csv(path) -> SpaceWeatherHistory:
    """Parse CelesTrak's CSV layout (``SW-All.csv``); see the module docstring for the rules.

    Columns are located by header name; required: DATE, AP1..AP8, AP_AVG, F10.7_OBS, F10.7_ADJ,
    F10.7_DATA_TYPE, F10.7_OBS_CENTER81, F10.7_OBS_LAST81. ``OBS`` and ``INT`` rows are observed,
    ``PRD`` rows daily-predicted, ``PRM`` rows (monthly) excluded and counted. Not cached.
    """
    path = Path(path)
    rows = _Rows(path)
    n_prm = 0
    with open(path, newline="", encoding="ascii", errors="replace") as fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ValueError(f"{path}: empty file") from None
        missing = [c for c in _CSV_REQUIRED if c not in header]
        if missing:
            raise ValueError(f"{path}:1: CSV header lacks column(s) {', '.join(missing)}")
        ix = {c: header.index(c) for c in _CSV_REQUIRED}
        ap_ix = [ix[f"AP{i + 1}"] for i in range(8)]
        ncol = len(header)
        for rec in reader:
            lineno = reader.line_num
            if not rec or (len(rec) == 1 and not rec[0].strip()):
                continue
            if len(rec) != ncol:
                raise ValueError(f"{path}:{lineno}: {len(rec)} fields, header has {ncol}")

            def get(name, conv, col=None):
                s = rec[ix[name] if col is None else col].strip()
                try:
                    return conv(s)
                except ValueError:
                    what = "blank" if not s else f"not a number: {s!r}"
                    raise ValueError(f"{path}:{lineno}: field {name} is {what}") from None

            dtype = rec[ix["F10.7_DATA_TYPE"]].strip()
            date_s = rec[ix["DATE"]].strip()
            try:
                day = int(np.datetime64(date_s, "D").astype(np.int64))
                if len(date_s) != 10:
                    raise ValueError
            except ValueError:
                raise ValueError(f"{path}:{lineno}: field DATE is not a YYYY-MM-DD date: {date_s!r}") from None
            if dtype == "PRM":
                n_prm += 1
                continue
            if dtype not in _CSV_TYPES:
                raise ValueError(f"{path}:{lineno}: field F10.7_DATA_TYPE has unknown value {dtype!r}")
            ap8 = [float(get(f"AP{i + 1}", int, c)) for i, c in enumerate(ap_ix)]
            ap_d = float(get("AP_AVG", int))
            f_obs = get("F10.7_OBS", float)
            f_adj = get("F10.7_ADJ", float)
            ctr = get("F10.7_OBS_CENTER81", float)
            lst = get("F10.7_OBS_LAST81", float)
            _check_values(path, lineno, f_obs, f_adj, ap8, ap_d, ctr, lst)
            rows.add(lineno, day, f_obs, f_adj, ctr, lst, ap_d, ap8, _CSV_TYPES[dtype])
    return rows.history("CelesTrak CSV layout", {"monthly-predicted (PRM)": n_prm})


def _sniff_layout(path: Path) -> str:
    with open(path, encoding="ascii", errors="replace") as fh:
        head = fh.read(4096)
    first = next((ln.strip() for ln in head.splitlines() if ln.strip()), "")
    if first.startswith("DATE,"):
        return "csv"
    if first.startswith("DATATYPE") or "BEGIN OBSERVED" in head or first.startswith("#"):
        return "txt"
    suffix = path.suffix.lower()
    if suffix in (".csv", ".txt"):
        return suffix[1:]
    raise ValueError(
        f"{path}: not a recognised space-weather file (expected a CelesTrak CSV header "
        f"'DATE,...' or the fixed-width 'DATATYPE CssiSpaceWeather' layout); starts {first[:60]!r}"
    )


def parse_space_weather(path) -> SpaceWeatherHistory:
    """Parse a space-weather file of either layout (chosen by content, extension as tie-break).

    Uncached; most callers want :func:`load_space_weather`.
    """
    path = Path(path)
    layout = _sniff_layout(path)
    return load_sw_csv(path) if layout == "csv" else load_sw_txt(path)


@functools.lru_cache(maxsize=16)
def _load_cached(path_str: str, mtime_ns: int, size: int) -> SpaceWeatherHistory:
    return parse_space_weather(path_str)


def load_space_weather(path) -> SpaceWeatherHistory:
    """Load a space-weather file of either layout, chosen by content (extension as tie-break).

    Parsed results are cached in-process per (resolved path, mtime, size), so repeated calls are
    free and a file replaced on disk (e.g. a fresh download) is re-read.
    """
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise FileNotFoundError(f"space-weather file not found: {path}") from None
    return _load_cached(str(path.resolve()), st.st_mtime_ns, st.st_size)


