"""Scoring the MSFC solar-cycle forecasts against what happened.

The "framework for scoring solar-cycle forecasts" of the whitepaper: every row of
every issue (its 13-month smoothed F10.7 at 5/50/95 %) is compared with the
*observed* 13-month smoothed F10.7 of that month, computed with the standard
smoothing (:func:`leonid_core.spaceweather.climatology.smooth13`: half weights at the
ends) from monthly means of the observed daily F10.7 (complete months only).

Lead time = row month - issue month, in months (-6 for the first row, which is
already partly an estimate: its smoothing window reaches month M). A row is
scored only when its observed smoothed value exists (all 13 months observed).

Per row: ``error_sfu = p50 - observed`` (positive = forecast too high),
``inside_5_95`` (p5 <= observed <= p95), ``z`` the error in units of the side's
sigma (split normal, see :func:`leonid_core.spaceweather.solar_forecast.issue_sigma`), so a
calibrated forecast has |z| <= 1.6449 in 90 % of rows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from leonid_core.spaceweather.solar_forecast import issue_sigma
from leonid_core.spaceweather.msfc import MsfcArchive
from leonid_core.spaceweather.climatology import observed_smoothed_f107


def score_issues(archive: MsfcArchive, obs_months, obs_smoothed_sfu, sigma_mode: str = "split") -> pd.DataFrame:
    """One row per (issue, forecast month) that has an observed smoothed value.

    Columns: issue, issue_month, month, lead_months, f107_p5, f107_p50, f107_p95,
    observed_sfu, error_sfu, abs_error_sfu, inside_5_95, above_p95, below_p5, z.
    """
    obs_months = np.asarray(obs_months, dtype="datetime64[M]")
    obs = np.asarray(obs_smoothed_sfu, dtype=float)
    first = obs_months[0]
    n_obs = obs_months.size
    frames = []
    for iss in archive:
        pos = (iss.months - first).astype(int)
        ok = (pos >= 0) & (pos < n_obs)
        val = np.full(iss.months.size, np.nan)
        val[ok] = obs[pos[ok]]
        if not np.array_equal(obs_months[pos[ok]], iss.months[ok]):
            raise ValueError("score_issues: observed months must be a consecutive monthly grid")
        have = np.isfinite(val)
        if not np.any(have):
            continue
        sp, sm = issue_sigma(iss, sigma_mode)
        err = iss.f107_p50 - val
        sig = np.where(val >= iss.f107_p50, sp, sm)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(sig > 0, (val - iss.f107_p50) / sig, np.nan)
        frames.append(
            pd.DataFrame(
                {
                    "issue": iss.name,
                    "issue_month": np.repeat(iss.issue_month, have.sum()).astype("datetime64[s]"),
                    "month": iss.months[have].astype("datetime64[s]"),
                    "lead_months": iss.lead_months()[have],
                    "f107_p5": iss.f107_p5[have],
                    "f107_p50": iss.f107_p50[have],
                    "f107_p95": iss.f107_p95[have],
                    "observed_sfu": val[have],
                    "error_sfu": err[have],
                    "abs_error_sfu": np.abs(err[have]),
                    "inside_5_95": (iss.f107_p5[have] <= val[have]) & (val[have] <= iss.f107_p95[have]),
                    "above_p95": val[have] > iss.f107_p95[have],
                    "below_p5": val[have] < iss.f107_p5[have],
                    "z": z[have],
                }
            )
        )
    if not frames:
        raise ValueError("score_issues: no issue month has an observed 13-month smoothed value")
    return pd.concat(frames, ignore_index=True)


def summarise_by_lead(table: pd.DataFrame) -> pd.DataFrame:
    """Per lead time [months]: n_rows, n_issues, median_abs_error_sfu, mean_error_sfu (bias),
    rmse_sfu, p90_abs_error_sfu, calibration_5_95 (fraction inside; 0.90 if calibrated),
    frac_above_p95, frac_below_p5."""
    g = table.groupby("lead_months")
    out = pd.DataFrame(
        {
            "n_rows": g.size(),
            "n_issues": g["issue"].nunique(),
            "median_abs_error_sfu": g["abs_error_sfu"].median(),
            "mean_error_sfu": g["error_sfu"].mean(),
            "rmse_sfu": g["error_sfu"].apply(lambda e: float(np.sqrt(np.mean(np.square(e))))),
            "p90_abs_error_sfu": g["abs_error_sfu"].quantile(0.9),
            "calibration_5_95": g["inside_5_95"].mean(),
            "frac_above_p95": g["above_p95"].mean(),
            "frac_below_p5": g["below_p5"].mean(),
        }
    )
    return out.reset_index()


#: First month of each solar cycle (SILSO minima of the 13-month smoothed sunspot number:
#: 1996-08, 2008-12, 2019-12); an issue belongs to the cycle in progress in its issue month.
SOLAR_CYCLE_STARTS = {23: "1996-08", 24: "2008-12", 25: "2019-12"}


def solar_cycle_of(months) -> np.ndarray:
    """Solar cycle number (23, 24, 25; 22 before 1996-08) of months (datetime64)."""
    m = np.asarray(months).astype("datetime64[M]")
    starts = np.array(list(SOLAR_CYCLE_STARTS.values()), dtype="datetime64[M]")
    first = min(SOLAR_CYCLE_STARTS)
    return first - 1 + np.searchsorted(starts, m, side="right")


def summarise_by_cycle(table: pd.DataFrame) -> pd.DataFrame:
    """:func:`summarise_by_lead` per solar cycle of the issue month: a ``cycle`` column first."""
    cyc = solar_cycle_of(table["issue_month"].to_numpy())
    parts = [summarise_by_lead(table[cyc == c]).assign(cycle=int(c)) for c in np.unique(cyc)]
    out = pd.concat(parts, ignore_index=True)
    return out[["cycle"] + [c for c in out.columns if c != "cycle"]]


def write_table(df: pd.DataFrame, path) -> Path:
    """Write a score table as CSV (``.csv``) or Parquet (``.parquet``); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".csv":
        df.to_csv(path, index=False)
    elif path.suffix == ".parquet":
        df.to_parquet(path, index=False)
    else:
        raise ValueError(f"{path}: unsupported table format (use .csv or .parquet)")
    return path


def score_archive(archive: MsfcArchive, history, sigma_mode: str = "split"):
    """(row table, summary by lead) for an archive against a SpaceWeatherHistory's observed F10.7."""
    months, smoothed, _ = observed_smoothed_f107(history)
    table = score_issues(archive, months, smoothed, sigma_mode=sigma_mode)
    return table, summarise_by_lead(table)
