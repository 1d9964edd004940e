"""SATCAT loading, the whitepaper's test-set selection filters 1-8, and DISCOS C_B.

SATCAT
------
:func:`load_satcat` reads a CelesTrak-style SATCAT (``OBJECT_NAME, OBJECT_ID,
NORAD_CAT_ID, OBJECT_TYPE, OWNER, LAUNCH_DATE, LAUNCH_SITE, DECAY_DATE, ...``) or a
Space-Track ``satcat`` export (``SATNAME``/``OBJECT_NAME``, ``INTLDES``, ``LAUNCH``,
``DECAY``, ``RCS_SIZE``, ...), CSV or JSON, into canonical columns ``norad_id,
object_name, object_id, object_type, launch_date, decay_date`` and, when available,
``rcs_size``.  Object-type abbreviations (``PAY``, ``R/B``, ``DEB``, ``UNK``) are
expanded.  With no ``RCS_SIZE`` but a numeric CelesTrak ``RCS`` [m^2] column, the size
class is derived with the whitepaper's bounds (SMALL < 0.1 m^2 <= MEDIUM <= 1 m^2 <
LARGE) and that is noted; with neither, filter 2 is *not applied* and the report says
``RCS_SIZE column absent: filter 2 not applied``.

Filters (definitions in ``leonid_core/data/whitepaper_filters.json``)
-------------------------------------------------------------
1. ``OBJECT_TYPE`` in DEBRIS / ROCKET BODY / UNKNOWN / OTHER;
2. ``RCS_SIZE`` not SMALL (objects with an empty RCS_SIZE are kept -- "not equal to
   SMALL" -- and counted in the note);
3. ``DECAY`` before 2025-01-01T00:00:00Z (no decay date -> removed);
4. ``LAUNCH + 1 calendar year + 90 days <= DECAY`` (missing launch -> removed);
5. a TLE history exists (non-empty);
6. first element set: 80 km <= perigee and apogee altitude <= 2000 km;
7. first element set: mean SMA altitude > 300 km;
8. last element set: perigee altitude < 500 km.

Altitudes are those of the tidy TLE table (:mod:`leonid_core.elements.tidy`: SGP4 Brouwer mean
semi-major axis minus R_EARTH_KM).  Every filter reports ``{filter, removed,
remaining}`` (:class:`FilterStep`) and the removed ids.

DISCOS C_B: :mod:`leonid_core.catalog.discos`.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from leonid_core.elements.report import Collector, IngestReport
from leonid_core.elements.tle import read_text_file
from leonid_core.records import BadRecord, csv_records, json_records

__all__ = [
    "FILTER_SETS",
    "load_filter_definitions",
    "RCS_ABSENT_NOTE",
    "FilterResult",
    "FilterStep",
    "Satcat",
    "apply_satcat_filters",
    "apply_tle_filters",
    "load_satcat",
    "select_test_set",
]

RCS_ABSENT_NOTE = "RCS_SIZE column absent: filter 2 not applied"

# canonical column -> accepted source names (first match wins)
_ALIASES = {
    "norad_id": ("NORAD_CAT_ID", "OBJECT_NUMBER", "norad_id", "NORAD_ID"),
    "object_name": ("OBJECT_NAME", "SATNAME", "object_name"),
    "object_id": ("OBJECT_ID", "INTLDES", "object_id"),
    "object_type": ("OBJECT_TYPE", "object_type"),
    "launch_date": ("LAUNCH_DATE", "LAUNCH", "launch_date"),
    "decay_date": ("DECAY_DATE", "DECAY", "decay_date"),
    "rcs_size": ("RCS_SIZE", "rcs_size"),
    "rcs_m2": ("RCS",),
}
_TYPE_ABBREV = {"PAY": "PAYLOAD", "R/B": "ROCKET BODY", "DEB": "DEBRIS", "UNK": "UNKNOWN", "TBA": "UNKNOWN"}


@dataclass
class Satcat:
    """A normalised SATCAT: ``table`` (canonical columns), ``source``, load ``notes`` and the
    per-row ``report`` (read = ok + duplicates + quarantined; every quarantined row with its
    file, line, code and reason)."""

    table: pd.DataFrame
    source: str = "<satcat>"
    notes: list[str] = field(default_factory=list)
    report: IngestReport = field(default_factory=IngestReport)

    @property
    def has_rcs_size(self) -> bool:
        return "rcs_size" in self.table.columns


#: NORAD catalogue numbers are positive 9-digit integers at most (Space-Track)
MAX_NORAD_ID = 999_999_999


def _raw_records(path: Path) -> tuple[pd.DataFrame, list[tuple[int, str]]]:
    """(rows as strings with a ``_line`` column, structurally bad records (line, reason))."""
    if not path.exists():
        raise FileNotFoundError(f"SATCAT file {path} not found")
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        try:
            df = pd.read_parquet(path)
        except Exception as exc:  # noqa: BLE001 - pyarrow raises OSError/ArrowInvalid/...: name the file
            raise ValueError(f"{path}: not a readable Parquet SATCAT ({type(exc).__name__}: {exc})") from None
        return df.assign(_line=np.arange(1, len(df) + 1)), []
    text = read_text_file(path)
    if suffix == ".json":
        records = json_records(text, str(path), "a JSON SATCAT")
    else:
        _, records = csv_records(text, str(path), what="SATCAT CSV")
    good, bad = [], []
    for line, rec in records:
        if isinstance(rec, BadRecord):
            bad.append((line, str(rec)))
        elif not isinstance(rec, dict):
            bad.append((line, f"record is a {type(rec).__name__} ({str(rec)[:40]}), not an object"))
        else:
            good.append({**{str(k).strip(): v for k, v in rec.items()}, "_line": line})
    return pd.DataFrame(good), bad


#: Plausible SATCAT launch/decay dates (Sputnik 1 .. 2100); anything else is a damaged value
DATE_RANGE = (pd.Timestamp("1957-10-04"), pd.Timestamp("2100-01-01"))


def _one_date(v: str):
    try:
        t = pd.Timestamp(v)
    except (ValueError, OverflowError, TypeError):
        return pd.NaT
    if t is pd.NaT or t.tzinfo is not None or not DATE_RANGE[0] <= t < DATE_RANGE[1]:
        return pd.NaT
    return t


def _date_values(s: pd.Series) -> tuple[pd.Series, pd.Series]:
    """(datetime64[ns] with NaT for empty, mask of present-but-unparsable or implausible values
    (outside :data:`DATE_RANGE`))."""
    raw = s.astype(object).where(s.notna(), None)
    raw = raw.map(lambda v: None if v is None or str(v).strip() in ("", "None", "null", "NaT") else str(v).strip())
    parsed = {v: _one_date(v) for v in raw.dropna().unique()}
    out = pd.Series([pd.NaT if pd.isna(v) else parsed[v] for v in raw], index=s.index, dtype="datetime64[ns]")
    return out, out.isna() & raw.notna()


def load_satcat(src: str | Path | pd.DataFrame, source: str | None = None) -> Satcat:
    """Load and normalise a SATCAT (path to CSV/JSON/Parquet, or a DataFrame).

    Raises ``ValueError`` naming the file when it is not a table or the ``NORAD_CAT_ID`` /
    ``OBJECT_TYPE`` / launch / decay columns are absent. A damaged row costs that row only:
    it is quarantined (``Satcat.report``) with file, line (physical line for CSV/JSON, row
    number for Parquet/DataFrames), code and reason -- ``parse_error`` (not a record),
    ``id_range`` (NORAD_CAT_ID not an integer in 1..999999999), ``field_format`` (an
    unparsable launch/decay date or an unknown RCS_SIZE), ``duplicate_id`` (the same NORAD id
    with different contents; identical repeats are counted as duplicates and kept once).
    """
    if isinstance(src, pd.DataFrame):
        raw, source, bad = src.copy(), source or "<dataframe>", []
        raw["_line"] = np.arange(1, len(raw) + 1)
    else:
        source = source or str(src)
        raw, bad = _raw_records(Path(src))
    col = Collector(source, strict=False)
    for line, reason in bad:
        col.read()
        col.reject(line, "parse_error", reason)
    cols = {str(c).strip(): c for c in raw.columns if c != "_line"}
    picked: dict[str, str] = {}
    for canon, names in _ALIASES.items():
        for n in names:
            if n in cols:
                picked[canon] = cols[n]
                break
    required = ("norad_id", "object_type", "launch_date", "decay_date")
    missing = [c for c in required if c not in picked]
    if missing:
        want = {c: _ALIASES[c][:2] for c in missing}
        why = f"; {col.report.n_quarantined} record(s) unreadable, first: {col.report.quarantine[0]}" \
            if col.report.quarantine else ""
        raise ValueError(f"{source}: SATCAT lacks columns {want} (has {list(cols)[:20]}{why})")
    raw = raw.reset_index(drop=True)
    col.report.n_read += len(raw)
    problem = pd.Series("", index=raw.index, dtype=object)
    code = pd.Series("", index=raw.index, dtype=object)

    def flag(mask: pd.Series, c: str, reasons: pd.Series | str) -> None:
        new = mask & (problem == "")
        code[new] = c
        problem[new] = reasons[new] if isinstance(reasons, pd.Series) else reasons

    id_raw = raw[picked["norad_id"]]
    with np.errstate(all="ignore"):
        ids = pd.to_numeric(id_raw.map(lambda v: None if v is None else str(v).strip() or None), errors="coerce")
        ok_id = ids.notna() & np.isfinite(ids) & (ids % 1 == 0) & (ids >= 1) & (ids <= MAX_NORAD_ID)
    flag(~ok_id, "id_range", id_raw.map(lambda v: f"NORAD_CAT_ID {v!r} is not an integer in 1..{MAX_NORAD_ID}"))
    t = pd.DataFrame(index=raw.index)
    t["norad_id"] = ids.where(ok_id, 0).astype("int64")
    for c in ("object_name", "object_id"):
        t[c] = raw[picked[c]].astype(object) if c in picked else None
    ot = raw[picked["object_type"]].astype(object).where(raw[picked["object_type"]].notna(), "")
    ot = ot.map(lambda v: str(v).strip().upper())
    t["object_type"] = ot.map(lambda v: _TYPE_ABBREV.get(v, v))
    for canon, what in (("launch_date", "launch date"), ("decay_date", "decay date")):
        t[canon], bad_date = _date_values(raw[picked[canon]])
        flag(bad_date, "field_format",
             raw[picked[canon]].map(lambda v, w=what: f"unparsable or implausible {w} {v!r} (1957-10-04 .. 2100)"))
    notes: list[str] = []
    if "rcs_size" in picked:
        rs = raw[picked["rcs_size"]].astype(object).where(raw[picked["rcs_size"]].notna(), None)
        t["rcs_size"] = rs.map(lambda v: None if v is None or str(v).strip() == "" else str(v).strip().upper())
        unknown = t["rcs_size"].notna() & ~t["rcs_size"].isin(["SMALL", "MEDIUM", "LARGE"])
        flag(unknown, "field_format", t["rcs_size"].map(lambda v: f"unknown RCS_SIZE {v!r} (SMALL/MEDIUM/LARGE)"))
    elif "rcs_m2" in picked:
        rcs = pd.to_numeric(raw[picked["rcs_m2"]].replace("", None), errors="coerce")
        t["rcs_size"] = pd.Series(
            [None if np.isnan(v) else "SMALL" if v < 0.1 else "MEDIUM" if v <= 1.0 else "LARGE" for v in rcs],
            index=t.index,
            dtype=object,
        )
        notes.append("RCS_SIZE derived from the numeric RCS column [m^2]: SMALL < 0.1 <= MEDIUM <= 1.0 < LARGE")
    else:
        notes.append(RCS_ABSENT_NOTE)
    # repeated ids among the valid rows: identical repeats are duplicates, different ones all quarantined
    valid = problem == ""
    canon_cols = [c for c in ("norad_id", "object_name", "object_id", "object_type", "launch_date",
                              "decay_date", "rcs_size") if c in t.columns]
    rep_id = valid & t["norad_id"].duplicated(keep=False)
    identical = rep_id & t[canon_cols].astype(str).duplicated(keep="first")
    conflicting_ids = set(t.loc[rep_id & ~t[canon_cols].astype(str).duplicated(keep=False), "norad_id"])
    conflict = valid & t["norad_id"].isin(conflicting_ids)
    flag(conflict, "duplicate_id", t["norad_id"].map(lambda v: f"NORAD_CAT_ID {v} listed more than once "
                                                             "with different contents"))
    dup = identical & ~conflict
    for i in np.flatnonzero((problem != "").to_numpy()):
        col.reject(int(raw.at[i, "_line"]), str(code.iat[i]), str(problem.iat[i]))
    col.report.n_duplicates += int(dup.sum())
    keep = (problem == "") & ~dup
    table = t.loc[keep].reset_index(drop=True)
    col.report.n_ok = len(table)
    col.report.n_objects = len(table)
    if col.report.n_quarantined:
        notes.append(f"{col.report.n_quarantined} SATCAT row(s) quarantined: "
                     + ", ".join(f"{k}={v}" for k, v in col.report.reason_counts().items()))
    if col.report.n_duplicates:
        notes.append(f"{col.report.n_duplicates} identical repeated SATCAT row(s) kept once")
    return Satcat(table=table, source=source, notes=notes, report=col.report)


# ---------------------------------------------------------------------------
# filters
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class FilterStep:
    """One filter's effect: ``removed`` of the objects entering it, ``remaining`` after."""

    filter: str
    description: str
    removed: int
    remaining: int
    applied: bool = True
    note: str = ""


