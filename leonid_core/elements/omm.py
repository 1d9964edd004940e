"""Space-Track / CelesTrak GP (OMM keyword) records: CSV and JSON.

Space-Track ``gp_history`` (and ``gp``) CSV and JSON, field names exactly as Space-Track
writes them (``NORAD_CAT_ID``, ``EPOCH``, ``EPOCH_MICROSECONDS``, ``MEAN_MOTION``, ...,
``TLE_LINE1``, ``TLE_LINE2``).  CelesTrak OMM CSV/JSON (same keywords, no TLE lines, ISO
epoch) is accepted too.  :func:`parse_gp_csv_text`, :func:`parse_gp_json_text`.

For records carrying TLE lines, the lines are validated as in
:mod:`leonid_core.elements.tle` and the OMM fields must agree with them (NORAD id, epoch
within 1 ms, elements within the TLE's printed precision).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable

import numpy as np
import pandas as pd
from sgp4.api import WGS72, Satrec

from leonid_core.elements.report import Collector, IngestReport
from leonid_core.elements.tidy import finalize
from leonid_core.records import BadRecord, csv_records, json_records
from leonid_core.elements.tle import (
    MAX_MEAN_MOTION_REV_PER_DAY,
    clean_line,
    derived_from_satrec,
    plausibility,
    name_from_line,
    row_from_lines,
    validate_tle_pair,
)

__all__ = ["parse_gp_csv_text", "parse_gp_json_text", "parse_gp_records"]

#: Tolerance for OMM-field vs TLE-line agreement of the epoch [s]
_EPOCH_TOL_S = 1e-3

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
        us = str(micro).strip()
        if not (us.isdigit() and int(us) <= 999_999):
            raise ValueError(f"EPOCH_MICROSECONDS {micro!r} is not an integer in 0..999999")
        t = t + np.timedelta64(int(us) * 1000, "ns")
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

    norad = _norad_id(rec["NORAD_CAT_ID"])
    epoch = _omm_epoch(rec)
    vals = {k: _num(rec, k) for k in _OMM_NUMERIC}
    checks = (
        (0.0 <= vals["INCLINATION"] <= 180.0, f"INCLINATION {vals['INCLINATION']} outside 0-180"),
        (0.0 <= vals["ECCENTRICITY"] < 1.0, f"ECCENTRICITY {vals['ECCENTRICITY']} outside [0, 1)"),
        *((0.0 <= vals[k] < 360.0, f"{k} {vals[k]} outside 0-360")
          for k in ("RA_OF_ASC_NODE", "ARG_OF_PERICENTER", "MEAN_ANOMALY")),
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
    derived = derived_from_satrec(sat)
    if isinstance(derived, str):
        return ("sgp4_error", derived)
    sma_km, n_brouwer = derived
    implausible = plausibility(epoch, vals["ECCENTRICITY"], sma_km)
    if implausible is not None:
        return implausible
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
    if _norad_id(rec["NORAD_CAT_ID"]) != row["norad_id"]:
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


#: NORAD catalogue numbers are positive 9-digit integers at most (Space-Track)
MAX_NORAD_ID = 999_999_999


def _norad_id(value) -> int:
    """NORAD_CAT_ID -> int, or ValueError (not an integer, non-finite, out of 1..999999999)."""
    x = float(value)
    if not math.isfinite(x) or x != int(x) or not 1 <= x <= MAX_NORAD_ID:
        raise ValueError(f"NORAD_CAT_ID {value!r} is not an integer in 1..{MAX_NORAD_ID}")
    return int(x)


class _Reject(Exception):
    """One record's rejection: (code, reason, text)."""


