"""NASA MSFC (MSAFE) monthly solar-cycle forecasts: parsing, the archive container, contemporary selection.

Reading an archive from folders (packaged copy + download cache) is :mod:`leonid_core.io.msfc_files`.

Every month NASA Marshall Space Flight Center publishes a table of *13-month
smoothed* F10.7 [sfu] and Ap [-] predictions at the 95 %, 50 % and 5 %
percentiles ("TABLE 3 ESTIMATES OF 13-MONTH SMOOTH SOLAR ACTIVITY ..."). The
issue for month M is named ``mmmYYYYf10.txt`` (to 2019-04), ``mmmYYYYf10_prd.txt``
(2019-05..2023-08) or ``mmmYYYYf10-prd.txt`` (from 2023-09) and its first row is
month M - 6 (the files are rejected otherwise: a file whose content does not
match its name must not be used, the same check Orekit's loader relies on).

Parsing rules (every quirk of the 325 shipped issues 1999-03..2026-03 is
handled and counted, never silently):

* CRLF or LF line ends, tabs or spaces between fields (82 files are CRLF,
  ``aug2012f10.txt`` has a tab-separated header);
* header variants (title with or without "TABLE 3", different "BALANCE OF
  CYCLE ..." lines) and page breaks with repeated headers mid-table
  (``nov2001f10.txt``): any non-blank non-data line must contain one of the
  known header words (:data:`HEADER_WORDS`), anything else (e.g. an HTML error
  page) is an error naming the file and line;
* a data line is ``<decimal year> <MON> f95 f50 f5 ap95 ap50 ap5``; its decimal
  year must agree with the month name (within 0.005 yr);
* a month repeated with identical values (the last row of mar/sep 1999) is
  dropped and counted in ``n_duplicate_rows``; a repeated month with different
  values, a gap between months or percentiles out of order
  (not p95 >= p50 >= p5) are errors naming the file and line;
* Ap 5 % <= 0 (some 2009-09..2010-06 issues, down to -2.3) is kept as published
  and counted in ``n_ap_p5_nonpositive``; it only matters to an Ap dispersion,
  which :mod:`leonid_core.spaceweather.solar_forecast` does not use (Ap is taken from the 50 % curve).

Publication-lag rule (:func:`publication_mjd`): issue M is treated as available
from 00:00 UTC on the 1st of month M + 1. Evidence: issues are released early in
their month (the MSFC page read "Updated 4 Nov 2016" for the Nov 2016 issue and
"Updated 11 September 2023" for Sep 2023; the ARRL bulletin of 2013-05 reports the
May issue released on May 1 and that "these arrive at the start of every month"),
but the release day is not recorded per issue, so the whole month M is given as
margin. A backtest therefore never uses an issue before it could have been read;
the cost is using a forecast up to one month staler than necessary. The less
conservative ``rule="mid-month"`` (the 15th of month M) is available.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from leonid_core.timeutil import datetime64_to_mjd, to_mjd
from leonid_core.errors import LeonidError

MONTHS = ("jan", "feb", "mar", "apr", "may", "jun", "jul", "aug", "sep", "oct", "nov", "dec")

#: Words of which every non-blank, non-data line of an issue must contain one.
HEADER_WORDS = (
    "ESTIMATES",
    "SOLAR ACTIVITY",
    "CYCLE",
    "PERCENTILE",
    "SOLAR FLUX",
    "GEOMAGNETIC",
    "TIME",
    "%",
    "NASA/MSFC",
    "PAGE",
    "ENCLOSURE",
)
_PAGE_COUNTER = re.compile(r"^\(\s*\d+\s+of\s+\d+\s*\)$", re.IGNORECASE)
_DATA_START = re.compile(r"^\s*\d{4}\.\d")
_NUM = r"(-?\d+(?:\.\d*)?)"
_DATA_LINE = re.compile(r"^\s*(\d{4}\.\d+)\s+([A-Za-z]{3})" + r"\s+" + r"\s+".join([_NUM] * 6) + r"\s*$")
ISSUE_FILE_NAME_RE = re.compile(r"^([a-z]{3})(\d{4})f10(|_prd|-prd)\.txt$")

#: Lag rules accepted by :func:`publication_mjd`.
PUBLICATION_RULES = ("next-month", "mid-month")


#: An issue's table runs from issue month - 6 to the end of the predicted solar cycle: every
#: one of the 325 published issues 1999-03..2026-03 has 132..262 monthly rows. Fewer than
#: this many rows is a truncated file (code ``msfc_incomplete``).
MIN_ISSUE_MONTHS = 120

#: Plausible 13-month smoothed values (all published issues: F10.7 54..241 sfu, Ap -2.3..27);
#: a value outside is a damaged row (code ``msfc_range``).
F107_RANGE_SFU = (30.0, 400.0)
AP_RANGE = (-10.0, 400.0)


class MsfcFormatError(LeonidError, ValueError):
    """An MSFC issue file is malformed (the message names the file and line).

    ``code``: the quarantine code (``msfc_format``, ``msfc_range``, ``msfc_incomplete``,
    ``msfc_conflict``); ``line``: the 1-based line, when one line is at fault."""

    def __init__(self, message: str, code: str = "msfc_format", line: int | None = None):
        super().__init__(message)
        self.code = code
        self.line = line


@dataclass(frozen=True)
class MsfcIssue:
    """One MSFC monthly forecast issue.

    ``issue_month`` is the month in the file name (datetime64[M]); ``months``
    (datetime64[M], consecutive) the table rows, starting at ``issue_month - 6``.
    ``f107_p95/p50/p5`` [sfu] and ``ap_p95/p50/p5`` [-] are the 13-month smoothed
    values at the 95/50/5 % levels, as published.
    """

    name: str
    issue_month: np.datetime64
    months: np.ndarray
    f107_p95: np.ndarray
    f107_p50: np.ndarray
    f107_p5: np.ndarray
    ap_p95: np.ndarray
    ap_p50: np.ndarray
    ap_p5: np.ndarray
    n_duplicate_rows: int = 0
    n_ap_p5_nonpositive: int = 0
    line_ending: str = "LF"
    source_path: str = ""

    def __post_init__(self) -> None:
        # issues are cached and shared (default_archive): make the arrays read-only
        for name in ("months", "f107_p95", "f107_p50", "f107_p5", "ap_p95", "ap_p50", "ap_p5"):
            arr = np.array(getattr(self, name), copy=True)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def first_month(self) -> np.datetime64:
        return self.months[0]

    @property
    def last_month(self) -> np.datetime64:
        return self.months[-1]

    def published_mjd(self, rule: str = "next-month") -> float:
        """UTC MJD from which this issue counts as published (see :func:`publication_mjd`)."""
        return publication_mjd(self.issue_month, rule)

    def month_mid_mjd(self) -> np.ndarray:
        """UTC MJD of the middle of each row's month (where the monthly value is placed)."""
        return month_mid_mjd(self.months)

    def lead_months(self) -> np.ndarray:
        """Lead time of each row in months: row month - issue month (-6 for the first row)."""
        return (self.months - self.issue_month).astype(int)


