"""The tidy per-object element table: columns, dtypes, deduplication, splitting.

One row per element set, columns :data:`TIDY_COLUMNS`.  Identical element sets
(same NORAD id and identical epoch, ndot, nddot, BSTAR, ephemeris type, i, RAAN, e,
omega, M and mean motion fields -- i.e. differing at most in element-set number,
revolution number, checksum or name) are removed (first occurrence kept, counted in
``n_duplicates``); rows are sorted by epoch.  Distinct element sets with the same
epoch are kept and counted in ``n_epoch_conflicts``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from leonid_core.constants import R_EARTH_KM
from leonid_core.elements.report import Collector, IngestReport
from leonid_core.timeutil import datetime64_to_mjd

__all__ = ["DEDUP_COLUMNS", "TIDY_COLUMNS", "altitudes_from_sma", "empty_tidy_table", "finalize", "split_by_object"]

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


def finalize(col: Collector) -> tuple[pd.DataFrame, IngestReport]:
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
