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

Filters (definitions in ``catalogs/whitepaper_filters.json``)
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

DISCOS C_B
----------
:func:`load_discos_cb`: ``C_B = C_D * xSectAvg / mass`` [m^2/kg] with ``C_D = 2.2`` from a
DISCOS object table (Parquet/CSV with ``satno``, ``mass`` [kg], ``xSectAvg`` [m^2]).
Objects with missing, zero or negative mass or area, duplicated conflicting rows, or
(for requested ids) absent from DISCOS are reported in ``problems`` -- never a silent NaN.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = [
    "DISCOS_CD",
    "RCS_ABSENT_NOTE",
    "DiscosCB",
    "FilterResult",
    "FilterStep",
    "Satcat",
    "apply_satcat_filters",
    "apply_tle_filters",
    "load_discos_cb",
    "load_satcat",
    "select_test_set",
]

#: Drag coefficient used with DISCOS areas (DRAMA/DAS convention of the whitepaper).
DISCOS_CD = 2.2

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
    """A normalised SATCAT: ``table`` (canonical columns), ``source`` and load ``notes``."""

    table: pd.DataFrame
    source: str = "<satcat>"
    notes: list[str] = field(default_factory=list)

    @property
    def has_rcs_size(self) -> bool:
        return "rcs_size" in self.table.columns


def _read_any(path: Path) -> pd.DataFrame:
    if not path.exists():
        raise FileNotFoundError(f"SATCAT file {path} not found")
    if path.suffix.lower() == ".json":
        with path.open(encoding="utf-8") as fh:
            data = json.load(fh)
        if isinstance(data, dict) and "data" in data:
            data = data["data"]
        return pd.DataFrame(data)
    if path.suffix.lower() == ".parquet":
        return pd.read_parquet(path)
    return pd.read_csv(path, dtype=str, keep_default_na=False)


def _dates(s: pd.Series, what: str, source: str) -> pd.Series:
    raw = s.astype(object).where(s.notna(), None)
    raw = raw.map(lambda v: None if v is None or str(v).strip() in ("", "None", "null", "NaT") else str(v).strip())
    out = pd.to_datetime(raw, errors="coerce", utc=False, format="mixed")
    bad = out.isna() & raw.notna()
    if bad.any():
        ex = raw[bad].iloc[:3].tolist()
        raise ValueError(f"{source}: {int(bad.sum())} unparsable {what} value(s), e.g. {ex}")
    return out.astype("datetime64[ns]")


def load_satcat(src: str | Path | pd.DataFrame, source: str | None = None) -> Satcat:
    """Load and normalise a SATCAT (path to CSV/JSON/Parquet, or a DataFrame).

    Raises ``ValueError`` naming the file when ``NORAD_CAT_ID`` / ``OBJECT_TYPE`` /
    launch / decay columns are absent, ids are not integers or duplicated, or dates
    are unparsable.
    """
    if isinstance(src, pd.DataFrame):
        raw, source = src.copy(), source or "<dataframe>"
    else:
        raw, source = _read_any(Path(src)), source or str(src)
    cols = {c.strip(): c for c in raw.columns}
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
        raise ValueError(f"{source}: SATCAT lacks columns {want} (has {list(raw.columns)[:20]})")
    notes: list[str] = []
    t = pd.DataFrame(index=raw.index)
    ids = pd.to_numeric(raw[picked["norad_id"]], errors="coerce")
    if ids.isna().any() or (ids % 1 != 0).any():
        bad = raw.loc[ids.isna() | (ids % 1 != 0), picked["norad_id"]].iloc[:3].tolist()
        raise ValueError(f"{source}: non-integer NORAD_CAT_ID values, e.g. {bad}")
    t["norad_id"] = ids.astype("int64")
    dup = t["norad_id"].duplicated()
    if dup.any():
        raise ValueError(f"{source}: NORAD_CAT_ID duplicated, e.g. {t.loc[dup, 'norad_id'].iloc[:5].tolist()}")
    for c in ("object_name", "object_id"):
        t[c] = raw[picked[c]].astype(object) if c in picked else None
    ot = raw[picked["object_type"]].astype(object).where(raw[picked["object_type"]].notna(), "")
    ot = ot.map(lambda v: str(v).strip().upper())
    t["object_type"] = ot.map(lambda v: _TYPE_ABBREV.get(v, v))
    t["launch_date"] = _dates(raw[picked["launch_date"]], "launch date", source)
    t["decay_date"] = _dates(raw[picked["decay_date"]], "decay date", source)
    if "rcs_size" in picked:
        rs = raw[picked["rcs_size"]].astype(object).where(raw[picked["rcs_size"]].notna(), None)
        t["rcs_size"] = rs.map(lambda v: None if v is None or str(v).strip() == "" else str(v).strip().upper())
        unknown = set(t["rcs_size"].dropna()) - {"SMALL", "MEDIUM", "LARGE"}
        if unknown:
            raise ValueError(f"{source}: unknown RCS_SIZE values {sorted(unknown)[:5]}")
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
    return Satcat(table=t.reset_index(drop=True), source=source, notes=notes)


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

    def report_table(self) -> pd.DataFrame:
        """The steps as a DataFrame (columns filter, description, removed, remaining, applied, note)."""
        return pd.DataFrame([asdict(s) for s in self.steps])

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


def _defs(definitions: dict | str | Path | None) -> dict:
    if definitions is None:
        from catalogs import load_filter_definitions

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


# ---------------------------------------------------------------------------
# DISCOS ballistic coefficients
# ---------------------------------------------------------------------------


