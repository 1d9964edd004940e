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

Rules applied by the parsers (both layouts) -- damage costs that day only:

* Kept rows: observed rows (``observed=True``; OBSERVED section, CSV ``OBS``/``INT``) followed by
  daily-predicted rows (``observed=False``), placed on one consecutive daily grid.
* Monthly rows (``MONTHLY_PREDICTED``, ``MONTHLY_FIT``, CSV ``PRM``) are **excluded**: they are
  one record per month (CelesTrak leaves their Kp/ap blank; AGI fills in a constant), so they
  are neither daily nor history. They are counted (``report.n_skipped_other``, ``source``).
* A damaged daily row is **quarantined** (``report.quarantine``: file, line, code, reason) and
  its day becomes a gap (``valid`` False, NaN values, ``gaps[day]`` says why), codes:
  ``sw_format`` (a kept field blank or not a number, a CSV line of the wrong width, a blank line
  inside a section, an unknown F10.7_DATA_TYPE, an observed row among predicted ones),
  ``sw_range`` (a value outside the plausible ranges below), ``sw_date`` (an invalid date, or a
  date that does not fit between its neighbours -- a damaged date costs that row, not the rows
  after it), ``sw_conflict`` (two different rows for one day: both). An identical repeat of a
  row is a duplicate, kept once. A day with no row at all is a gap too.
* Consumers never see a gap as data: :class:`~leonid_core.spaceweather.history.HistoricalSpaceWeather`
  raises naming the date when a time needs it.
* File-level errors (``ValueError`` naming the file and line): not a space-weather file, a
  header without a required column, an unknown or unclosed section, no usable observed row.
  ``NUM_<SECTION>_POINTS`` counts that disagree with the section are a note in the report.

Units: F10.7 in solar flux units (sfu, 1e-22 W m^-2 Hz^-1); ap and Ap in the dimensionless
ap-unit scale (~2 nT). Days are UTC calendar days.
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path

import numpy as np

