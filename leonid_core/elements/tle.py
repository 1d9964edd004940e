"""TLE / GP element-set parsers and the tidy per-object element table.

Inputs understood
-----------------
* 2-line and 3-line TLE text (``2le`` / ``3le``; the name line may be CelesTrak's
  bare name or Space-Track's ``0 NAME``).  :func:`parse_tle_text`, :func:`parse_tle_lines`.
* Space-Track ``gp_history`` (and ``gp``) CSV and JSON, field names exactly as
  Space-Track writes them (``NORAD_CAT_ID``, ``EPOCH``, ``EPOCH_MICROSECONDS``,
  ``MEAN_MOTION``, ..., ``TLE_LINE1``, ``TLE_LINE2``).  CelesTrak OMM CSV/JSON (same
  keywords, no TLE lines, ISO epoch) is accepted too.  :func:`parse_gp_csv_text`,
  :func:`parse_gp_json_text`.

Validation rules (every failure is quarantined with file, line and reason, or
raised as :class:`TLEFormatError` with ``strict=True``; nothing is dropped silently)
-----------------------------------------------------------------------------
* each TLE line is exactly 69 characters (trailing whitespace/CR ignored), with line
  number ``1`` / ``2`` in column 1 and the fixed blanks of the format;
* the mod-10 checksum in column 69 (digits add their value, ``-`` adds 1);
* every field matches its fixed-column format (epoch ``YYDDD.DDDDDDDD``, ndot
  ``±.NNNNNNNN``, nddot/BSTAR implied-decimal ``±NNNNN±N``, angles ``NNN.NNNN``, ...);
* the catalog numbers of both lines agree (Alpha-5 accepted);
* sane ranges: inclination 0-180 deg, RAAN / argument of perigee / mean anomaly
  0-360 deg, day of year 1-366.99999999, mean motion 0 < n < 18 rev/day
  (:data:`MAX_MEAN_MOTION_REV_PER_DAY`);
* SGP4 can initialise the element set (``Satrec.error == 0`` at epoch);
* for CSV/JSON records carrying TLE lines, the OMM fields must agree with the lines
  (NORAD id, epoch within 1 ms, elements within the TLE's printed precision).

Tidy table
----------
One row per element set, columns :data:`TIDY_COLUMNS`.  Identical element sets
(same NORAD id and identical epoch, ndot, nddot, BSTAR, ephemeris type, i, RAAN, e,
omega, M and mean motion fields -- i.e. differing at most in element-set number,
revolution number, checksum or name) are removed (first occurrence kept, counted in
``n_duplicates``); rows are sorted by epoch.  Distinct element sets with the same
epoch are kept and counted in ``n_epoch_conflicts``.

Derived orbit sizes (documented choice)
---------------------------------------
``mean_motion_rev_per_day`` is the TLE value, i.e. the *Kozai* mean motion.
``sma_km`` is SGP4's own mean semi-major axis: ``Satrec.a * radiusearthkm`` from
python-sgp4 with WGS-72 constants, which is ``(xke / n_Brouwer)^(2/3)`` Earth radii
with ``n_Brouwer`` the un-Kozai'd mean motion (``Satrec.no_unkozai``, reported as
``mean_motion_brouwer_rev_per_day``).  Altitudes subtract the project Earth radius
:data:`leonid_core.constants.R_EARTH_KM` (WGS-84 equatorial, 2 m above WGS-72):
``sma_alt_km = a - R``, ``perigee_alt_km = a (1 - e) - R``, ``apogee_alt_km = a (1 + e) - R``.
(Space-Track's ``SEMIMAJOR_AXIS`` column is Kepler's law applied to the *Kozai* mean
motion; it is smaller than SGP4's Brouwer value by a J2 term of order 0.1-1 km.)
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from sgp4.alpha5 import from_alpha5
from sgp4.api import WGS72, Satrec
from sgp4.io import compute_checksum

from leonid_core.constants import R_EARTH_KM
from leonid_core.timeutil import datetime64_to_mjd

__all__ = [
    "DEDUP_COLUMNS",
    "FORMATS",
    "MAX_MEAN_MOTION_REV_PER_DAY",
    "TIDY_COLUMNS",
    "IngestReport",
    "ObjectProblem",
    "QuarantineEntry",
    "TLEFormatError",
    "altitudes_from_sma",
    "empty_tidy_table",
    "parse_gp_csv_text",
    "parse_gp_json_text",
    "parse_gp_records",
    "parse_history_file",
    "parse_tle_file",
    "parse_tle_lines",
    "parse_tle_text",
    "read_text_file",
    "split_by_object",
    "tle_checksum",
    "validate_tle_pair",
]

#: Upper sanity bound on the TLE mean motion [rev/day]; a circular orbit at the
#: Earth's surface has ~17.0 rev/day, so anything above 18 is not an orbit.
MAX_MEAN_MOTION_REV_PER_DAY = 18.0

#: Tolerance for OMM-field vs TLE-line agreement of the epoch [s]
_EPOCH_TOL_S = 1e-3

#: Columns of the tidy element table, in order.  Units in the names; angles in degrees.
TIDY_COLUMNS = [
    "norad_id",  # int64
    "epoch",  # datetime64[ns], UTC (naive)
    "epoch_mjd",  # float64, UTC MJD [days]
    "object_name",  # str or None (name line / OBJECT_NAME)
    "classification",  # 'U', 'C', 'S'
    "intldes",  # international designator as in line 1 (cols 10-17), stripped
    "mean_motion_rev_per_day",  # TLE (Kozai) mean motion [rev/day]
    "mean_motion_brouwer_rev_per_day",  # un-Kozai'd (Brouwer) mean motion [rev/day]
    "eccentricity",  # [-]
    "inclination_deg",
    "raan_deg",
    "argp_deg",
    "mean_anomaly_deg",
    "bstar_per_earth_radii",  # BSTAR [1/earth radii]
    "ndot_tle_rev_per_day2",  # line-1 cols 34-43: half the 1st derivative of n [rev/day^2], as written
    "nddot_tle_rev_per_day3",  # line-1 cols 45-52: 1/6 of the 2nd derivative of n [rev/day^3], as written
    "ephemeris_type",  # int
    "element_set_no",  # int
    "rev_at_epoch",  # int
    "sma_km",  # SGP4 (Brouwer) mean semi-major axis [km]
    "sma_alt_km",  # sma_km - R_EARTH_KM
    "perigee_alt_km",  # sma_km (1 - e) - R_EARTH_KM
    "apogee_alt_km",  # sma_km (1 + e) - R_EARTH_KM
    "line1",  # raw TLE line 1 (69 chars)
    "line2",  # raw TLE line 2 (69 chars)
    "lines_synthesized",  # True when the source had no TLE lines (OMM only) and they were exported by sgp4
    "source_file",  # file (or URL/label) the record came from
    "source_line",  # 1-based line number of the record (TLE line 1 / CSV row / JSON object start)
]

_INT_COLS = ("norad_id", "ephemeris_type", "element_set_no", "rev_at_epoch", "source_line")
_FLOAT_COLS = (
    "epoch_mjd",
    "mean_motion_rev_per_day",
    "mean_motion_brouwer_rev_per_day",
    "eccentricity",
    "inclination_deg",
    "raan_deg",
    "argp_deg",
    "mean_anomaly_deg",
    "bstar_per_earth_radii",
    "ndot_tle_rev_per_day2",
    "nddot_tle_rev_per_day3",
    "sma_km",
    "sma_alt_km",
    "perigee_alt_km",
    "apogee_alt_km",
)


# ---------------------------------------------------------------------------
# report types
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class QuarantineEntry:
    """One rejected record: where it was, a short machine code and a human reason.

    ``code`` is one of: ``length``, ``line_number``, ``checksum``, ``field_format``,
    ``catalog_mismatch``, ``range``, ``sgp4_error``, ``orphan_line``, ``missing_field``,
    ``omm_mismatch``, ``object_mismatch``, ``parse_error``.
    """

    source: str
    line: int | None
    code: str
    reason: str
    text: str = ""  # the offending raw text (first line of the record), for inspection

    def __str__(self) -> str:
        where = f"{self.source}:{self.line}" if self.line is not None else self.source
        return f"{where}: {self.reason}"


@dataclass(frozen=True)
class ObjectProblem:
    """An object-level problem (missing history file, unknown format, empty history...)."""

    norad_id: int | None
    source: str
    reason: str

    def __str__(self) -> str:
        return f"NORAD {self.norad_id} ({self.source}): {self.reason}"


class TLEFormatError(ValueError):
    """Raised instead of quarantining when ``strict=True``; carries the entry."""

    def __init__(self, entry: QuarantineEntry | ObjectProblem):
        super().__init__(str(entry))
        self.entry = entry


@dataclass
class IngestReport:
    """Counts for one ingest (a file, a directory, a download).

    * ``n_read``        -- records encountered: element sets (TLE pairs / CSV rows / JSON
      objects) plus stray lines that could not be assigned to an element set;
    * ``n_quarantined`` -- records rejected (see ``quarantine`` for file, line, reason);
    * ``n_duplicates``  -- valid records removed as identical element sets;
    * ``n_ok``          -- records kept: ``n_read - n_quarantined - n_duplicates - n_skipped_other``;
    * ``n_skipped_other`` -- valid-looking records of objects outside a requested id set
      (bulk-archive filtering), not validated further;
    * ``n_epoch_conflicts`` -- kept rows whose epoch equals another kept row of the same
      object while their elements differ (information only);
    * ``object_problems`` -- object-level problems (histories directories).
    """

    n_read: int = 0
    n_ok: int = 0
    n_duplicates: int = 0
    n_quarantined: int = 0
    n_skipped_other: int = 0
    n_epoch_conflicts: int = 0
    quarantine: list[QuarantineEntry] = field(default_factory=list)
    object_problems: list[ObjectProblem] = field(default_factory=list)
    n_objects: int = 0

    def merge(self, other: IngestReport) -> IngestReport:
        """Add ``other``'s counts and lists into this report (in place); returns self."""
        self.n_read += other.n_read
        self.n_ok += other.n_ok
        self.n_duplicates += other.n_duplicates
        self.n_quarantined += other.n_quarantined
        self.n_skipped_other += other.n_skipped_other
        self.n_epoch_conflicts += other.n_epoch_conflicts
        self.quarantine.extend(other.quarantine)
        self.object_problems.extend(other.object_problems)
        self.n_objects += other.n_objects
        return self

    def reason_counts(self) -> dict[str, int]:
        """Quarantine counts by ``code``, most frequent first."""
        return dict(Counter(e.code for e in self.quarantine).most_common())

    def to_dict(self, max_entries: int | None = None) -> dict:
        """JSON-serialisable view; ``max_entries`` truncates the quarantine list."""
        q = self.quarantine if max_entries is None else self.quarantine[:max_entries]
        return {
            "n_objects": self.n_objects,
            "n_read": self.n_read,
            "n_ok": self.n_ok,
            "n_duplicates": self.n_duplicates,
            "n_quarantined": self.n_quarantined,
            "n_skipped_other": self.n_skipped_other,
            "n_epoch_conflicts": self.n_epoch_conflicts,
            "quarantine_by_code": self.reason_counts(),
            "quarantine": [asdict(e) for e in q],
            "quarantine_truncated": len(q) < len(self.quarantine),
            "object_problems": [asdict(p) for p in self.object_problems],
        }

    def summary(self, max_entries: int = 20) -> str:
        """Human-readable multi-line summary."""
        head = (
            f"objects: {self.n_objects}  read: {self.n_read}  ok: {self.n_ok}  "
            f"duplicates: {self.n_duplicates}  quarantined: {self.n_quarantined}  "
            f"skipped (other objects): {self.n_skipped_other}  epoch conflicts kept: {self.n_epoch_conflicts}"
        )
        out = [head]
        if self.quarantine:
            out.append("quarantine by reason: " + ", ".join(f"{k}={v}" for k, v in self.reason_counts().items()))
            for e in self.quarantine[:max_entries]:
                out.append(f"  {e}")
            if len(self.quarantine) > max_entries:
                out.append(f"  ... {len(self.quarantine) - max_entries} more")
        for p in self.object_problems:
            out.append(f"object problem: {p}")
        return "\n".join(out)


