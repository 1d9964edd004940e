"""TLE-estimated against catalog (DISCOS) ballistic coefficients: per-object scores side by side.

The whitepaper's "Comparison against other Lifetime Tools" (Figures 18 / 19) backtests the
same objects twice, once with C_B estimated from the element sets and once with the catalog
C_B DRAMA / DAS users take (DISCOS ``2.2 * xSectAvg / mass``), with known space weather.
:func:`compare_scores` pairs the per-object score tables of the two runs (the tables of
:func:`leonid_core.backtest.report.score_predictions`) on the objects both scored and
summarises them: median CRPS both ways and their ratio (catalog / TLE, > 1 means the catalog
C_B predicts worse), the same for the nominal-case absolute error (the whitepaper's figures
are nominal runs), and the catalog / TLE C_B ratio.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

#: per-object columns taken from each score table (suffixed ``_tle`` / ``_<catalog source>``)
PAIRED_COLUMNS = ("crps_days", "crps_pct", "median_error_days", "nominal_error_days", "rank_percentile",
                  "cb_m2_per_kg")


def compare_scores(tle: pd.DataFrame, catalog: pd.DataFrame, catalog_source: str = "discos"
                   ) -> tuple[pd.DataFrame, dict]:
    """(per-object table, summary) of two score tables of ONE scenario (see module docstring).

    ``tle`` / ``catalog``: per-object scores with ``norad_id`` and :data:`PAIRED_COLUMNS`
    (plus ``remaining_days``). Objects scored by only one side are counted, not compared.
    ValueError when the tables mix scenarios or share no object.
    """
    scen = set(tle["scenario"]) | set(catalog["scenario"])
    if len(scen) != 1:
        raise ValueError(f"score tables of different scenarios {sorted(scen)}; compare one scenario")
    s = f"_{catalog_source}"
    a = tle[["norad_id", "remaining_days", *PAIRED_COLUMNS]].add_suffix("_tle").rename(
        columns={"norad_id_tle": "norad_id", "remaining_days_tle": "remaining_days"})
    b = catalog[["norad_id", *PAIRED_COLUMNS]].add_suffix(s).rename(columns={f"norad_id{s}": "norad_id"})
    both = a.merge(b, on="norad_id", how="inner").sort_values("norad_id").reset_index(drop=True)
    if both.empty:
        raise ValueError("no object was scored with both C_B sources")
    for side in ("_tle", s):
        both[f"nominal_abs_error_days{side}"] = both[f"nominal_error_days{side}"].abs()
    both["cb_ratio"] = both[f"cb_m2_per_kg{s}"] / both["cb_m2_per_kg_tle"]
    both["crps_ratio"] = both[f"crps_days{s}"] / both["crps_days_tle"]
    med = {side: float(both[f"crps_days{side}"].median()) for side in ("_tle", s)}
    nom = {side: float(both[f"nominal_abs_error_days{side}"].median()) for side in ("_tle", s)}
    summary = {
        "scenario": next(iter(scen)),
        "catalog_source": catalog_source,
        "n_scored_tle": int(tle["norad_id"].nunique()),
        f"n_scored{s}": int(catalog["norad_id"].nunique()),
        "n_common": int(len(both)),
        "median_crps_days_tle": med["_tle"],
        f"median_crps_days{s}": med[s],
        "ratio_median_crps": _ratio(med[s], med["_tle"]),
        "p90_crps_days_tle": float(both["crps_days_tle"].quantile(0.9)),
        f"p90_crps_days{s}": float(both[f"crps_days{s}"].quantile(0.9)),
        "median_crps_pct_tle": float(both["crps_pct_tle"].median()),
        f"median_crps_pct{s}": float(both[f"crps_pct{s}"].median()),
        "median_nominal_abs_error_days_tle": nom["_tle"],
        f"median_nominal_abs_error_days{s}": nom[s],
        "ratio_median_nominal_abs_error": _ratio(nom[s], nom["_tle"]),
        "n_catalog_better": int((both[f"crps_days{s}"] < both["crps_days_tle"]).sum()),
        "cb_ratio_median": float(both["cb_ratio"].median()),
        "cb_ratio_p10": float(both["cb_ratio"].quantile(0.1)),
        "cb_ratio_p90": float(both["cb_ratio"].quantile(0.9)),
    }
    return both, summary


def _ratio(num: float, den: float) -> float | None:
    return float(num / den) if np.isfinite(num) and np.isfinite(den) and den > 0 else None
