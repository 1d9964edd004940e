"""Parquet store of tidy TLE tables, partitioned by NORAD id, and histories directories.

Store layout (Hive-style, readable by pyarrow.dataset / dask / duckdb)::

    STORE/norad_id=<id>/data.parquet     one file per object, all columns of
                                         leonid_core.elements.tidy.TIDY_COLUMNS except norad_id
                                         (the partition key carries it)
    STORE/_ingest_report.json            the last ingest report (optional)

Every file is written to a temporary name in the same directory and moved into place
with ``os.replace``, so readers never see a half-written partition.  Temporary names
start with ``.``; pyarrow ignores names starting with ``.`` or ``_``.

Histories directory layout (like the project's shared TLE data)::

    DIR/index.csv                norad_id, decay_date [, object_name, object_type, format, source]
    DIR/histories/<id>.tle       format 3le (or 2le)
    DIR/histories/<id>.csv       format spacetrack-gp-history-csv
    DIR/histories/<id>.json      format gp-history-json

When ``format`` is absent it is inferred from the file found (``.tle`` -> 3le,
``.csv`` -> Space-Track CSV, ``.json`` -> JSON).  A missing file, an unknown format,
a duplicated index row, an unparsable id, an empty history, or a history file not listed
in the index are reported per object (:class:`~leonid_core.elements.report.ObjectProblem`).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as pads
import pyarrow.parquet as pq

from leonid_core.io.atomic import atomic_output, atomic_write_bytes
from leonid_core.elements.history import parse_history_file
from leonid_core.elements.tle import read_text_file
from leonid_core.records import BadRecord, csv_records
from leonid_core.elements.report import IngestReport, ObjectProblem, TLEFormatError
from leonid_core.elements.tidy import TIDY_COLUMNS, empty_tidy_table, split_by_object

__all__ = [
    "SCHEMA_VERSION",
    "TIDY_SCHEMA",
    "HistorySet",
    "atomic_write_bytes",
    "ingest_histories_dir",
    "list_objects",
    "load_histories_dir",
    "read_object",
    "read_store",
    "write_object",
    "write_report",
    "write_store",
]

SCHEMA_VERSION = "1"

#: Arrow schema of one partition file (norad_id lives in the directory name).
TIDY_SCHEMA = pa.schema(
    [
        ("epoch", pa.timestamp("ns")),
        ("epoch_mjd", pa.float64()),
        ("object_name", pa.string()),
        ("classification", pa.string()),
        ("intldes", pa.string()),
        ("mean_motion_rev_per_day", pa.float64()),
        ("mean_motion_brouwer_rev_per_day", pa.float64()),
        ("eccentricity", pa.float64()),
        ("inclination_deg", pa.float64()),
        ("raan_deg", pa.float64()),
        ("argp_deg", pa.float64()),
        ("mean_anomaly_deg", pa.float64()),
        ("bstar_per_earth_radii", pa.float64()),
        ("ndot_tle_rev_per_day2", pa.float64()),
        ("nddot_tle_rev_per_day3", pa.float64()),
        ("ephemeris_type", pa.int64()),
        ("element_set_no", pa.int64()),
        ("rev_at_epoch", pa.int64()),
        ("sma_km", pa.float64()),
        ("sma_alt_km", pa.float64()),
        ("perigee_alt_km", pa.float64()),
        ("apogee_alt_km", pa.float64()),
        ("line1", pa.string()),
        ("line2", pa.string()),
        ("lines_synthesized", pa.bool_()),
        ("source_file", pa.string()),
        ("source_line", pa.int64()),
    ],
    metadata={"leonid.tle_schema_version": SCHEMA_VERSION, "leonid.partition_key": "norad_id"},
)
assert [f.name for f in TIDY_SCHEMA] == [c for c in TIDY_COLUMNS if c != "norad_id"]

_PART_FILE = "data.parquet"


def _partition_dir(store: Path, norad_id: int) -> Path:
    return store / f"norad_id={int(norad_id)}"


def write_object(store_dir: str | Path, norad_id: int, df: pd.DataFrame) -> Path:
    """Write (replace) one object's tidy table as ``STORE/norad_id=<id>/data.parquet``.

    Raises ``ValueError`` if the table holds rows of another NORAD id or lacks columns.
    """
    store = Path(store_dir)
    missing = [c for c in TIDY_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"table for NORAD {norad_id} lacks tidy columns {missing}")
    ids = np.unique(df["norad_id"].to_numpy())
    if len(ids) and (len(ids) > 1 or int(ids[0]) != int(norad_id)):
        raise ValueError(f"table for NORAD {norad_id} holds rows of NORAD ids {ids.tolist()}")
    body = df[[f.name for f in TIDY_SCHEMA]].reset_index(drop=True)
    table = pa.Table.from_pandas(body, schema=TIDY_SCHEMA, preserve_index=False)
    final = _partition_dir(store, norad_id) / _PART_FILE
    with atomic_output(final) as tmp:
        pq.write_table(table, tmp, compression="zstd")
    return final


def write_store(store_dir: str | Path, data: pd.DataFrame | Mapping[int, pd.DataFrame]) -> list[Path]:
    """Write tidy tables (one combined table, or ``{norad_id: table}``) partition by partition."""
    histories = split_by_object(data) if isinstance(data, pd.DataFrame) else data
    return [write_object(store_dir, nid, df) for nid, df in sorted(histories.items())]


def write_report(store_dir: str | Path, report: IngestReport) -> Path:
    """Store ``report`` as ``STORE/_ingest_report.json`` (atomically)."""
    data = json.dumps(report.to_dict(), indent=1, default=str).encode()
    return atomic_write_bytes(Path(store_dir) / "_ingest_report.json", data)


def _from_table(table: pa.Table, norad_id: int | None = None) -> pd.DataFrame:
    df = table.to_pandas()
    if norad_id is not None:
        df.insert(0, "norad_id", np.int64(norad_id))
    df["norad_id"] = df["norad_id"].astype("int64")
    df["epoch"] = df["epoch"].astype("datetime64[ns]")
    for c in ("object_name", "classification", "intldes", "line1", "line2", "source_file"):
        df[c] = df[c].astype(object).where(df[c].notna(), None)
    return df[TIDY_COLUMNS].reset_index(drop=True)


def read_object(store_dir: str | Path, norad_id: int) -> pd.DataFrame:
    """One object's tidy table (sorted by epoch). ``FileNotFoundError`` names the path."""
    path = _partition_dir(Path(store_dir), norad_id) / _PART_FILE
    if not path.exists():
        raise FileNotFoundError(f"no stored TLE history for NORAD {norad_id} ({path})")
    return _from_table(pq.read_table(path), norad_id)