class _Collector:
    """Accumulates good rows and the report for one source."""

    def __init__(self, source: str, strict: bool):
        self.source = source
        self.strict = strict
        self.rows: list[dict] = []
        self.report = IngestReport()

    def read(self) -> None:
        self.report.n_read += 1

    def reject(self, line: int | None, code: str, reason: str, text: str = "") -> None:
        entry = QuarantineEntry(self.source, line, code, reason, text[:200])
        if self.strict:
            raise TLEFormatError(entry)
        self.report.n_quarantined += 1
        self.report.quarantine.append(entry)

    def skip_other(self) -> None:
        self.report.n_skipped_other += 1


# ---------------------------------------------------------------------------
# TLE line validation and field parsing
# ---------------------------------------------------------------------------

_CATNUM_RE = re.compile(r"^(?: *\d+|[A-HJ-NP-Z]\d{4})$")
_EPOCH_RE = re.compile(r"^\d{2}[ \d]{2}\d\.\d{8}$")
_NDOT_RE = re.compile(r"^[ +-]\.\d{8}$")
_IMPLIED_RE = re.compile(r"^([ +-])(\d{5})([ +-])(\d)$")
_ANGLE_RE = re.compile(r"^[ \d]{2}\d\.\d{4}$")
_ECC_RE = re.compile(r"^\d{7}$")
_MM_RE = re.compile(r"^[ \d]\d\.\d{8}$")
_REV_RE = re.compile(r"^[ \d]{4}\d$")
_ELNUM_RE = re.compile(r"^[ \d]{3}\d$")