from leonid_core.elements.report import QuarantineEntry
from leonid_core.records import BadRecord, csv_records, split_lines
from leonid_core.spaceweather.history import MJD_OF_UNIX_EPOCH, SpaceWeatherHistory, SpaceWeatherReport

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
    """Collects a file's daily rows and quarantined lines; builds the gap-aware history."""

    def __init__(self, path: Path):
        self.path = path
        self.lines: list[int] = []
        self.day: list[int] = []  # days since 1970-01-01
        self.values: list[tuple] = []  # (f_obs, f_adj, ctr, lst, ap_d, *ap8)
        self.observed: list[bool] = []
        self.text: list[str] = []
        self.quarantine: list[QuarantineEntry] = []
        self.q_day: dict[int, list[QuarantineEntry]] = {}  # entries whose (claimed) day is known
        self.n_read = 0
        self.n_monthly = 0
        self.monthly: list[tuple[int, int, str]] = []  # (line, day, text) of monthly rows
        self.notes: list[str] = []

    def reject(self, lineno: int, code: str, reason: str, text: str = "", day: int | None = None) -> None:
        e = QuarantineEntry(str(self.path), lineno, code, reason, text[:200])
        self.quarantine.append(e)
        if day is not None:
            self.q_day.setdefault(day, []).append(e)

    def add(self, lineno, day, f_obs, f_adj, ctr, lst, ap_d, ap8, observed, text=""):
        self.lines.append(lineno)
        self.day.append(day)
        self.values.append((f_obs, f_adj, ctr, lst, ap_d, *ap8))
        self.observed.append(bool(observed))
        self.text.append(text)

    def _drop(self, idx, code: str, reason) -> None:
        """Quarantine kept rows ``idx`` (reason: str or callable(i) -> str)."""
        for i in sorted(idx, reverse=True):
            self.reject(self.lines[i], code, reason(i) if callable(reason) else reason, self.text[i], self.day[i])
            for lst in (self.lines, self.day, self.values, self.observed, self.text):
                del lst[i]

    def _date_outliers(self) -> None:
        """A row whose date continues neither its predecessor nor its successor (by one day,
        or by as many days as lines lie between them) is quarantined (sw_date): a damaged
        date costs that row, not the rows after it. Rows still out of order after that are
        quarantined too, and both rows of a day given twice differently (sw_conflict)."""
        d, ln = self.day, self.lines

        def same(i, j):  # an identical repeat is a duplicate, not a damaged date
            return d[i] == d[j] and self.values[i] == self.values[j] and self.observed[i] == self.observed[j]

        def continues(i, j):  # row j (the earlier one) and row i
            return d[i] - d[j] in (1, ln[i] - ln[j]) or same(i, j)

        m = len(d)
        bad = [i for i in range(m)
               if m >= 3 and not ((i > 0 and continues(i, i - 1)) or (i + 1 < m and continues(i + 1, i)))]

        def outlier(i):
            return (f"date {np.datetime64(self.day[i], 'D')} does not fit between its neighbours' "
                    f"(lines {self.lines[i - 1] if i else '-'} / {self.lines[i + 1] if i + 1 < len(self.day) else '-'}): "
                    "damaged date?")

        self._drop(bad, "sw_date", outlier)
        # what is left out of order (swapped blocks), then days given twice
        order, dup, conflict, top, first_of = [], [], set(), None, {}
        for i, day in enumerate(self.day):
            if top is not None and day < top:
                order.append(i)
                continue
            if day == top:
                j = first_of[day]
                if self.values[j] == self.values[i] and self.observed[j] == self.observed[i]:
                    dup.append(i)
                else:
                    conflict.update((j, i))
                continue
            top = day
            first_of[day] = i
        for i in order:
            self.reject(self.lines[i], "sw_date", f"date {np.datetime64(self.day[i], 'D')} out of order "
                        "(after a later day)", self.text[i], self.day[i])
        for i in sorted(conflict):
            self.reject(self.lines[i], "sw_conflict", f"two different rows for {np.datetime64(self.day[i], 'D')} "
                        "(both quarantined)", self.text[i], self.day[i])
        self.n_duplicates = len(dup)
        for i in sorted(set(order) | set(dup) | conflict, reverse=True):
            for lst in (self.lines, self.day, self.values, self.observed, self.text):
                del lst[i]

    def _observed_boundary(self) -> None:
        """Observed rows must precede predicted ones: the boundary that breaks the fewest rows
        is kept; the rows on its wrong side are quarantined (sw_format)."""
        obs = np.array(self.observed, bool)
        if obs.size == 0:
            return
        pred_before = np.concatenate([[0], np.cumsum(~obs)])
        obs_after = np.concatenate([np.cumsum(obs[::-1])[::-1], [0]])
        b = int(np.argmin(pred_before + obs_after))
        wrong = [i for i in range(obs.size) if (i < b) != obs[i]]
        self._drop(wrong, "sw_format", lambda i: ("observed row after the daily-predicted rows" if self.observed[i]
                                                  else "daily-predicted row among the observed rows"))

    def history(self, layout: str, excluded: dict[str, int]) -> SpaceWeatherHistory:
        self._date_outliers()
        self._observed_boundary()
        if self.day:  # monthly rows must come after the daily series (else: a damaged daily row)
            inside = [(ln, day, t) for ln, day, t in self.monthly if day <= self.day[-1]]
            for ln, day, t in inside:
                self.reject(ln, "sw_format", f"monthly row dated {np.datetime64(day, 'D')}, inside the daily series",
                            t, day)
            self.n_monthly -= len(inside)
            if inside:
                first = next(iter(excluded))
                excluded = {**excluded, first: excluded[first] - len(inside)}
        n_q = len(self.quarantine)
        if not self.day:
            first = f"; first: {self.quarantine[0]}" if n_q else ""
            raise ValueError(f"{self.path}: no usable daily (observed or daily-predicted) rows "
                             f"({n_q} quarantined{first})")
        if not any(self.observed):
            raise ValueError(f"{self.path}: no observed rows found")
        day = np.array(self.day, dtype=np.int64)
        n = int(day[-1] - day[0]) + 1
        pos = day - day[0]
        vals = np.full((n, 13), np.nan)
        vals[pos] = np.array(self.values, dtype=float)
        valid = np.zeros(n, bool)
        valid[pos] = True
        obs_k = np.array(self.observed, bool)
        # a gap day is observed when the kept rows on both sides are (else predicted: not history)
        prev_k = np.maximum.accumulate(np.where(valid, np.arange(n), -1))
        nxt = np.where(valid, np.arange(n), n)
        next_k = np.minimum.accumulate(nxt[::-1])[::-1]
        row_of = np.full(n, -1)
        row_of[pos] = np.arange(pos.size)
        observed = obs_k[row_of[prev_k]] & obs_k[row_of[np.minimum(next_k, n - 1)]]
        dates = (np.datetime64(int(day[0]), "D") + np.arange(n)).astype("datetime64[D]")
        gaps = {}
        line_of = np.array(self.lines)
        q_sorted = sorted(self.quarantine, key=lambda e: e.line)
        q_lines = np.array([e.line for e in q_sorted], dtype=np.int64)
        for g in np.flatnonzero(~valid):
            la, lb = line_of[row_of[prev_k[g]]], line_of[row_of[next_k[g]]]
            near = q_sorted[int(np.searchsorted(q_lines, la, "right")):int(np.searchsorted(q_lines, lb, "left"))][:3]
            mine = self.q_day.get(int(day[0]) + int(g), [])
            entries = list(dict.fromkeys(mine + near))
            gaps[str(dates[g])] = ("quarantined: " + "; ".join(f"{e.source}:{e.line}: {e.code}: {e.reason}"
                                                               for e in entries[:3])
                                   if entries else f"no row in {self.path} between lines {la} and {lb}")
        n_obs = int(observed.sum())
        parts = [f"{self.path} [{layout}", f"observed {dates[0]}..{dates[n_obs - 1]}"]
        if n_obs < n:
            parts.append(f"{n - n_obs} daily-predicted rows to {dates[-1]}")
        for what, count in excluded.items():
            if count:
                parts.append(f"{count} {what} rows excluded")
                log.info("%s: excluded %d %s rows (monthly, not daily history)", self.path, count, what)
        if n_q or (~valid).any():
            parts.append(f"{n_q} rows quarantined, {int((~valid).sum())} days without a usable row")
            log.warning("%s: %d rows quarantined, %d days without a usable row (first: %s)", self.path, n_q,
                        int((~valid).sum()), self.quarantine[0] if n_q else next(iter(gaps.values())))
        for note in self.notes:
            log.warning("%s", note)
        report = SpaceWeatherReport(n_read=self.n_read, n_ok=len(self.day), n_duplicates=self.n_duplicates,
                                    n_quarantined=n_q, n_skipped_other=self.n_monthly,
                                    quarantine=tuple(sorted(self.quarantine, key=lambda e: e.line or 0)),
                                    notes=tuple(self.notes))
        assert report.n_read == report.n_ok + report.n_duplicates + report.n_quarantined + report.n_skipped_other
        return SpaceWeatherHistory(
            mjd0=int(day[0]) + MJD_OF_UNIX_EPOCH,
            dates=dates,
            f107_obs=vals[:, 0],
            f107_adj=vals[:, 1],
            f107_obs_ctr81=vals[:, 2],
            f107_obs_lst81=vals[:, 3],
            ap_daily=vals[:, 4],
            ap_3h=vals[:, 5:13],
            observed=observed,
            source="; ".join(parts) + "]",
            valid=valid,
            gaps=gaps,
            report=report,
        )