@dataclass
class FilterResult:
    """``selected``: NORAD ids (sorted) passing all applied filters; ``steps``: the report;
    ``removed``: ``{filter: [ids]}``; ``table``: the SATCAT rows of the selection (when known)."""

    selected: list[int]
    steps: list[FilterStep]
    removed: dict[str, list[int]] = field(default_factory=dict)
    table: pd.DataFrame | None = None
    n_input: int = 0

    def to_dict(self) -> dict:
        return {
            "n_input": self.n_input,
            "n_selected": len(self.selected),
            "steps": [asdict(s) for s in self.steps],
            "selected": self.selected,
        }

    def extend(self, other: FilterResult) -> FilterResult:
        """Chain ``other`` (applied to this result's selection) after this one."""
        table = self.table
        if table is not None:
            table = table[table["norad_id"].isin(other.selected)].reset_index(drop=True)
        return FilterResult(
            selected=other.selected,
            steps=self.steps + other.steps,
            removed={**self.removed, **other.removed},
            table=table,
            n_input=self.n_input,
        )


#: Named filter-definition sets shipped as package data (``leonid_core/data/``).
FILTER_SETS = {"whitepaper": "whitepaper_filters.json"}


def load_filter_definitions(name: str = "whitepaper") -> dict:
    """A shipped filter-definition set (see ``leonid_core/data/whitepaper_filters.json`` for the schema)."""
    from importlib import resources

    try:
        fname = FILTER_SETS[name]
    except KeyError:
        raise ValueError(f"unknown filter set {name!r} (known: {', '.join(FILTER_SETS)})") from None
    with resources.files("leonid_core").joinpath("data", fname).open("r", encoding="utf-8") as fh:
        return json.load(fh)