# (slice, regex, field description) for each line
_L1_FIELDS = (
    (slice(2, 7), _CATNUM_RE, "catalog number (cols 3-7)"),
    (slice(18, 32), _EPOCH_RE, "epoch YYDDD.DDDDDDDD (cols 19-32)"),
    (slice(33, 43), _NDOT_RE, "ndot/2 ±.NNNNNNNN (cols 34-43)"),
    (slice(44, 52), _IMPLIED_RE, "nddot/6 ±NNNNN±N (cols 45-52)"),
    (slice(53, 61), _IMPLIED_RE, "BSTAR ±NNNNN±N (cols 54-61)"),
    (slice(62, 63), re.compile(r"^[ \d]$"), "ephemeris type (col 63)"),
    (slice(64, 68), _ELNUM_RE, "element set number (cols 65-68)"),
    (slice(7, 8), re.compile(r"^[UCS ]$"), "classification U/C/S (col 8)"),
)
_L1_BLANKS = (1, 8, 17, 32, 43, 52, 61, 63)
_L2_FIELDS = (
    (slice(2, 7), _CATNUM_RE, "catalog number (cols 3-7)"),
    (slice(8, 16), _ANGLE_RE, "inclination NNN.NNNN (cols 9-16)"),
    (slice(17, 25), _ANGLE_RE, "RAAN NNN.NNNN (cols 18-25)"),
    (slice(26, 33), _ECC_RE, "eccentricity NNNNNNN (cols 27-33)"),
    (slice(34, 42), _ANGLE_RE, "argument of perigee NNN.NNNN (cols 35-42)"),
    (slice(43, 51), _ANGLE_RE, "mean anomaly NNN.NNNN (cols 44-51)"),
    (slice(52, 63), _MM_RE, "mean motion NN.NNNNNNNN (cols 53-63)"),
    (slice(63, 68), _REV_RE, "revolution number (cols 64-68)"),
)
_L2_BLANKS = (1, 7, 16, 25, 33, 42, 51)


def tle_checksum(line: str) -> int:
    """Mod-10 TLE checksum of columns 1-68: digits add their value, '-' adds 1 (sgp4.io)."""
    return compute_checksum(line)


def _catnum(field: str) -> int:
    """Catalog number field (cols 3-7), Alpha-5 aware -> int."""
    field = field.strip()
    if field[:1].isalpha():
        return int(from_alpha5(field))
    return int(field)


def _implied(field: str) -> float:
    """Implied-decimal TLE field ``±NNNNN±N`` -> float (``-11606-4`` = -0.11606e-4)."""
    m = _IMPLIED_RE.match(field)
    sign = "-" if m.group(1) == "-" else ""
    esign = "-" if m.group(3) == "-" else ""
    # decimal string -> correctly rounded float, bit-identical to parsing the OMM value
    return float(f"{sign}0.{m.group(2)}e{esign}{m.group(4)}")


