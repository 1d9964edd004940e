"""Characterisation of a backtest's test set (the whitepaper's Figures 4 and 5; pure).

For the objects a backtest set up: the mean-SMA-altitude trace of each over its prediction
year (start .. 300 km truth crossing, :func:`prediction_year_trace`), and per object its type,
start altitude, eccentricity, inclination and truth epoch, summarised by :func:`characterise`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

TRACE_COLUMNS = ("norad_id", "epoch_mjd", "days_to_truth", "sma_alt_km")
UNKNOWN_TYPE = "not given"


def prediction_year_trace(norad_id: int, table: pd.DataFrame, start_mjd: float, truth_mjd: float) -> pd.DataFrame:
    """The element sets of ``table`` (tidy TLE columns ``epoch_mjd``, ``sma_alt_km``) from the
    start to the truth crossing, with ``days_to_truth`` (negative before the crossing)."""
    t = table[(table["epoch_mjd"] >= start_mjd) & (table["epoch_mjd"] <= truth_mjd)].sort_values("epoch_mjd")
    ep = t["epoch_mjd"].to_numpy(float)
    return pd.DataFrame({"norad_id": np.full(ep.size, int(norad_id), dtype=np.int64), "epoch_mjd": ep,
                         "days_to_truth": ep - float(truth_mjd), "sma_alt_km": t["sma_alt_km"].to_numpy(float)})


def characterise(objects: pd.DataFrame) -> dict:
    """Counts and ranges of a test set: ``objects`` with ``norad_id, object_type, start_sma_alt_km,
    start_e, start_inc_deg, truth_epoch`` (and optionally ``has_discos_cb``)."""
    if objects.empty:
        return {"n_objects": 0}
    types = objects["object_type"].fillna(UNKNOWN_TYPE)
    years = pd.to_datetime(objects["truth_epoch"]).dt.year

    def rng(col):
        v = objects[col].to_numpy(float)
        return {"min": float(np.min(v)), "median": float(np.median(v)), "max": float(np.max(v))}

    out = {
        "n_objects": int(len(objects)),
        "object_types": {str(k): int(v) for k, v in types.value_counts().sort_index().items()},
        "start_sma_alt_km": rng("start_sma_alt_km"),
        "start_e": rng("start_e"),
        "start_inc_deg": rng("start_inc_deg"),
        "truth_years": {str(k): int(v) for k, v in years.value_counts().sort_index().items()},
    }
    if "has_discos_cb" in objects:
        has = objects["has_discos_cb"].astype(bool)
        out["n_with_discos_cb"] = int(has.sum())
        out["with_discos_cb_by_type"] = {str(k): int(v) for k, v in has.groupby(types).sum().items()}
    return out