def _defs(definitions: dict | str | Path | None) -> dict:
    if definitions is None:
        return load_filter_definitions("whitepaper")
    if isinstance(definitions, (str, Path)):
        with Path(definitions).open(encoding="utf-8") as fh:
            return json.load(fh)
    return definitions


def apply_satcat_filters(satcat: Satcat | pd.DataFrame, definitions: dict | str | Path | None = None) -> FilterResult:
    """Filters 1-4 on a SATCAT (see module docstring), in order, each reporting its count."""
    sc = satcat if isinstance(satcat, Satcat) else load_satcat(satcat)
    d = _defs(definitions)["satcat"]
    t = sc.table
    keep = pd.Series(True, index=t.index)
    steps: list[FilterStep] = []
    removed: dict[str, list[int]] = {}

    def step(key: str, passes: pd.Series | None, note: str = "") -> None:
        nonlocal keep
        desc = d[key]["description"]
        if passes is None:
            steps.append(FilterStep(key, desc, 0, int(keep.sum()), applied=False, note=note))
            removed[key] = []
            return
        drop = keep & ~passes.fillna(False).astype(bool)
        removed[key] = sorted(t.loc[drop, "norad_id"].tolist())
        keep = keep & ~drop
        steps.append(FilterStep(key, desc, int(drop.sum()), int(keep.sum()), note=note))

    types = {s.upper() for s in d["1"]["object_types"]}
    step("1", t["object_type"].isin(types))

    if "rcs_size" in t.columns:
        excl = {s.upper() for s in d["2"]["exclude_rcs_sizes"]}
        rcs = t["rcs_size"]
        n_unknown = int((keep & rcs.isna()).sum())
        note = "; ".join(sc.notes)
        if n_unknown:
            note = (note + "; " if note else "") + f"{n_unknown} object(s) with empty RCS_SIZE kept (not SMALL)"
        step("2", ~rcs.isin(excl) | rcs.isna(), note)
    else:
        step("2", None, RCS_ABSENT_NOTE)

    cutoff = pd.Timestamp(d["3"]["decay_before"].rstrip("Z"))
    n_nodecay = int((keep & t["decay_date"].isna()).sum())
    step("3", t["decay_date"] < cutoff, f"{n_nodecay} object(s) without a decay date removed" if n_nodecay else "")

    offset = pd.DateOffset(years=int(d["4"]["min_years"])) if int(d["4"]["min_years"]) else pd.DateOffset(0)
    earliest = t["launch_date"] + offset + pd.Timedelta(days=float(d["4"]["plus_days"]))
    n_nolaunch = int((keep & t["launch_date"].isna()).sum())
    step("4", earliest <= t["decay_date"], f"{n_nolaunch} object(s) without a launch date removed" if n_nolaunch else "")

    sel = t.loc[keep].sort_values("norad_id").reset_index(drop=True)
    return FilterResult(
        selected=sel["norad_id"].tolist(), steps=steps, removed=removed, table=sel, n_input=len(t)
    )