def validate_tle_pair(line1: str, line2: str) -> list[tuple[str, str]]:
    """Check two TLE lines; return a list of ``(code, reason)`` (empty when valid).

    Applies the length, line-number, fixed-blank, field-format, checksum, catalog-number
    and range rules of the module docstring (SGP4 initialisation is checked by the parsers).
    """
    problems: list[tuple[str, str]] = []
    ok_format = True
    for num, line, fields, blanks in (("1", line1, _L1_FIELDS, _L1_BLANKS), ("2", line2, _L2_FIELDS, _L2_BLANKS)):
        if len(line) != 69:
            problems.append(("length", f"line {num} has {len(line)} characters (expected 69)"))
            ok_format = False
            continue
        if line[0] != num:
            problems.append(("line_number", f"line {num} of the element set has line number {line[0]!r} in column 1 (expected {num!r})"))
            ok_format = False
        if not line[68].isdigit():
            problems.append(("checksum", f"line {num} column 69 {line[68]!r} is not a checksum digit"))
        else:
            expected = tle_checksum(line)
            if int(line[68]) != expected:
                problems.append(("checksum", f"line {num} checksum {line[68]} does not match computed {expected}"))
        bad_blanks = [i + 1 for i in blanks if line[i] != " "]
        if bad_blanks:
            problems.append(("field_format", f"line {num} expects blanks in columns {bad_blanks}"))
            ok_format = False
        for sl, rx, desc in fields:
            if not rx.match(line[sl]):
                problems.append(("field_format", f"line {num} field {desc} malformed: {line[sl]!r}"))
                ok_format = False
    if not ok_format:
        return problems
    c1, c2 = _catnum(line1[2:7]), _catnum(line2[2:7])
    if c1 != c2:
        problems.append(("catalog_mismatch", f"catalog numbers differ between line 1 ({c1}) and line 2 ({c2})"))
    doy = float(line1[20:32])
    checks = (
        (1.0 <= doy < 367.0, f"epoch day of year {doy} outside 1-366.99999999"),
        (float(line2[8:16]) <= 180.0, f"inclination {line2[8:16].strip()} deg outside 0-180"),
        (float(line2[17:25]) < 360.0, f"RAAN {line2[17:25].strip()} deg outside 0-360"),
        (float(line2[34:42]) < 360.0, f"argument of perigee {line2[34:42].strip()} deg outside 0-360"),
        (float(line2[43:51]) < 360.0, f"mean anomaly {line2[43:51].strip()} deg outside 0-360"),
        (
            0.0 < float(line2[52:63]) < MAX_MEAN_MOTION_REV_PER_DAY,
            f"mean motion {line2[52:63].strip()} rev/day outside (0, {MAX_MEAN_MOTION_REV_PER_DAY})",
        ),
    )
    problems.extend(("range", msg) for ok, msg in checks if not ok)
    return problems


def _tle_epoch_ns(line1: str) -> np.datetime64:
    """Exact epoch of line 1 (cols 19-32) as datetime64[ns] UTC.

    Two-digit years 57-99 are 1957-1999, 00-56 are 2000-2056 (the TLE convention).
    The fraction of day is converted with integer arithmetic (1e-8 day = 864 us).
    """
    yy = int(line1[18:20])
    year = 1900 + yy if yy >= 57 else 2000 + yy
    day_int = int(line1[20:23])
    frac = int(line1[24:32])
    start = np.datetime64(f"{year:04d}-01-01T00:00:00", "ns")
    return start + np.timedelta64((day_int - 1) * 86_400_000_000_000 + frac * 864_000, "ns")


_SGP4_ERRORS = {
    1: "mean eccentricity outside [0, 1) or mean semi-major axis < 0.95 Earth radii",
    2: "mean motion < 0",
    3: "perturbed eccentricity outside [0, 1]",
    4: "semi-latus rectum < 0",
    5: "epoch elements are sub-orbital",
    6: "satellite has decayed (radius below the Earth's surface)",
}


def _derived_from_satrec(sat: Satrec) -> tuple[float, float] | str:
    """(sma_km, brouwer mean motion [rev/day]) from an initialised Satrec, or an error text."""
    if sat.error != 0:
        return f"SGP4 cannot initialise the element set (error {sat.error}: {_SGP4_ERRORS.get(sat.error, 'unknown')})"
    a_er = float(sat.a)
    if not math.isfinite(a_er) or a_er <= 0:
        return f"SGP4 mean semi-major axis not finite/positive ({a_er})"
    n_brouwer_rad_min = a_er**-1.5 / sat.tumin  # inverse of a = (no_unkozai * tumin)^(-2/3)
    return a_er * sat.radiusearthkm, n_brouwer_rad_min * 1440.0 / (2.0 * math.pi)


def _row_from_lines(line1: str, line2: str, name: str | None, source: str, lineno: int) -> dict | tuple[str, str]:
    """Parse validated TLE lines into a tidy row (dict) or return ``(code, reason)``."""
    sat = Satrec.twoline2rv(line1, line2, WGS72)
    derived = _derived_from_satrec(sat)
    if isinstance(derived, str):
        return ("sgp4_error", derived)
    sma_km, n_brouwer = derived
    epoch = _tle_epoch_ns(line1)
    return {
        "norad_id": _catnum(line1[2:7]),
        "epoch": epoch,
        "object_name": name,
        "classification": line1[7].strip() or "U",
        "intldes": line1[9:17].strip(),
        "mean_motion_rev_per_day": float(line2[52:63]),
        "mean_motion_brouwer_rev_per_day": n_brouwer,
        "eccentricity": float("0." + line2[26:33]),
        "inclination_deg": float(line2[8:16]),
        "raan_deg": float(line2[17:25]),
        "argp_deg": float(line2[34:42]),
        "mean_anomaly_deg": float(line2[43:51]),
        "bstar_per_earth_radii": _implied(line1[53:61]),
        "ndot_tle_rev_per_day2": float(line1[33:43].replace(" ", "")),
        "nddot_tle_rev_per_day3": _implied(line1[44:52]),
        "ephemeris_type": int(line1[62]) if line1[62].strip() else 0,
        "element_set_no": int(line1[64:68]),
        "rev_at_epoch": int(line2[63:68]) if line2[63:68].strip() else 0,
        "sma_km": sma_km,
        "line1": line1,
        "line2": line2,
        "lines_synthesized": False,
        "source_file": source,
        "source_line": lineno,
    }


def _clean(line: str) -> str:
    return line.rstrip("\r\n").rstrip()


_TLE_START_RE = re.compile(r"^[12] [ 0-9A-HJ-NP-Z][ 0-9]{3}[0-9]")


def _is_tle_line(line: str) -> bool:
    """A line shaped like a TLE data line: any digit + blank start at TLE length (names
    are at most ~24 characters), or ``1 NNNNN``/``2 NNNNN`` at any length (so a truncated
    data line is reported as such, not taken for a name)."""
    if line[:1].isdigit() and line[1:2] == " " and len(line) >= 60:
        return True
    return bool(_TLE_START_RE.match(line))


def _name_from(line: str) -> str:
    line = line.strip()
    return line[2:].strip() if line.startswith("0 ") else line