@dataclass(frozen=True)
class MsfcArchive:
    """All parsed issues, sorted by issue month, with the quirk counts.

    ``quirks`` counts: ``crlf_files``, ``duplicate_rows`` (identical repeated
    months dropped), ``files_with_duplicates``, ``ap_p5_nonpositive_rows``,
    ``files_with_ap_p5_nonpositive``, ``header_lines``, ``skipped_files`` (names in
    the directories that are not f10 issues), ``duplicate_issue_files`` (the same
    month found twice with identical content, e.g. cache and packaged copy).
    """

    issues: tuple[MsfcIssue, ...]
    quirks: dict = field(default_factory=dict)
    skipped_files: tuple[str, ...] = ()
    #: issue files that could not be used, as QuarantineEntry (file, line, code, reason);
    #: their months are absent from ``issues`` and :func:`select_issue` refuses to fall back
    #: over them
    quarantine: tuple = ()

    def __len__(self) -> int:
        return len(self.issues)

    def __iter__(self):
        return iter(self.issues)

    @property
    def issue_months(self) -> np.ndarray:
        return np.array([i.issue_month for i in self.issues], dtype="datetime64[M]")

    def get(self, issue_month) -> MsfcIssue:
        """The issue for a month ('2010-06', datetime64 or date); KeyError naming it if absent."""
        m = np.datetime64(issue_month, "M")
        idx = np.nonzero(self.issue_months == m)[0]
        if idx.size == 0:
            raise KeyError(f"no MSFC issue for {m} in the archive ({self.describe()})")
        return self.issues[int(idx[0])]

    def describe(self) -> str:
        if not self.issues:
            return "empty archive"
        return f"{len(self.issues)} issues {self.issues[0].issue_month}..{self.issues[-1].issue_month}"


