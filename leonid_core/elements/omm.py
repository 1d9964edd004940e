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

import csv
import io
import json
import math
from collections.abc import Iterable, Iterator

import numpy as np
import pandas as pd
from sgp4.api import WGS72, Satrec

from leonid_core.elements.report import Collector, IngestReport
from leonid_core.elements.tidy import finalize
from leonid_core.elements.tle import (
    MAX_MEAN_MOTION_REV_PER_DAY,
    clean_line,
    derived_from_satrec,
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
    derived = derived_from_satrec(sat)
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
    col = Collector(source, strict)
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
            name = name_from_line(str(rec["TLE_LINE0"]))
        try:
            if l1 not in (None, "") or l2 not in (None, ""):
                l1 = clean_line(str(l1 or ""))
                l2 = clean_line(str(l2 or ""))
                problems = validate_tle_pair(l1, l2)
                if problems:
                    col.reject(lineno, problems[0][0], "; ".join(p[1] for p in problems), l1)
                    continue
                row = row_from_lines(l1, l2, None if name in (None, "") else str(name).strip(), source, lineno)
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
    return finalize(col)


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
        col = Collector(source, kw.get("strict", False))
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