class _Reject(Exception):
    """One row's quarantine (code, reason) while parsing it."""


def _day_number(y: int, m: int, d: int) -> int:
    try:
        return int(np.datetime64(f"{y:04d}-{m:02d}-{d:02d}", "D").astype(np.int64))
    except ValueError:
        raise _Reject("sw_date", f"invalid date {y:04d}-{m:02d}-{d:02d}") from None


#: Plausible daily F10.7 [sfu] (observed or adjusted): the quietest Sun measured ~60 sfu (the
#: files' minimum 52.5 adjusted), flare-contaminated daily values reach ~1000 (938.6 on
#: 2011-03-07 in CelesTrak's file); anything outside is a damaged or missing value.
F107_DAILY_RANGE_SFU = (30.0, 2000.0)
#: Plausible 81-day F10.7 averages [sfu] (the files: 65.8..279.6)
F107_AVERAGE_RANGE_SFU = (30.0, 600.0)
#: ap / Ap scale [-] (defined on 0..400)
AP_RANGE = (0.0, 400.0)


def _check_values(f_obs, f_adj, ap8, ap_d, ctr=None, lst=None):
    """Value ranges of one daily row; _Reject (sw_range) naming the field and value."""
    daily = (("F10.7_obs", f_obs), ("F10.7_adj", f_adj))
    averages = (("F10.7_obs_ctr81", ctr), ("F10.7_obs_lst81", lst))
    for fields, (lo, hi), unit in ((daily, F107_DAILY_RANGE_SFU, " sfu"),
                                   (averages, F107_AVERAGE_RANGE_SFU, " sfu"),
                                   (tuple(zip(_AP_FIELDS + ["Ap"], ap8 + [ap_d])), AP_RANGE, "")):
        for name, v in fields:
            if v is not None and not lo <= v <= hi:  # NaN fails too
                raise _Reject("sw_range", f"field {name}: {v:g}{unit} outside the plausible "
                              f"{lo:g}..{hi:g}{unit} (missing or damaged value?)")