def list_objects(store_dir: str | Path) -> list[int]:
    """NORAD ids present in the store (sorted)."""
    store = Path(store_dir)
    if not store.is_dir():
        raise FileNotFoundError(f"TLE store {store} does not exist")
    out = []
    for p in store.iterdir():
        if p.is_dir() and p.name.startswith("norad_id=") and (p / _PART_FILE).exists():
            out.append(int(p.name.split("=", 1)[1]))
    return sorted(out)


def read_store(store_dir: str | Path, norad_ids: Iterable[int] | None = None) -> pd.DataFrame:
    """All (or the listed) objects as one tidy table, via pyarrow.dataset with Hive
    partitioning (sorted by NORAD id then epoch).  Unknown ids raise ``FileNotFoundError``."""
    store = Path(store_dir)
    available = list_objects(store)
    if norad_ids is not None:
        wanted = sorted({int(i) for i in norad_ids})
        absent = sorted(set(wanted) - set(available))
        if absent:
            raise FileNotFoundError(f"TLE store {store} has no history for NORAD {absent[:20]}")
    if not available:
        return empty_tidy_table()
    part = pads.partitioning(pa.schema([("norad_id", pa.int64())]), flavor="hive")
    ds = pads.dataset(str(store), format="parquet", partitioning=part, schema=TIDY_SCHEMA.append(pa.field("norad_id", pa.int64())))
    filt = None if norad_ids is None else pads.field("norad_id").isin(wanted)
    df = _from_table(ds.to_table(filter=filt))
    return df.sort_values(["norad_id", "epoch"], kind="stable").reset_index(drop=True)


# ---------------------------------------------------------------------------
# histories directories
# ---------------------------------------------------------------------------

_EXT_FORMAT = {".tle": "3le", ".csv": "spacetrack-gp-history-csv", ".json": "gp-history-json"}
_FORMAT_EXTS = {
    "3le": (".tle", ".3le", ".txt"),
    "tle": (".tle", ".3le", ".txt"),
    "2le": (".tle", ".2le", ".txt"),
    "spacetrack-gp-history-csv": (".csv",),
    "gp-history-csv": (".csv",),
    "omm-csv": (".csv",),
    "gp-history-json": (".json",),
    "spacetrack-gp-history-json": (".json",),
    "omm-json": (".json",),
}
INDEX_REQUIRED = ("norad_id", "decay_date")