# ---------------------------------------------------------------------------
# TLE text parser
# ---------------------------------------------------------------------------


def parse_tle_lines(
    lines: Iterable[str],
    source: str,
    fmt: str = "auto",
    *,
    strict: bool = False,
    norad_ids: Iterable[int] | None = None,
    expected_norad_id: int | None = None,
) -> tuple[pd.DataFrame, IngestReport]:
    """Parse 2-line / 3-line TLE text given as an iterable of lines (streams fine).

    ``fmt``: ``"2le"`` (a non-TLE line is quarantined), ``"3le"`` / ``"tle"`` / ``"auto"``
    (a non-TLE line is the name of the following element set; a name line followed by
    no element set is quarantined).  ``norad_ids``: keep only these objects (others are
    counted in ``n_skipped_other`` without validation -- for bulk archives).
    ``expected_norad_id``: element sets of any other object are quarantined
    (``object_mismatch``; a per-object history file).  Blank lines are ignored.
    Returns the tidy table (deduplicated, sorted by epoch) and the report.
    """
    if fmt not in ("auto", "2le", "3le", "tle"):
        raise ValueError(f"{source}: unknown TLE text format {fmt!r} (expected 2le, 3le, tle or auto)")
    keep = None if norad_ids is None else {int(i) for i in norad_ids}
    col = _Collector(source, strict)
    pending_name: tuple[int, str] | None = None  # (lineno, text)
    pending: tuple[int, str] | None = None  # first TLE-shaped line of an element set

    def orphan(lineno: int, text: str, what: str) -> None:
        col.read()
        col.reject(lineno, "orphan_line", what, text)

    def flush_pending(suffix: str = "") -> None:
        nonlocal pending, pending_name
        if pending is None:
            return
        if pending[1].startswith("2 "):
            orphan(pending[0], pending[1], "TLE line 2 without a preceding line 1" + suffix)
        else:
            orphan(pending[0], pending[1], "TLE line not followed by a second line" + suffix)
        pending = None
        if pending_name is not None:
            orphan(pending_name[0], pending_name[1], "name line not followed by a complete element set")
            pending_name = None

    def finish_pair(l1no: int, l1: str, l2: str) -> None:
        nonlocal pending_name
        name = None
        if pending_name is not None:
            name = _name_from(pending_name[1])
            pending_name = None
        if keep is not None:
            try:
                cat = _catnum(l1[2:7])
            except ValueError:
                cat = None
            if cat is not None and cat not in keep:
                col.skip_other()
                col.read()
                return
        col.read()
        problems = validate_tle_pair(l1, l2)
        if problems:
            col.reject(l1no, problems[0][0], "; ".join(p[1] for p in problems), l1)
            return
        row = _row_from_lines(l1, l2, name, source, l1no)
        if isinstance(row, tuple):
            col.reject(l1no, row[0], row[1], l1)
            return
        if expected_norad_id is not None and row["norad_id"] != expected_norad_id:
            col.reject(
                l1no,
                "object_mismatch",
                f"element set of NORAD {row['norad_id']} in the history of NORAD {expected_norad_id}",
                l1,
            )
            return
        col.rows.append(row)

    for lineno, raw in enumerate(lines, start=1):
        line = _clean(raw)
        if not line.strip():
            continue
        if _is_tle_line(line):
            if pending is None:
                pending = (lineno, line)
            elif line.startswith("1 ") and pending[1][:2] in ("1 ", "2 "):
                # the pending line cannot start an element set ending here
                flush_pending()
                pending = (lineno, line)
            else:
                finish_pair(pending[0], pending[1], line)
                pending = None
            continue
        # a non-TLE line
        flush_pending()
        if fmt == "2le":
            orphan(lineno, line, "unexpected non-TLE line in a 2-line element file")
            continue
        if pending_name is not None:
            orphan(pending_name[0], pending_name[1], "name line not followed by an element set")
        pending_name = (lineno, line)
    flush_pending(" (end of file)")
    if pending_name is not None:
        orphan(pending_name[0], pending_name[1], "name line not followed by an element set (end of file)")
    return _finalize(col)


def parse_tle_text(text: str, source: str = "<text>", fmt: str = "auto", **kw) -> tuple[pd.DataFrame, IngestReport]:
    """Parse TLE text (see :func:`parse_tle_lines` for ``fmt`` and keywords)."""
    return parse_tle_lines(text.splitlines(), source, fmt, **kw)


def read_text_file(path: str | Path) -> str:
    """Read a text file as UTF-8 (BOM tolerated); undecodable bytes raise naming the file."""
    path = Path(path)
    try:
        return path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not UTF-8 text ({exc})") from exc


def parse_tle_file(path: str | Path, fmt: str = "auto", **kw) -> tuple[pd.DataFrame, IngestReport]:
    """Parse a TLE text file (``2le``/``3le``/``auto``)."""
    return parse_tle_text(read_text_file(path), str(path), fmt, **kw)


# ---------------------------------------------------------------------------
# Space-Track / CelesTrak GP (OMM keyword) records: CSV and JSON
# ---------------------------------------------------------------------------

_OMM_REQUIRED = (
    "NORAD_CAT_ID",
    "EPOCH",
    "MEAN_MOTION",
    "ECCENTRICITY",
    "INCLINATION",
    "RA_OF_ASC_NODE",
    "ARG_OF_PERICENTER",
    "MEAN_ANOMALY",
    "BSTAR",
    "MEAN_MOTION_DOT",
    "MEAN_MOTION_DDOT",
)
_OMM_NUMERIC = _OMM_REQUIRED[2:]

