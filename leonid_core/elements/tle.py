"""TLE text: line validation, field parsing and the 2-line / 3-line parser.

Inputs understood: 2-line and 3-line TLE text (``2le`` / ``3le``; the name line may be
CelesTrak's bare name or Space-Track's ``0 NAME``).  :func:`parse_tle_text`,
:func:`parse_tle_lines`.  (Space-Track / CelesTrak OMM CSV and JSON:
:mod:`leonid_core.elements.omm`; a history file of any format:
:mod:`leonid_core.elements.history`; the tidy table: :mod:`leonid_core.elements.tidy`.)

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
* plausibility (:func:`plausibility`): epoch within 1957-10-04 .. now + 30 d
  (``epoch_range``), 0 <= e < 1 and finite values (``range``), perigee above the Earth's
  surface (``perigee_below_surface``);
* any other failure to convert a record is ``parse_error`` for that record only (an
  element set never aborts the file);
* for CSV/JSON records carrying TLE lines, the OMM fields must agree with the lines
  (NORAD id, epoch within 1 ms, elements within the TLE's printed precision).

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

import datetime as _dt
import math
import re
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd
from sgp4.alpha5 import from_alpha5
from sgp4.api import WGS72, Satrec

from leonid_core.constants import R_EARTH_KM
from leonid_core.elements.report import Collector, IngestReport, TLEFormatError
from leonid_core.elements.tidy import finalize
from leonid_core.records import split_lines

__all__ = [
    "MAX_MEAN_MOTION_REV_PER_DAY",
    "TLEFormatError",
    "parse_tle_file",
    "parse_tle_lines",
    "parse_tle_text",
    "read_text_file",
    "validate_tle_pair",
]

#: Upper sanity bound on the TLE mean motion [rev/day]; a circular orbit at the
#: Earth's surface has ~17.0 rev/day, so anything above 18 is not an orbit.
MAX_MEAN_MOTION_REV_PER_DAY = 18.0

#: Earliest plausible element-set epoch: the launch of Sputnik 1 (1957-10-04 UTC).
EPOCH_MIN = np.datetime64("1957-10-04T00:00:00", "ns")

#: Element sets may be dated at most this far after the current time [days] (predicted
#: element sets); anything later is a wrong two-digit year or a damaged epoch.
EPOCH_MAX_AHEAD_DAYS = 30.0


def epoch_max() -> np.datetime64:
    """Latest plausible element-set epoch: now (UTC) + :data:`EPOCH_MAX_AHEAD_DAYS`."""
    now = np.datetime64(_dt.datetime.now(_dt.timezone.utc).replace(tzinfo=None), "ns")
    return now + np.timedelta64(int(EPOCH_MAX_AHEAD_DAYS * 86400), "s")


def plausibility(epoch: np.datetime64, eccentricity: float, sma_km: float) -> tuple[str, str] | None:
    """The physical plausibility rules every element set must pass, ``(code, reason)`` or None:

    * ``epoch_range`` -- epoch within :data:`EPOCH_MIN` .. :func:`epoch_max` (a TLE year 57
      on a day before 277 is 1957 before Sputnik; year 56 is 2056);
    * ``range`` -- 0 <= e < 1 (also checked by the field rules) and finite values;
    * ``perigee_below_surface`` -- the perigee radius a (1 - e) is above the Earth's
      surface (:data:`~leonid_core.constants.R_EARTH_KM`).
    """
    hi = epoch_max()
    if not EPOCH_MIN <= epoch <= hi:
        return ("epoch_range", f"epoch {str(epoch)[:19]} outside {str(EPOCH_MIN)[:10]} .. now + "
                               f"{EPOCH_MAX_AHEAD_DAYS:g} d ({str(hi)[:10]})")
    if not (math.isfinite(eccentricity) and math.isfinite(sma_km)):
        return ("range", f"non-finite eccentricity {eccentricity} or semi-major axis {sma_km} km")
    if not 0.0 <= eccentricity < 1.0:
        return ("range", f"eccentricity {eccentricity} outside [0, 1)")
    perigee_alt = sma_km * (1.0 - eccentricity) - R_EARTH_KM
    if not perigee_alt > 0.0:
        return ("perigee_below_surface", f"perigee altitude {perigee_alt:.1f} km (a = {sma_km:.1f} km, "
                                         f"e = {eccentricity}) is below the Earth's surface")
    return None

_CATNUM_RE = re.compile(r"^(?: *\d+|[A-HJ-NP-Z]\d{4})$")
# fields may be padded with leading blanks, never have a blank between digits
_EPOCH_RE = re.compile(r"^\d{2}(?:\d{3}| \d{2}|  \d)\.\d{8}$")
_NDOT_RE = re.compile(r"^[ +-]\.\d{8}$")
_IMPLIED_RE = re.compile(r"^([ +-])(\d{5})([ +-])(\d)$")
_ANGLE_RE = re.compile(r"^(?:\d{3}| \d{2}|  \d)\.\d{4}$")
_ECC_RE = re.compile(r"^\d{7}$")
_MM_RE = re.compile(r"^[ \d]\d\.\d{8}$")
_REV_RE = re.compile(r"^ *\d+$")  # 5 columns (slice)
_ELNUM_RE = re.compile(r"^ *\d+$")  # 4 columns (slice)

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


#: byte -> its checksum value: a digit its value, '-' 1, anything else 0 (the TLE rule)
_CHECKSUM_VALUE = bytes(
    (b - 48) if 48 <= b <= 57 else 1 if b == 45 else 0 for b in range(256)
)


def tle_checksum(line: str) -> int:
    """TLE checksum of columns 1-68: the digits' sum plus 1 per '-', mod 10.

    The same number as python-sgp4's ``sgp4.io.compute_checksum`` (tested on every ASCII
    character and on non-ASCII lines), summed in C over the line's bytes instead of a Python
    generator over its characters (the ingest's largest cost). A line with a non-ASCII
    character takes python-sgp4's own rule (``str.isdigit``/``int`` per character, so a
    non-ASCII digit counts its value and a digit-like character ``int`` rejects raises
    ValueError, an unparsable element set), so both give the same verdict on every line."""
    head = line[:68]
    try:
        raw = head.encode("ascii")
    except UnicodeEncodeError:
        return sum((int(c) if c.isdigit() else c == "-") for c in head) % 10
    return sum(raw.translate(_CHECKSUM_VALUE)) % 10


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
            expected = tle_checksum(line)  # mod 10 of columns 1-68, '-' counts 1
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


def derived_from_satrec(sat: Satrec) -> tuple[float, float] | str:
    """(sma_km, brouwer mean motion [rev/day]) from an initialised Satrec, or an error text."""
    if sat.error != 0:
        return f"SGP4 cannot initialise the element set (error {sat.error}: {_SGP4_ERRORS.get(sat.error, 'unknown')})"
    a_er = float(sat.a)
    if not math.isfinite(a_er) or a_er <= 0:
        return f"SGP4 mean semi-major axis not finite/positive ({a_er})"
    n_brouwer_rad_min = a_er**-1.5 / sat.tumin  # inverse of a = (no_unkozai * tumin)^(-2/3)
    return a_er * sat.radiusearthkm, n_brouwer_rad_min * 1440.0 / (2.0 * math.pi)


def row_from_lines(line1: str, line2: str, name: str | None, source: str, lineno: int) -> dict | tuple[str, str]:
    """Parse validated TLE lines into a tidy row (dict) or return ``(code, reason)``."""
    sat = Satrec.twoline2rv(line1, line2, WGS72)
    derived = derived_from_satrec(sat)
    if isinstance(derived, str):
        return ("sgp4_error", derived)
    sma_km, n_brouwer = derived
    epoch = _tle_epoch_ns(line1)
    ecc = float("0." + line2[26:33])
    bad = plausibility(epoch, ecc, sma_km)
    if bad is not None:
        return bad
    return {
        "norad_id": _catnum(line1[2:7]),
        "epoch": epoch,
        "object_name": name,
        "classification": line1[7].strip() or "U",
        "intldes": line1[9:17].strip(),
        "mean_motion_rev_per_day": float(line2[52:63]),
        "mean_motion_brouwer_rev_per_day": n_brouwer,
        "eccentricity": ecc,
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


def clean_line(line: str) -> str:
    return line.rstrip("\r\n").rstrip()


_TLE_START_RE = re.compile(r"^[12] [ 0-9A-HJ-NP-Z][ 0-9]{3}[0-9]")


def _is_tle_line(line: str) -> bool:
    """A line shaped like a TLE data line: any digit + blank start at TLE length (names
    are at most ~24 characters), or ``1 NNNNN``/``2 NNNNN`` at any length (so a truncated
    data line is reported as such, not taken for a name)."""
    if line[:1].isdigit() and line[1:2] == " " and len(line) >= 60:
        return True
    return bool(_TLE_START_RE.match(line))


def name_from_line(line: str) -> str:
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
    col = Collector(source, strict)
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
            name = name_from_line(pending_name[1])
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
        try:
            problems = validate_tle_pair(l1, l2)
            row = None if problems else row_from_lines(l1, l2, name, source, l1no)
        except (ValueError, OverflowError, ArithmeticError, IndexError) as exc:  # never one record's fault to abort
            col.reject(l1no, "parse_error", f"unparsable element set: {type(exc).__name__}: {exc}", l1)
            return
        if problems:
            col.reject(l1no, problems[0][0], "; ".join(p[1] for p in problems), l1)
            return
        if isinstance(row, tuple):
            col.reject(l1no, row[0], row[1], l1)
            return
        col.keep(l1no, row, expected_norad_id, l1)

    for lineno, raw in enumerate(lines, start=1):
        line = clean_line(raw)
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
    return finalize(col)


def parse_tle_text(text: str, source: str = "<text>", fmt: str = "auto", **kw) -> tuple[pd.DataFrame, IngestReport]:
    """Parse TLE text (see :func:`parse_tle_lines` for ``fmt`` and keywords)."""
    return parse_tle_lines(split_lines(text), source, fmt, **kw)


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