def _gp_row(rec: dict, lineno: int, source: str, keep: set[int] | None) -> dict | None:
    """The tidy row of one OMM record; None for an object outside ``keep``; raises
    :class:`_Reject` with the quarantine code and reason."""
    missing = [k for k in _OMM_REQUIRED if rec.get(k) in (None, "")]
    if missing:
        raise _Reject("missing_field", f"missing or empty field(s) {', '.join(missing)}", _text(rec))
    try:
        norad = _norad_id(rec["NORAD_CAT_ID"])
    except (TypeError, ValueError, OverflowError) as exc:
        raise _Reject("id_range", str(exc), _text(rec)) from None
    if keep is not None and norad not in keep:
        return None
    l1 = rec.get("TLE_LINE1")
    l2 = rec.get("TLE_LINE2")
    name = rec.get("OBJECT_NAME")
    if name in (None, "") and rec.get("TLE_LINE0"):
        name = name_from_line(str(rec["TLE_LINE0"]))
    try:
        if l1 not in (None, "") or l2 not in (None, ""):
            l1 = clean_line(str(l1 or ""))
            l2 = clean_line(str(l2 or ""))
            problems = validate_tle_pair(l1, l2)
            if problems:
                raise _Reject(problems[0][0], "; ".join(p[1] for p in problems), l1)
            row = row_from_lines(l1, l2, None if name in (None, "") else str(name).strip(), source, lineno)
            if isinstance(row, tuple):
                raise _Reject(row[0], row[1], l1)
            mism = _omm_mismatches(rec, row)
            if mism:
                raise _Reject("omm_mismatch", "; ".join(mism), l1)
        else:
            row = _row_from_omm(rec, source, lineno)
            if isinstance(row, tuple):
                raise _Reject(row[0], row[1], _text(rec))
    except (TypeError, ValueError, OverflowError, ArithmeticError) as exc:
        raise _Reject("field_format", f"unparsable field value: {exc}", _text(rec)) from None
    return row


def _text(rec) -> str:
    return json.dumps(rec, default=str)[:200]


def parse_gp_records(
    records: Iterable[tuple[int, object]],
    source: str,
    *,
    strict: bool = False,
    norad_ids: Iterable[int] | None = None,
    expected_norad_id: int | None = None,
) -> tuple[pd.DataFrame, IngestReport]:
    """Parse OMM-keyword records ``(line_number, {FIELD: value})`` (values str, number or None;
    a :class:`~leonid_core.records.BadRecord` is a record that failed structural parsing).

    With ``TLE_LINE1``/``TLE_LINE2`` present (Space-Track ``gp``/``gp_history``) the lines
    are validated like TLE text and the OMM fields must agree with them; without them
    (CelesTrak OMM) the OMM fields themselves are the elements.  Every record is read,
    kept, skipped or quarantined -- a damaged record never aborts the rest.  Other keywords
    as in :func:`~leonid_core.elements.tle.parse_tle_lines`.
    """
    keep = None if norad_ids is None else {int(i) for i in norad_ids}
    col = Collector(source, strict)
    for lineno, rec in records:
        col.read()
        if isinstance(rec, BadRecord):
            col.reject(lineno, "parse_error", str(rec))
            continue
        if not isinstance(rec, dict):
            col.reject(lineno, "parse_error", f"record is a {type(rec).__name__}, not an object", _text(rec))
            continue
        rec = {str(k).strip(): v for k, v in rec.items()}
        try:
            row = _gp_row(rec, lineno, source, keep)
        except _Reject as rej:
            col.reject(lineno, *rej.args)
            continue
        if row is None:
            col.skip_other()
            continue
        col.keep(lineno, row, expected_norad_id, str(row.get("line1") or ""))
    return finalize(col)


def parse_gp_csv_text(text: str, source: str = "<csv>", **kw) -> tuple[pd.DataFrame, IngestReport]:
    """Parse Space-Track ``gp_history``/``gp`` CSV (or CelesTrak OMM CSV) text.

    Line numbers are physical lines (header = line 1; LF, CRLF or CR-only ends).  Each line
    is parsed on its own (:func:`leonid_core.records.csv_records`): a line that is not a row
    of the header's width -- e.g. a stray ``"`` -- is quarantined (``parse_error``) and the
    next line is read normally.  Keywords as in :func:`parse_gp_records`.
    """
    _, records = csv_records(text, source, ("NORAD_CAT_ID", "EPOCH", "MEAN_MOTION"), "GP/OMM CSV")
    return parse_gp_records(records, source, **kw)


def parse_gp_json_text(text: str, source: str = "<json>", **kw) -> tuple[pd.DataFrame, IngestReport]:
    """Parse Space-Track ``gp_history``/``gp`` JSON (a list of objects, values strings or
    null) or CelesTrak OMM JSON (numbers).  Line numbers are those of each object's
    opening brace.  An object that does not decode is quarantined and reading resumes at the
    next object (:func:`leonid_core.records.json_records`); text that is not a JSON array or
    object raises ``ValueError`` naming the file.  Keywords as in :func:`parse_gp_records`."""
    return parse_gp_records(json_records(text, source, "JSON GP data"), source, **kw)