# OMM field -> (tidy column, absolute tolerance, relative tolerance) for the cross-check
_OMM_VS_TLE = (
    ("MEAN_MOTION", "mean_motion_rev_per_day", 5.1e-9, 0.0),
    ("ECCENTRICITY", "eccentricity", 5.1e-8, 0.0),
    ("INCLINATION", "inclination_deg", 5.1e-5, 0.0),
    ("RA_OF_ASC_NODE", "raan_deg", 5.1e-5, 0.0),
    ("ARG_OF_PERICENTER", "argp_deg", 5.1e-5, 0.0),
    ("MEAN_ANOMALY", "mean_anomaly_deg", 5.1e-5, 0.0),
    ("BSTAR", "bstar_per_earth_radii", 1e-14, 5.1e-5),
    ("MEAN_MOTION_DOT", "ndot_tle_rev_per_day2", 5.1e-9, 0.0),
    ("MEAN_MOTION_DDOT", "nddot_tle_rev_per_day3", 1e-17, 5.1e-5),
)


def _omm_epoch(rec: dict) -> np.datetime64:
    """OMM ``EPOCH`` (ISO, 'T' or space separated, optional fraction) + Space-Track's
    optional ``EPOCH_MICROSECONDS`` -> datetime64[ns] UTC."""
    text = str(rec["EPOCH"]).strip().replace(" ", "T").rstrip("Z")
    t = np.datetime64(text, "ns")
    micro = rec.get("EPOCH_MICROSECONDS")
    if micro not in (None, ""):
        if "." in text:
            raise ValueError(f"EPOCH {rec['EPOCH']!r} has a fraction and EPOCH_MICROSECONDS is also given")
        t = t + np.timedelta64(int(micro), "us").astype("timedelta64[ns]")
    return t


def _num(rec: dict, key: str) -> float:
    v = rec[key]
    x = float(v)
    if not math.isfinite(x):
        raise ValueError(f"{key}={v!r} is not finite")
    return x


def _opt_int(rec: dict, key: str, default: int = 0) -> int:
    v = rec.get(key)
    if v in (None, ""):
        return default
    return int(float(v))


def _row_from_omm(rec: dict, source: str, lineno: int) -> dict | tuple[str, str]:
    """Tidy row from an OMM record without TLE lines (elements initialise sgp4 directly;
    the TLE lines are exported by ``sgp4.exporter``, flagged ``lines_synthesized``)."""
    from sgp4.exporter import export_tle

    norad = int(float(rec["NORAD_CAT_ID"]))
    epoch = _omm_epoch(rec)
    vals = {k: _num(rec, k) for k in _OMM_NUMERIC}
    checks = (
        (0.0 <= vals["INCLINATION"] <= 180.0, f"INCLINATION {vals['INCLINATION']} outside 0-180"),
        (0.0 <= vals["ECCENTRICITY"] < 1.0, f"ECCENTRICITY {vals['ECCENTRICITY']} outside [0, 1)"),
        (
            0.0 < vals["MEAN_MOTION"] < MAX_MEAN_MOTION_REV_PER_DAY,
            f"MEAN_MOTION {vals['MEAN_MOTION']} outside (0, {MAX_MEAN_MOTION_REV_PER_DAY})",
        ),
    )
    bad = [m for ok, m in checks if not ok]
    if bad:
        return ("range", "; ".join(bad))
    epoch_days_1949 = (epoch - np.datetime64("1949-12-31T00:00:00", "ns")) / np.timedelta64(1, "D")
    two_pi = 2.0 * math.pi
    sat = Satrec()
    sat.sgp4init(
        WGS72,
        "i",
        norad,
        float(epoch_days_1949),
        vals["BSTAR"],
        vals["MEAN_MOTION_DOT"] * two_pi / 1440.0**2,  # rev/day^2 -> rad/min^2 (TLE convention ndot/2)
        vals["MEAN_MOTION_DDOT"] * two_pi / 1440.0**3,
        vals["ECCENTRICITY"],
        math.radians(vals["ARG_OF_PERICENTER"]),
        math.radians(vals["INCLINATION"]),
        math.radians(vals["MEAN_ANOMALY"]),
        vals["MEAN_MOTION"] * two_pi / 1440.0,
        math.radians(vals["RA_OF_ASC_NODE"]),
    )
    derived = _derived_from_satrec(sat)
    if isinstance(derived, str):
        return ("sgp4_error", derived)
    sma_km, n_brouwer = derived
    intldes = str(rec.get("OBJECT_ID") or "")
    sat.classification = str(rec.get("CLASSIFICATION_TYPE") or "U")
    sat.intldesg = intldes[2:].replace("-", "") if len(intldes) > 4 and intldes[4] == "-" else intldes
    sat.ephtype = _opt_int(rec, "EPHEMERIS_TYPE")
    sat.elnum = _opt_int(rec, "ELEMENT_SET_NO") % 10000
    sat.revnum = _opt_int(rec, "REV_AT_EPOCH") % 100000
    line1 = line2 = None
    if norad < 340000:  # representable in Alpha-5
        line1, line2 = export_tle(sat)
    name = rec.get("OBJECT_NAME")
    return {
        "norad_id": norad,
        "epoch": epoch,
        "object_name": None if name in (None, "") else str(name).strip(),
        "classification": sat.classification,
        "intldes": sat.intldesg,
        "mean_motion_rev_per_day": vals["MEAN_MOTION"],
        "mean_motion_brouwer_rev_per_day": n_brouwer,
        "eccentricity": vals["ECCENTRICITY"],
        "inclination_deg": vals["INCLINATION"],
        "raan_deg": vals["RA_OF_ASC_NODE"],
        "argp_deg": vals["ARG_OF_PERICENTER"],
        "mean_anomaly_deg": vals["MEAN_ANOMALY"],
        "bstar_per_earth_radii": vals["BSTAR"],
        "ndot_tle_rev_per_day2": vals["MEAN_MOTION_DOT"],
        "nddot_tle_rev_per_day3": vals["MEAN_MOTION_DDOT"],
        "ephemeris_type": sat.ephtype,
        "element_set_no": _opt_int(rec, "ELEMENT_SET_NO"),
        "rev_at_epoch": _opt_int(rec, "REV_AT_EPOCH"),
        "sma_km": sma_km,
        "line1": line1,
        "line2": line2,
        "lines_synthesized": True,
        "source_file": source,
        "source_line": lineno,
    }