@dataclass
class DiscosCB:
    """DISCOS-derived ballistic coefficients.

    ``table``: ``norad_id, name, mass_kg, xsect_avg_m2, cb_m2_per_kg`` for objects with
    usable data; ``problems``: ``norad_id, reason`` for objects without;
    ``n_rows``/``n_without_norad_id``: rows read / rows without a NORAD id (not addressable).
    """

    table: pd.DataFrame
    problems: pd.DataFrame
    source: str
    cd: float = DISCOS_CD
    n_rows: int = 0
    n_without_norad_id: int = 0

    def cb_m2_per_kg(self, norad_id: int) -> float:
        """C_B of one object; ``KeyError`` with the reason when it has none."""
        hit = self.table.loc[self.table["norad_id"] == int(norad_id), "cb_m2_per_kg"]
        if len(hit):
            return float(hit.iloc[0])
        why = self.problems.loc[self.problems["norad_id"] == int(norad_id), "reason"]
        reason = why.iloc[0] if len(why) else "not in DISCOS"
        raise KeyError(f"NORAD {norad_id}: no DISCOS C_B ({reason}; {self.source})")

    def as_mapping(self) -> dict[int, float]:
        """``{norad_id: C_B [m^2/kg]}`` for every object with usable data."""
        return dict(zip(self.table["norad_id"].tolist(), self.table["cb_m2_per_kg"].tolist()))

    def summary(self) -> dict:
        return {
            "source": self.source,
            "cd": self.cd,
            "n_rows": self.n_rows,
            "n_without_norad_id": self.n_without_norad_id,
            "n_with_cb": len(self.table),
            "n_problems": len(self.problems),
            "problems_by_reason": self.problems["reason"].value_counts().to_dict(),
        }


def load_discos_cb(
    path: str | Path, norad_ids: Iterable[int] | None = None, cd: float = DISCOS_CD
) -> DiscosCB:
    """C_B = ``cd`` * xSectAvg / mass [m^2/kg] per NORAD id from a DISCOS object table.

    ``path``: Parquet (or CSV) with columns ``satno``, ``mass`` [kg], ``xSectAvg`` [m^2]
    (``name`` optional).  ``norad_ids``: restrict to these; requested ids absent from the
    file are reported ``not in DISCOS``.  Problem reasons: ``mass missing``,
    ``mass not positive``, ``xSectAvg missing``, ``xSectAvg not positive``,
    ``conflicting duplicate DISCOS rows``.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"DISCOS table {path} not found")
    cols = ["satno", "mass", "xSectAvg", "name"]
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        have = set(pq.read_schema(path).names)
        missing = [c for c in cols[:3] if c not in have]
        if missing:
            raise ValueError(f"{path}: DISCOS table lacks columns {missing}")
        raw = pd.read_parquet(path, columns=[c for c in cols if c in have])
    else:
        raw = pd.read_csv(path)
        missing = [c for c in cols[:3] if c not in raw.columns]
        if missing:
            raise ValueError(f"{path}: DISCOS table lacks columns {missing}")
    n_rows = len(raw)
    sat = pd.to_numeric(raw["satno"], errors="coerce")
    n_without = int(sat.isna().sum())
    raw = raw.loc[sat.notna()].copy()
    raw["norad_id"] = sat[sat.notna()].astype("int64")
    if "name" not in raw:
        raw["name"] = None
    if norad_ids is not None:
        wanted = sorted({int(i) for i in norad_ids})
        raw = raw[raw["norad_id"].isin(wanted)]
    mass = pd.to_numeric(raw["mass"], errors="coerce")
    area = pd.to_numeric(raw["xSectAvg"], errors="coerce")
    reason = np.select(
        [mass.isna(), mass <= 0, area.isna(), area <= 0],
        ["mass missing", "mass not positive", "xSectAvg missing", "xSectAvg not positive"],
        default="",
    )
    t = pd.DataFrame(
        {
            "norad_id": raw["norad_id"].to_numpy(),
            "name": raw["name"].astype(object).to_numpy(),
            "mass_kg": mass.to_numpy(dtype=float),
            "xsect_avg_m2": area.to_numpy(dtype=float),
            "reason": reason,
        }
    )
    t["cb_m2_per_kg"] = np.where(t["reason"] == "", cd * t["xsect_avg_m2"] / t["mass_kg"], np.nan)
    # duplicated NORAD ids: identical usable values collapse, otherwise all rows are problems
    problems = [t.loc[t["reason"] != "", ["norad_id", "reason"]]]
    good = t[t["reason"] == ""]
    dup_ids = good["norad_id"][good["norad_id"].duplicated(keep=False)].unique()
    conflicting = [i for i in dup_ids if good.loc[good["norad_id"] == i, "cb_m2_per_kg"].nunique() > 1]
    if conflicting:
        problems.append(pd.DataFrame({"norad_id": conflicting, "reason": "conflicting duplicate DISCOS rows"}))
        good = good[~good["norad_id"].isin(conflicting)]
    good = good.drop_duplicates("norad_id")
    if norad_ids is not None:
        absent = sorted(set(wanted) - set(t["norad_id"]))
        if absent:
            problems.append(pd.DataFrame({"norad_id": absent, "reason": "not in DISCOS"}))
    prob = pd.concat(problems, ignore_index=True)
    prob = prob[~prob["norad_id"].isin(good["norad_id"])].drop_duplicates("norad_id")
    return DiscosCB(
        table=good.drop(columns="reason").sort_values("norad_id").reset_index(drop=True),
        problems=prob.sort_values("norad_id").reset_index(drop=True),
        source=str(path),
        cd=cd,
        n_rows=n_rows,
        n_without_norad_id=n_without,
    )