def apply_tle_filters(
    norad_ids: Iterable[int],
    histories: Mapping[int, pd.DataFrame],
    definitions: dict | str | Path | None = None,
) -> FilterResult:
    """Filters 5-8 on TLE histories ``{norad_id: tidy table}`` for the given ids.

    "First"/"last" element set = earliest/latest epoch of the (deduplicated) history.
    """
    d = _defs(definitions)["tle"]
    ids = sorted({int(i) for i in norad_ids})
    first_peri, first_apo, first_sma, last_peri = {}, {}, {}, {}
    for i in ids:
        h = histories.get(i)
        if h is None or len(h) == 0:
            continue
        h = h.sort_values("epoch", kind="stable")
        f, l_ = h.iloc[0], h.iloc[-1]
        first_peri[i], first_apo[i], first_sma[i] = f["perigee_alt_km"], f["apogee_alt_km"], f["sma_alt_km"]
        last_peri[i] = l_["perigee_alt_km"]
    steps: list[FilterStep] = []
    removed: dict[str, list[int]] = {}
    cur = list(ids)

    def step(key: str, ok) -> None:
        nonlocal cur
        drop = [i for i in cur if not ok(i)]
        dropset = set(drop)
        cur = [i for i in cur if i not in dropset]
        removed[key] = drop
        steps.append(FilterStep(key, d[key]["description"], len(drop), len(cur)))

    lo, hi = float(d["6"]["min_alt_km"]), float(d["6"]["max_alt_km"])
    step("5", lambda i: i in first_sma)
    step("6", lambda i: lo <= first_peri[i] <= hi and lo <= first_apo[i] <= hi)
    step("7", lambda i: first_sma[i] > float(d["7"]["min_sma_alt_km"]))
    step("8", lambda i: last_peri[i] < float(d["8"]["max_perigee_alt_km"]))
    return FilterResult(selected=cur, steps=steps, removed=removed, n_input=len(ids))


def select_test_set(
    satcat: Satcat | pd.DataFrame,
    histories: Mapping[int, pd.DataFrame] | None = None,
    definitions: dict | str | Path | None = None,
) -> FilterResult:
    """Filters 1-4 on the SATCAT, then (if ``histories`` is given) 5-8 on the survivors."""
    res = apply_satcat_filters(satcat, definitions)
    if histories is None:
        return res
    return res.extend(apply_tle_filters(res.selected, histories, definitions))