# ----------------------------------------------------------------------------- names and dates
def parse_issue_name(name: str) -> np.datetime64:
    """File name -> issue month (datetime64[M]); MsfcFormatError if it is not an f10 issue name."""
    m = ISSUE_FILE_NAME_RE.match(Path(name).name)
    if not m:
        raise MsfcFormatError(f"{name}: not an MSFC F10.7 issue name (expected mmmYYYYf10[-prd|_prd].txt)")
    if m.group(1) not in MONTHS:
        raise MsfcFormatError(f"{name}: unknown month abbreviation {m.group(1)!r}")
    return np.datetime64(f"{m.group(2)}-{MONTHS.index(m.group(1)) + 1:02d}", "M")


def issue_file_name(issue_month) -> str:
    """The name MSFC uses for an issue month (naming era: f10 to 2019-04, f10_prd to 2023-08, f10-prd after)."""
    m = np.datetime64(issue_month, "M")
    year, mon = int(str(m)[:4]), int(str(m)[5:7])
    stem = f"{MONTHS[mon - 1]}{year}f10"
    if m <= np.datetime64("2019-04", "M"):
        return stem + ".txt"
    if m <= np.datetime64("2023-08", "M"):
        return stem + "_prd.txt"
    return stem + "-prd.txt"


def month_mid_mjd(months) -> np.ndarray:
    """datetime64[M] array -> UTC MJD of the exact middle of each month."""
    months = np.asarray(months, dtype="datetime64[M]")
    start = datetime64_to_mjd(months.astype("datetime64[D]"))
    end = datetime64_to_mjd((months + 1).astype("datetime64[D]"))
    return 0.5 * (start + end)


def publication_mjd(issue_month, rule: str = "next-month") -> float | np.ndarray:
    """UTC MJD from which the issue for ``issue_month`` counts as published.

    ``rule="next-month"`` (default, conservative): 00:00 UTC on the 1st of month M+1.
    ``rule="mid-month"``: 00:00 UTC on the 15th of month M. See the module docstring
    for the evidence behind the rule.
    """
    m = np.asarray(issue_month, dtype="datetime64[M]")
    if rule == "next-month":
        day = (m + 1).astype("datetime64[D]")
    elif rule == "mid-month":
        day = m.astype("datetime64[D]") + 14
    else:
        raise ValueError(f"unknown publication rule {rule!r}; expected one of {PUBLICATION_RULES}")
    out = datetime64_to_mjd(day)
    return float(out) if np.ndim(out) == 0 else out


# ----------------------------------------------------------------------------- parsing
def _is_header_line(text: str) -> bool:
    up = text.upper()
    return any(w in up for w in HEADER_WORDS) or bool(_PAGE_COUNTER.match(text.strip()))