def _read_text(path: Path) -> str:
    with open(path, encoding="ascii", errors="replace", newline="") as fh:
        return fh.read()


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

    def field(line, name, conv):
        a, b = cols[name]
        s = line[a:b]
        try:
            return conv(s)
        except (ValueError, OverflowError):
            what = "blank" if not s.strip() else f"not a number: {s.strip()!r}"
            raise _Reject("sw_format", f"field {name} (columns {a + 1}-{b}) is {what}") from None

    for lineno, line in enumerate(split_lines(_read_text(path)), start=1):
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
        section_count += 1
        rows.n_read += 1
        day = None
        try:
            if not stripped:
                raise _Reject("sw_format", f"blank line inside section {section}")
            day = _day_number(field(line, "year", int), field(line, "month", int), field(line, "day", int))
            if section in _MONTHLY_SECTIONS:
                excluded[section] += 1
                rows.n_monthly += 1
                continue
            ap8 = [float(field(line, n, int)) for n in _AP_FIELDS]
            ap_d = float(field(line, "Ap", int))
            f_adj = field(line, "F10.7_adj", float)
            f_obs = field(line, "F10.7_obs", float)
            ctr = field(line, "F10.7_obs_ctr81", float)
            lst = field(line, "F10.7_obs_lst81", float)
            _check_values(f_obs, f_adj, ap8, ap_d, ctr, lst)
        except _Reject as rej:
            rows.reject(lineno, *rej.args, line, day)
            continue
        rows.add(lineno, day, f_obs, f_adj, ctr, lst, ap_d, ap8, _DAILY_SECTIONS[section], line)
    if section is not None:
        raise ValueError(f"{path}: file ends inside section {section} (missing 'END {section}')")
    if "OBSERVED" not in counted:
        raise ValueError(f"{path}: no 'BEGIN OBSERVED' section (not a CelesTrak/CSSI space-weather file?)")
    for sec, (count, lineno) in declared.items():
        if sec in counted and counted[sec] != count:
            rows.notes.append(f"{path}:{lineno}: NUM_{sec}_POINTS says {count} but the section has "
                              f"{counted[sec]} rows (rows missing or added?)")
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
    ``PRD`` rows daily-predicted, ``PRM`` rows (monthly) excluded and counted. Each physical line
    is read on its own (:func:`leonid_core.records.csv_records`). Not cached.
    """
    path = Path(path)
    rows = _Rows(path)
    text = _read_text(path)
    header, records = csv_records(text, str(path), _CSV_REQUIRED, "CelesTrak space-weather CSV")
    if not header:
        raise ValueError(f"{path}: empty file")
    lines = split_lines(text)
    for lineno, rec in records:
        rows.n_read += 1
        day = None
        try:
            if isinstance(rec, BadRecord):
                raise _Reject("sw_format", str(rec))

            def get(name, conv):
                s = (rec[name] or "").strip()
                try:
                    return conv(s)
                except (ValueError, OverflowError):
                    what = "blank" if not s else f"not a number: {s!r}"
                    raise _Reject("sw_format", f"field {name} is {what}") from None

            date_s = (rec["DATE"] or "").strip()
            try:
                if len(date_s) != 10:
                    raise ValueError
                day = int(np.datetime64(date_s, "D").astype(np.int64))
            except ValueError:
                raise _Reject("sw_date", f"field DATE is not a YYYY-MM-DD date: {date_s!r}") from None
            dtype = (rec["F10.7_DATA_TYPE"] or "").strip()
            if dtype == "PRM":
                rows.n_monthly += 1
                rows.monthly.append((lineno, day, lines[lineno - 1]))
                continue
            if dtype not in _CSV_TYPES:
                raise _Reject("sw_format", f"field F10.7_DATA_TYPE has unknown value {dtype!r}")
            ap8 = [float(get(f"AP{i + 1}", int)) for i in range(8)]
            ap_d = float(get("AP_AVG", int))
            f_obs = get("F10.7_OBS", float)
            f_adj = get("F10.7_ADJ", float)
            ctr = get("F10.7_OBS_CENTER81", float)
            lst = get("F10.7_OBS_LAST81", float)
            _check_values(f_obs, f_adj, ap8, ap_d, ctr, lst)
        except _Reject as rej:
            rows.reject(lineno, *rej.args, lines[lineno - 1], day)
            continue
        rows.add(lineno, day, f_obs, f_adj, ctr, lst, ap_d, ap8, _CSV_TYPES[dtype], lines[lineno - 1])
    return rows.history("CelesTrak CSV layout", {"monthly-predicted (PRM)": rows.n_monthly})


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