@dataclass
class HistorySet:
    """A loaded histories directory.

    ``index``: the index table (``norad_id`` int, ``decay_date`` datetime64[ns] or NaT,
    plus the optional columns as read); ``histories``: ``{norad_id: tidy table}`` for every
    object that yielded at least one element set; ``report``: merged ingest report with
    per-object problems.
    """

    index: pd.DataFrame
    histories: dict[int, pd.DataFrame] = field(default_factory=dict)
    report: IngestReport = field(default_factory=IngestReport)


def _problem(report: IngestReport, strict: bool, norad_id, source, reason) -> None:
    p = ObjectProblem(None if norad_id is None else int(norad_id), str(source), reason)
    if strict:
        raise TLEFormatError(p)
    report.object_problems.append(p)


def _read_index(path: Path) -> list[tuple[int, dict | BadRecord]]:
    """``(line, row)`` per index line (one physical line each: a damaged row costs that
    object only); a row that is not a record is a :class:`~leonid_core.records.BadRecord`."""
    if not path.exists():
        raise FileNotFoundError(f"histories directory index {path} not found")
    header, records = csv_records(read_text_file(path), str(path), INDEX_REQUIRED, "histories index")
    if not header:
        raise ValueError(f"{path}: empty index (expected a header with {', '.join(INDEX_REQUIRED)})")
    return [(line, rec if isinstance(rec, BadRecord) else {k: (v or "").strip() for k, v in rec.items()})
            for line, rec in records]


#: NORAD catalogue numbers are positive 9-digit integers at most (Space-Track)
MAX_NORAD_ID = 999_999_999
#: Plausible decay dates in an index (Sputnik 1 .. 2100)
DECAY_DATE_RANGE = (pd.Timestamp("1957-10-04"), pd.Timestamp("2100-01-01"))


def _index_problem(row: dict) -> str | None:
    """Why an index row cannot be used (NORAD id, decay date), or None."""
    text = row["norad_id"]
    if not (text.isdigit() and 1 <= int(text) <= MAX_NORAD_ID):
        return f"norad_id {text!r} is not an integer in 1..{MAX_NORAD_ID}"
    dd = row.get("decay_date") or ""
    if dd:
        try:
            t = pd.Timestamp(dd)
        except (ValueError, OverflowError):
            t = None
        if t is None or t is pd.NaT or t.tzinfo is not None or not DECAY_DATE_RANGE[0] <= t < DECAY_DATE_RANGE[1]:
            return f"decay_date {dd!r} is not a date in 1957-10-04 .. 2100"
    return None


@dataclass(frozen=True)
class HistoryEntry:
    """One indexed object whose history file exists: ``path`` and its ``fmt``; ``row`` is
    its index row (strings as read); ``source`` is ``index.csv:line``."""

    norad_id: int
    path: Path
    fmt: str
    row: dict
    source: str


def embedded_sample_dir() -> Path:
    """The small real sample of decayed objects shipped with the package (index.csv + histories/)."""
    return Path(__file__).resolve().parents[1] / "data" / "sample_histories"