def parse_issue_text(text: str, name: str, source_path: str = "") -> MsfcIssue:
    """Parse the text of one issue named ``name`` (see module docstring for the rules)."""
    issue_month = parse_issue_name(name)
    line_ending = "CRLF" if "\r\n" in text else "LF"
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    saw_title = saw_flux_header = False
    rows: list[tuple] = []
    row_lines: list[int] = []
    n_dup = 0
    for lineno, line in enumerate(lines, start=1):
        s = line.strip()
        if not s:
            continue
        where = f"{name} line {lineno}"
        if _DATA_START.match(line):
            m = _DATA_LINE.match(line)
            if not m:
                raise MsfcFormatError(f"{where}: malformed data row {s!r} (expected year.frac MON and 6 numbers)", line=lineno)
            if not (saw_title and saw_flux_header):
                raise MsfcFormatError(f"{where}: data row before the '13-MONTH SMOOTH' / '10.7 CM SOLAR FLUX' header", line=lineno)
            dec_year = float(m.group(1))
            mon_name = m.group(2).lower()
            if mon_name not in MONTHS:
                raise MsfcFormatError(f"{where}: unknown month {m.group(2)!r}", line=lineno)
            mon = MONTHS.index(mon_name) + 1
            year = int(dec_year)
            if abs(dec_year - (year + (mon - 1) / 12.0)) > 0.005:
                raise MsfcFormatError(f"{where}: decimal year {dec_year} does not match month {m.group(2)}", line=lineno)
            vals = tuple(float(v) for v in m.groups()[2:])
            month = np.datetime64(f"{year:04d}-{mon:02d}", "M")
            f95, f50, f5, a95, a50, a5 = vals
            lo, hi = F107_RANGE_SFU
            if not all(lo <= v <= hi for v in vals[:3]):
                raise MsfcFormatError(f"{where}: F10.7 {vals[:3]} outside the plausible {lo:g}..{hi:g} sfu",
                                      "msfc_range", lineno)
            lo, hi = AP_RANGE
            if not all(lo <= v <= hi for v in vals[3:]):
                raise MsfcFormatError(f"{where}: Ap {vals[3:]} outside the plausible {lo:g}..{hi:g}",
                                      "msfc_range", lineno)
            if not (f95 >= f50 >= f5 > 0):
                raise MsfcFormatError(f"{where}: F10.7 percentiles not ordered p95 >= p50 >= p5 > 0: {vals[:3]}", line=lineno)
            if not (a95 >= a50 >= a5) or a50 < 0:
                raise MsfcFormatError(f"{where}: Ap percentiles not ordered p95 >= p50 >= p5, p50 >= 0: {vals[3:]}", line=lineno)
            if rows:
                prev = rows[-1][0]
                if month == prev:
                    if vals != rows[-1][1]:
                        raise MsfcFormatError(
                            f"{where}: month {month} repeated with different values "
                            f"(first at line {row_lines[-1]})"
                        )
                    n_dup += 1
                    continue
                if month != prev + 1:
                    raise MsfcFormatError(f"{where}: month {month} does not follow {prev}", line=lineno)
            elif month != issue_month - 6:
                raise MsfcFormatError(
                    f"{where}: first row is {month}, expected issue month - 6 = {issue_month - 6} "
                    "(content does not match the file name)"
                )
            rows.append((month, vals))
            row_lines.append(lineno)
            continue
        if not _is_header_line(s):
            raise MsfcFormatError(f"{where}: unexpected text {s[:60]!r} (not a header or data row)", line=lineno)
        up = s.upper()
        saw_title |= "13-MONTH SMOOTH" in up
        saw_flux_header |= "10.7 CM SOLAR FLUX" in up
    if not rows:
        raise MsfcFormatError(f"{name}: no data rows")
    if len(rows) < MIN_ISSUE_MONTHS:
        raise MsfcFormatError(f"{name}: only {len(rows)} monthly rows (truncated? every published issue has "
                              f"at least 132; {MIN_ISSUE_MONTHS} required)", "msfc_incomplete")
    months = np.array([r[0] for r in rows], dtype="datetime64[M]")
    v = np.array([r[1] for r in rows], dtype=float)
    return MsfcIssue(
        name=name,
        issue_month=issue_month,
        months=months,
        f107_p95=v[:, 0],
        f107_p50=v[:, 1],
        f107_p5=v[:, 2],
        ap_p95=v[:, 3],
        ap_p50=v[:, 4],
        ap_p5=v[:, 5],
        n_duplicate_rows=n_dup,
        n_ap_p5_nonpositive=int(np.sum(v[:, 5] <= 0)),
        line_ending=line_ending,
        source_path=source_path,
    )


def parse_issue(path) -> MsfcIssue:
    """Parse one issue file (errors name the file and line)."""
    path = Path(path)
    raw = path.read_bytes()
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise MsfcFormatError(f"{path.name} line {line}: non-ASCII byte (not an MSFC text table)") from None
    return parse_issue_text(text, path.name, source_path=str(path))


# ----------------------------------------------------------------------------- selection
def select_issue(archive: MsfcArchive, at, rule: str = "next-month") -> MsfcIssue:
    """The most recent issue already published at ``at`` (date/ISO string/MJD float).

    Published means ``publication_mjd(issue_month, rule) <= at``. Raises ValueError
    naming the date when no issue had been published yet (before 1999-04 with the
    default rule).
    """
    at_mjd = float(at) if isinstance(at, (int, float, np.floating, np.integer)) else float(to_mjd(at))
    if not len(archive):
        raise ValueError("select_issue: the MSFC archive is empty")
    pub = publication_mjd(archive.issue_months, rule)
    ok = np.nonzero(pub <= at_mjd)[0]
    chosen = archive.issue_months[int(ok[-1])] if ok.size else None
    newer = []  # issues published by `at`, newer than the chosen one, but unusable: no silent fallback
    for q in archive.quarantine:
        try:
            month = parse_issue_name(Path(q.source).name)
        except MsfcFormatError:
            continue
        if publication_mjd(month, rule) <= at_mjd and (chosen is None or month > chosen):
            newer.append((month, q))
    if newer:
        _, q = max(newer, key=lambda mq: mq[0])
        raise ValueError(f"the MSFC issue published by {at} is quarantined ({q.source}: {q.code}: {q.reason})")
    if ok.size == 0:
        from leonid_core.timeutil import mjd_to_iso

        raise ValueError(
            f"no MSFC issue was published by {mjd_to_iso(at_mjd)} (first issue {archive.issues[0].name} "
            f"counts as published from {mjd_to_iso(pub[0])}, rule {rule!r})"
        )
    return archive.issues[int(ok[-1])]