def _omm_mismatches(rec: dict, row: dict) -> list[str]:
    """Disagreements between a record's OMM fields and its own TLE lines."""
    out = []
    if int(float(rec["NORAD_CAT_ID"])) != row["norad_id"]:
        out.append(f"NORAD_CAT_ID {rec['NORAD_CAT_ID']} but the TLE lines carry {row['norad_id']}")
    dt_s = abs((_omm_epoch(rec) - row["epoch"]) / np.timedelta64(1, "s"))
    if dt_s > _EPOCH_TOL_S:
        out.append(f"EPOCH {rec['EPOCH']} differs from the TLE epoch by {dt_s:.6f} s")
    for key, colname, atol, rtol in _OMM_VS_TLE:
        v = _num(rec, key)
        t = row[colname]
        if abs(v - t) > atol + rtol * abs(t):
            out.append(f"{key}={rec[key]} disagrees with the TLE line value {t:.10g}")
    return out


def parse_gp_records(
    records: Iterable[tuple[int, dict]],
    source: str,
    *,
    strict: bool = False,
    norad_ids: Iterable[int] | None = None,
    expected_norad_id: int | None = None,
) -> tuple[pd.DataFrame, IngestReport]:
    """Parse OMM-keyword records ``(line_number, {FIELD: value})`` (values str, number or None).

    With ``TLE_LINE1``/``TLE_LINE2`` present (Space-Track ``gp``/``gp_history``) the lines
    are validated like TLE text and the OMM fields must agree with them; without them
    (CelesTrak OMM) the OMM fields themselves are the elements.  Other keywords as in
    :func:`parse_tle_lines`.
    """
    keep = None if norad_ids is None else {int(i) for i in norad_ids}
    col = _Collector(source, strict)
    for lineno, rec in records:
        col.read()
        if not isinstance(rec, dict):
            col.reject(lineno, "parse_error", f"record is a {type(rec).__name__}, not an object")
            continue
        rec = {str(k).strip(): v for k, v in rec.items()}
        missing = [k for k in _OMM_REQUIRED if rec.get(k) in (None, "")]
        if missing:
            col.reject(lineno, "missing_field", f"missing or empty field(s) {', '.join(missing)}", json.dumps(rec)[:200])
            continue
        try:
            norad = int(float(rec["NORAD_CAT_ID"]))
        except (TypeError, ValueError):
            col.reject(lineno, "field_format", f"NORAD_CAT_ID {rec['NORAD_CAT_ID']!r} is not an integer")
            continue
        if keep is not None and norad not in keep:
            col.skip_other()
            continue
        l1 = rec.get("TLE_LINE1")
        l2 = rec.get("TLE_LINE2")
        name = rec.get("OBJECT_NAME")
        if name in (None, "") and rec.get("TLE_LINE0"):
            name = _name_from(str(rec["TLE_LINE0"]))
        try:
            if l1 not in (None, "") or l2 not in (None, ""):
                l1 = _clean(str(l1 or ""))
                l2 = _clean(str(l2 or ""))
                problems = validate_tle_pair(l1, l2)
                if problems:
                    col.reject(lineno, problems[0][0], "; ".join(p[1] for p in problems), l1)
                    continue
                row = _row_from_lines(l1, l2, None if name in (None, "") else str(name).strip(), source, lineno)
                if isinstance(row, tuple):
                    col.reject(lineno, row[0], row[1], l1)
                    continue
                mism = _omm_mismatches(rec, row)
                if mism:
                    col.reject(lineno, "omm_mismatch", "; ".join(mism), l1)
                    continue
            else:
                row = _row_from_omm(rec, source, lineno)
                if isinstance(row, tuple):
                    col.reject(lineno, row[0], row[1], json.dumps(rec)[:200])
                    continue
        except (TypeError, ValueError) as exc:
            col.reject(lineno, "field_format", f"unparsable field value: {exc}", json.dumps(rec, default=str)[:200])
            continue
        if expected_norad_id is not None and row["norad_id"] != expected_norad_id:
            col.reject(
                lineno,
                "object_mismatch",
                f"element set of NORAD {row['norad_id']} in the history of NORAD {expected_norad_id}",
                str(l1 or ""),
            )
            continue
        col.rows.append(row)
    return _finalize(col)


def _csv_records(text: str, source: str) -> Iterator[tuple[int, dict]]:
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        return
    header = [h.strip().lstrip("\ufeff") for h in header]
    missing = [k for k in ("NORAD_CAT_ID", "EPOCH", "MEAN_MOTION") if k not in header]
    if missing:
        raise ValueError(f"{source}: not a GP/OMM CSV: header lacks {', '.join(missing)} (got {header[:6]}...)")
    start = reader.line_num
    for row in reader:
        line = start + 1
        start = reader.line_num
        if not any(c.strip() for c in row):
            continue
        if len(row) != len(header):
            yield line, _BadRecord(f"row has {len(row)} fields, header has {len(header)}")
            continue
        yield line, {h: (v if v != "" else None) for h, v in zip(header, row)}


def parse_gp_csv_text(text: str, source: str = "<csv>", **kw) -> tuple[pd.DataFrame, IngestReport]:
    """Parse Space-Track ``gp_history``/``gp`` CSV (or CelesTrak OMM CSV) text.

    Line numbers are physical CSV lines (header = line 1).  A row whose field count
    differs from the header is quarantined.  Keywords as in :func:`parse_gp_records`.
    """
    return _parse_with_bad(_csv_records(text, source), source, kw)


class _BadRecord(str):
    """Marker for a record that failed structural parsing (carries the reason)."""


def _parse_with_bad(records, source: str, kw: dict) -> tuple[pd.DataFrame, IngestReport]:
    good: list[tuple[int, dict]] = []
    bad: list[tuple[int, str]] = []
    for line, rec in records:
        (bad if isinstance(rec, _BadRecord) else good).append((line, rec))
    df, rep = parse_gp_records(good, source, **kw)
    if bad:
        col = _Collector(source, kw.get("strict", False))
        for line, reason in bad:
            col.read()
            col.reject(line, "parse_error", str(reason))
        rep.merge(col.report)
    return df, rep