def resolve_histories_dir(
    directory: str | Path, *, strict: bool = False, norad_ids: Iterable[int] | None = None
) -> tuple[list[HistoryEntry], pd.DataFrame, IngestReport]:
    """Read a histories directory's ``index.csv`` and find each object's history file,
    without parsing the histories: ``(entries, index table, report)``.

    Object problems go to ``report`` (bad or repeated ids, unknown format, missing file,
    files not listed in the index); ``strict=True`` raises at the first. ``norad_ids``
    restricts the entries (the index table keeps every valid row).
    """
    root = Path(directory)
    index_path = root / "index.csv"
    hist_dir = root / "histories"
    rows = _read_index(index_path)
    wanted = None if norad_ids is None else {int(i) for i in norad_ids}
    report = IngestReport()
    entries: list[HistoryEntry] = []
    seen: set[int] = set()
    index_rows = []
    for line, row in rows:
        src = f"{index_path}:{line}"
        if isinstance(row, BadRecord):
            _problem(report, strict, None, src, f"unreadable index row: {row}")
            continue
        why = _index_problem(row)
        if why is not None:
            nid = int(row["norad_id"]) if row["norad_id"].isdigit() and int(row["norad_id"]) <= MAX_NORAD_ID else None
            _problem(report, strict, nid, src, why)
            if nid is not None:
                seen.add(nid)  # listed (its history file is not "unlisted"), but unusable
            continue
        nid = int(row["norad_id"])
        if nid in seen:
            _problem(report, strict, nid, src, "NORAD id listed more than once in the index")
            continue
        seen.add(nid)
        index_rows.append({**row, "norad_id": nid})
        if wanted is not None and nid not in wanted:
            continue
        fmt = row.get("format") or ""
        if fmt:
            exts = _FORMAT_EXTS.get(fmt.lower())
            if exts is None:
                _problem(report, strict, nid, src, f"unknown history format {fmt!r} (known: {', '.join(sorted(_FORMAT_EXTS))})")
                continue
            candidates = [hist_dir / f"{nid}{e}" for e in exts]
        else:
            candidates = [hist_dir / f"{nid}{e}" for e in _EXT_FORMAT]
        found = [p for p in candidates if p.exists()]
        if not found:
            names = ", ".join(p.name for p in candidates)
            _problem(report, strict, nid, src, f"no history file ({names}) in {hist_dir}: file missing")
            continue
        path = found[0]
        entries.append(HistoryEntry(nid, path, fmt or _EXT_FORMAT[path.suffix], row, src))
    if hist_dir.is_dir():
        for p in sorted(hist_dir.iterdir()):
            stem = p.stem
            if p.is_file() and not p.name.startswith(".") and stem.isdigit() and int(stem) not in seen:
                _problem(report, strict, int(stem), p, "history file not listed in index.csv (not loaded)")
    index = pd.DataFrame(index_rows, columns=list(dict.fromkeys(["norad_id", "decay_date", *(k for r in index_rows for k in r)])))
    index["norad_id"] = index["norad_id"].astype("int64")
    index["decay_date"] = pd.to_datetime(index["decay_date"].replace("", None), errors="coerce").astype("datetime64[ns]")
    return entries, index, report


def load_histories_dir(
    directory: str | Path, *, strict: bool = False, norad_ids: Iterable[int] | None = None
) -> HistorySet:
    """Load every indexed object of a histories directory (see module docstring).

    Each history is parsed with its file's format and ``expected_norad_id`` = the
    indexed id, so element sets of other objects are quarantined.  ``norad_ids``
    restricts loading to those objects.  ``strict=True`` raises
    :class:`~leonid_core.elements.report.TLEFormatError` at the first record or object problem.
    """
    entries, index, report = resolve_histories_dir(directory, strict=strict, norad_ids=norad_ids)
    histories: dict[int, pd.DataFrame] = {}
    for e in entries:
        try:
            df, rep = parse_history_file(e.path, e.fmt, strict=strict, expected_norad_id=e.norad_id)
        except TLEFormatError:
            raise
        except ValueError as exc:  # structural problem of the whole file
            _problem(report, strict, e.norad_id, e.path, str(exc))
            continue
        report.merge(rep)
        if df.empty:
            _problem(report, strict, e.norad_id, e.path, "history yielded no valid element set")
            continue
        histories[e.norad_id] = df
    report.n_objects = len(histories)
    return HistorySet(index=index, histories=histories, report=report)


def ingest_histories_dir(
    directory: str | Path, store_dir: str | Path, *, strict: bool = False
) -> IngestReport:
    """Load a histories directory and write every object into the Parquet store, plus
    ``_ingest_report.json``.  Returns the ingest report."""
    hs = load_histories_dir(directory, strict=strict)
    write_store(store_dir, hs.histories)
    write_report(store_dir, hs.report)
    return hs.report


def read_watch_list(path: str | Path) -> list[int]:
    """The NORAD ids of a watch-list CSV (a ``norad_id`` column; other columns are notes).
    Raises InputDataError naming the file and line of a bad id; repeats are an error too."""
    import csv

    from leonid_core.errors import InputDataError

    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            if not reader.fieldnames or "norad_id" not in reader.fieldnames:
                raise InputDataError(f"{path}: a watch-list needs a norad_id column (found {reader.fieldnames})")
            ids: list[int] = []
            for line, row in enumerate(reader, start=2):
                text = (row.get("norad_id") or "").strip()
                if not text.isdigit() or int(text) < 1:
                    raise InputDataError(f"{path}:{line}: norad_id {text!r} is not a NORAD catalogue number")
                if int(text) in ids:
                    raise InputDataError(f"{path}:{line}: NORAD id {text} listed twice")
                ids.append(int(text))
    except OSError as exc:
        raise InputDataError(f"{path}: cannot read the watch-list ({exc.strerror or exc})") from None
    if not ids:
        raise InputDataError(f"{path}: the watch-list lists no object")
    return ids