def _json_records(text: str, source: str) -> Iterator[tuple[int, object]]:
    """Yield (line number of the object's opening brace, parsed object) from a JSON array
    (or a single object, or Space-Track's ``{"request_metadata":..., "data": [...]}``)."""
    dec = json.JSONDecoder()
    n = len(text)
    i = 0
    while i < n and text[i].isspace():
        i += 1
    if i >= n:
        return
    if text[i] == "{":
        obj, _ = dec.raw_decode(text, i)
        if isinstance(obj, dict) and isinstance(obj.get("data"), list):
            # metadata-wrapped response: line numbers are those of the objects in the text
            j = text.find("[", text.find('"data"', i))
            yield from _json_array_items(text, j, source, dec)
            return
        yield text.count("\n", 0, i) + 1, obj
        return
    if text[i] != "[":
        raise ValueError(f"{source}: not JSON GP data (starts with {text[i:i + 20]!r})")
    yield from _json_array_items(text, i, source, dec)


def _json_array_items(text: str, i: int, source: str, dec: json.JSONDecoder) -> Iterator[tuple[int, object]]:
    n = len(text)
    i += 1
    line = text.count("\n", 0, i) + 1
    pos = i
    while True:
        while i < n and text[i] in " \t\r\n,":
            i += 1
        if i >= n:
            raise ValueError(f"{source}: JSON array not terminated")
        if text[i] == "]":
            return
        line += text.count("\n", pos, i)
        pos = i
        try:
            obj, end = dec.raw_decode(text, i)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{source}:{line}: invalid JSON ({exc.msg})") from exc
        yield line, obj
        line += text.count("\n", pos, end)
        pos = i = end


def parse_gp_json_text(text: str, source: str = "<json>", **kw) -> tuple[pd.DataFrame, IngestReport]:
    """Parse Space-Track ``gp_history``/``gp`` JSON (a list of objects, values strings or
    null) or CelesTrak OMM JSON (numbers).  Line numbers are those of each object's
    opening brace.  Structural JSON errors raise ``ValueError`` naming file and line.
    Keywords as in :func:`parse_gp_records`."""
    return parse_gp_records(_json_records(text, source), source, **kw)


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


# ---------------------------------------------------------------------------
# tidy table assembly
# ---------------------------------------------------------------------------


def altitudes_from_sma(sma_km, eccentricity) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sma_alt_km, perigee_alt_km, apogee_alt_km) from mean SMA [km] and eccentricity,
    relative to :data:`~leonid_core.constants.R_EARTH_KM` (vectorised)."""
    a = np.asarray(sma_km, dtype=float)
    e = np.asarray(eccentricity, dtype=float)
    return a - R_EARTH_KM, a * (1.0 - e) - R_EARTH_KM, a * (1.0 + e) - R_EARTH_KM


def empty_tidy_table() -> pd.DataFrame:
    """A zero-row tidy table with the right columns and dtypes."""
    return _typed(pd.DataFrame({c: [] for c in TIDY_COLUMNS}))


def _typed(df: pd.DataFrame) -> pd.DataFrame:
    out = pd.DataFrame(index=range(len(df)))
    for c in TIDY_COLUMNS:
        v = df[c].to_numpy() if c in df else np.full(len(df), None, dtype=object)
        if c == "epoch":
            out[c] = pd.Series(np.asarray(v, dtype="datetime64[ns]"))
        elif c in _INT_COLS:
            out[c] = pd.Series(np.asarray(v, dtype="int64"))
        elif c in _FLOAT_COLS:
            out[c] = pd.Series(np.asarray(v, dtype="float64"))
        elif c == "lines_synthesized":
            out[c] = pd.Series(np.asarray(v, dtype=bool))
        else:
            out[c] = pd.Series(list(v), dtype=object)
    return out


#: Columns whose equality defines "identical element set" (the line-1 epoch, ndot,
#: nddot, BSTAR and ephemeris type and the line-2 elements; element-set number,
#: revolution number, checksum and name may differ).  Values parsed from identical
#: digits are bit-identical floats, whether read from TLE lines or OMM fields.
DEDUP_COLUMNS = [
    "norad_id",
    "epoch",
    "ndot_tle_rev_per_day2",
    "nddot_tle_rev_per_day3",
    "bstar_per_earth_radii",
    "ephemeris_type",
    "inclination_deg",
    "raan_deg",
    "eccentricity",
    "argp_deg",
    "mean_anomaly_deg",
    "mean_motion_rev_per_day",
]


def _finalize(col: _Collector) -> tuple[pd.DataFrame, IngestReport]:
    rep = col.report
    if not col.rows:
        rep.n_ok = 0
        return empty_tidy_table(), rep
    df = pd.DataFrame(col.rows)
    df["epoch"] = np.asarray(df["epoch"].to_numpy(), dtype="datetime64[ns]")
    df["epoch_mjd"] = datetime64_to_mjd(df["epoch"].to_numpy())
    df["sma_alt_km"], df["perigee_alt_km"], df["apogee_alt_km"] = altitudes_from_sma(df["sma_km"], df["eccentricity"])
    df = df.sort_values(["norad_id", "epoch", "source_file", "source_line"], kind="stable").reset_index(drop=True)
    dup = df.duplicated(DEDUP_COLUMNS, keep="first").to_numpy()
    rep.n_duplicates += int(dup.sum())
    df = df.loc[~dup].reset_index(drop=True)
    rep.n_epoch_conflicts += int(df.duplicated(["norad_id", "epoch"], keep="first").sum())
    rep.n_ok = len(df)
    rep.n_objects = int(df["norad_id"].nunique())
    return _typed(df), rep


def split_by_object(df: pd.DataFrame) -> dict[int, pd.DataFrame]:
    """Split a tidy table into ``{norad_id: table}`` (each sorted by epoch, index reset)."""
    return {
        int(k): g.sort_values("epoch", kind="stable").reset_index(drop=True)
        for k, g in df.groupby("norad_id", sort=True)
    }
